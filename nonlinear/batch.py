"""The batch API: many parameter sets (bundles x scenes) in one call.

:func:`simulate_batch` and :func:`find_periodic_batch` take a list of bundles and a list
of scenes (either may be a single one, used for every problem) and return one
:class:`~.result.SimulationResult` per problem, with the same frames and scene results
(Upsilon_x, the first harmonic, the periodicity...) as :func:`.estimate.simulate` and
:func:`.estimate.find_periodic` give one at a time; they take the same options (names,
groups and defaults, :mod:`.options`).

How: problems of the same *structure* (the same compiled program and state and parameter
sizes; every scene built from the package's terms, the free swimmer included, shares the
program) are integrated by one compiled loop over the stack (:mod:`._grouploop`): Python
runs once per group, not once per step, frame or problem.  :func:`find_periodic_batch`
runs the shooting of every problem (scipy's Anderson or Newton-Krylov, exactly as
find_periodic) in lock step: each round, the one-beat maps every problem asks for are
integrated in one compiled call (:mod:`._lockstep`).  The integrator takes the same steps
as the one-at-a-time run, so the results agree to round-off (tests/test_batch.py: 1e-12).

Every scene runs in the compiled groups (the free swimmer; Probe's static stop is checked
by the compiled loop after every step, with simulate's steps); problems no compiled
adapter covers (a base angle or motion without declared harmonics, another method) run
one at a time through simulate / find_periodic (``BatchResult.groups`` says which, and
why).
Each problem has its own N, rtol and atol; problems are grouped by structure and
tolerances.  Error bars (:mod:`.errorbars`): :func:`simulate_companions` and
:func:`periodic_companions` run the coarse levels of many problems' error estimates (N/4,
N/2 and N/4 at tenfold tighter tolerances) as one batch; ``error_estimate=True`` of
simulate_batch / find_periodic_batch, of ``counterbend.nonlinear.simulate`` /
``find_periodic`` (:mod:`.estimate`) and of sweeps is built on them.
A problem that fails (the integrator, the shooting, the scene analysis) gets
``status = "failed: <reason>"`` and the batch goes on; bad input is rejected before
anything runs, with a one-line error naming the problem and the field.
"""
from __future__ import annotations

import math
import time
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Any, Optional, Union, cast

import numpy as np
from numpy.typing import ArrayLike

from . import _executors, _ndf
from ._grouploop import (AS_SIMULATE, HALTED, Job, adapter_for, chunk_for, integrate_batch,
                         structures)
from ._grouploop import run as run_jobs
from ._lockstep import Lockstep
from .errorbars import apply_estimate
from .fields import record_block
from .model import Model
from .options import (PERIODIC_TOLERANCES, SIMULATE_TOLERANCES, Numerics, OptionGroups,
                      Recording, Shooting, Start, default, given_options, keyword_only,
                      option_groups)
from .parameters import BundleParameters, brief
from .result import PeriodicInfo, SimulationResult
from .scenes import Scene
from .scenes.base import scene_initial_state, scene_model
from .simulation import (MAX_BEATS, SOLVERS, InputError, check_count, check_error_estimate,
                         check_inputs, check_max_steps, check_observables, check_real,
                         check_warmup, default_warmup, frame_schedule, run_periodic,
                         run_scene, scene_grid, shoot, tighter_tolerances)
from .solvers import SolverStats, StiffIntegrator
from .stops import RunStatus, SignalStop, StaticStop
from .units import ParameterWarning, warn_parameters

__all__ = ["BatchResult", "MAX_LOCKSTEP", "METHOD", "batchable", "companion_runs",
           "find_periodic_batch", "integrate_batch", "periodic_companions",
           "simulate_batch", "simulate_companions"]

METHOD = _executors.METHOD
#: the methods a batch integrates in compiled groups (where a compiled program covers the
#: problem; the others run one at a time with "auto")
GROUPED = ("auto", METHOD)
#: problems shot in lock step at a time by find_periodic_batch (one thread each: a few
#: MB of address space apiece, which a sweep's memory limit counts)
MAX_LOCKSTEP = 64
#: most floats of problem arrays (dense states, p, integrator state) stacked for one
#: compiled call (160 MB); a larger group is integrated in slices
def batchable(params: BundleParameters, scene: Scene, N: int, method: str = METHOD,
              grid: str = "auto", grading: Optional[float] = None) -> bool:
    """Whether simulate_batch / find_periodic_batch integrate this problem in a compiled
    group (rather than one at a time): ``method`` resolves to CompiledBDF, the scene
    has a compiled form, and a compiled adapter covers its model (on this segment grid;
    a stop rule, e.g. Probe's static state, is checked by the compiled loop)."""
    if not getattr(scene, "compiled_bdf", True):
        return False
    model = scene_model(scene, params, int(N), scene_grid(scene, params, int(N), grid, grading))
    return _resolved(method, model) == METHOD and adapter_for(model)[0] is not None


def _resolved(method, model):
    """The method StiffIntegrator runs the model with."""
    return StiffIntegrator(method).resolved_method(model)



# --------------------------------------------------------------------------
# the result
# --------------------------------------------------------------------------
#: simulate_companions' problem: (params, scene, coarse levels, rtol, atol)
CompanionProblem = tuple[BundleParameters, Scene, Sequence[int], float, float]
#: periodic_companions' problem: (params, scene, coarse levels, rtol, atol, tol, warmup)
PeriodicCompanionProblem = tuple[BundleParameters, Scene, Sequence[int], float, float, float,
                                 int]
#: a group of problems integrated together: (structure, problem indices); the structure
#: is (adapter, N, size of the parameter array p) for a compiled group, ("one at a time",
#: reason) otherwise
Group = tuple[tuple[Any, ...], list[int]]


@dataclass
class BatchResult:
    """One :class:`~.result.SimulationResult` per problem, in input order (a sequence:
    ``len``, indexing, iteration).

    Attributes
    ----------
    results : list of SimulationResult
        The problems' results (also ``out[i]``).
    groups : list of (structure, indices)
        The problems integrated together: structure (adapter, N, size of the parameter
        array p) for a compiled group (terms that vanish, e.g. sliding at mu = 0, are
        left out of p), ("one at a time", reason) otherwise.
    wall_s : float
        Wall time of the whole call, s.
    info : list of PeriodicInfo (or None), or None
        find_periodic_batch: per problem find_periodic's
        :class:`~.result.PeriodicInfo` (``wall_s``: the batch's shooting time per
        problem), None for a problem whose integration failed; None for simulate_batch.

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters, Actuation, simulate_batch
    >>> out = simulate_batch([BundleParameters(mu=mu, Sp=4) for mu in (10, 100)],
    ...                      Actuation(periods=1, start="linear"), N=20, observables=())
    >>> len(out), out.status
    (2, ['complete', 'complete'])
    """

    results: list[SimulationResult]
    groups: list[Group]
    wall_s: float
    info: Optional[list[Optional[PeriodicInfo]]] = None

    def __len__(self) -> int:
        return len(self.results)

    def __getitem__(self, i: int) -> SimulationResult:
        return self.results[i]

    def __iter__(self) -> Iterator[SimulationResult]:
        return iter(self.results)

    @property
    def status(self) -> list[str]:
        """Each problem's status, "complete" or "failed: <reason>"."""
        return [r.status for r in self.results]

    @property
    def failed(self) -> list[int]:
        """Indices of the failed problems."""
        return [i for i, r in enumerate(self.results)
                if RunStatus.of(r.status) is RunStatus.FAILED]

    def values(self, name: str) -> np.ndarray:
        """A scalar result per problem as an array (NaN where a problem has none):
        ``"upsilon_x"``, ``"periodicity"``, ``"tip_amplitude"`` / ``"tip_phase"`` (first
        harmonic of the tip segment), ``"tip_angle"`` (last frame), or a scene output."""
        out = np.full(len(self.results), np.nan)
        for i, r in enumerate(self.results):
            v: Any = None
            if name == "tip_amplitude" and r.harmonic_amplitude is not None:
                v = r.harmonic_amplitude[-1]
            elif name == "tip_phase" and r.harmonic_phase is not None:
                v = r.harmonic_phase[-1]
            elif name == "tip_angle" and r.theta is not None and len(r.theta):
                v = r.theta[-1, -1]
            elif name in r.scene_output:
                v = r.scene_output[name]
            else:
                v = getattr(r, name, None)
            if v is not None and np.ndim(v) == 0:
                out[i] = float(v)
        return out

    def __repr__(self) -> str:
        return (f"BatchResult({len(self)} problems, {len(self.failed)} failed, "
                f"{len(self.groups)} groups, {self.wall_s:.3g} s)")


# --------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------
def _broadcast(bundles, scenes, N, initial):
    """Lists of equal length B from single values or sequences (the one-line errors name
    the argument)."""
    def as_list(name, value, single, what):
        if isinstance(value, single) or value is None:
            return None, value
        if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
            raise InputError(name, f"{name} must be one {what} or a sequence of them, got "
                                   f"{brief(value)}")
        return list(value), None

    bl, b1 = as_list("bundles", bundles, BundleParameters, "BundleParameters")
    sl, s1 = as_list("scenes", scenes, Scene, "Scene")
    nl, n1 = as_list("N", N, (int, np.integer, float, np.floating), "integer")
    lengths = {name: len(v) for name, v in (("bundles", bl), ("scenes", sl), ("N", nl))
               if v is not None}
    if initial is not None:
        if not hasattr(initial, "__len__") or isinstance(initial, (str, bytes)):
            raise InputError("initial", f"initial must be a sequence of one state (or None) "
                                        f"per problem, got {brief(initial)}")
        lengths["initial"] = len(initial)
    sizes = set(lengths.values())
    if len(sizes) > 1:
        raise InputError(next(iter(lengths)), "bundles, scenes, N and initial must have the "
                         f"same length when given as sequences, got {lengths}")
    B = sizes.pop() if sizes else 1
    if B == 0:
        raise InputError(next(iter(lengths)), "the batch is empty: give at least one problem")
    bl = bl if bl is not None else [b1] * B
    sl = sl if sl is not None else [s1] * B
    nl = nl if nl is not None else [n1] * B
    il = list(initial) if initial is not None else [None] * B
    return bl, sl, nl, il


def _per_problem(name, value, B):
    """A value given once or once per problem, as a list of B."""
    if np.ndim(value) == 0:
        return [value] * B
    value = list(value)
    if len(value) != B:
        raise InputError(name, f"{name} must be one value or one per problem ({B}), got "
                               f"{len(value)}")
    return value


def _check(i, fn, *args, **kw):
    """fn(*args) with the problem's index in front of a bad input's message."""
    try:
        return fn(*args, **kw)
    except InputError as exc:
        raise InputError(exc.key, f"problem {i}: {exc}") from None
    except ValueError as exc:
        raise ValueError(f"problem {i}: {exc}") from None


def _initial(i, scene, params, N, initial, lengths, size):
    if initial is None:
        return np.ascontiguousarray(scene_initial_state(scene, params, N, lengths), dtype=float)
    try:
        y0 = np.asarray(initial, dtype=float)
    except (TypeError, ValueError):
        y0 = np.empty(0)
    if y0.shape != (size,) or not np.all(np.isfinite(y0)):
        what = "angles" if size == N else "state values (angles, head)"
        raise InputError("initial", f"problem {i}: initial must be {size} finite {what}")
    return np.ascontiguousarray(y0)


def _failed(sim, status, wall=0.0, method=METHOD):
    return SimulationResult(t=np.empty(0), theta=np.empty((0, sim.N)),
                            stats=SolverStats(method, 0, 0, 0, 0, wall, False, status),
                            params=sim.params, scene=sim.scene, N=sim.N, status=status,
                            segment_lengths=sim.lengths)


def _reason(exc):
    text = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    return text.splitlines()[0]


# --------------------------------------------------------------------------
# simulate_batch
# --------------------------------------------------------------------------
class _Asked(Exception):
    """Raised by :class:`_SampleProbe` at the analysis' first request."""

    def __init__(self, times):
        super().__init__("sample times")
        self.times = times


class _SampleProbe:
    """A dry-run sample: stops the scene's analysis at its first request for states and
    keeps the times asked for."""

    def __init__(self, t_start, t_end, N):
        self.t_start, self.t_end, self.stopped = t_start, t_end, False
        self.y_end = np.zeros(N)

    def __call__(self, times):
        raise _Asked(np.atleast_1d(np.asarray(times, float)))


class _Sample:
    """The dense solution at the recorded times (as simulation.DenseSample)."""

    def __init__(self, t_start, t_end, times, states):
        self.t_start, self.t_end, self.stopped = t_start, t_end, False
        self.times, self.states = times, states
        self.y_end = states[-1] if len(states) else None

    def __call__(self, times):
        times = np.atleast_1d(np.asarray(times, float))
        k = np.minimum(np.searchsorted(self.times, times), self.times.size - 1)
        if not np.array_equal(self.times[k], times):
            raise ValueError("the scene analysis asked for states at times the batch did not "
                             "record")
        return self.states[k]


def _analysis_times(scene, params, model, t0, t1):
    """The times at which a scene's analysis samples the dense solution (a dry run up to
    its first request; an analysis that asks again, elsewhere, fails with a message)."""
    if not scene.analysis_window:
        return np.empty(0)
    try:
        scene.analyse(params, model, _SampleProbe(t0, t1, model.N))
    except _Asked as asked:
        return asked.times
    except Exception:
        pass
    return np.empty(0)


@dataclass
class _Sim:
    """One problem of simulate_batch: inputs, model, the job, its result."""

    index: int
    params: BundleParameters
    scene: Scene
    N: int
    # set by _prepare (the model, its frame times, its job) and the run (its result)
    model: Any = None
    lengths: Optional[np.ndarray] = None     # segment lengths (None: uniform)
    frames: np.ndarray = cast(np.ndarray, None)
    job: Job = cast(Job, None)
    result: SimulationResult = cast(SimulationResult, None)
    fallback: str = ""


def _prepare(i, params, scene, N, initial, n_frames, frame_interval, rtol, atol, method,
             grid, grading):
    grouped = method in GROUPED
    own = grouped and not getattr(scene, "compiled_bdf", True)
    if n_frames is None and frame_interval is None:
        raise InputError("n_frames", "n_frames must be an integer >= 2 (or give "
                                     "frame_interval), got None")
    # a scene with no compiled form runs one at a time with "auto"
    check_inputs(params, scene, N, n_frames, rtol, atol, "auto" if own else method,
                 frame_interval, grid, grading)
    N = int(N)
    warn_parameters(params, scene, N)        # pointing at the caller of the batch function
    sim = _Sim(i, params, scene, N)
    sim.lengths = scene_grid(scene, params, N, grid, grading)
    model = sim.model = scene_model(scene, params, N, sim.lengths)
    y0 = _initial(i, scene, params, N, initial, sim.lengths, model.state_size)
    t0, t1 = scene.t_span
    sim.frames = frame_schedule((t0, t1), n_frames, frame_interval)
    if own:
        ad, p = None, f"the {scene.kind} scene has no compiled form"
    else:
        ad, p = adapter_for(model) if grouped else (None, f"method {method!r}")
    if ad is None:
        sim.fallback = p
        sim.job = Job(None, np.empty(0), y0, t0, t1, sim.frames, float(rtol), float(atol))
        return sim
    times = np.union1d(sim.frames, _analysis_times(scene, params, model, t0, t1))
    times = times[(times >= t0) & (times <= t1)]
    # a stop rule (Probe: a static state) is checked by the compiled loop itself
    static = scene.stop_tolerance if scene.stop_tolerance is not None else 0.0
    sim.job = Job(ad, p, y0, float(t0), float(t1), times, float(rtol), float(atol),
                   float(static))
    return sim


def _finish(sim, observables, method=METHOD):
    """SimulationResult of an integrated problem (frames, observables, scene analysis)."""
    j, model, scene = sim.job, sim.model, sim.scene
    at = np.searchsorted(j.times, sim.frames)
    nf = sim.frames.size if j.status == _ndf.FINISHED else int(np.searchsorted(at, j.filled))
    t = sim.frames[:nf]
    states = j.y[at[:nf]]
    stopped = j.status == _ndf.STOPPED
    if stopped and (nf == 0 or t[-1] != j.t_end):     # a stopped run's last frame: its end
        t = np.append(t, j.t_end)
        states = np.concatenate([states, j.y_end[None]])
    theta = np.ascontiguousarray(states[:, :sim.N])
    if stopped:
        status = StaticStop(j.static).stop_at(j.t_end).text
    elif j.success:
        status = RunStatus.COMPLETE.text()
    else:
        status = RunStatus.FAILED.text(
            j.message if j.status == HALTED else f"{method} integration failed: {j.message}")
    observables = check_observables(observables, scene)     # the scene's own fields too
    data = {}
    if observables and nf:
        data = record_block(model, t, states, observables)
        data.pop("theta")                    # the states' own angles are the result's theta
    stats = SolverStats(method, j.counters.get("nfev", 0), j.counters.get("njev", 0),
                        j.counters.get("nlu", 0), j.counters.get("steps", 0), j.wall,
                        j.success, status)
    res = SimulationResult(t=t, theta=theta, stats=stats, params=sim.params, scene=scene,
                           N=sim.N, status=status, segment_lengths=sim.lengths, frames=data)
    if j.success:
        try:
            sample = _Sample(j.t0, j.t1, j.times, j.y)
            if stopped:
                sample.t_end, sample.stopped, sample.y_end = j.t_end, True, j.y_end
            for key, value in scene.analyse(sim.params, model, sample).items():
                res.set_scene_output(key, value)
        except Exception as exc:     # frames are fine; the scene's analysis failed
            res.status = RunStatus.FAILED.text(f"scene analysis: {_reason(exc)}")
            res.stats = replace(stats, success=False, message=res.status)
    return res


def _one_at_a_time(sim, run):
    """A problem no compiled group covers, through the driver (``run``: run_scene or
    run_periodic)."""
    try:
        return run()
    except Exception as exc:
        res = getattr(exc, "result", None)
        if isinstance(res, SimulationResult):
            return res
        return _failed(sim, RunStatus.FAILED.text(_reason(exc)))


def _groups(run, groups, sims):
    """[(structure, problem indices)]: the compiled groups (``groups`` of _run over the
    jobs of ``run``) and the problems of ``sims`` run one at a time, by reason."""
    out = [(k, [run[i].index for i in idx]) for k, idx in groups.items()]
    loose = {}
    for s in sims:
        if s.fallback:
            loose.setdefault(s.fallback, []).append(s.index)
    return out + [(("one at a time", why), idx) for why, idx in loose.items()]


#: the options' former positional order (the TypeError of a positional call spells it)
_SIMULATE_ORDER = ("N", "rtol", "atol", "n_frames", "frame_interval", "observables", "initial",
                   "max_steps", "method", "grid", "grading", "error_estimate", "trackers")
_PERIODIC_ORDER = ("N", "rtol", "atol", "tol", "maxiter", "initial", "n_frames", "warmup",
                   "solver", "observables", "method", "grid", "grading", "error_estimate")


def _batch_groups(what: str, options: dict[str, Any], numerics: Optional[Numerics],
                  recording: Optional[Recording], start: Optional[Start],
                  shooting: Optional[Shooting], tolerances: tuple[float, float]
                  ) -> OptionGroups:
    """The option groups of a batch call; what a batch does not do (write a file, show
    progress, start mid-run) is refused, naming the option."""
    groups = option_groups(options, numerics, recording, start, shooting, tolerances)
    rec, st = groups.recording, groups.start
    refused = [("output", rec.output, rec.output is not None,
                "writes no files: give output to simulate, or run a sweep for many files"),
               ("progress", rec.progress, bool(rec.progress), "shows no progress bar"),
               ("t_start", st.t_start, st.t_start is not None,
                "starts every problem at its scene's start"),
               ("restart_of", st.restart_of, st.restart_of is not None,
                "continues no file (restart does)"),
               ("first_frame", st.first_frame, st.first_frame != 0,
                "continues no file (restart does)")]
    for key, value, bad, why in refused:
        if bad:
            raise InputError(key, f"{what} {why}; got {key} = {brief(value)}")
    return groups


@keyword_only(("bundles", "scenes"), _SIMULATE_ORDER, renamed={"stops": "trackers"})
def simulate_batch(bundles: Union[BundleParameters, Sequence[BundleParameters]],
                   scenes: Union[Scene, Sequence[Scene]], *,
                   N: Union[int, Sequence[int]] = default(Numerics.N),
                   rtol: Union[float, Sequence[float]] = default(SIMULATE_TOLERANCES[0]),
                   atol: Union[float, Sequence[float]] = default(SIMULATE_TOLERANCES[1]),
                   method: str = default(Numerics.method),
                   max_steps: int = default(Numerics.max_steps),
                   grid: str = default(Numerics.grid),
                   grading: Optional[float] = default(Numerics.grading),
                   error_estimate: bool = default(Numerics.error_estimate),
                   n_frames: Optional[int] = default(Recording.n_frames),
                   frame_interval: Optional[float] = default(Recording.frame_interval),
                   observables: Sequence[str] = default(Recording.observables),
                   initial: Optional[Sequence[Optional[ArrayLike]]] = default(None),
                   numerics: Optional[Numerics] = None, recording: Optional[Recording] = None,
                   start: Optional[Start] = None,
                   trackers: Sequence[SignalStop] = ()) -> BatchResult:
    """:func:`~counterbend.nonlinear.simulate` for many problems in one call.

    Problems of the same structure (the same N and terms) are stacked and integrated by
    one compiled loop, with the same steps, hence the same numbers, as one at a time.
    The options, their names, groups and defaults are simulate's; ``N``, ``rtol``,
    ``atol`` and ``initial`` may also be given once per problem.

    Parameters
    ----------
    bundles, scenes : BundleParameters, Scene, or sequences of them
        Problem i is ``bundles[i]`` with ``scenes[i]``; a single one is used for every
        problem.
    N, rtol, atol : int, float, or one per problem
        As :func:`~counterbend.nonlinear.simulate`'s (defaults 80, 1e-6, 1e-8).
    method : str, default "auto"
        "auto" and "CompiledBDF": problems a compiled program covers are grouped by
        structure and tolerances, one compiled call per group; the others, and every
        problem of another method, run one at a time (``BatchResult.groups`` says
        which, and why).
    max_steps, grid, grading, n_frames, frame_interval :
        As simulate's, for every problem.
    observables : sequence of str, default every one
        Per-frame observables as simulate's (``()``: theta only, the fastest).
    error_estimate : bool, default False
        Every problem with error bars; the coarse levels of all problems run afterwards
        as one more batch.
    initial : None or one state (or None) per problem
        Start states (rad); None: each scene's own.
    numerics, recording, start : Numerics, Recording, Start, optional
        The options above, grouped (a batch writes no file, shows no progress bar and
        starts every problem at its scene's start: ``output``, ``progress``,
        ``t_start`` are refused).
    trackers : sequence of SignalStop, optional
        Once one is requested, the problems not integrated yet get status
        "failed: <its reason>" (``stops=`` is the deprecated name).

    Returns
    -------
    BatchResult
        One SimulationResult per problem (``out[i]``), ``out.values(name)`` (NaN where a
        problem failed), ``out.status``, ``out.failed``, ``out.groups`` (which problems
        ran together, and why others ran alone).

    Raises
    ------
    ValueError
        Bad input, before anything runs, naming the problem and the field. Integrator
        and analysis failures are per problem (status "failed: ...").

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters, Actuation, simulate_batch
    >>> bundles = [BundleParameters(mu=mu, gamma=0.5, Sp=4) for mu in (0, 10, 100)]
    >>> out = simulate_batch(bundles, Actuation(periods=2, start="linear"), N=40,
    ...                      observables=())
    >>> len(out.values("upsilon_x")), out.failed
    (3, [])
    """
    wall0 = time.perf_counter()
    num, rec, st, _ = _batch_groups("simulate_batch", given_options(locals()), numerics,
                                    recording, start, None, SIMULATE_TOLERANCES)
    method, grid, grading = num.method, num.grid, num.grading
    observables = check_observables(rec.observables)
    max_steps = check_max_steps(num.max_steps)
    n_frames, frame_interval = rec.n_frames, rec.frame_interval
    bl, sl, nl, il = _broadcast(bundles, scenes, num.N, st.initial)
    rl, al = _per_problem("rtol", num.rtol, len(bl)), _per_problem("atol", num.atol, len(bl))
    levels = _levels(num.error_estimate, bl, sl, nl, rl, al, il, method, grid, grading)
    halt = _halt(trackers)
    sims = [_check(i, _prepare, i, b, s, n, ini, n_frames, frame_interval, r, a, method,
                   grid, grading)
            for i, (b, s, n, ini, r, a) in enumerate(zip(bl, sl, nl, il, rl, al))]
    batched = [s for s in sims if not s.fallback]
    groups = run_jobs([s.job for s in batched], max_steps, AS_SIMULATE, halt)
    for s in batched:
        s.result = _finish(s, observables)
    alone = Recording(n_frames=n_frames, frame_interval=frame_interval, observables=observables)
    for s in sims:
        if s.fallback:
            one = replace(num, N=s.N, rtol=s.job.rtol, atol=s.job.atol, error_estimate=False,
                          method=method if method != METHOD else "auto")
            s.result = _one_at_a_time(s, lambda s=s, one=one: run_scene(
                s.params, s.scene, one, alone, Start(initial=s.job.y0), list(trackers)))
    out = BatchResult([s.result for s in sims], _groups(batched, groups, sims),
                      time.perf_counter() - wall0)
    if num.error_estimate:
        done = [i for i in range(len(out)) if i not in out.failed]
        found = simulate_companions([(bl[i], sl[i], levels[i], rl[i], al[i]) for i in done],
                                    n_frames, frame_interval, max_steps, method, grid, grading,
                                    trackers)
        for i, kw in zip(done, found):
            apply_estimate(out[i], **kw)
        out.wall_s = time.perf_counter() - wall0
    return out


def _levels(error_estimate, bl, sl, nl, rl, al, il, method, grid, grading):
    """The coarse levels of each problem's error estimate (checked before anything runs;
    [] each without error_estimate)."""
    if not isinstance(error_estimate, (bool, np.bool_)):
        raise InputError("error_estimate", "error_estimate must be True or False, got "
                                           f"{brief(error_estimate)}")
    if not error_estimate:
        return [[] for _ in bl]
    return [_check(i, check_error_estimate, b, s,
                   Numerics(N=n, rtol=r, atol=a, method=method if method != METHOD else "auto",
                            grid=grid, grading=grading, error_estimate=True),
                   Start(initial=ini))
            for i, (b, s, n, r, a, ini) in enumerate(zip(bl, sl, nl, rl, al, il))]


def _halt(trackers):
    """_run's halt: the reason of the first requested stop, or None (a batch's trackers
    are SignalStop rules only: it has no observers and no per-step checks)."""
    if isinstance(trackers, (str, bytes)) or not hasattr(trackers, "__iter__"):
        raise InputError("trackers", f"trackers must be a sequence of SignalStop, got "
                                     f"{brief(trackers)}")
    stops = list(trackers)
    for tr in stops:
        if not isinstance(tr, SignalStop):
            raise InputError("trackers", f"a batch's trackers must be SignalStop rules "
                                         f"(counterbend.nonlinear.SignalStop; observers and "
                                         f"other stop rules need simulate), got {brief(tr)}")
    if not stops:
        return None
    return lambda: next((tr.reason for tr in stops if tr.requested), None)


# --------------------------------------------------------------------------
# error estimates: the coarse levels of many problems in one batch call
# --------------------------------------------------------------------------
def companion_runs(levels: Sequence[int], rtol: float,
                   atol: float) -> list[tuple[int, float, float, bool]]:
    """[(N, rtol, atol, tighter)]: an error estimate's coarse levels, and the coarsest
    once more at tenfold tighter tolerances (not when rtol is the smallest allowed)."""
    tight = tighter_tolerances(rtol, atol)
    runs = [(n, rtol, atol, False) for n in levels]
    if tight is not None:
        runs.append((levels[0], *tight, True))
    return runs


def _plan(problems):
    """[(problem index, N, rtol, atol, tighter)] of the companions of ``problems`` (tuples
    whose first five entries are params, scene, levels, rtol, atol)."""
    return [(k, *run) for k, p in enumerate(problems) for run in companion_runs(*p[2:5])]


def _gathered(plan, results, count, wall):
    """Per problem, :func:`.errorbars.apply_estimate`'s keywords from its companions'
    results (``results[j]`` of ``plan[j]``): the coarse levels (ascending), the tighter
    run, the first failure ("N = n: reason", as a run of its own would say)."""
    out = [dict(companions=[], tight=None, tight_rtol=math.nan, failure=None, wall_s=wall)
           for _ in range(count)]
    for (k, n, r, _, tighter), res in zip(plan, results):
        o = out[k]
        if tighter:
            o["tight_rtol"] = r
        if o["failure"] is not None:
            continue
        if RunStatus.of(res.status) is RunStatus.FAILED:
            reason = res.status.split(": ", 1)[-1]
            o["failure"] = f"N = {n}{' at rtol ' + format(r, 'g') if tighter else ''}: {reason}"
        elif tighter:
            o["tight"] = res
        else:
            o["companions"].append(res)
    return out


def _quietly(fn, *args, **kw):
    """fn(*args, **kw) without ParameterWarnings: under-resolved coarse levels are the
    order check's to report."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ParameterWarning)
        return fn(*args, **kw)


def simulate_companions(problems: Sequence[CompanionProblem], n_frames: Optional[int],
                        frame_interval: Optional[float], max_steps: int = 2_000_000,
                        method: str = METHOD, grid: str = "auto",
                        grading: Optional[float] = None,
                        trackers: Sequence[SignalStop] = ()) -> list[dict[str, Any]]:
    """The coarse runs of ``error_estimate`` for simulate: ``problems`` are (params,
    scene, levels, rtol, atol); every problem's levels (and tighter run) go into one
    :func:`simulate_batch` call (one per recording: a relaxation records its frames'
    energies on the schedule ``n_frames`` / ``frame_interval``, for its decay rate; the
    other scenes two frames). Returns per problem :func:`.errorbars.apply_estimate`'s
    keywords. ``method``: simulate's ("auto" runs as CompiledBDF where it covers)."""
    wall0 = time.perf_counter()
    plan = _plan(problems)
    results = [None] * len(plan)
    method = METHOD if method in ("auto", METHOD) else method
    by_recording: dict[tuple[str, ...], list[int]] = {}
    for j, (k, *_) in enumerate(plan):
        # what the scene's error observables are computed from (a relaxation's decay
        # rate: the energies of its frames); nothing: two frames
        frames = tuple(problems[k][1].error_frame_observables)
        by_recording.setdefault(frames, []).append(j)
    for frames, js in by_recording.items():
        rec = dict(n_frames=n_frames, frame_interval=frame_interval,
                   observables=frames) if frames else dict(n_frames=2, observables=())
        out = _quietly(simulate_batch, [problems[plan[j][0]][0] for j in js],
                       [problems[plan[j][0]][1] for j in js], N=[plan[j][1] for j in js],
                       rtol=[plan[j][2] for j in js], atol=[plan[j][3] for j in js],
                       max_steps=max_steps, method=method, grid=grid, grading=grading,
                       trackers=trackers, **rec)
        for j, res in zip(js, out):
            results[j] = res
    wall = (time.perf_counter() - wall0) / max(len(problems), 1)
    return _gathered(plan, results, len(problems), wall)


def periodic_companions(problems: Sequence[PeriodicCompanionProblem], maxiter: int = 50,
                        solver: str = "anderson", method: str = METHOD, grid: str = "auto",
                        grading: Optional[float] = None, trackers: Sequence[SignalStop] = ()
                        ) -> list[tuple[dict[str, Any], bool]]:
    """The coarse runs of ``error_estimate`` for find_periodic: ``problems`` are (params,
    scene, levels, rtol, atol, tol, warmup); every problem's levels (and the coarsest at
    rtol, atol and tol ten times smaller), each from the scene's own initial state, in
    one :func:`find_periodic_batch` call (``trackers``: its SignalStops). Returns per
    problem (apply_estimate's keywords, whether every coarse orbit converged)."""
    wall0 = time.perf_counter()
    plan = _plan(problems)
    tol = [problems[k][5] / (10.0 if tighter else 1.0) for k, _, _, _, tighter in plan]
    out = _quietly(find_periodic_batch, [problems[k][0] for k, *_ in plan],
                   [problems[k][1] for k, *_ in plan], N=[p[1] for p in plan],
                   rtol=[p[2] for p in plan], atol=[p[3] for p in plan], tol=tol,
                   maxiter=maxiter, warmup=[problems[k][6] for k, *_ in plan], solver=solver,
                   n_frames=2, observables=(),
                   method=METHOD if method in ("auto", METHOD) else method, grid=grid,
                   grading=grading, trackers=trackers)
    wall = (time.perf_counter() - wall0) / max(len(problems), 1)
    found = _gathered(plan, list(out), len(problems), wall)
    converged = [True] * len(problems)
    for (k, *_), inf in zip(plan, out.info):
        if inf is not None:                  # a failed level: the estimate says so
            converged[k] = converged[k] and bool(inf.converged)
    return list(zip(found, converged))



@keyword_only(("bundles", "scenes"), _PERIODIC_ORDER)
def find_periodic_batch(bundles: Union[BundleParameters, Sequence[BundleParameters]],
                        scenes: Union[Scene, Sequence[Scene]], *,
                        N: Union[int, Sequence[int]] = default(Numerics.N),
                        rtol: Union[float, Sequence[float]] = default(PERIODIC_TOLERANCES[0]),
                        atol: Union[float, Sequence[float]] = default(PERIODIC_TOLERANCES[1]),
                        method: str = default(Numerics.method),
                        max_steps: int = default(Numerics.max_steps),
                        grid: str = default(Numerics.grid),
                        grading: Optional[float] = default(Numerics.grading),
                        error_estimate: bool = default(Numerics.error_estimate),
                        tol: Union[float, Sequence[float]] = default(Shooting.tol),
                        maxiter: int = default(Shooting.maxiter),
                        warmup: Union[Optional[int], Sequence[Optional[int]]] =
                        default(Shooting.warmup),
                        solver: str = default(Shooting.solver),
                        n_frames: Optional[int] = default(Recording.n_frames),
                        frame_interval: Optional[float] = default(Recording.frame_interval),
                        observables: Sequence[str] = default(Recording.observables),
                        initial: Optional[Sequence[Optional[ArrayLike]]] = default(None),
                        numerics: Optional[Numerics] = None,
                        recording: Optional[Recording] = None, start: Optional[Start] = None,
                        shooting: Optional[Shooting] = None,
                        trackers: Sequence[SignalStop] = ()) -> BatchResult:
    """:func:`~counterbend.nonlinear.find_periodic` for many problems in one call.

    Every problem is shot exactly as find_periodic would; each round, the one-beat maps
    all problems ask for are integrated together (one compiled call per structure and
    tolerances).  The options, their names, groups and defaults are find_periodic's;
    ``N``, ``rtol``, ``atol``, ``tol``, ``warmup`` and ``initial`` may also be given
    once per problem.

    Parameters
    ----------
    bundles, scenes : BundleParameters, Scene, or sequences of them
        As :func:`simulate_batch`'s; the scenes are driven.
    N, rtol, atol, tol, warmup : one value or one per problem
        As find_periodic's (defaults 80, 1e-9, 1e-11, 1e-7, None).
    maxiter, solver, max_steps, grid, grading :
        As find_periodic's, for every problem (``max_steps``: of the recorded beat).
    n_frames, frame_interval, observables :
        The recorded beat's, as find_periodic's (default 101 frames, every observable).
    method : str, default "auto"
        As :func:`simulate_batch`'s.
    error_estimate : bool, default False
        Every problem with error bars; the coarse levels of all problems are shot
        afterwards as one more batch (``info[i].error_estimate``).
    initial : None or one state (or None) per problem
        Starts of the shooting (rad); None: each scene's own.
    numerics, recording, start, shooting : option groups, optional
        The options above, grouped (as :func:`simulate_batch`'s).
    trackers : sequence of SignalStop, optional
        Once one is requested, the problems whose shooting is not finished get status
        "failed: <its reason>".

    Returns
    -------
    BatchResult
        The one-beat result from each periodic state, with ``info`` (find_periodic's
        :class:`~counterbend.nonlinear.PeriodicInfo` per problem). A problem whose
        integration fails gets status "failed: ..." and info None; one that does not
        converge keeps ``converged`` False.

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters, Actuation, find_periodic_batch
    >>> bundles = [BundleParameters(mu=100, gamma=0, Sp=sp) for sp in (2, 4, 8)]
    >>> out = find_periodic_batch(bundles, Actuation(amplitude=0.4362, start="linear"), N=40)
    >>> [info.converged for info in out.info]
    [True, True, True]
    """
    wall0 = time.perf_counter()
    num, rec, st, sh = _batch_groups("find_periodic_batch", given_options(locals()), numerics,
                                     recording, start, shooting, PERIODIC_TOLERANCES)
    method, grid, grading, solver, maxiter = num.method, num.grid, num.grading, sh.solver, \
        sh.maxiter
    observables = check_observables(rec.observables)
    max_steps = check_max_steps(num.max_steps)
    if not isinstance(solver, str) or solver not in SOLVERS:
        raise InputError("solver", f"solver must be 'anderson' or 'newton_krylov', got "
                                   f"{brief(solver)}")
    if check_count("maxiter", maxiter, 1) > MAX_BEATS:
        raise InputError("maxiter", f"maxiter must be an integer in [1, {MAX_BEATS}], got {maxiter}")
    bl, sl, nl, il = _broadcast(bundles, scenes, num.N, st.initial)
    B = len(bl)
    tols, rl, al = (_per_problem(k, v, B) for k, v in (("tol", sh.tol), ("rtol", num.rtol),
                                                        ("atol", num.atol)))
    warm = _per_problem("warmup", sh.warmup, B)
    for i, (t, w) in enumerate(zip(tols, warm)):
        _check(i, check_real, "tol", t, 0.0, 1.0, low_open=True)
        _check(i, check_warmup, w)
    warm = [default_warmup(sl[i], il[i]) if w is None else w for i, w in enumerate(warm)]
    for i, s in enumerate(sl):
        if not (isinstance(s, Scene) and s.periodic):
            raise InputError("scenes", f"problem {i}: find_periodic needs a periodically "
                                       f"driven scene (Actuation, TransverseDrive), got "
                                       f"{type(s).__name__}")
    # a periodic orbit does not depend on its start: the coarse levels shoot from their own
    levels = _levels(num.error_estimate, bl, sl, nl, rl, al, [None] * B, method, grid, grading)
    halt = _halt(trackers)
    sims = [_check(i, _prepare, i, b, replace(s, periods=1.0), n, ini, rec.n_frames,
                   rec.frame_interval, r, a, method, grid, grading)
            for i, (b, s, n, ini, r, a) in enumerate(zip(bl, sl, nl, il, rl, al))]
    batched = [s for s in sims if not s.fallback]
    info: list[Optional[PeriodicInfo]] = [None] * len(sims)
    shots = {}
    for k in range(0, len(batched), MAX_LOCKSTEP):
        part = batched[k:k + MAX_LOCKSTEP]
        t_shoot = time.perf_counter()
        last: dict = {}
        out = Lockstep(lambda reqs, part=part, last=last: _beats(part, reqs, last, halt)).run(
            {n: (lambda beat, s=s: shoot(beat, s.job.y0, tols[s.index], maxiter,
                                         warm[s.index], solver, s.job.rtol))
             for n, s in enumerate(part)})
        per = (time.perf_counter() - t_shoot) / max(len(part), 1)
        for n, s in enumerate(part):
            shots[s.index] = (out[n], per, last.get(n))
    final, again = [], []
    for s in batched:
        value, per, beat = shots[s.index]
        if isinstance(value, BaseException):
            if not isinstance(value, Exception):
                raise value
            why = str(value) if isinstance(value, _Halted) else _reason(value)
            s.result = _failed(s, RunStatus.FAILED.text(why), per)
            continue
        x, converged, count = value
        x = np.ascontiguousarray(x, dtype=float)
        info[s.index] = PeriodicInfo(residual=math.nan, converged=converged,
                                     map_evaluations=count, wall_s=per, solver=solver)
        final.append(s)
        # the shooting's last beat started from x: it is the final beat when it took the
        # steps simulate takes (one call, <= a chunk of steps), else integrate again
        if beat is not None and beat[0] == x.tobytes() and beat[1].success and \
                beat[1].counters["steps"] <= chunk_for(s.N):
            s.job = beat[1]
        else:
            s.job = replace(s.job, y0=x)
            again.append(s.job)
    run_jobs(again, max_steps, AS_SIMULATE, halt)
    groups = structures([s.job for s in final])
    for s in final:
        s.result = _finish(s, observables)
        found = info[s.index]
        if found is not None and s.result.periodicity is not None:
            found.residual = float(s.result.periodicity)
    alone = Recording(n_frames=rec.n_frames, frame_interval=rec.frame_interval,
                      observables=observables)
    for s in sims:
        if s.fallback:
            def run(s: _Sim = s) -> SimulationResult:
                i = s.index
                one = replace(num, N=s.N, rtol=s.job.rtol, atol=s.job.atol, error_estimate=False,
                              method=method if method != METHOD else "auto")
                res, info[i] = run_periodic(
                    s.params, sl[i], one, alone, Start(initial=il[i]),
                    Shooting(tol=tols[i], maxiter=maxiter, warmup=warm[i], solver=solver),
                    list(trackers))
                return res
            s.result = _one_at_a_time(s, run)
    out = BatchResult([s.result for s in sims], _groups(final, groups, sims),
                      time.perf_counter() - wall0, info)
    if num.error_estimate:
        done = [i for i in range(B) if i not in out.failed and info[i] is not None]
        found = periodic_companions([(bl[i], sl[i], levels[i], rl[i], al[i], tols[i], warm[i])
                                     for i in done], maxiter, solver, method, grid, grading,
                                    trackers)
        for i, (kw, converged) in zip(done, found):
            inf = info[i]
            assert inf is not None
            inf.error_estimate = apply_estimate(out[i], **kw)
            inf.converged = inf.converged and converged
            inf.wall_s += kw["wall_s"]
        out.wall_s = time.perf_counter() - wall0
    return out


class _Halted(RuntimeError):
    """A beat not integrated because a stop was requested (the message is its reason)."""


def _beats(part, reqs, last, halt=None):
    """One beat (t = 0 .. 2 pi) from each requested state, as simulation.period_map
    (which asks for the state at 2 pi only; the states at the final beat's frame and
    analysis times come on the way, from the same steps); ``last[n]`` keeps the latest
    (start bytes, job) of each problem; ``halt`` as :func:`_run`'s."""
    jobs = {}
    for n, x in reqs.items():
        x = np.ascontiguousarray(x)
        jobs[n] = replace(part[n].job, y0=x, t0=0.0, t1=2.0 * math.pi, y=None)
        last[n] = (x.tobytes(), jobs[n])
    run_jobs(list(jobs.values()), 10_000_000, halt=halt)
    return {n: (j.y[-1].copy() if j.success else _Halted(j.message) if j.status == HALTED else
                RuntimeError(f"{METHOD} integration failed: {j.message}"))
            for n, j in jobs.items()}
