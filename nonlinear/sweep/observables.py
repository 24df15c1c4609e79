"""What a sweep records per case, and how one case is run (inside a worker process).

A driven scene (actuation, transverse drive) on the default route is solved for its
periodic orbit by shooting (:func:`counterbend.nonlinear.find_periodic`) from the linear
periodic solution; the last beat gives the nonlinear values, ``counterbend.linear`` (or
the transverse drive's linear solution) the linear ones at the same tip segment
``s_N = (N - 1/2)/N``. Relative deviation = (nonlinear - linear) / |linear|.

What a case records beyond the route's values and the solver's counters is the scene's
(:meth:`Scene.sweep_observables`, :meth:`Scene.sweep_values`, ``Scene.sweep_estimated``).
"""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Optional, Union, cast

from ..batch import METHOD, batchable, find_periodic_batch, simulate_batch
from ..estimate import find_periodic, simulate
from ..limit_cycle import NoCycleError, find_limit_cycle
from ..result import PeriodicInfo, SimulationResult
from ..scenefile import KeyReader, SceneSpec, parse_scene
from ..scenes import Scene, scene_class, scene_classes
from ..simulation import SimulationFailed

__all__ = ["batch_key", "observables_for", "describe", "is_text", "run_case", "run_cases"]

#: name -> description (netCDF long_name); per route and scene kind below
STATS = {
    "wall_s": "wall time of the case (periodic route: shooting and final beat), s",
    "steps": "integrator steps of the run (periodic route: of the final beat)",
    "nfev": "right-hand-side evaluations of the run (periodic route: of the final beat)",
    "njev": "Jacobian evaluations of the run (periodic route: of the final beat)",
    "nlu": "matrix factorisations of the run (periodic route: of the final beat)",
}
#: the periodic route's own (the orbit solve)
PERIODIC = {
    "converged": "periodic orbit solve converged (1) or not (0)",
    "map_evaluations": "one-beat map evaluations of the periodic orbit solve",
}
#: the simulate route's own
SIMULATED = {
    "tip_angle": "tip segment's angle at the end of the run, rad",
}
#: the limit-cycle route's own (an autonomous scene: find_limit_cycle)
LIMIT_CYCLE = {
    "period": "period of the limit cycle, in the scene's time unit",
    "frequency": "angular frequency 2 pi / period of the limit cycle",
    "amplitude": "first-harmonic amplitude of the tip angle on the cycle, rad",
    "tip_range": "half the peak-to-peak range of the tip angle on the cycle, rad",
    "direction": "wave direction on the cycle: +1 base to tip, -1 tip to base, 0 none",
    "stable": "Floquet stability: 1 stable, 0 unstable, nan undetermined (within the error)",
    "stability_margin": "1 - max |non-trivial Floquet multiplier| (> 0: inside the unit circle)",
    "multiplier_error": "largest numerical error of the reported Floquet multipliers",
    "converged": "Newton on (state, period) converged to a cycle (1) or not (0)",
    "newton_iterations": "Newton steps of the cycle search",
    "integrations": "flows integrated by the cycle search (transient, Newton, multipliers)",
}
ERROR = "estimated absolute error of the extrapolated {} (error_estimate)"
REGIME = ("how the error of {} was obtained: 'asymptotic' (second order observed), "
          "'pre-asymptotic (observed order p)', ... (counterbend.nonlinear.errorbars)")


def is_text(name: str) -> bool:
    """Whether a recorded value is a string (the error estimate's regime flags)."""
    return name.endswith("_regime")


def observables_for(kind: str, route: str, error_estimate: bool = False) -> dict[str, str]:
    """{name: description} a sweep of this scene kind and route can record (with
    ``error_estimate``: also ``<name>_error`` and ``<name>_regime`` of each extrapolated
    value)."""
    cls = scene_class(kind)
    if route == "limit_cycle":                         # find_limit_cycle's values only
        return {**LIMIT_CYCLE, "wall_s": STATS["wall_s"]}
    common = (SIMULATED if route == "simulate" else
              PERIODIC if cls.periodic else {})       # only a periodic drive has an orbit
    out = cls.sweep_observables(common)
    out.update(STATS)
    if error_estimate:
        for name in cls.sweep_estimated:
            if name in out:
                out[f"{name}_error"] = ERROR.format(name)
                out[f"{name}_regime"] = REGIME.format(name)
    return out


def describe(name: str) -> str:
    """The description of a recorded value (netCDF long_name), any scene's."""
    tables = [PERIODIC, SIMULATED, LIMIT_CYCLE, STATS] + [cls.sweep_table for cls in scene_classes().values()]
    for table in tables:
        if name in table:
            return table[name]
    for suffix, text in (("_error", ERROR), ("_regime", REGIME)):
        if name.endswith(suffix):
            return text.format(name[:-len(suffix)])
    return name


def _periodic_scene(spec):
    """The scene the periodic route shoots on: a driven scene from rest starts from the
    linear solution instead."""
    scene = spec.scene
    if getattr(scene, "start", None) == "rest" and getattr(scene, "clamp_angle", 0.0) == 0.0:
        scene = dataclasses.replace(scene, start="linear")
    return scene


def _tolerance(payload, spec, scene):
    amp = abs(scene.amplitude) or 1.0
    return payload["tol"] if payload["tol"] is not None else max(30.0 * spec.rtol, 1e-9) * amp


def _spec(payload):
    return parse_scene(payload["data"], KeyReader(payload["name"]))


def run_case(payload: dict[str, Any]) -> dict[str, Union[float, str]]:
    """Run one case (payload from :meth:`SweepSpec.payload`); returns {observable: value}.
    Raises on failure (the worker records the reason)."""
    spec = _spec(payload)
    traj = payload.get("trajectory")
    N = spec.N
    t0 = time.perf_counter()
    out: dict[str, Union[float, str]] = {}
    frames = dict(n_frames=spec.n_frames or 101, frame_interval=spec.frame_interval) if traj \
        else dict(n_frames=2)
    obs = spec.observables if traj else ()
    if payload["route"] == "limit_cycle":
        return _limit_cycle_case(payload, spec, t0)
    if payload["route"] == "periodic":
        scene = _periodic_scene(spec)
        res, info = find_periodic(spec.params, scene, N=N, rtol=spec.rtol, atol=spec.atol,
                                  method=spec.method, tol=_tolerance(payload, spec, scene),
                                  maxiter=payload["maxiter"], n_frames=2, grid=spec.grid,
                                  grading=spec.grading, error_estimate=spec.error_estimate)
        out.update(converged=float(info.converged), map_evaluations=float(info.map_evaluations))
        if traj:
            simulate(spec.params, dataclasses.replace(scene, periods=1.0), N=N, rtol=spec.rtol,
                     atol=spec.atol, method=spec.method, initial=res.theta[0], output=traj,
                     overwrite=True, observables=obs, grid=spec.grid, grading=spec.grading,
                     **frames)
    else:
        try:
            res = simulate(spec.params, spec.scene, N=N, rtol=spec.rtol, atol=spec.atol,
                           method=spec.method, observables=obs, output=traj, overwrite=True,
                           grid=spec.grid, grading=spec.grading,
                           error_estimate=spec.error_estimate, **frames)
        except SimulationFailed as exc:
            raise RuntimeError(str(exc)) from None
        out["tip_angle"] = float(res.theta[-1, -1])
    return _values(payload, spec, res, out, time.perf_counter() - t0)


def _limit_cycle_case(payload: dict[str, Any], spec: SceneSpec,
                      t0: float) -> dict[str, Union[float, str]]:
    """One case of the limit-cycle route: find_limit_cycle on the scene as given."""
    kw: dict[str, Any] = {"maxiter": payload["maxiter"]}
    if payload["tol"] is not None:
        kw["tol"] = payload["tol"]
    try:
        c = find_limit_cycle(spec.params, spec.scene, N=spec.N, rtol=spec.rtol,
                             atol=spec.atol, method=spec.method, grid=spec.grid,
                             grading=spec.grading, **kw)
    except NoCycleError:              # the quiescent state is stable here: no cycle, not a fault
        out: dict[str, Union[float, str]] = dict(amplitude=0.0, tip_range=0.0, converged=0.0)
    else:
        out = dict(period=c.period, frequency=c.frequency, amplitude=c.amplitude,
                   tip_range=c.tip_range, direction=float(c.direction),
                   stable={"stable": 1.0, "unstable": 0.0}.get(c.stability, math.nan),
                   stability_margin=c.stability_margin,
                   multiplier_error=float(max(c.multiplier_errors, default=math.nan)),
                   converged=float(c.converged), newton_iterations=float(c.newton_iterations),
                   integrations=float(c.integrations))
    out["wall_s"] = time.perf_counter() - t0
    return {k: out.get(k, math.nan) for k in payload["observables"]}


def batch_key(payload: dict[str, Any]) -> Optional[tuple[Any, ...]]:
    """Cases with the same key can run as one batch (:func:`run_cases`); None: alone
    (a trajectory file to write, or a problem no compiled batch covers)."""
    if payload.get("trajectory") or payload["route"] == "limit_cycle":
        return None
    try:
        spec = _spec(payload)
        scene = _periodic_scene(spec) if payload["route"] == "periodic" else spec.scene
        if not batchable(spec.params, scene, spec.N, spec.method, spec.grid, spec.grading):
            return None
    except Exception:                 # the case's own run reports it
        return None
    return (payload["route"], spec.N, spec.rtol, spec.atol, spec.method, spec.grid,
            spec.grading, payload["maxiter"], tuple(payload["observables"]),
            spec.error_estimate)


def run_cases(payloads: list[dict[str, Any]]) -> list[Union[dict[str, Union[float, str]], Exception]]:
    """Run cases of one :func:`batch_key` as one batch (:mod:`counterbend.nonlinear.batch`);
    returns one {observable: value} or exception per case.  A case that fails in the
    batch is rerun alone, so that its failure reads exactly as :func:`run_case`'s; the
    others are the same numbers as run alone (the same integrator steps)."""
    specs = [_spec(p) for p in payloads]
    first, route = specs[0], payloads[0]["route"]
    t0 = time.perf_counter()
    params = [s.params for s in specs]
    if route == "periodic":
        scenes = [_periodic_scene(s) for s in specs]
        tols = [_tolerance(p, s, sc) for p, s, sc in zip(payloads, specs, scenes)]
        out = find_periodic_batch(params, scenes, N=first.N, rtol=first.rtol, atol=first.atol,
                                  tol=tols, maxiter=payloads[0]["maxiter"], n_frames=2,
                                  observables=(), method=METHOD, grid=first.grid, grading=first.grading,
                                  error_estimate=first.error_estimate)
    else:
        out = simulate_batch(params, [s.scene for s in specs], N=first.N, rtol=first.rtol,
                             atol=first.atol, n_frames=2, observables=(), method=METHOD,
                             grid=first.grid,
                             grading=first.grading, error_estimate=first.error_estimate)
    wall = (time.perf_counter() - t0) / len(payloads)
    answers: list[Union[dict[str, Union[float, str]], Exception]] = []
    for k, (p, s, res) in enumerate(zip(payloads, specs, out)):
        try:
            if k in out.failed:
                answers.append(run_case(p))
                continue
            extra: dict[str, Union[float, str]] = {}
            if route == "periodic":
                info = cast(list[PeriodicInfo], out.info)[k]
                extra.update(converged=float(info.converged),
                             map_evaluations=float(info.map_evaluations))
            else:
                extra["tip_angle"] = float(res.theta[-1, -1])
            answers.append(_values(p, s, res, extra, wall))
        except Exception as exc:
            answers.append(exc)
    return answers


def _values(payload: dict[str, Any], spec: SceneSpec, res: SimulationResult,
            out: dict[str, Union[float, str]], wall: float) -> dict[str, Union[float, str]]:
    """The recorded values of a finished case (``out``: those the route set)."""
    want = tuple(payload["observables"])
    scene = spec.scene
    st = res.stats
    est = res.error_estimate                 # error_estimate: extrapolated values, errors
    out.update(wall_s=wall, steps=float(st.steps), nfev=float(st.nfev), njev=float(st.njev),
               nlu=float(st.nlu))
    out.update(scene.sweep_values(spec.params, res, want))
    if est is not None:
        if "tip_angle" in est.estimates:   # probe, relaxation: the tip angle extrapolated
            out["tip_angle"] = float(est.estimates["tip_angle"].value)
        for name in scene.sweep_estimated:
            e = est.estimates.get(name)
            out[f"{name}_error"] = e.error if e is not None else math.nan
            out[f"{name}_regime"] = e.regime if e is not None else est.status
    return {k: out.get(k, "" if is_text(k) else math.nan) for k in want}
