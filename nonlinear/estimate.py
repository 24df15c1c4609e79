"""simulate and find_periodic with error bars: ``counterbend.nonlinear.simulate`` and
``counterbend.nonlinear.find_periodic``.

Without ``error_estimate`` these are :func:`.simulation.simulate` and
:func:`.simulation.find_periodic`.  With it, the run at N is the ordinary one, and its
coarse levels (N/4, N/2, and N/4 at tenfold tighter tolerances: :mod:`.errorbars`) run
afterwards as one batch (:func:`.batch.simulate_companions`,
:func:`.batch.periodic_companions`, the same integrator steps as one at a time) before
the result is finished: analysed, extrapolated, written.  This layer sits above the
batch, which itself runs single problems through the driver (:mod:`.simulation`).
"""
from __future__ import annotations

import functools
import inspect
import time

from . import simulation
from .batch import periodic_companions, simulate_companions
from .errorbars import apply_estimate
from .simulation import (check_error_estimate, check_periodic_inputs, default_warmup, run_scene,
                         simulate_options)
from .stops import RunStatus, SignalStop

__all__ = ["find_periodic", "simulate"]


@functools.wraps(simulation.simulate)
def simulate(params, scene, *args, numerics=None, recording=None, start=None, trackers=(),
             **options):
    num, rec, st = simulate_options(*args, numerics=numerics, recording=recording, start=start,
                                    **options)
    levels = check_error_estimate(params, scene, num, st)
    if not levels:
        return run_scene(params, scene, num, rec, st, trackers)
    stops = [tr for tr in trackers if isinstance(tr, SignalStop)]

    def companions(run, status):
        try:
            run.estimate, = simulate_companions(
                [(params, scene, levels, run.integ.rtol, run.integ.atol)], rec.n_frames,
                rec.frame_interval, num.max_steps, num.method, num.grid, num.grading, stops)
        except KeyboardInterrupt:
            run.estimate = None
            return RunStatus.FAILED.text("interrupted")
        reason = next((tr.reason for tr in stops if tr.requested), None)
        if reason is not None:        # SIGTERM or Ctrl-C during the coarse levels
            run.estimate = None
            return RunStatus.FAILED.text(reason)
        return status

    return run_scene(params, scene, num, rec, st, trackers, companions)


simulate.__module__ = __name__


_PERIODIC = inspect.signature(simulation.find_periodic)


@functools.wraps(simulation.find_periodic)
def find_periodic(params, scene, *args, **kwargs):
    a = _PERIODIC.bind(params, scene, *args, **kwargs)
    a.apply_defaults()
    kw = dict(a.arguments)
    error_estimate = kw.pop("error_estimate")
    levels = check_periodic_inputs(*(kw[k] for k in (
        "params", "scene", "N", "rtol", "atol", "method", "tol", "maxiter", "n_frames", "warmup",
        "solver", "grid", "grading")), error_estimate)
    t0 = time.perf_counter()
    res, info = simulation.find_periodic(**kw)
    if levels:
        warmup = kw["warmup"] if kw["warmup"] is not None else default_warmup(scene, kw["initial"])
        (found, converged), = periodic_companions(
            [(params, scene, levels, kw["rtol"], kw["atol"], kw["tol"], warmup)], kw["maxiter"],
            kw["solver"], kw["method"], kw["grid"], kw["grading"])
        info["converged"] = info["converged"] and converged
        info["error_estimate"] = apply_estimate(res, **found)
        info["wall_s"] = time.perf_counter() - t0
    return res, info


find_periodic.__module__ = __name__
