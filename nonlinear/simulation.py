"""The driver: one run of a scene, one periodic orbit of a drive.

:func:`run_scene` steps a stiff integrator (:mod:`.solvers`) over the scene's time span,
samples output frames from its dense output, and hands them in blocks to observers
(:mod:`.observers`: in-memory recorder, progress bar, HDF5 writer).  The loop knows
nothing of files; a failed or interrupted run still finishes every observer, so what was
written stays readable and is marked ``failed: <reason>``.  :func:`run_periodic` shoots
for the periodic orbit of a drive and records one beat from it.

These are the layer below the user API: ``counterbend.nonlinear.simulate`` and
``find_periodic`` (:mod:`.estimate`, which adds the error estimate) and the batch
functions (:mod:`.batch`) call them with the option groups of :mod:`.options` merged;
``restart``, which continues a stored run, is :mod:`.restarting`.
"""
from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Optional

from numpy.typing import ArrayLike

import numpy as np

from counterbend.linear.checks import number_text

# the analysis helpers had their home here (old imports keep working)
from .analysis import (PERIOD_SAMPLES, first_harmonic, period_mean_force,  # noqa: F401
                       periodic_analysis, propulsive_force, spectral_rates)
from . import _observables  # noqa: F401  (the frame fields' compiled block forms)
from ._jit import CompileTimer
from .errorbars import (MIN_LEVEL_N, apply_estimate, coarse_levels, estimating_kinds,
                        supports_estimate)
from .fields import record_block, selectable_observables
from .grid import check_grid, grid_ratio, segment_grid
from .h5md import H5MDWriter
from .model import Model
from .observers import FrameBlock, FrameRecorder, OutputError, ProgressBar, RunInfo, Tracker
from .options import BLOCK_SIZE, Numerics, Recording, Shooting, Start
from .parameters import BundleParameters, brief
from .result import PeriodicInfo, SimulationResult
from .scenes import Scene
from .scenes.base import scene_build, scene_initial_state, scene_model
from .solvers import (DEFAULT_METHOD, METHODS, LoopSolver, SolverStats, StiffIntegrator,
                      blas_limit)
from .stops import MaxSteps, RunStatus, SignalStop, StaticStop, Step
from .units import warn_parameters
from .xdmf import XDMFWriter

__all__ = ["BLOCK_SIZE", "Companions", "InputError", "MAX_BEATS", "MAX_FRAMES", "N_MAX",
           "Numerics", "OutputFailed", "Recording", "SOLVERS", "Shooting", "SimulationFailed",
           "Start", "build_model", "check_count", "check_error_estimate", "check_inputs",
           "check_max_steps", "check_numerics", "check_observables", "check_periodic_inputs",
           "check_real", "check_warmup", "default_warmup", "frame_schedule", "initial_state",
           "observe", "period_map", "run_periodic", "run_scene", "scene_grid", "shoot",
           "tighter_tolerances"]

#: the nonlinear solvers of the shooting (:class:`.options.Shooting`)
SOLVERS = ("anderson", "newton_krylov")

#: ... or after this many seconds of wall time, whichever comes first (few, costly frames)
FLUSH_SECONDS = 5.0
#: a run whose frames no observer streams (the in-memory recorder and stop rules only)
#: computes its frame fields in blocks of up to this many state values, not block_size
#: frames: one block for a short run (the fields' Python cost is per block), the pending
#: states still bounded (512 KB)
MEMORY_BLOCK_FLOATS = 65_536
#: the compiled loop writes the frames of up to this many floats per call (then returns to
#: hand them over; the steps do not depend on it)
FRAME_WINDOW_FLOATS = 1_000_000
#: largest frame schedule accepted
MAX_FRAMES = 10_000_000


class SimulationFailed(RuntimeError):
    """The integrator failed or the run was interrupted; ``result`` holds the frames so far."""

    def __init__(self, message: str, result: Optional[SimulationResult] = None) -> None:
        super().__init__(message)
        self.result = result


class OutputFailed(SimulationFailed):
    """An observer could not write its output (full disk, lost permission...); the message
    names the file and the cause, ``result`` holds the frames computed so far."""


#: most segments accepted. The default path (CompiledBDF or ChainBDF) is O(N) in memory and time per step
#: (no N x N array); measured (validation/bench_input_ranges.py, relaxation mu = 100,
#: gamma = 0.5, arc 1, t = 0.01): N = 20000 takes ~300 steps, 25 s, 74 MB peak, and the
#: tip angle has converged to 8 digits from N = 2000 on (error ~ h^2 = 2.5e-9 at N_MAX,
#: below any tolerance); more segments buy no accuracy, only minutes and memory, and the
#: chain's stiffness (N/Sp)^4 approaches 1/eps.
N_MAX = 20_000
#: at most this many beats of warm-up or shooting iterations in find_periodic (as periods)
MAX_BEATS = 10_000
#: largest max_steps accepted
MAX_STEPS_LIMIT = 10 ** 12
#: most segments for the dense-Jacobian methods (LSODA, BDF, Radau): an N x N Jacobian
#: and an O(N^3) factorisation (N = 2000: 32 MB per matrix, ~1 s per factorisation)
DENSE_N_MAX = 2_000
#: relative tolerance range: above 0.1 the error control accepts O(1) errors (rtol = 2
#: gives Upsilon_x = -0.154 instead of -0.510); below 1e-13 scipy silently raises it to
#: 100 eps and the right-hand side's round-off makes it unreachable anyway
RTOL_RANGE = (1e-13, 0.1)
#: absolute tolerance (angles in rad, O(1)): in (0, 0.1] for the same reason
ATOL_MAX = 0.1
#: Sp/N at most this: the penetration length L/Sp must not be shorter than one segment
#: (measured, N = 40, mu = 100: Upsilon_x off by 2.6 % at Sp/N = 0.25, by 100 % at 1)
SP_PER_SEGMENT_MAX = 1.0
#: N/Sp at most this: the stiffness ratio (N/Sp)^4 of a driven run must stay below
#: ~1/eps = 1e16 (measured: N = 40, Sp = 1e-3 and N = 320, Sp = 1e-2 take 3e4-7e4 steps
#: and give a wrong Upsilon_x; N = 320, Sp = 0.03 is fine)
SEGMENTS_PER_SP_MAX = 1e4
#: most frame values (frames x (N + 1)) kept in memory by a run: 5e7 doubles are 0.4 GB
#: for theta and ~2.4 GB with every observable
MAX_FRAME_VALUES = 5e7


class InputError(ValueError):
    """Bad input to simulate(); ``key`` is the argument (or parameter) it names."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(message)
        self.key = key


#: run_scene's hook after the integration: ``companions(run, status) -> status``
Companions = Callable[["_Run", str], str]


def _real(key, value, low, high, low_open=False):
    """One finite real number in [low, high] ((low, high] with low_open)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(key, f"{key} must be a real number, got {brief(value)}")
    try:
        v = float(value)
    except OverflowError:                      # an int beyond the float range
        v = math.inf if value > 0 else -math.inf
    bad = not math.isfinite(v) or v > high or (v <= low if low_open else v < low)
    if bad:
        lo = "(" if low_open else "["
        raise InputError(key, f"{key} must be in {lo}{low:g}, {high:g}], got "
                              f"{number_text(value, low, high)}")
    return v


def _count(key, value, low, high=None, unit=""):
    """An integer in [low, high] (>= low without ``high``); the message names the range."""
    if (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low
            or (high is not None and value > high)):
        allowed = f">= {low}" if high is None else f"in [{low}, {high:g}]"
        raise InputError(key, f"{key} must be an integer {allowed}{unit}, got {brief(value)}")
    return int(value)


def check_numerics(N: int, rtol: Optional[float], atol: Optional[float], method: str,
                   grid: str = "auto",
                   grading: Optional[float] = None) -> None:
    """Range checks of the numerical knobs (messages name the argument and the range)."""
    try:
        check_grid(grid, grading)
    except ValueError as exc:
        raise InputError("grading" if str(exc).startswith("grading") else "grid",
                         str(exc)) from None
    if not isinstance(method, str) or method not in METHODS:
        raise InputError("method", f"method must be one of {', '.join(METHODS)}, got {brief(method)}")
    if (isinstance(N, bool) or not isinstance(N, (int, np.integer, float, np.floating))
            or (isinstance(N, (float, np.floating)) and not math.isfinite(N))
            or int(N) != N or not 2 <= N <= N_MAX):
        raise InputError("N", f"N must be an integer in [2, {N_MAX}] (beyond, the h^2 "
                              f"discretisation error is below any tolerance), got {brief(N)}")
    if method in ("LSODA", "BDF", "Radau") and N > DENSE_N_MAX:
        raise InputError("N", f"N must be at most {DENSE_N_MAX} with method {method!r} (dense "
                              f"N x N Jacobian); use method 'auto' (CompiledBDF, O(N)), got {N}")
    _real("rtol", rtol, *RTOL_RANGE)
    _real("atol", atol, 0.0, ATOL_MAX, low_open=True)


def check_inputs(params: BundleParameters, scene: Scene, N: int, n_frames: Optional[int],
                 rtol: Optional[float] = 1e-6, atol: Optional[float] = 1e-8,
                 method: str = "auto", frame_interval: Optional[float] = None, grid: str = "auto",
                 grading: Optional[float] = None) -> None:
    """simulate's inputs checked before anything runs: the bundle, the scene and its
    resolution, the numerics, the frame schedule (InputError naming the field)."""
    if not isinstance(params, BundleParameters):
        raise InputError("params", f"params must be a BundleParameters, got {type(params).__name__}")
    if not isinstance(scene, Scene):
        raise InputError("scene", f"scene must be a counterbend scene (a Scene: Actuation, "
                                  f"Relaxation, Probe, TransverseDrive), got "
                                  f"{type(scene).__name__}")
    check_numerics(N, rtol, atol, method, grid, grading)
    N = int(N)
    kind = getattr(scene, "kind", type(scene).__name__)
    if method == "CompiledBDF" and not getattr(scene, "compiled_bdf", True):
        raise InputError("method", f"method 'CompiledBDF' does not cover the {kind} scene; "
                                   "use method 'auto' (ChainBDF)")
    try:
        scene.check_resolution(params, N)
    except ValueError as exc:
        raise InputError("N", str(exc)) from None
    try:                                  # the scene's fields against the bundle
        scene.check_bundle(params)
    except ValueError as exc:
        raise InputError(str(exc).split(": ", 1)[0], str(exc)) from None
    if "Sp" in getattr(scene, "needs", ()):
        kind = getattr(scene, "kind", type(scene).__name__)
        if not params.has_Sp:
            article = "an" if kind[:1] in "aeiou" else "a"
            raise InputError("Sp", f"Sp (sperm number) is required by {article} {kind} scene: give "
                                   "BundleParameters(..., Sp=...) in (0, inf)")
        if params.Sp > SP_PER_SEGMENT_MAX * N:
            need = params.Sp / SP_PER_SEGMENT_MAX        # the N it needs, if there is one
            fix = (f"use N >= {math.ceil(need)}" if need <= N_MAX else
                   f"Sp must be at most {SP_PER_SEGMENT_MAX * N_MAX:g} (N <= {N_MAX})")
            raise InputError("Sp", f"Sp = {params.Sp:g} with N = {N}: the penetration length "
                                   f"L/Sp is shorter than a segment (Sp/N must be <= "
                                   f"{SP_PER_SEGMENT_MAX:g}); {fix}")
        if N > SEGMENTS_PER_SP_MAX * params.Sp:
            most = math.floor(SEGMENTS_PER_SP_MAX * params.Sp)
            fix = (f"use N <= {most} or a larger Sp" if most >= 2 else
                   f"Sp must be at least {2 / SEGMENTS_PER_SP_MAX:g} (N >= 2)")
            raise InputError("Sp", f"Sp = {params.Sp:g} with N = {N}: the stiffness (N/Sp)^4 "
                                   f"exceeds 1/eps (N/Sp must be <= {SEGMENTS_PER_SP_MAX:g}); "
                                   f"{fix}")
    if n_frames is not None and frame_interval is None:
        if (isinstance(n_frames, bool) or np.ndim(n_frames) != 0
                or not isinstance(n_frames, (int, np.integer, float, np.floating))
                or (isinstance(n_frames, (float, np.floating)) and not math.isfinite(n_frames))
                or int(n_frames) != n_frames or n_frames < 2):
            raise InputError("n_frames", f"n_frames must be an integer >= 2, got {brief(n_frames)}")
        count = float(n_frames) if n_frames < 1e300 else math.inf
        key = "n_frames"
    elif frame_interval is not None:
        t0, t1 = scene.t_span
        count = (t1 - t0) / _real("frame_interval", frame_interval, 0.0, math.inf, low_open=True)
        key = "frame_interval"
    else:
        return
    if count * (N + 1) > MAX_FRAME_VALUES:
        raise InputError(key, f"{key} gives {count:.3g} frames of N + 1 = {N + 1} values, "
                              f"more than the {MAX_FRAME_VALUES:g} values a run keeps in memory; "
                              "ask for fewer frames")


def scene_grid(scene: Scene, params: BundleParameters, N: int, grid: str = "auto",
               grading: Optional[float] = None) -> Optional[np.ndarray]:
    """The segment lengths (None: uniform) of a scene's run: the grid choice at the
    bundle's mu, refined at the scene's interior layer points."""
    points = getattr(scene, "layer_points", lambda: ())()
    return segment_grid(N, grid, params.mu, grading, points)


def build_model(params: BundleParameters, scene: Scene, N: int, grid: str = "auto",
                grading: Optional[float] = None) -> Model:
    """The model a scene defines for these parameters, on the segment grid ``grid``
    (:mod:`.grid`)."""
    return scene_model(scene, params, N, scene_grid(scene, params, N, grid, grading))


def frame_schedule(t_span: tuple, n_frames: Optional[int] = None,
                   frame_interval: Optional[float] = None) -> np.ndarray:
    """Output times: ``n_frames`` uniform over ``t_span`` or every ``frame_interval``
    (the end time is always a frame)."""
    t0, t1 = t_span
    if frame_interval is not None:
        if not (np.isfinite(frame_interval) and frame_interval > 0):
            raise ValueError(f"frame_interval must be in (0, inf), got {number_text(frame_interval, 0)}")
        count = (t1 - t0) / frame_interval
        if count > MAX_FRAMES:
            raise ValueError(f"frame_interval {frame_interval:g} gives {count:.3g} frames over "
                             f"[{t0:g}, {t1:g}]; at most {MAX_FRAMES:g} allowed")
        k = np.arange(int(math.floor(count * (1 + 1e-12))) + 1)
        times = t0 + k * frame_interval
        tol = 1e-9 * frame_interval
        times = times[times < t1 - tol]        # the end time is added exactly below
        return np.append(times, t1)
    if n_frames is None:
        raise ValueError("give n_frames or frame_interval")
    if n_frames > MAX_FRAMES:
        raise ValueError(f"n_frames must be at most {MAX_FRAMES:g}, got {n_frames}")
    return np.linspace(t0, t1, int(n_frames))


class DenseSample:
    """States at arbitrary times inside the analysis window, from the kept dense outputs;
    ``y_end`` is the state at ``t_end`` (where the run ended or stopped)."""

    def __init__(self, t_start: float, t_end: float, stopped: bool) -> None:
        self.t_start, self.t_end, self.stopped = t_start, t_end, stopped
        self.y_end: Optional[np.ndarray] = None
        # (t_old, t_new, dense) in time order
        self.pieces: list[tuple[float, float, Callable[[ArrayLike], np.ndarray]]] = []

    def add(self, t_old: float, t_new: float, dense: Callable[[ArrayLike], np.ndarray]) -> None:
        """Keep one step's dense output over [t_old, t_new] (scene time)."""
        self.pieces.append((t_old, t_new, dense))

    def __call__(self, times: ArrayLike) -> np.ndarray:
        times = np.atleast_1d(np.asarray(times, float))
        if len(self.pieces) == 1:           # one call of the compiled loop: no search
            return np.ascontiguousarray(np.atleast_2d(self.pieces[0][2](times).T))
        ends = np.array([p[1] for p in self.pieces])
        idx = np.minimum(np.searchsorted(ends, times), len(self.pieces) - 1)
        size = (self.y_end.size if self.y_end is not None
                else self.pieces[0][2](self.pieces[0][1]).size)
        out = np.empty((times.size, size))
        if times.size > 1 and np.all(idx[1:] >= idx[:-1]):    # sorted: runs of one piece
            cut = np.flatnonzero(idx[1:] != idx[:-1]) + 1
            for a, b in zip(np.r_[0, cut], np.r_[cut, times.size]):
                out[a:b] = np.atleast_2d(self.pieces[idx[a]][2](times[a:b]).T)
            return out
        for j in np.unique(idx):
            sel = idx == j
            out[sel] = np.atleast_2d(self.pieces[j][2](times[sel]).T)
        return out


# ---------------------------------------------------------------------------
# frames
# ---------------------------------------------------------------------------
def observe(model: Model, t: float, y: np.ndarray,
            observables: Sequence[str]) -> dict[str, np.ndarray]:
    """Per-frame quantities of one state (theta and the requested observables): a block
    of one frame (:func:`.fields.record_block`)."""
    return {k: v[0] for k, v in record_block(model, np.array([t], float),
                                             np.array([y], float), observables).items()}


class _Frames:
    """The frames of a run: their states come in pieces (the compiled loop writes a window
    of them per call, :meth:`window`; Python adds single ones, :meth:`add`) and go to the
    observers in blocks of ``block_size`` (or after FLUSH_SECONDS), the frame fields
    computed per block (:func:`.fields.record_block`)."""

    def __init__(self, trackers, model, observables, block_size, n):
        self.trackers, self.model, self.observables = trackers, model, observables
        self.block_size, self.n = block_size, n
        self.pending_t, self.pending_y = [], []     # pieces not yet handed over
        self.count = 0                               # frames pending
        self.last_t = None                           # time of the last frame taken
        self.last_flush = time.monotonic()
        self._buffer = None

    def add(self, t, y):
        """One frame (copied: the solver reuses its own arrays)."""
        self.take(np.array([float(t)]), np.array(y, dtype=float).reshape(1, self.n))

    def take(self, t, states):
        """Frames ``t`` (m,) with ``states`` (m, n), the caller's arrays or copies."""
        if t.size:
            self.pending_t.append(t)
            self.pending_y.append(states)
            self.count += t.size
            self.last_t = float(t[-1])
        if self.count >= self.block_size or time.monotonic() - self.last_flush > FLUSH_SECONDS:
            self.flush(whole=False)

    def window(self, size):
        """A buffer (size, n) for the compiled loop to write frames into (reused: the
        frames taken from it are copied)."""
        if self._buffer is None or self._buffer.shape[0] < size:
            self._buffer = np.empty((size, self.n))
        return self._buffer[:size]

    def flush(self, whole=True):
        """Hand the pending frames over in blocks of block_size (``whole``: the rest too,
        or after FLUSH_SECONDS)."""
        now = time.monotonic()
        whole = whole or now - self.last_flush > FLUSH_SECONDS
        self.last_flush = now
        if not self.count:
            return
        t = np.concatenate(self.pending_t) if len(self.pending_t) > 1 else self.pending_t[0]
        y = np.concatenate(self.pending_y) if len(self.pending_y) > 1 else self.pending_y[0]
        end = t.size if whole else t.size - t.size % self.block_size
        self.pending_t, self.pending_y = ([t[end:]], [y[end:]]) if end < t.size else ([], [])
        self.count = t.size - end
        for a in range(0, end, self.block_size):
            b = min(a + self.block_size, end)
            data = record_block(self.model, t[a:b], y[a:b], self.observables)
            block = FrameBlock(t[a:b].copy(), data)
            for tr in self.trackers:
                tr.frames(block)

    def drop(self):
        """Forget the pending frames (their fields could not be computed)."""
        self.pending_t, self.pending_y, self.count = [], [], 0


def _check_observables(observables, scene=None):
    allowed = selectable_observables()           # the field registry's (.fields)
    if isinstance(observables, str) or not hasattr(observables, "__iter__"):
        raise ValueError(f"observables must be a sequence of names from {allowed}, "
                         f"got {brief(observables)}")
    own = tuple(getattr(scene, "frame_observables", ()))
    observables = tuple(o for o in observables if o not in own)
    for name in observables:
        if name not in allowed:
            raise ValueError(f"observables must be a subset of {allowed}, got {brief(name)}")
    if len(set(observables)) != len(observables):
        raise ValueError(f"observables must not repeat a name, got {observables}")
    return observables + own


#: the argument checks, under public names for the batch API (nonlinear/batch.py)
check_real, check_count, check_observables = _real, _count, _check_observables


def check_max_steps(max_steps: int) -> int:
    """An integer in [1, 1e12] (the compiled loop counts steps in 64 bits)."""
    return _count("max_steps", max_steps, 1, MAX_STEPS_LIMIT)


def initial_state(initial: ArrayLike, size: int, N: int, parts: str = "") -> np.ndarray:
    """A given start state as ``size`` finite floats (ValueError naming ``initial``;
    ``parts``: the state's parts in words, :attr:`.model.Model.state_parts`)."""
    try:
        y0 = np.asarray(initial, dtype=float)
    except (TypeError, ValueError, OverflowError):
        y0 = np.empty(0)
    if y0.shape != (size,) or not np.all(np.isfinite(y0)):
        what = "angles" if size == N else f"state values ({parts or 'angles, head'})"
        raise InputError("initial", f"initial must be {size} finite {what}, got "
                                    f"{brief(initial)}")
    return y0


def run_scene(params: BundleParameters, scene: Scene, num: Numerics, rec: Recording,
              st: Start, trackers: Sequence[Tracker] = (),
              companions: Optional[Companions] = None) -> SimulationResult:
    """One run of a scene from merged option groups: the driver under
    :func:`counterbend.nonlinear.simulate`.

    Checks the inputs (one-line errors naming the field), integrates, then (unless that
    failed) calls ``companions(run, status) -> status`` (the error estimate's coarse
    levels: it sets ``run.estimate`` for :func:`.errorbars.apply_estimate`), then
    finishes the analysis and every observer (:meth:`_Run.finish`).  Units as
    simulate's: lengths in L, time in the scene's unit, angles in rad.

    Parameters
    ----------
    params : BundleParameters
        The bundle.
    scene : Scene
        What to run.
    num, rec, st : Numerics, Recording, Start
        The options, merged (:func:`.options.option_groups`: ``rtol`` and ``atol`` set);
        ``num.error_estimate`` must be False without ``companions`` (the error bars are
        simulate's).
    trackers : sequence of Tracker, optional
        Observers and stop rules, called as the run goes.
    companions : callable, optional
        ``companions(run, status) -> status`` after a run that did not fail.

    Returns
    -------
    SimulationResult
        As simulate's.

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters, Numerics, Recording, Relaxation, Start
    >>> from counterbend.nonlinear.simulation import run_scene
    >>> res = run_scene(BundleParameters(mu=100, gamma=0), Relaxation(duration=0.01),
    ...                 Numerics(N=20, rtol=1e-6, atol=1e-8), Recording(n_frames=3), Start())
    >>> res.status, res.theta.shape
    ('complete', (3, 20))
    """
    if companions is None and num.error_estimate in (True,):      # np.True_ too
        raise InputError("error_estimate", "error_estimate=True is counterbend.nonlinear."
                                           "simulate's (the coarse levels run as a batch); "
                                           "the driver's run_scene runs one level")
    run = _Run(params, scene, num, rec, st, trackers)
    status = run.integrate()
    if companions is not None and RunStatus.of(status) is not RunStatus.FAILED:
        status = companions(run, status)
    return run.finish(status)


def check_error_estimate(params: BundleParameters, scene: Scene, num: Numerics,
                         st: Optional[Start] = None) -> list[int]:
    """The coarse levels of ``num.error_estimate`` ([] without it), checked before
    anything runs (InputError naming ``error_estimate``); ``st``: the Start group."""
    st = st or Start()
    if not isinstance(num.error_estimate, (bool, np.bool_)):
        raise InputError("error_estimate", "error_estimate must be True or False, got "
                                           f"{brief(num.error_estimate)}")
    if not num.error_estimate:
        return []
    check_inputs(params, scene, num.N, None, num.rtol, num.atol, num.method, grid=num.grid,
                 grading=num.grading)
    if not supports_estimate(scene):
        raise InputError("error_estimate", f"error_estimate extrapolates the results of "
                         f"{', '.join(estimating_kinds())} scenes (and their subclasses), not of a "
                         f"{getattr(scene, 'kind', '') or type(scene).__name__} scene")
    if (st.initial is not None or st.t_start is not None) and st.restart_of is None:
        raise InputError("error_estimate", "error_estimate needs the scene's own start "
                         "(it reruns the scene at N/2 and N/4 from it); an initial array "
                         "of N angles fixes N, and t_start must stay the scene's")
    if isinstance(getattr(scene, "initial", None), np.ndarray):
        raise InputError("error_estimate", "error_estimate needs an initial shape defined "
                         "at every N (('mode', n, amplitude), ('arc', curvature) or a "
                         "callable theta(s)); an array of N angles fixes N")
    levels = coarse_levels(int(num.N), lambda n: _valid_level(params, scene, n, num))
    if not levels:
        raise InputError("error_estimate", f"error_estimate needs N/2 >= {MIN_LEVEL_N} "
                         f"segments valid for this scene (it reruns the scene at N/2 and "
                         f"N/4), got N = {int(num.N)}")
    return levels


def _valid_level(params, scene, n, num):
    try:
        check_inputs(params, scene, n, None, num.rtol, num.atol, num.method, grid=num.grid,
                     grading=num.grading)
    except InputError:
        return False
    return True


def tighter_tolerances(rtol: float, atol: float) -> Optional[tuple[float, float]]:
    """Tolerances ten times tighter (None if rtol is already the smallest allowed)."""
    if rtol <= RTOL_RANGE[0] * (1 + 1e-12):
        return None
    return max(rtol / 10.0, RTOL_RANGE[0]), atol / 10.0


class _Run:
    """One run: set-up (checks, model, schedule, observers), the step loop, the end."""

    def __init__(self, params, scene, num, rec, st, trackers):
        if rec.n_frames is None and rec.frame_interval is None:
            raise InputError("n_frames", "n_frames must be an integer >= 2 (or give "
                                         "frame_interval), got None")
        if rec.output is not None and not isinstance(rec.output, (str, os.PathLike)):
            raise InputError("output", f"output must be a file name (str or os.PathLike), "
                                       f"got {brief(rec.output)}")
        check_inputs(params, scene, num.N, rec.n_frames, num.rtol, num.atol, num.method,
                      rec.frame_interval, num.grid, num.grading)
        self.observables = _check_observables(rec.observables, scene)
        check_max_steps(num.max_steps)
        _count("block_size", rec.block_size, 1)
        self.params, self.scene, self.N = params, scene, int(num.N)
        if st.restart_of is None:
            # one ParameterWarning per boundary value, pointing at the caller of simulate
            warn_parameters(params, scene, self.N)
        self.integ = StiffIntegrator(num.method, *num.tolerances)
        self.grid = (num.grid, grid_ratio(num.grid, params.mu, num.grading))
        self.lengths = scene_grid(scene, params, self.N, num.grid, num.grading)
        self.model, self.y0 = scene_build(scene, params, self.N, self.lengths,
                                          initial=st.initial is None)
        self.method = self.integ.resolved_method(self.model)
        t0, self.t1 = scene.t_span
        self.times = frame_schedule((t0, self.t1), rec.n_frames, rec.frame_interval)
        self.t_start = _real("t_start", t0 if st.t_start is None else st.t_start,
                             -math.inf, math.inf)
        if st.initial is not None:
            self.y0 = initial_state(st.initial, self.model.state_size, self.N,
                                    self.model.state_parts)
        if not (t0 <= self.t_start < self.t1):
            raise ValueError(f"t_start must be in [{t0:g}, {self.t1:g}), got "
                             f"{number_text(self.t_start, t0, self.t1)}")
        self.skip = (int(np.searchsorted(self.times, self.t_start, side="right"))
                     if self.t_start > t0 else 0)
        trackers = list(trackers)
        if rec.output is not None:
            trackers.append(H5MDWriter(rec.output, append=st.restart_of is not None,
                                       overwrite=rec.overwrite))
            trackers.append(XDMFWriter(rec.output, overwrite=rec.overwrite))
        if rec.progress:
            trackers.append(ProgressBar())
        self.max_steps = num.max_steps
        rules = [MaxSteps(num.max_steps)]
        if scene.stop_tolerance is not None:
            rules.append(StaticStop(scene.stop_tolerance))
        streamed = any(_streams_frames(tr) for tr in (*trackers, *rules))
        self.recorder = FrameRecorder(keep_blocks=not streamed)
        self.trackers = [self.recorder, *trackers, *rules]
        info = RunInfo(params=params, scene=scene, N=self.N, method=self.method,
                       rtol=self.integ.rtol, atol=self.integ.atol, t_span=(t0, self.t1),
                       frame_times=self.times, observables=self.observables,
                       t_start=float(self.t_start), first_frame=st.first_frame + self.skip,
                       restart_of=st.restart_of, frame_interval=rec.frame_interval,
                       grid=self.grid[0], grading=self.grid[1], segment_lengths=self.lengths,
                       error_estimate=bool(num.error_estimate))
        for i, tr in enumerate(self.trackers):
            try:
                tr.start(info)
            except BaseException as exc:   # finish those already started (locks, files)
                for other in self.trackers[:i]:
                    try:
                        other.finish(f"failed: {exc}", None)
                    except Exception:
                        pass
                raise
        self.output_error = None
        n = self.model.state_size
        block = rec.block_size
        if not streamed:
            block = max(block, MEMORY_BLOCK_FLOATS // max(1, n))
        self.frames = _Frames(self.trackers, self.model, self.observables, block, n)
        self.sample = DenseSample(self.t_start, self.t1, False)
        self.solver = None
        self.n_steps = 0
        self.estimate = None           # error_estimate: the coarse runs
        self.num = num

    def integrate(self) -> str:
        """Step to the end or until a stop rule fires; returns the status string."""
        times, window, t1 = self.times, self.scene.analysis_window, self.t1
        k = self.skip
        if k < times.size and times[k] <= self.t_start:      # fresh run: frame at t0
            self.frames.add(times[k], self.y0)
            k += 1
        wall0 = time.perf_counter()
        # the first run after install compiles kernels here: not the solver's time
        compiling = CompileTimer().start()
        status = RunStatus.COMPLETE.text()
        try:
            # CompiledBDF calls no BLAS (and the limit costs ~1-7 ms per run)
            compiled = self.method == "CompiledBDF"
            with blas_limit(compiled):
                solver = self.solver = self.integ.make_solver(self.model, self.t_start,
                                                              self.y0, t1)
                if isinstance(solver, LoopSolver):
                    status = self._loop(solver, times, k, window, wall0)
                else:
                    status = self._steps(solver, times, k, window, wall0)
                self.sample.y_end = np.array(solver.y)
        except KeyboardInterrupt:
            status = RunStatus.FAILED.text("interrupted")
        except OutputError as exc:            # a writer failed: stop, keep what was written
            status, self.output_error = RunStatus.FAILED.text(str(exc)), exc
        except Exception as exc:              # numerical failure inside the model or solver
            status = RunStatus.FAILED.text(f"{type(exc).__name__}: {exc}")
        self.wall = time.perf_counter() - wall0 - compiling.stop()
        return status

    def _loop(self, solver, times, k, window, wall0):
        """The compiled loop's run: the frames are written by the loop itself (a window of
        up to FRAME_WINDOW_FLOATS per call), Python once per call of many steps."""
        t1 = self.t1
        solver.max_steps = self.max_steps
        statics = [tr for tr in self.trackers if type(tr) is StaticStop]
        if statics:                          # checked in the loop, after every step
            solver.stop_when_static(max(tr.tolerance for tr in statics))
        if any(_looks_at_every_step(tr) for tr in self.trackers):
            solver.chunk_steps = 1           # a stop rule of Python's sees each step
        size = max(self.frames.block_size, FRAME_WINDOW_FLOATS // max(1, solver.n))
        if solver.status == "failed":        # it could not start (a non-finite derivative)
            return RunStatus.FAILED.text(f"{self.method} integration failed: {solver.message}")
        done = k                             # frames of the schedule taken
        win = self.frames.window(0)
        while solver.status == "running":
            if done < times.size and k + win.shape[0] == done:    # the window is full
                k = done
                win = self.frames.window(min(size, times.size - done))
                solver.record_at(times[k:k + win.shape[0]], win)
            t_old = solver.t
            message = solver.step()
            self.n_steps += solver.steps_taken
            new = k + solver.recorded        # a failed call's frames before it failed too
            if new > done:
                self.frames.take(times[done:new], win[done - k:new - k].copy())
                done = new
            if solver.status == "failed":
                return RunStatus.FAILED.text(f"{self.method} integration failed: {message}")
            if window and solver.steps_taken and solver.t >= t1 - window * (1 + 1e-9) - 1e-12:
                self.sample.add(t_old, solver.t, solver.dense_output())
            for tr in self.trackers:
                tr.progress(solver.t, time.perf_counter() - wall0)
            stop = self._check(solver, statics if solver.stopped else ())
            if stop is not None:
                return self._stopped(stop, solver)
        return RunStatus.COMPLETE.text()

    def _steps(self, solver, times, k, window, wall0):
        """A scipy solver's run: Python after every step, frames from its dense output."""
        t1 = self.t1
        while solver.status == "running":
            t_old = solver.t
            message = solver.step()
            self.n_steps += 1
            if solver.status == "failed":
                return RunStatus.FAILED.text(f"{self.method} integration failed: {message}")
            if not np.isfinite(solver.y).all():    # LSODA steps on through NaN
                return RunStatus.FAILED.text(f"{self.method} integration failed: the state "
                                             f"is not finite at t = {solver.t:.6g}")
            dense = solver.dense_output()
            if window and solver.t >= t1 - window * (1 + 1e-9) - 1e-12:
                self.sample.add(t_old, solver.t, dense)
            while k < times.size and times[k] <= solver.t * (1 + 1e-14) + 1e-14:
                self.frames.add(times[k], dense(times[k]) if times[k] < solver.t
                                else solver.y)
                k += 1
            for tr in self.trackers:
                tr.progress(solver.t, time.perf_counter() - wall0)
            stop = self._check(solver)
            if stop is not None:
                return self._stopped(stop, solver)
        return RunStatus.COMPLETE.text()

    def _stopped(self, stop, solver):
        """The status of a run a stop rule ended (a stopped run's last frame is its end)."""
        if stop.status is RunStatus.STOPPED:
            if self.frames.last_t != solver.t:
                self.frames.add(solver.t, solver.y)
            self.sample.t_end, self.sample.stopped = solver.t, True
        return stop.text

    def _check(self, solver, statics=()):
        """The first stop rule's verdict on the solver's state (None: go on). ``statics``:
        the StaticStop rules the loop checked, when it found a static state: the first of
        them whose tolerance the state meets ends the run (the loosest if round-off
        differs), after any rule before it."""
        running = solver.status == "running" or bool(statics)
        step = Step(solver.t, solver.y, self.n_steps, running, self.method, self.model)
        if statics:
            value = float(np.max(np.abs(self.model.rhs(solver.t, solver.y))))
            met = [tr for tr in statics if value < tr.tolerance]
            statics = met or [max(statics, key=lambda tr: tr.tolerance)]
        for tr in self.trackers:
            stop = tr.stop_at(solver.t) if tr in statics else tr.check(step)
            if stop is not None:
                return stop
        return None

    def finish(self, status: str) -> SimulationResult:
        """Result, scene analysis, every observer finished; raise if the run failed."""
        if self.output_error is None:
            try:
                self.frames.flush()
            except OutputError as exc:
                status, self.output_error = RunStatus.FAILED.text(str(exc)), exc
            except Exception as exc:          # a frame field's computation failed
                self.frames.drop()
                if RunStatus.of(status) is not RunStatus.FAILED:
                    status = RunStatus.FAILED.text(f"{type(exc).__name__}: {exc}")
        stats = _stats(self.method, self.solver, self.n_steps, self.wall, status)
        t_arr, data = self.recorder.arrays()
        theta = data.pop("theta", None)
        res = SimulationResult(t=t_arr, theta=theta, stats=stats, params=self.params,
                               scene=self.scene, N=self.N, status=status,
                               segment_lengths=self.lengths, frames=data)
        failed = RunStatus.of(status) is RunStatus.FAILED
        if not failed:
            sample = self.sample
            if not sample.stopped:
                sample.t_end = self.solver.t
            try:
                if self.scene.analysis_window == 0.0 or sample.pieces or sample.stopped:
                    for key, value in self.scene.analyse(self.params, self.model,
                                                         sample).items():
                        res.set_scene_output(key, value)
            except Exception as exc:         # frames are fine; the scene's analysis failed
                status = RunStatus.FAILED.text(f"scene analysis: {type(exc).__name__}: {exc}")
                res.status = status
                failed = True
            if self.estimate is not None and not failed:
                apply_estimate(res, **self.estimate)
        errors = []
        for tr in self.trackers:             # every observer is finished, whatever the others do
            try:
                tr.finish(status, res)
            except OutputError as exc:
                self.output_error = self.output_error or exc
            except Exception as exc:
                errors.append(f"{type(tr).__name__}: {exc}")
        if status == RunStatus.FAILED.text("interrupted"):
            raise KeyboardInterrupt
        if self.output_error is not None:
            raise OutputFailed(str(self.output_error), res)
        if failed:
            raise SimulationFailed(status.split(": ", 1)[1], res)
        if errors:
            raise SimulationFailed("; ".join(errors), res)
        return res


def _streams_frames(tracker):
    """A tracker that sees the frames as they come in blocks of block_size (a writer, a
    user's observer), not only the in-memory recorder or a stop rule."""
    return type(tracker) is not FrameRecorder and type(tracker).frames is not Tracker.frames


def _looks_at_every_step(tracker):
    """A tracker whose check() must see every integrator step (the max-steps limit and a
    static state are checked inside the compiled loop, a signal is answered at the end of a
    call)."""
    return (type(tracker).check is not Tracker.check and type(tracker) is not StaticStop
            and not isinstance(tracker, (MaxSteps, SignalStop)))


def _stats(method, solver, steps, wall, status):
    if solver is None:
        return SolverStats(method, 0, 0, 0, 0, wall, False, status)
    return SolverStats(method, int(solver.nfev), int(getattr(solver, "njev", 0)),
                       int(getattr(solver, "nlu", 0)), int(steps), wall,
                       RunStatus.of(status) is not RunStatus.FAILED, status)


def period_map(params: BundleParameters, scene: Scene, N: int, theta0: ArrayLike,
               rtol: float = 1e-8, atol: float = 1e-10, method: str = DEFAULT_METHOD,
               grid: str = "auto", grading: Optional[float] = None) -> np.ndarray:
    """Integrate one beat of a periodic drive from t = 0: theta(2 pi; theta0)."""
    model = build_model(params, scene, N, grid, grading)
    integ = StiffIntegrator(method, rtol, atol)
    sol, _ = integ.integrate(model, (0.0, 2.0 * math.pi), theta0, t_eval=[2.0 * math.pi])
    return sol.y[:, -1]


def run_periodic(params: BundleParameters, scene: Scene, num: Numerics, rec: Recording,
                 st: Start, shooting: Shooting, trackers: Sequence[Tracker] = (),
                 companions: Optional[Companions] = None
                 ) -> tuple[SimulationResult, PeriodicInfo]:
    """find_periodic's run from its option groups, one level (``counterbend.nonlinear.
    find_periodic`` adds the error estimate): shoot on the one-beat map from
    ``st.initial`` (None: the scene's initial state) after the warm-up beats, then record
    one beat from the orbit found, through :func:`run_scene` (``rec``, ``trackers`` and
    ``companions`` as there).  Bad input raises before anything runs
    (:func:`check_periodic_inputs`)."""
    if companions is None and num.error_estimate in (True,):      # np.True_ too
        raise InputError("error_estimate", "error_estimate=True is counterbend.nonlinear."
                                           "find_periodic's (the coarse levels run as a "
                                           "batch); the driver's run_periodic finds one level")
    check_periodic_inputs(params, scene, replace(num, error_estimate=False), rec, st, shooting)
    N = int(num.N)
    lengths = scene_grid(scene, params, N, num.grid, num.grading)
    model = scene_model(scene, params, N, lengths)   # one model and integrator for every beat
    x0 = (scene_initial_state(scene, params, N, lengths) if st.initial is None
          else initial_state(st.initial, model.state_size, N, model.state_parts))
    wall0 = time.perf_counter()
    warmup = default_warmup(scene, st.initial) if shooting.warmup is None else shooting.warmup
    integ = StiffIntegrator(num.method, *num.tolerances)

    def beat(x):
        sol, _ = integ.integrate(model, (0.0, 2.0 * math.pi), x, t_eval=[2.0 * math.pi])
        return sol.y[:, -1]

    x, converged, count = shoot(beat, x0, shooting.tol, shooting.maxiter, warmup,
                                shooting.solver, num.tolerances[0])
    wall = time.perf_counter() - wall0
    res = run_scene(params, replace(scene, periods=1.0), num, rec, Start(initial=x), trackers,
                    companions)
    residual = math.nan if res.periodicity is None else float(res.periodicity)
    info = PeriodicInfo(residual=residual, converged=converged, map_evaluations=count,
                        wall_s=wall, solver=shooting.solver)
    return res, info


def check_periodic_inputs(params: BundleParameters, scene: Scene, num: Numerics,
                          rec: Recording, st: Start, shooting: Shooting) -> list[int]:
    """find_periodic's options checked before anything runs (InputError naming the
    field); returns the coarse levels of ``num.error_estimate`` ([] without)."""
    if not (isinstance(scene, Scene) and scene.periodic):
        raise InputError("scene", f"find_periodic needs a periodically driven scene "
                                  f"(Actuation, TransverseDrive), got {type(scene).__name__}")
    if not isinstance(shooting.solver, str) or shooting.solver not in SOLVERS:
        raise InputError("solver", f"solver must be 'anderson' or 'newton_krylov', got "
                                   f"{brief(shooting.solver)}")
    if rec.n_frames is None and rec.frame_interval is None:
        raise InputError("n_frames", "n_frames must be an integer >= 2 (or give "
                                     "frame_interval), got None")
    check_inputs(params, scene, num.N, rec.n_frames, num.rtol, num.atol, num.method,
                 rec.frame_interval, num.grid, num.grading)
    _real("tol", shooting.tol, 0.0, 1.0, low_open=True)
    _count("maxiter", shooting.maxiter, 1, MAX_BEATS)
    check_warmup(shooting.warmup)
    for key in ("t_start", "restart_of"):
        if getattr(st, key) is not None:
            raise InputError(key, f"find_periodic records one beat from t = 0 of the orbit it "
                                  f"finds: {key} is simulate's, got {brief(getattr(st, key))}")
    # a periodic orbit does not depend on its start: the coarse levels shoot from their own
    return check_error_estimate(params, scene, num)


def check_warmup(warmup: Optional[int]) -> None:
    """None (the default) or an integer number of beats in [0, MAX_BEATS]."""
    if warmup is not None:
        _count("warmup", warmup, 0, MAX_BEATS, " beats")


def default_warmup(scene: Scene, initial: Optional[ArrayLike]) -> int:
    """find_periodic's plain beats before shooting: 0 from an explicit ``initial`` or
    start="linear", 2 from rest."""
    return 0 if (initial is not None or getattr(scene, "start", "rest") == "linear") else 2


def shoot(beat: Callable[[np.ndarray], np.ndarray], x0: np.ndarray, tol: float, maxiter: int,
          warmup: int = 0, solver: str = "anderson",
          rtol: float = 1e-9) -> tuple[np.ndarray, bool, int]:
    """Fixed point of the one-beat map ``beat`` (x -> P(x)) from x0 after ``warmup``
    plain beats: F(x) = P(x) - x = 0 by scipy's ``anderson`` or ``newton_krylov`` (see
    :func:`find_periodic`; ``rtol`` sets newton_krylov's difference step). Returns
    (x, converged, evaluations of P while shooting)."""
    # scipy.optimize here, not at the top: simulate never needs it (start-up time)
    from scipy.optimize import NoConvergence, anderson, newton_krylov
    count = [0]

    def residual(x):
        count[0] += 1
        return beat(x) - x

    for _ in range(int(warmup)):
        x0 = beat(x0)
    # The solvers' first call is F(x0). Made here, it answers a start that is already
    # periodic to tol (scipy's own first test divides inf by inf there and warns), and
    # is handed to the solver so that no beat is computed twice.
    x0 = np.asarray(x0, float)
    f0 = residual(x0)
    if np.max(np.abs(f0)) <= tol:            # the solvers' f_tol test (max norm)
        return x0, True, count[0]
    pending = {"x": x0.ravel().copy(), "f": f0}

    def solver_residual(x):
        if pending and np.array_equal(x, pending["x"]):
            f = pending["f"]
        else:
            f = residual(x)
        pending.clear()
        return f

    try:
        if solver == "anderson":
            x = anderson(solver_residual, x0, alpha=1.0, M=5, f_tol=tol, maxiter=maxiter)
        else:
            x = newton_krylov(solver_residual, x0, f_tol=tol, maxiter=maxiter,
                              method="lgmres", rdiff=max(1e-7, 30 * rtol),
                              line_search="armijo")
        converged = True
    except NoConvergence as exc:
        x = np.asarray(exc.args[0])
        converged = False
    return x, converged, count[0]

