"""The user API of one problem: :func:`simulate` and :func:`find_periodic`
(``counterbend.nonlinear.simulate``, ``counterbend.nonlinear.find_periodic``).

Each merges its options (:mod:`.options`: keyword arguments over the option groups) and
runs the driver (:func:`.simulation.run_scene`, :func:`.simulation.run_periodic`).  With
``error_estimate`` the run at N is the ordinary one, and its coarse levels (N/4, N/2, and
N/4 at tenfold tighter tolerances: :mod:`.errorbars`) run before the result is finished
(analysed, extrapolated, written) as one batch (:func:`.batch.simulate_companions`,
:func:`.batch.periodic_companions`: the same integrator steps as one at a time).  This
layer sits above the batch, which itself runs single problems through the driver.
"""
from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any, Callable, Optional, Union

from numpy.typing import ArrayLike

from .batch import periodic_companions, simulate_companions
from .observers import Tracker
from .options import (PERIODIC_TOLERANCES, SIMULATE_TOLERANCES, Numerics, Recording, Shooting,
                      Start, default, given_options, keyword_only, option_groups)
from .parameters import BundleParameters
from .result import PeriodicInfo, SimulationResult
from .scenes import Scene
from .simulation import (Companions, check_error_estimate, check_periodic_inputs,
                         default_warmup, run_periodic, run_scene)
from .stops import RunStatus, SignalStop

__all__ = ["find_periodic", "simulate"]

#: the options' former positional order (the TypeError of a positional call spells it)
_SIMULATE_ORDER = ("N", "rtol", "atol", "method", "n_frames", "initial")
_PERIODIC_ORDER = ("N", "rtol", "atol", "method", "tol", "maxiter", "initial", "n_frames",
                   "warmup", "solver", "grid", "grading", "error_estimate")


def _signal_stops(trackers: Sequence[Tracker]) -> list[SignalStop]:
    return [tr for tr in trackers if isinstance(tr, SignalStop)]


def _with_estimate(coarse: Callable[[], dict[str, Any]],
                   stops: Sequence[SignalStop]) -> Companions:
    """run_scene's companions hook: the coarse levels' runs (``coarse()``: the keywords of
    :func:`.errorbars.apply_estimate`) once the run at N is integrated; Ctrl-C or a
    requested stop during them fails the run with its reason (what was written stays)."""
    def companions(run: Any, status: str) -> str:
        try:
            run.estimate = coarse()
        except KeyboardInterrupt:
            run.estimate = None
            return RunStatus.FAILED.text("interrupted")
        reason = next((tr.reason for tr in stops if tr.requested), None)
        if reason is not None:        # SIGTERM or Ctrl-C during the coarse levels
            run.estimate = None
            return RunStatus.FAILED.text(reason)
        return status
    return companions


@keyword_only(("params", "scene"), _SIMULATE_ORDER)
def simulate(params: BundleParameters, scene: Scene, *,
             N: int = default(Numerics.N),
             rtol: float = default(SIMULATE_TOLERANCES[0]),
             atol: float = default(SIMULATE_TOLERANCES[1]),
             method: str = default(Numerics.method),
             max_steps: int = default(Numerics.max_steps),
             grid: str = default(Numerics.grid),
             grading: Optional[float] = default(Numerics.grading),
             error_estimate: bool = default(Numerics.error_estimate),
             n_frames: Optional[int] = default(Recording.n_frames),
             frame_interval: Optional[float] = default(Recording.frame_interval),
             observables: Sequence[str] = default(Recording.observables),
             output: Optional[Union[str, os.PathLike[str]]] = default(Recording.output),
             overwrite: bool = default(Recording.overwrite),
             progress: bool = default(Recording.progress),
             block_size: int = default(Recording.block_size),
             initial: Optional[ArrayLike] = default(Start.initial),
             t_start: Optional[float] = default(Start.t_start),
             restart_of: Optional[str] = default(Start.restart_of),
             first_frame: int = default(Start.first_frame),
             numerics: Optional[Numerics] = None, recording: Optional[Recording] = None,
             start: Optional[Start] = None,
             trackers: Sequence[Tracker] = ()) -> SimulationResult:
    """Simulate ``scene`` for the bundle ``params``: its frames and its results.

    Dimensionless throughout: lengths in units of L, forces in E/L^2, energies in E/L,
    angles in rad; time in the scene's unit (1/omega for driven scenes, zeta_perp L^4/E
    otherwise).

    ``params`` and ``scene`` go by position, every option by name.  The options are the
    fields of three groups, :class:`Numerics` (how to integrate), :class:`Recording`
    (what to record) and :class:`Start` (where to start): name one as a keyword argument
    (``N=40``), or pass its group (``numerics=Numerics(N=40, rtol=1e-8)``) to reuse the
    same settings across calls; a keyword argument overrides its group's field.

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
    max_steps : int, default 2000000
        Integrator steps allowed: a run that crawls fails rather than runs forever.
    grid, grading : str and float, default "auto" and None
        The segment grid, "auto", "uniform" or "graded" (density ratio ``grading``).
    error_estimate : bool, default False
        Also run the scene at N/2 and N/4 (and N/4 at tenfold tighter tolerances; one
        batch call, nothing written) and Richardson-extrapolate the scalar results,
        each with its estimated error.
    n_frames : int, default 101
        Frames recorded, uniformly over the run (or ``frame_interval``: one frame every
        this much time).
    observables : sequence of str, default every one
        Per-frame fields beside theta: a subset of "positions", "sliding", "energies",
        "fluid" (``()``: theta only, the fastest); the scene adds its own.
    output : str or os.PathLike, optional
        An H5MD trajectory file streamed during the run, with its XDMF sidecar for
        ParaView; ``overwrite`` an existing one.  ``progress``: a progress bar;
        ``block_size``: frames written at a time.
    initial : array of N angles, optional
        The start (rad, at the segment midpoints; a swimmer: its whole state); default:
        the scene's own.  ``t_start``: the start time (default the scene's);
        ``restart_of``, ``first_frame``: set by :func:`~counterbend.nonlinear.restart`.
    numerics, recording, start : Numerics, Recording, Start, optional
        The options above, grouped.
    trackers : sequence of Tracker, optional
        Observers and stop rules (``counterbend.nonlinear.stops``: ``StaticStop``,
        ``MaxSteps``, ``SignalStop``), called as the run goes.

    Returns
    -------
    SimulationResult
        ``t`` (F,), ``theta`` (F, N), ``positions`` (F, N+1, 2), ``sliding`` (F, N) as
        Delta/a, ``energy_*`` (F,), ``fluid_force`` (F, 2), ``status``, ``stats``; a
        driven scene adds ``upsilon_x`` and the first harmonic of theta over the last
        beat, every scene its ``scene_output``.  With ``error_estimate=True`` the scalar
        results are extrapolated and ``estimated_error`` maps each to its error.

    Raises
    ------
    ValueError
        Bad input, before anything runs: one line naming the field and its range.
    TypeError
        An option given by position (the message spells the call by name).
    SimulationFailed
        The integrator failed or the run was interrupted; ``.result`` holds the frames
        so far, and a trajectory file written so far is kept and marked failed.

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters, Actuation, Numerics, simulate
    >>> p = BundleParameters(mu=100, gamma=0, Sp=4)
    >>> res = simulate(p, Actuation(amplitude=0.4362, periods=5, start="linear"), N=80)
    >>> res.status, round(res.upsilon_x, 4)
    ('complete', -0.5098)
    >>> numerics = Numerics(N=80, error_estimate=True)      # reusable settings
    >>> res = simulate(p, Actuation(periods=5, start="linear"), numerics=numerics, n_frames=11)
    >>> res.t.size, res.error_estimate.status, res.estimated_error["upsilon_x"] < 1e-4
    (11, 'asymptotic', True)
    """
    num, rec, st, _ = option_groups(given_options(locals()), numerics, recording, start)
    levels = check_error_estimate(params, scene, num, st)
    if not levels:
        return run_scene(params, scene, num, rec, st, trackers)
    stops = _signal_stops(trackers)

    def coarse() -> dict[str, Any]:
        found, = simulate_companions(
            [(params, scene, levels, *num.tolerances)], rec.n_frames, rec.frame_interval,
            num.max_steps, num.method, num.grid, num.grading, stops)
        return found

    return run_scene(params, scene, num, rec, st, trackers, _with_estimate(coarse, stops))


@keyword_only(("params", "scene"), _PERIODIC_ORDER)
def find_periodic(params: BundleParameters, scene: Scene, *,
                  N: int = default(Numerics.N),
                  rtol: float = default(PERIODIC_TOLERANCES[0]),
                  atol: float = default(PERIODIC_TOLERANCES[1]),
                  method: str = default(Numerics.method),
                  max_steps: int = default(Numerics.max_steps),
                  grid: str = default(Numerics.grid),
                  grading: Optional[float] = default(Numerics.grading),
                  error_estimate: bool = default(Numerics.error_estimate),
                  tol: float = default(Shooting.tol),
                  maxiter: int = default(Shooting.maxiter),
                  warmup: Optional[int] = default(Shooting.warmup),
                  solver: str = default(Shooting.solver),
                  n_frames: Optional[int] = default(Recording.n_frames),
                  frame_interval: Optional[float] = default(Recording.frame_interval),
                  observables: Sequence[str] = default(Recording.observables),
                  output: Optional[Union[str, os.PathLike[str]]] = default(Recording.output),
                  overwrite: bool = default(Recording.overwrite),
                  progress: bool = default(Recording.progress),
                  block_size: int = default(Recording.block_size),
                  initial: Optional[ArrayLike] = default(Start.initial),
                  numerics: Optional[Numerics] = None, recording: Optional[Recording] = None,
                  start: Optional[Start] = None, shooting: Optional[Shooting] = None,
                  trackers: Sequence[Tracker] = ()) -> tuple[SimulationResult, PeriodicInfo]:
    """The periodic orbit of a driven scene, by shooting on the one-beat map P.

    Solves P(theta0) - theta0 = 0 (max-norm residual <= ``tol``, rad) from the scene's
    initial state (``start="linear"``, the linear periodic solution, is a good guess)
    after ``warmup`` plain beats, and returns one recorded beat from the periodic state.

    The options are :func:`simulate`'s (the groups :class:`Numerics`,
    :class:`Recording`, :class:`Start`; by keyword or grouped) and those of the
    shooting, :class:`Shooting`; only the integrator's tolerances default tighter.

    Parameters
    ----------
    params : BundleParameters
        The bundle (``Sp`` required: the scene is driven).
    scene : Actuation or TransverseDrive
        The drive; its ``periods`` is ignored (one beat is 2 pi in units of 1/omega).
    N, method, max_steps, grid, grading :
        As :func:`simulate`'s (default N = 80).
    rtol, atol : float, default 1e-9 and 1e-11
        Integrator tolerances; they must sit below ``tol`` (at N ~ 1000, rtol below
        ~1e-8 fails: the stiffness ~ (N/Sp)^4 amplifies round-off).
    error_estimate : bool, default False
        Also find the periodic state at N/2 and N/4 and at N/4 with tenfold tighter
        tolerances (one batch call); the scalar results are Richardson-extrapolated,
        with ``result.estimated_error``.
    tol : float, default 1e-7
        Residual of the periodic orbit, rad.
    maxiter : int, default 50
        Evaluations of P allowed to the nonlinear solver.
    warmup : int, optional
        Plain beats before shooting (default 0 from ``initial`` or ``start="linear"``,
        2 from rest).
    solver : {"anderson", "newton_krylov"}, default "anderson"
        Anderson-accelerated fixed-point iteration, or Newton-Krylov with
        finite-difference products (:class:`Shooting`).
    n_frames, frame_interval, observables, output, overwrite, progress, block_size :
        The recorded beat's, as :func:`simulate`'s (default 101 frames, every
        observable, no file).
    initial : array of N angles, optional
        Start of the shooting; default: the scene's initial state.
    numerics, recording, start, shooting : option groups, optional
        The options above, grouped (``start``: ``initial`` only; the beat starts at 0).
    trackers : sequence of Tracker, optional
        Observers and stop rules of the recorded beat.

    Returns
    -------
    result : SimulationResult
        One beat from the periodic state (``upsilon_x``, the first harmonic of theta,
        ``periodicity``, the frames).
    info : PeriodicInfo
        ``residual`` (that beat's periodicity, rad), ``converged``,
        ``map_evaluations``, ``wall_s``, ``solver``; with ``error_estimate`` also the
        ``error_estimate``.

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters, Actuation, find_periodic
    >>> beat, info = find_periodic(BundleParameters(mu=100, gamma=0, Sp=4),
    ...                            Actuation(amplitude=0.4362, start="linear"), N=80)
    >>> info.converged, info.residual < 1e-7, round(beat.upsilon_x, 4)
    (True, True, -0.5098)
    """
    num, rec, st, sh = option_groups(given_options(locals()), numerics, recording, start,
                                     shooting, tolerances=PERIODIC_TOLERANCES)
    levels = check_periodic_inputs(params, scene, num, rec, st, sh)
    if not levels:
        return run_periodic(params, scene, num, rec, st, sh, trackers)
    warm = default_warmup(scene, st.initial) if sh.warmup is None else sh.warmup
    stops = _signal_stops(trackers)
    coarse_converged = []

    def coarse() -> dict[str, Any]:
        (found, converged), = periodic_companions(
            [(params, scene, levels, *num.tolerances, sh.tol, warm)], sh.maxiter,
            sh.solver, num.method, num.grid, num.grading, stops)
        coarse_converged.append(converged)
        return found

    res, info = run_periodic(params, scene, num, rec, st, sh, trackers,
                             _with_estimate(coarse, stops))
    info.converged = info.converged and all(coarse_converged)
    info.error_estimate = res.error_estimate
    if res.error_estimate is not None:
        info.wall_s += res.error_estimate.wall_s
    return res, info
