"""The driver: simulate a scene, find the periodic state of a drive (``restart``, which
continues a stored run, is :mod:`.restart`).

:func:`simulate` steps a stiff integrator (:mod:`.solvers`) over the scene's time span,
samples output frames from its dense output, and hands them in blocks to observers
(:mod:`.observers`: in-memory recorder, progress bar, HDF5 writer).  The loop knows
nothing of files; a failed or interrupted run still finishes every observer, so what was
written stays readable and is marked ``failed: <reason>``.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

# the analysis helpers had their home here (old imports keep working)
from .analysis import (PERIOD_SAMPLES, first_harmonic, period_mean_force,  # noqa: F401
                       periodic_analysis, propulsive_force, spectral_rates)
from .errorbars import (MIN_LEVEL_N, apply_estimate, coarse_levels, estimating_kinds,
                        supports_estimate)
from .fields import record_block, selectable_observables
from .grid import check_grid, grid_ratio, segment_grid
from .h5md import H5MDWriter
from .observers import (OBSERVABLES, FrameBlock, FrameRecorder, OutputError, ProgressBar,
                        RunInfo, Tracker)
from .parameters import BundleParameters, brief
from .result import SimulationResult
from .scenes import Scene
from .scenes.base import scene_initial_state, scene_model
from .solvers import DEFAULT_METHOD, METHODS, SolverStats, StiffIntegrator, blas_limit
from .stops import MaxSteps, RunStatus, SignalStop, StaticStop, Step
from .units import warn_parameters
from .xdmf import XDMFWriter

__all__ = ["BLOCK_SIZE", "InputError", "MAX_BEATS", "MAX_FRAMES", "N_MAX", "Numerics", "OutputFailed", "Recording",
           "SimulationFailed", "Start", "build_model", "check_count", "check_error_estimate",
           "check_inputs", "check_max_steps", "check_periodic_inputs", "check_warmup", "run_scene",
           "simulate_options", "tighter_tolerances", "check_numerics", "check_observables",
           "check_real",
           "default_warmup", "find_periodic", "frame_schedule", "observe", "period_map",
           "scene_grid", "shoot", "simulate"]

#: frames handed to observers at a time (HDF5 appends in blocks: 64 frames 0.5 s,
#: one at a time 25 s for the same 2000 frames of N = 500)
BLOCK_SIZE = 64
#: ... or after this many seconds of wall time, whichever comes first (few, costly frames)
FLUSH_SECONDS = 5.0
#: largest frame schedule accepted
MAX_FRAMES = 10_000_000


class SimulationFailed(RuntimeError):
    """The integrator failed or the run was interrupted; ``result`` holds the frames so far."""

    def __init__(self, message, result=None):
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

    def __init__(self, key, message):
        super().__init__(message)
        self.key = key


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
        raise InputError(key, f"{key} must be in {lo}{low:g}, {high:g}], got {brief(value)}")
    return v


def _count(key, value, low):
    """An integer >= low."""
    if (isinstance(value, bool) or not isinstance(value, (int, np.integer))) or value < low:
        raise InputError(key, f"{key} must be an integer >= {low}, got {brief(value)}")
    return int(value)


def check_numerics(N, rtol, atol, method, grid="auto", grading=None):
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


def check_inputs(params, scene, N, n_frames, rtol=1e-6, atol=1e-8, method="auto",
                  frame_interval=None, grid="auto", grading=None):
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
    if "Sp" in getattr(scene, "needs", ()):
        kind = getattr(scene, "kind", type(scene).__name__)
        if not params.has_Sp:
            article = "an" if kind[:1] in "aeiou" else "a"
            raise InputError("Sp", f"Sp (sperm number) is required by {article} {kind} scene: give "
                                   "BundleParameters(..., Sp=...) in (0, inf)")
        if params.Sp > SP_PER_SEGMENT_MAX * N:
            raise InputError("Sp", f"Sp = {params.Sp:g} with N = {N}: the penetration length "
                                   f"L/Sp is shorter than a segment (Sp/N must be <= "
                                   f"{SP_PER_SEGMENT_MAX:g}); use N >= {math.ceil(params.Sp)}")
        if N > SEGMENTS_PER_SP_MAX * params.Sp:
            raise InputError("Sp", f"Sp = {params.Sp:g} with N = {N}: the stiffness (N/Sp)^4 "
                                   f"exceeds 1/eps (N/Sp must be <= {SEGMENTS_PER_SP_MAX:g}); use "
                                   f"N <= {math.floor(SEGMENTS_PER_SP_MAX * params.Sp)} or a "
                                   "larger Sp")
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


def scene_grid(scene, params, N, grid="auto", grading=None):
    """The segment lengths (None: uniform) of a scene's run: the grid choice at the
    bundle's mu, refined at the scene's interior layer points."""
    points = getattr(scene, "layer_points", lambda: ())()
    return segment_grid(N, grid, params.mu, grading, points)


def build_model(params: BundleParameters, scene: Scene, N: int, grid: str = "auto",
                grading=None):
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
            raise ValueError(f"frame_interval must be in (0, inf), got {frame_interval!r}")
        count = (t1 - t0) / frame_interval
        if count > MAX_FRAMES:
            raise ValueError(f"frame_interval {frame_interval:g} gives {count:.3g} frames over "
                             f"[{t0:g}, {t1:g}]; at most {MAX_FRAMES:g} allowed")
        k = np.arange(int(math.floor(count * (1 + 1e-12))) + 1)
        times = t0 + k * frame_interval
        tol = 1e-9 * frame_interval
        times = times[times < t1 - tol]        # the end time is added exactly below
        return np.append(times, t1)
    if n_frames > MAX_FRAMES:
        raise ValueError(f"n_frames must be at most {MAX_FRAMES:g}, got {n_frames}")
    return np.linspace(t0, t1, int(n_frames))


class DenseSample:
    """States at arbitrary times inside the analysis window, from the kept dense outputs;
    ``y_end`` is the state at ``t_end`` (where the run ended or stopped)."""

    def __init__(self, t_start, t_end, stopped):
        self.t_start, self.t_end, self.stopped = t_start, t_end, stopped
        self.y_end = None
        self.pieces = []              # (t_old, t_new, dense) in time order

    def add(self, t_old, t_new, dense):
        self.pieces.append((t_old, t_new, dense))

    def __call__(self, times):
        times = np.atleast_1d(np.asarray(times, float))
        ends = np.array([p[1] for p in self.pieces])
        idx = np.minimum(np.searchsorted(ends, times), len(self.pieces) - 1)
        out = np.empty((times.size, self.pieces[0][2](self.pieces[0][1]).size))
        for j in np.unique(idx):
            sel = idx == j
            out[sel] = np.atleast_2d(self.pieces[j][2](times[sel]).T)
        return out


# ---------------------------------------------------------------------------
# frames
# ---------------------------------------------------------------------------
def observe(model, t: float, y: np.ndarray, observables) -> dict[str, np.ndarray]:
    """Per-frame quantities of one state (theta and the requested observables): a block
    of one frame (:func:`.fields.record_block`)."""
    return {k: v[0] for k, v in record_block(model, np.array([t], float),
                                             np.array([y], float), observables).items()}


class _Frames:
    """Collects frames and hands full blocks to the observers; the frame fields are
    computed per block (:func:`.fields.record_block`)."""

    def __init__(self, trackers, model, observables, block_size):
        self.trackers, self.model, self.observables = trackers, model, observables
        self.block_size = block_size
        self.t, self.states = [], []
        self.last_flush = time.monotonic()

    def add(self, t, y):
        self.t.append(float(t))
        self.states.append(np.array(y, dtype=float))     # a copy: the solver reuses its own
        if len(self.t) >= self.block_size or time.monotonic() - self.last_flush > FLUSH_SECONDS:
            self.flush()

    def flush(self):
        self.last_flush = time.monotonic()
        if not self.t:
            return
        t = np.array(self.t)
        data = record_block(self.model, t, np.array(self.states), self.observables)
        block = FrameBlock(t, data)
        self.t, self.states = [], []
        for tr in self.trackers:
            tr.frames(block)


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


def check_max_steps(max_steps):
    """An integer in [1, 1e12] (the compiled loop counts steps in 64 bits)."""
    if _count("max_steps", max_steps, 1) > MAX_STEPS_LIMIT:
        raise InputError("max_steps", f"max_steps must be an integer in [1, {MAX_STEPS_LIMIT:g}], "
                                      f"got {brief(max_steps)}")
    return int(max_steps)


@dataclass(frozen=True)
class Numerics:
    """How to integrate: N segments, tolerances, integrator, step budget, and the
    segment grid (``grid`` "auto", "uniform" or "graded" with density ratio
    ``grading``; :mod:`.grid`); with ``error_estimate`` the run is repeated at N/2 and
    N/4 (and the coarsest once more at tenfold tighter tolerances) and its scalar
    results are Richardson-extrapolated, each with its estimated error
    (:mod:`.errorbars`)."""

    N: int = 80
    rtol: float = 1e-6
    atol: float = 1e-8
    method: str = DEFAULT_METHOD
    max_steps: int = 2_000_000
    grid: str = "auto"
    grading: Optional[float] = None
    error_estimate: bool = False


@dataclass(frozen=True)
class Recording:
    """What to record: the frame schedule (``n_frames`` uniform frames or one every
    ``frame_interval``), the per-frame ``observables``, an HDF5 ``file`` (``overwrite``
    it if it exists), a ``progress`` bar, frames per block handed to observers."""

    n_frames: Optional[int] = 101
    frame_interval: Optional[float] = None
    observables: tuple = OBSERVABLES
    file: Optional[str] = None
    overwrite: bool = False
    progress: bool = False
    block_size: int = BLOCK_SIZE


@dataclass(frozen=True)
class Start:
    """Where to start: ``initial`` state (None: the scene's), ``t_start`` (None: the
    scene's start); a continuation also names the file it continues (``restart_of``)
    and the index of its first frame in the full schedule (``first_frame``)."""

    initial: Optional[np.ndarray] = None
    t_start: Optional[float] = None
    restart_of: Optional[str] = None
    first_frame: int = 0


class _Unset:
    """Default of simulate's positional options: not given (None is a value, and wrong)."""

    def __repr__(self):
        return "<from the option group>"


_UNSET = _Unset()

#: simulate's keyword arguments by option group (``output`` is Recording.file)
_GROUPS = {Numerics: ("N", "rtol", "atol", "method", "max_steps", "grid", "grading",
                      "error_estimate"),
           Recording: ("n_frames", "frame_interval", "observables", "output", "overwrite",
                       "progress", "block_size"),
           Start: ("initial", "t_start", "restart_of", "first_frame")}


def _grouped(numerics, recording, start, flat):
    """The three option groups, with the flat keyword arguments applied on top."""
    groups = {Numerics: numerics or Numerics(), Recording: recording or Recording(),
              Start: start or Start()}
    for cls, names in _GROUPS.items():
        kw = {("file" if n == "output" else n): flat.pop(n) for n in names if n in flat}
        if kw:
            groups[cls] = replace(groups[cls], **kw)
    if flat:
        raise TypeError(f"simulate() got unexpected keyword arguments {sorted(flat)}")
    return groups[Numerics], groups[Recording], groups[Start]


def simulate(params: BundleParameters, scene: Scene, N=_UNSET, rtol=_UNSET, atol=_UNSET,
             method=_UNSET, n_frames=_UNSET, initial=_UNSET, *, numerics: Optional[Numerics] = None,
             recording: Optional[Recording] = None, start: Optional[Start] = None,
             trackers=(), **options) -> SimulationResult:
    """Simulate ``scene`` for the bundle ``params``: its frames and its results.

    Dimensionless throughout: lengths in units of L, forces in E/L^2, energies in E/L,
    angles in rad; time in the scene's unit (1/omega for driven scenes, zeta_perp L^4/E
    otherwise).

    Parameters
    ----------
    params : BundleParameters
        The bundle: ``mu`` (sliding resistance), ``gamma`` (basal compliance), ``Sp``
        (sperm number; driven scenes only), ``drag_ratio``.
    scene : Scene
        What to run and for how long: ``Actuation``, ``Relaxation``, ``Probe``,
        ``TransverseDrive``, ``Swimmer`` (or a scene of your own).
    N : int, default 80
        Number of segments, in [2, 20000] ([2, 2000] for the dense scipy methods).
    rtol, atol : float, default 1e-6 and 1e-8
        Tolerances of the stiff integrator: the accuracy knob (there is no time step).
    method : str, default "auto"
        "auto" (CompiledBDF for every model it covers, else ChainBDF), "CompiledBDF",
        "ChainBDF" (the same steps, interpreted), or scipy's "LSODA", "BDF", "Radau".
    n_frames : int, default 101
        Frames recorded, uniformly over the run (or ``frame_interval=`` in time units).
    initial : array of N angles, optional
        The start (rad, at the segment midpoints); default: the scene's own.
    numerics, recording, start : Numerics, Recording, Start, optional
        The options above and below, grouped; a keyword argument overrides its group's
        field.
    trackers : sequence, optional
        Observers and stop rules (``counterbend.nonlinear.stops``: ``StaticStop``,
        ``MaxSteps``, ``SignalStop``).
    **options
        Any field of the groups: ``max_steps`` (default 2e6: a crawl fails rather than
        runs forever), ``grid`` ("auto", "uniform", "graded") and ``grading``,
        ``error_estimate`` (bool), ``frame_interval``, ``observables`` (a subset of
        "positions", "sliding", "energies", "fluid"; theta is always recorded),
        ``output`` (path of an H5MD trajectory file streamed during the run, with its
        XDMF sidecar for ParaView), ``overwrite``, ``progress``, ``t_start``.

    Returns
    -------
    SimulationResult
        ``t`` (F,), ``theta`` (F, N), ``positions`` (F, N+1, 2), ``sliding`` (F, N) as
        Delta/a, ``energy_*`` (F,), ``fluid_force`` (F, 2), ``status``, ``stats``; a
        driven scene adds ``upsilon_x`` and the first harmonic of theta over the last
        beat, every scene its ``scene_output``. With ``error_estimate=True`` the scene
        also runs at N/2 and N/4 (one batch call, nothing written), the scalar results
        are Richardson-extrapolated and ``estimated_error`` maps each to its error.

    Raises
    ------
    ValueError
        Bad input, before anything runs: one line naming the field and its range.
    SimulationFailed
        The integrator failed or the run was interrupted; ``.result`` holds the frames
        so far, and a trajectory file written so far is kept and marked failed.

    Notes
    -----
    This is ``counterbend.nonlinear.simulate``; the driver underneath,
    ``counterbend.nonlinear.simulation.simulate``, runs one level and refuses
    ``error_estimate=True``.

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters, Actuation, simulate
    >>> p = BundleParameters(mu=100, gamma=0, Sp=4)
    >>> res = simulate(p, Actuation(amplitude=0.4362, periods=5, start="linear"), N=80)
    >>> res.status, round(res.upsilon_x, 4)
    ('complete', -0.5098)
    >>> res = simulate(p, Actuation(periods=5, start="linear"), N=80, error_estimate=True)
    >>> res.error_estimate.status, res.estimated_error["upsilon_x"] < 1e-4
    ('asymptotic', True)
    """
    num, rec, st = simulate_options(N, rtol, atol, method, n_frames, initial, numerics=numerics,
                                    recording=recording, start=start, **options)
    if check_error_estimate(params, scene, num, st):
        raise InputError("error_estimate", "error_estimate=True is counterbend.nonlinear."
                                           "simulate's (the coarse levels run as a batch); "
                                           "counterbend.nonlinear.simulation.simulate runs one "
                                           "level")
    return run_scene(params, scene, num, rec, st, trackers)


def simulate_options(N=_UNSET, rtol=_UNSET, atol=_UNSET, method=_UNSET, n_frames=_UNSET,
                     initial=_UNSET, *, numerics=None, recording=None, start=None, **options):
    """simulate's arguments as its three option groups (Numerics, Recording, Start)."""
    flat = dict(options, **{k: v for k, v in dict(N=N, rtol=rtol, atol=atol, method=method,
                                                   n_frames=n_frames, initial=initial).items()
                            if v is not _UNSET})
    return _grouped(numerics, recording, start, flat)


def run_scene(params, scene, num, rec, st, trackers=(), companions=None) -> SimulationResult:
    """simulate's run from its option groups: integrate, then (unless that failed)
    ``companions(run, status) -> status`` (error_estimate: sets ``run.estimate``, the
    coarse runs for :func:`.errorbars.apply_estimate`), then the analysis and every
    observer finished (:meth:`_Run.finish`)."""
    run = _Run(params, scene, num, rec, st, trackers)
    status = run.integrate()
    if companions is not None and RunStatus.of(status) is not RunStatus.FAILED:
        status = companions(run, status)
    return run.finish(status)


def check_error_estimate(params, scene, num, st=None):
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


def tighter_tolerances(rtol, atol):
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
        if rec.file is not None and not isinstance(rec.file, (str, os.PathLike)):
            raise InputError("output", f"output must be a file name (str or os.PathLike), "
                                       f"got {brief(rec.file)}")
        check_inputs(params, scene, num.N, rec.n_frames, num.rtol, num.atol, num.method,
                      rec.frame_interval, num.grid, num.grading)
        self.observables = _check_observables(rec.observables, scene)
        check_max_steps(num.max_steps)
        _count("block_size", rec.block_size, 1)
        self.params, self.scene, self.N = params, scene, int(num.N)
        if st.restart_of is None:
            # one ParameterWarning per boundary value, pointing at the caller of simulate
            # (warn_parameters, _Run, run_scene, simulate, its caller)
            warn_parameters(params, scene, self.N, stacklevel=5)
        self.integ = StiffIntegrator(num.method, num.rtol, num.atol)
        self.grid = (num.grid, grid_ratio(num.grid, params.mu, num.grading))
        self.lengths = scene_grid(scene, params, self.N, num.grid, num.grading)
        self.model = scene_model(scene, params, self.N, self.lengths)
        self.method = self.integ.resolved_method(self.model)
        t0, self.t1 = scene.t_span
        self.times = frame_schedule((t0, self.t1), rec.n_frames, rec.frame_interval)
        self.t_start = _real("t_start", t0 if st.t_start is None else st.t_start,
                             -math.inf, math.inf)
        if st.initial is None:
            self.y0 = scene_initial_state(scene, params, self.N, self.lengths)
        else:
            try:
                self.y0 = np.asarray(st.initial, dtype=float)
            except (TypeError, ValueError, OverflowError):
                self.y0 = np.empty(0)
            size = self.model.state_size
            if self.y0.shape != (size,) or not np.all(np.isfinite(self.y0)):
                what = "angles" if size == self.N else "state values (angles, head)"
                raise ValueError(f"initial must be {size} finite {what}")
        if not (t0 <= self.t_start < self.t1):
            raise ValueError(f"t_start must be in [{t0:g}, {self.t1:g}), got {self.t_start!r}")
        self.skip = (int(np.searchsorted(self.times, self.t_start, side="right"))
                     if self.t_start > t0 else 0)
        trackers = list(trackers)
        if rec.file is not None:
            trackers.append(H5MDWriter(rec.file, append=st.restart_of is not None,
                                       overwrite=rec.overwrite))
            trackers.append(XDMFWriter(rec.file, overwrite=rec.overwrite))
        if rec.progress:
            trackers.append(ProgressBar())
        self.recorder = FrameRecorder()
        self.max_steps = num.max_steps
        rules = [MaxSteps(num.max_steps)]
        if scene.stop_tolerance is not None:
            rules.append(StaticStop(scene.stop_tolerance))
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
        self.frames = _Frames(self.trackers, self.model, self.observables, rec.block_size)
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
        status = RunStatus.COMPLETE.text()
        try:
            # CompiledBDF calls no BLAS (and the limit costs ~1-7 ms per run)
            compiled = self.method == "CompiledBDF"
            with blas_limit(compiled):
                solver = self.solver = self.integ.make_solver(self.model, self.t_start,
                                                              self.y0, t1)
                if hasattr(solver, "max_steps"):   # many steps per call: checks the limit
                    solver.max_steps = self.max_steps
                    if any(_looks_at_every_step(tr) for tr in self.trackers):
                        solver.chunk_steps = 1      # a stop rule (e.g. static) sees each step
                while solver.status == "running":
                    t_old = solver.t
                    message = solver.step()
                    self.n_steps += getattr(solver, "steps_taken", 1)
                    if solver.status == "failed":
                        status = RunStatus.FAILED.text(f"{self.method} integration failed: "
                                                       f"{message}")
                        break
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
                        status = stop.text
                        if stop.status is RunStatus.STOPPED:
                            if not (self.frames.t and self.frames.t[-1] == solver.t):
                                self.frames.add(solver.t, solver.y)
                            self.sample.t_end, self.sample.stopped = solver.t, True
                        break
                self.sample.y_end = np.array(solver.y)
        except KeyboardInterrupt:
            status = RunStatus.FAILED.text("interrupted")
        except OutputError as exc:            # a writer failed: stop, keep what was written
            status, self.output_error = RunStatus.FAILED.text(str(exc)), exc
        except Exception as exc:              # numerical failure inside the model or solver
            status = RunStatus.FAILED.text(f"{type(exc).__name__}: {exc}")
        self.wall = time.perf_counter() - wall0
        return status

    def _check(self, solver):
        step = Step(solver.t, solver.y, self.n_steps, solver.status == "running", self.method,
                    self.model)
        for tr in self.trackers:
            stop = tr.check(step)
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
                self.frames.t, self.frames.states = [], []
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


def _looks_at_every_step(tracker):
    """A tracker whose check() must see every integrator step (the max-steps limit is
    checked inside the compiled loop, a signal is answered at the end of a call)."""
    return (type(tracker).check is not Tracker.check
            and not isinstance(tracker, (MaxSteps, SignalStop)))


def _stats(method, solver, steps, wall, status):
    if solver is None:
        return SolverStats(method, 0, 0, 0, 0, wall, False, status)
    return SolverStats(method, int(solver.nfev), int(getattr(solver, "njev", 0)),
                       int(getattr(solver, "nlu", 0)), int(steps), wall,
                       RunStatus.of(status) is not RunStatus.FAILED, status)


def period_map(params: BundleParameters, scene: Scene, N: int, theta0, rtol: float = 1e-8,
               atol: float = 1e-10, method: str = DEFAULT_METHOD, grid: str = "auto",
               grading=None) -> np.ndarray:
    """Integrate one beat of a periodic drive from t = 0: theta(2 pi; theta0)."""
    model = build_model(params, scene, N, grid, grading)
    integ = StiffIntegrator(method, rtol, atol)
    sol, _ = integ.integrate(model, (0.0, 2.0 * math.pi), theta0, t_eval=[2.0 * math.pi])
    return sol.y[:, -1]


def find_periodic(params: BundleParameters, scene: Scene, N: int = 80, rtol: float = 1e-9,
                  atol: float = 1e-11, method: str = DEFAULT_METHOD, tol: float = 1e-7,
                  maxiter: int = 50, initial=None, n_frames: int = 101,
                  warmup: Optional[int] = None, solver: str = "anderson",
                  grid: str = "auto", grading=None,
                  error_estimate: bool = False) -> tuple[SimulationResult, dict]:
    """The periodic orbit of a driven scene, by shooting on the one-beat map P.

    Solves P(theta0) - theta0 = 0 (max-norm residual <= ``tol``, rad) from the scene's
    initial state (``start="linear"``, the linear periodic solution, is a good guess)
    after ``warmup`` plain beats, and returns one recorded beat from the periodic state.

    Parameters
    ----------
    params : BundleParameters
        The bundle (``Sp`` required: the scene is driven).
    scene : Actuation or TransverseDrive
        The drive; its ``periods`` is ignored (one beat is 2 pi in units of 1/omega).
    N : int, default 80
        Number of segments.
    rtol, atol : float, default 1e-9 and 1e-11
        Integrator tolerances; they must sit below ``tol`` (at N ~ 1000, rtol below
        ~1e-8 fails: the stiffness ~ (N/Sp)^4 amplifies round-off).
    method : str, default "auto"
        As :func:`simulate`'s.
    tol : float, default 1e-7
        Residual of the periodic orbit, rad.
    maxiter : int, default 50
        Evaluations of P allowed to the nonlinear solver.
    initial : array of N angles, optional
        Start of the shooting; default: the scene's initial state.
    n_frames : int, default 101
        Frames of the returned beat.
    warmup : int, optional
        Plain beats before shooting (default 0 from ``initial`` or ``start="linear"``,
        2 from rest).
    solver : {"anderson", "newton_krylov"}, default "anderson"
        Anderson-accelerated fixed-point iteration (P is strongly contracting except
        for the slowest modes: a few evaluations, no finite differences), or
        Newton-Krylov with finite-difference products (more evaluations, sensitive to
        integrator noise at large N).
    grid, grading :
        The segment grid, as :func:`simulate`'s.
    error_estimate : bool, default False
        Also find the periodic state at N/2 and N/4 and at N/4 with tenfold tighter
        tolerances (one batch call); the scalar results are Richardson-extrapolated,
        with ``result.estimated_error``.

    Returns
    -------
    result : SimulationResult
        One beat from the periodic state (``upsilon_x``, the first harmonic of theta,
        ``periodicity``, the frames).
    info : dict
        ``residual`` (that beat's periodicity, rad), ``converged``,
        ``map_evaluations``, ``wall_s``; with ``error_estimate`` also the
        ``error_estimate`` and the coarse levels' ``converged``.

    Notes
    -----
    This is ``counterbend.nonlinear.find_periodic``; the driver underneath,
    ``counterbend.nonlinear.simulation.find_periodic``, finds one level and refuses
    ``error_estimate=True``.

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters, Actuation, find_periodic
    >>> beat, info = find_periodic(BundleParameters(mu=100, gamma=0, Sp=4),
    ...                            Actuation(amplitude=0.4362, start="linear"), N=80)
    >>> info["converged"], info["residual"] < 1e-7, round(beat.upsilon_x, 4)
    (True, True, -0.5098)
    """
    if check_periodic_inputs(params, scene, N, rtol, atol, method, tol, maxiter, n_frames,
                             warmup, solver, grid, grading, error_estimate):
        raise InputError("error_estimate", "error_estimate=True is counterbend.nonlinear."
                                           "find_periodic's (the coarse levels run as a "
                                           "batch); counterbend.nonlinear.simulation."
                                           "find_periodic finds one level")
    N = int(N)
    lengths = scene_grid(scene, params, N, grid, grading)
    x0 = (scene_initial_state(scene, params, N, lengths) if initial is None
          else np.asarray(initial, float))
    wall0 = time.perf_counter()
    if warmup is None:
        warmup = default_warmup(scene, initial)
    model = scene_model(scene, params, N, lengths)   # one model and integrator for every beat
    integ = StiffIntegrator(method, rtol, atol)

    def beat(x):
        sol, _ = integ.integrate(model, (0.0, 2.0 * math.pi), x, t_eval=[2.0 * math.pi])
        return sol.y[:, -1]

    x, converged, count = shoot(beat, x0, tol, maxiter, warmup, solver, rtol)
    wall = time.perf_counter() - wall0
    one = replace(scene, periods=1.0)
    res = simulate(params, one, N=N, rtol=rtol, atol=atol, method=method,
                   n_frames=n_frames, initial=x, grid=grid, grading=grading)
    info = dict(residual=res.periodicity, converged=converged, map_evaluations=count,
                wall_s=wall, solver=solver)
    return res, info


def check_periodic_inputs(params, scene, N, rtol, atol, method, tol, maxiter, n_frames,
                          warmup, solver, grid, grading, error_estimate=False):
    """find_periodic's arguments checked before anything runs (ValueError / InputError
    naming the argument); returns the coarse levels of ``error_estimate`` ([] without)."""
    if not (isinstance(scene, Scene) and scene.periodic):
        raise ValueError(f"find_periodic needs a periodically driven scene (Actuation, "
                         f"TransverseDrive), got {type(scene).__name__}")
    if not isinstance(solver, str) or solver not in ("anderson", "newton_krylov"):
        raise ValueError(f"solver must be 'anderson' or 'newton_krylov', got {brief(solver)}")
    check_inputs(params, scene, N, n_frames, rtol, atol, method, grid=grid, grading=grading)
    _real("tol", tol, 0.0, 1.0, low_open=True)
    if _count("maxiter", maxiter, 1) > MAX_BEATS:
        raise InputError("maxiter", f"maxiter must be an integer in [1, {MAX_BEATS}], got {maxiter}")
    check_warmup(warmup)
    return check_error_estimate(params, scene, Numerics(N=N, rtol=rtol, atol=atol, method=method,
                                                        grid=grid, grading=grading,
                                                        error_estimate=error_estimate))


def check_warmup(warmup):
    """None (the default) or an integer number of beats in [0, MAX_BEATS]."""
    if warmup is not None and _count("warmup", warmup, 0) > MAX_BEATS:
        raise InputError("warmup", f"warmup must be an integer in [0, {MAX_BEATS}] beats, got {warmup}")


def default_warmup(scene, initial):
    """find_periodic's plain beats before shooting: 0 from an explicit ``initial`` or
    start="linear", 2 from rest."""
    return 0 if (initial is not None or getattr(scene, "start", "rest") == "linear") else 2


def shoot(beat, x0, tol, maxiter, warmup=0, solver="anderson", rtol=1e-9):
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

