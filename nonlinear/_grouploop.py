"""The compiled group loop: many problems of one structure integrated in one compiled call.

The BDF loop of :mod:`._ndf` takes a problem's parameters as an array p
(:meth:`.model.Model.packed`), so problems of the same *structure* (the same compiled
program -- the same term classes and features, :func:`._assembly.program` -- and the same
state and parameter sizes) are stacked and integrated by one compiled loop
over the stack (:func:`_group_run`, specialised to the program's start/advance kernels and
cached like them): Python runs once per group, not once per step, frame or problem. The
integrator takes the same steps as one run at a time (:mod:`.batch` builds on it).
"""
from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Optional, cast

import numpy as np
from numpy.typing import ArrayLike

from . import _assembly, _executors, _ndf
from ._jit import njit
from .model import Model
from .parameters import brief
from .solvers import compiled_coverage

__all__ = ["AS_SIMULATE", "HALTED", "Adapter", "Job", "adapter_for", "chunk_for",
           "integrate_batch", "run", "structures"]

#: most floats of problem arrays (dense states, p, integrator state) stacked for one
#: compiled call (160 MB); a larger group is integrated in slices
_EVAL_FLOATS = 20_000_000


# --------------------------------------------------------------------------
def _group_run(m, P, T0, Y0, T1, K0, STATIC, rtol, atol, max_steps, chunk, TE, YE, ST, CNT,
               D, YJ, first, done):
    """Integrate problems first.. of a stack of one program (its problem value ``m``, the
    addresses of its functions: :mod:`._ndf`): problem b has parameters P[b], starts at
    (T0[b], Y0[b]), ends at T1[b]; its states at TE[b, k] (sorted, +inf padded) are
    written to YE[b, k] for k >= K0[b] (those before are the caller's).  chunk > 0 takes
    the steps in chunks of chunk steps (as CompiledBDF.step does: _ndf's ST_CHUNK), 0 in
    one.  STATIC[b] > 0: stop at the first static state (max |y'| below it, after any
    step), with the steps of simulate's static stop (a fresh factorisation every step).
    done[0] is the problem being integrated (after a raise: the one that raised)."""
    n = Y0.shape[1]
    # no history: one call per problem (its chunks are the loop's own, ST_CHUNK)
    hist_t = np.empty(0)
    hist_h = np.empty(0)
    hist_order = np.empty(0, dtype=np.int64)
    hist_D = np.empty((0, _ndf.MAX_ORDER + 1, n))
    for b in range(first, P.shape[0]):
        done[0] = b
        START(m, P[b], T0[b], Y0[b], T1[b], rtol, atol, np.inf, 0.0, ST[b], CNT[b], D[b], YJ[b])
        ST[b, _ndf.ST_REFRESH] = 1.0     # the default Jacobian refresh, as simulate's
        ST[b, _ndf.ST_CHUNK] = chunk
        if STATIC[b] > 0.0:
            ST[b, _ndf.ST_STATIC] = STATIC[b]
            ST[b, _ndf.ST_CHUNK] = 1.0
        CNT[b, _ndf.CNT_KEVAL] = K0[b]
        while CNT[b, _ndf.CNT_STATUS] == _ndf.RUNNING:
            ADVANCE(m, P[b], ST[b], CNT[b], D[b], YJ[b], T1[b], max_steps, TE[b], YE[b],
                    hist_t, hist_h, hist_order, hist_D)
    done[0] = P.shape[0]


START = ADVANCE = None          # bound to the BDF loop in the specialisation


@dataclass(frozen=True)
class Adapter:
    """A compiled problem family: one assembly program (its name, its problem value
    ``m``: :meth:`._assembly.Program.pointers`), every model of it (held or free base)."""

    name: str
    m: np.ndarray = field(compare=False)

    def loop(self):
        """:func:`_group_run` compiled for the BDF loop of every program
        (:func:`._ndf.pointer_loop`), once (cached on disk, named by the digest of the
        loop and everything it calls)."""
        if not _LOOPS:
            start, advance = _ndf.pointer_loop(_assembly.FACTORS)
            tag = _ndf.source_digest((_group_run, start, advance))
            scope = dict(globals(), START=start, ADVANCE=advance)
            _LOOPS.append(njit(cache=True)(_ndf.copy_function(
                _group_run, scope, f"_group_run_{tag}")))
        return _LOOPS[0]


_LOOPS: list = []


def adapter_for(model):
    """(adapter, p): the compiled program of the model, or (None, reason)."""
    try:
        why = compiled_coverage(model)
    except ValueError as exc:
        return None, str(exc)
    if why is not None:
        return None, why
    prog = model.program
    return Adapter(prog.name, prog.pointers()), np.ascontiguousarray(model.packed(),
                                                                       dtype=float)


@dataclass
class Job:
    """One integration: model parameters p, y0 at t0 to t1, states wanted at ``times``."""

    adapter: object
    p: np.ndarray
    y0: np.ndarray
    t0: float
    t1: float
    times: np.ndarray
    rtol: float = 1e-6
    atol: float = 1e-8
    static: float = 0.0              # > 0: stop at a static state (max |y'| below it)
    # filled by _run
    y: Optional[np.ndarray] = None
    t_end: float = math.nan          # where the integration ended, and its state
    y_end: Optional[np.ndarray] = None
    filled: int = 0                  # states of y that are valid (times[:filled])
    status: int = _ndf.RUNNING
    message: str = ""
    counters: dict = field(default_factory=dict)
    wall: float = 0.0

    @property
    def key(self):
        return (self.adapter.name, self.y0.size, self.p.size)

    @property
    def success(self):
        return self.status in (_ndf.FINISHED, _ndf.STOPPED)


#: _run's chunk: the steps per compiled call of CompiledBDF.step (simulate's steps)
AS_SIMULATE = -1
#: the status of a job not run because a stop was requested (not one of _ndf's)
HALTED = -1000


def chunk_for(n):
    """CompiledBDF's steps per call for n unknowns: simulate takes its steps in calls of
    this many (each call refactorises on entry), so the batch does too, to take the very
    same steps."""
    return _executors.chunk_steps_for(n)


def structures(jobs, tolerances=False):
    """{structure: [job indices]}: the jobs of one structure (``tolerances``: keyed by
    (structure, rtol, atol), the jobs one compiled call integrates together)."""
    groups = {}
    for i, j in enumerate(jobs):
        groups.setdefault((j.key, j.rtol, j.atol) if tolerances else j.key, []).append(i)
    return groups


def run(jobs, max_steps, chunk=0, halt=None):
    """Integrate jobs (each at its own rtol, atol), grouped by structure and tolerances,
    one compiled call per group (per slice of a large group); failures are recorded in
    each job. chunk: steps per compiled call of the integrator (0: all in one, as
    period_map; AS_SIMULATE: as simulate). ``halt()``: checked before each compiled
    call, a reason (str) marks the jobs not yet run as failed with it.
    Returns {structure: [job indices]}."""
    for (_, rtol, atol), idx in structures(jobs, tolerances=True).items():
        n, size = jobs[idx[0]].y0.size, jobs[idx[0]].p.size
        m = max(1, max(jobs[i].times.size for i in idx))
        # floats per problem: states wanted, p, the difference array, y0, yj, times
        per = max(1, _EVAL_FLOATS // (m * n + size + (_ndf.MAX_ORDER + 5) * n + m))
        for s in range(0, len(idx), per):
            stack = [jobs[i] for i in idx[s:s + per]]
            why = halt() if halt is not None else None
            if why:                      # a stop was requested: these are not run
                for j in stack:
                    j.status, j.message = HALTED, why
                    j.y = np.full((j.times.size, n), np.nan)
                continue
            _run_stack(stack, rtol, atol, max_steps,
                       chunk_for(n) if chunk == AS_SIMULATE else chunk)
    return structures(jobs)


def _run_stack(stack, rtol, atol, max_steps, chunk):
    B, n = len(stack), stack[0].y0.size
    m = max(1, max(j.times.size for j in stack))
    P = np.stack([j.p for j in stack])
    Y0 = np.stack([j.y0 for j in stack])
    T0 = np.array([j.t0 for j in stack])
    T1 = np.array([j.t1 for j in stack])
    TE = np.full((B, m), np.inf)
    YE = np.full((B, m, n), np.nan)
    K0 = np.zeros(B, dtype=np.int64)
    STATIC = np.array([j.static for j in stack], dtype=float)
    for b, j in enumerate(stack):
        TE[b, :j.times.size] = j.times
        K0[b] = np.searchsorted(j.times, j.t0, side="right")
        YE[b, :K0[b]] = j.y0
    ST = np.zeros((B, _ndf.ST_SIZE))
    CNT = np.zeros((B, _ndf.CNT_SIZE), dtype=np.int64)
    D = np.zeros((B, _ndf.MAX_ORDER + 3, n))
    YJ = np.zeros((B, n))
    done = np.zeros(1, dtype=np.int64)
    loop = stack[0].adapter.loop()
    raised = {}
    first = 0
    wall0 = time.perf_counter()
    while first < B:
        try:
            loop(stack[0].adapter.m, P, T0, Y0, T1, K0, STATIC, float(rtol), float(atol),
                 int(max_steps), int(chunk), TE, YE, ST, CNT, D, YJ, first, done)
            break
        except Exception as exc:     # a kernel raised inside one problem: the others go on
            bad = int(done[0])
            raised[bad] = f"{type(exc).__name__}: {exc}"
            first = bad + 1
    wall = (time.perf_counter() - wall0) / B
    for b, j in enumerate(stack):
        c = CNT[b]
        j.y = YE[b, :j.times.size]
        j.t_end, j.y_end = float(ST[b, _ndf.ST_T]), D[b, 0].copy()
        j.status = _ndf.NOT_FINITE if b in raised else int(c[_ndf.CNT_STATUS])
        j.filled = int(min(c[_ndf.CNT_KEVAL], j.times.size))
        if b in raised:
            j.message = raised[b]
        elif j.status == _ndf.MAX_STEPS:
            j.message = (f"took more than {max_steps} steps (stalled at "
                         f"t = {ST[b, _ndf.ST_T]:.6g})")
        else:
            j.message = _ndf.MESSAGES[j.status]
        j.counters = dict(nfev=int(c[_ndf.CNT_NFEV]), njev=int(c[_ndf.CNT_NJEV]),
                          nlu=int(c[_ndf.CNT_NLU]), steps=int(c[_ndf.CNT_STEPS]),
                          rejected=int(c[_ndf.CNT_REJECT]))
        j.wall = wall


def integrate_batch(models: Sequence[Model], y0s: Sequence[ArrayLike],
                    t_spans: Sequence[tuple[float, float]],
                    t_evals: Optional[Sequence[Optional[ArrayLike]]] = None,
                    rtol: float = 1e-6, atol: float = 1e-8,
                    max_steps: int = 10_000_000) -> list[dict[str, Any]]:
    """States of many models at their t_eval in one compiled call per structure.

    models : models (:meth:`.scenes.Scene.build_model`) a compiled adapter covers
    (ValueError otherwise); y0s, t_spans, t_evals : one per model (t_eval None: the end).
    Returns a list of dicts as :func:`._executors.integrate` (t, y (n, m), success,
    status, message, nfev, njev, nlu, steps, rejected); a failed integration has
    success False and NaN for the states it did not reach."""
    models = list(models)
    y0s, t_spans = list(y0s), list(t_spans)
    t_evals = [None] * len(models) if t_evals is None else list(t_evals)
    if not (len(y0s) == len(t_spans) == len(t_evals) == len(models)):
        raise ValueError(f"integrate_batch needs one y0, t_span and t_eval per model "
                         f"({len(models)} models)")
    jobs = []
    for i, (mdl, y0, span, te) in enumerate(zip(models, y0s, t_spans, t_evals)):
        ad, p = adapter_for(mdl)
        if ad is None:
            raise ValueError(f"models[{i}]: {p}")
        t0, t1 = (float(v) for v in span)
        if not t1 > t0:
            raise ValueError(f"t_spans[{i}] must have t1 > t0, got {brief(span)}")
        times = np.array([t1] if te is None else te, dtype=float).ravel()
        if times.size and (times.min() < t0 or times.max() > t1 or np.any(np.diff(times) < 0)):
            raise ValueError(f"t_evals[{i}] must be sorted and within t_spans[{i}]")
        y0 = np.ascontiguousarray(y0, dtype=float)
        if y0.shape != (mdl.state_size,):
            raise ValueError(f"y0s[{i}] must have {mdl.state_size} values, got shape "
                             f"{y0.shape}")
        jobs.append(Job(ad, p, y0, t0, t1, times, float(rtol), float(atol)))
    run(jobs, max_steps)
    return [dict(t=j.times, y=cast(np.ndarray, j.y).T, success=j.success, status=j.status,
                 message=j.message,
                 **j.counters) for j in jobs]
