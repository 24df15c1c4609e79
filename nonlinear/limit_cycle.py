"""Limit cycles of autonomous scenes: the period unknown (issue 21: self-organised beating).

:func:`find_limit_cycle` integrates the scene's own transient, estimates the period from
the upward crossings of the tip angle through its mean, and then solves, by Newton on
(state, period),

    phi(x, T) - x = 0,        x_k = section value,

a Poincare section as the phase condition: k is the state component that swings most over
the transient's last quarter (an angle for a bending beat; the basal sliding for the
non-bending sliding mode of gamma = 1, where theta = 0), the value its late mean; the
component is fixed and the period T takes its place among the unknowns (a square system).  The flow phi is
the compiled integrator (:class:`~.solvers.StiffIntegrator`), the monodromy M = dphi/dx
acts by finite differences of two integrations (Newton-GMRES; the exact dphi/dT =
f(phi(x, T)) is the model's right-hand side).  The bundle is strongly dissipative: every
multiplier but a few lies near 0, so GMRES needs a few products per Newton step and an
Arnoldi iteration on M finds the leading Floquet multipliers in tens of integrations.

The multipliers' numerical error is measured, not assumed: the Arnoldi residual of each
Ritz value, the spread between two finite-difference steps, and the distance of the
trivial multiplier (the one whose vector is the flow direction f(x), exactly 1 in exact
arithmetic) from 1.  The cycle is "stable" only when every non-trivial multiplier lies
inside the unit circle by more than that error, "unstable" when one lies outside by more,
"undetermined" otherwise (and whenever Newton did not converge).  The flag is the discrete
model's at this N; the N-convergence of period and amplitude is validation's
(``validation/motors_study.py``).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike

from .errorbars import Estimate, coarse_levels, extrapolate
from .model import Model
from .options import (PERIODIC_TOLERANCES, Numerics, Shooting, Start, default, given_options,
                      option_groups)
from .parameters import BundleParameters, brief
from .scenes import Scene
from .scenes.base import scene_initial_state, scene_model
from .scenes.beating import travelling_index, wave_direction
from .simulation import (MAX_BEATS, InputError, check_count, check_inputs,
                         initial_state, scene_grid)
from .solvers import StiffIntegrator

__all__ = ["LimitCycle", "NoCycleError", "find_limit_cycle", "tip_harmonic",
           "STABILITY", "TRANSIENT_SAMPLES"]



class NoCycleError(InputError):
    """The scene's transient decays to its steady state: there is no cycle to find (below
    the onset, or a stable quiescent state). A sweep records it as amplitude 0, not as a
    failure."""


#: the stability flag's values
STABILITY = ("stable", "unstable", "undetermined")
#: frames of the transient searched for the crossings (at most; fewer for a large state,
#: TRANSIENT_FLOATS in all: the crossings only start Newton, 2001 frames over 60 periods
#: are ~30 a period)
TRANSIENT_SAMPLES = 20_001
TRANSIENT_FLOATS = 4_000_000
#: transients (each the scene's duration, continued from the last) before Newton gives up:
#: near onset the cycle attracts slowly (the multiplier near 1) and Newton from a state far
#: from it can fail
TRANSIENT_ROUNDS = 3
#: upward crossings the transient must show (the last intervals give the period guess)
MIN_CROSSINGS = 4
#: relative finite-difference steps of the monodromy's products (the second one only
#: measures the first one's error)
FD_STEPS = (1e-6, 1e-5)
#: relative tolerance of GMRES on each Newton step
GMRES_RTOL = 1e-6
#: most Floquet multipliers reported
MULTIPLIERS_MAX = 50


@dataclass
class LimitCycle:
    """A limit cycle of an autonomous scene (what :func:`find_limit_cycle` returns).

    Attributes
    ----------
    period, frequency : float
        T and 2 pi / T, in the scene's time unit (zeta_perp L^4 / E for the motors).
    amplitude : float
        The tip angle's first-harmonic amplitude |theta_N|_1 (rad): theta_N(t) ~ mean +
        amplitude cos(omega t + phase); supercritical onset: amplitude^2 ~ (mu_a - mu_a*).
    tip_range : float
        Half the peak-to-peak range of the tip angle over the sampled cycle, rad.
    direction : int
        +1 a wave from base to tip, -1 tip to base, 0 none (the first harmonic's phase
        along s, as :attr:`counterbend.linear.hopf` 's ``direction``; 0 also for a cycle
        that does not bend, angles below 1e3 x max(tol, atol): the sliding mode).
    travelling : float
        The direction's weight in [0, 1] (:func:`~.scenes.beating.travelling_index`): 1 a
        pure travelling wave, near 0 a standing one (its direction the sign of a nearly
        cancelling integral); nan for a cycle that does not bend.
    trivial_multiplier : complex
        The Floquet multiplier along the flow (1 up to the numerical error).
    multipliers, multiplier_errors : arrays
        The leading non-trivial multipliers, largest modulus first, and each one's
        numerical error (Arnoldi residual, finite-difference spread, |trivial - 1|).
    stability : {"stable", "unstable", "undetermined"}
        See the module docstring.
    converged : bool
        Newton reached ``tol``, on a cycle (not the steady state).
    residual : float
        max |phi(x, T) - x| of the returned cycle.
    status : str
        "converged" or why not.
    t, states : arrays
        The cycle sampled at n_frames times t in [0, T] (states (n_frames, n), the last
        equal to the first to ``residual``).
    newton_iterations, integrations : int
        Newton steps; flows integrated (transient, Newton, multipliers, sampling).
    cpu_s, wall_s : float
        CPU and wall time of the whole search.
    N, params, scene, section :
        The problem; ``section`` is (state index, value) of the phase condition.
    section_amplitude : float
        The section coordinate's first-harmonic amplitude (the basal sliding's for the
        non-bending mode, whose tip amplitude is 0).
    estimates : dict or None
        With ``error_estimate=True``: ``{"period", "frequency", "amplitude"}`` ->
        :class:`~.errorbars.Estimate` (Richardson-extrapolated ``value``, its ``error``
        with the discretisation and time-integration parts, observed ``order``,
        ``regime``) from the cycles at N/4, N/2, N and N/4 at tenfold tighter
        tolerances; None without.
    """

    period: float
    frequency: float
    amplitude: float
    tip_range: float
    direction: int
    travelling: float
    trivial_multiplier: complex
    multipliers: np.ndarray
    multiplier_errors: np.ndarray
    stability: str
    converged: bool
    residual: float
    status: str
    t: np.ndarray
    states: np.ndarray
    newton_iterations: int
    integrations: int
    cpu_s: float
    wall_s: float
    N: int
    params: BundleParameters
    scene: Scene
    section: tuple[int, float]
    section_amplitude: float
    model: Optional[Model] = field(default=None, repr=False)
    estimates: Optional[dict[str, Estimate]] = None

    @property
    def theta(self) -> np.ndarray:
        """The segment angles over the cycle, (n_frames, N)."""
        return self.states[:, :self.N]

    @property
    def stability_margin(self) -> float:
        """1 - max |non-trivial multiplier| (positive: inside the unit circle)."""
        if self.multipliers.size == 0:
            return math.nan
        return float(1.0 - np.max(np.abs(self.multipliers)))


def tip_harmonic(t: ArrayLike, theta: ArrayLike, period: float) -> np.ndarray:
    """First-harmonic complex amplitudes c(s_i) of theta_i(t) over one period sampled at
    equispaced ``t`` in [0, T) (the endpoint excluded): theta_i ~ mean + Re(c_i e^{i omega
    t}); the trapezoidal rule, spectrally accurate for a smooth periodic signal."""
    t = np.asarray(t, float)
    th = np.asarray(theta, float)
    w = np.exp(-2j * np.pi * t / period)
    return 2.0 * (w @ th) / t.size


class _Flow:
    """phi(x, T) of one model by the stiff integrator, counted."""

    def __init__(self, model: Model, integ: StiffIntegrator) -> None:
        self.model, self.integ, self.count = model, integ, 0

    def __call__(self, x: np.ndarray, T: float) -> np.ndarray:
        self.count += 1
        try:
            sol, _ = self.integ.integrate(self.model, (0.0, T), x, t_eval=[T])
        except ArithmeticError as exc:       # a trial state far outside the model's range
            raise RuntimeError(f"integration failed: {type(exc).__name__}: {exc}") from None
        return np.asarray(sol.y[:, -1], float)

    def frames(self, x: np.ndarray, t: np.ndarray) -> np.ndarray:
        self.count += 1
        sol, _ = self.integ.integrate(self.model, (0.0, float(t[-1])), x, t_eval=t)
        return np.asarray(sol.y.T, float)

    def rhs(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(self.model.rhs(0.0, x), float)


def _crossings(t: np.ndarray, y: np.ndarray, level: float) -> np.ndarray:
    """Times of the upward crossings of ``level`` by the sampled y(t) (linear interpolation)."""
    d = y - level
    i = np.nonzero((d[:-1] < 0.0) & (d[1:] >= 0.0))[0]
    return t[i] - d[i] * (t[i + 1] - t[i]) / (d[i + 1] - d[i])


def _transient(flow: _Flow, x0: np.ndarray, t1: float
               ) -> tuple[np.ndarray, float, float, int]:
    """The start of Newton: the state on the last upward crossing of the section
    coordinate (the one swinging most late in the transient) through its late mean, the
    period from the last crossings, the section value and index."""
    m = int(min(TRANSIENT_SAMPLES, max(2001, TRANSIENT_FLOATS // x0.size)))
    t = np.linspace(0.0, t1, m)
    ys = flow.frames(x0, t)
    last = ys[-m // 4:]
    swings = np.ptp(last, axis=0)
    k = int(np.argmax(swings))
    for j in np.argsort(-swings)[:20]:       # the largest that oscillates (not a drift)
        if swings[j] > 0 and _crossings(t[-last.shape[0]:], last[:, j],
                                        float(np.mean(last[:, j]))).size >= MIN_CROSSINGS:
            k = int(j)
            break
    tip = ys[:, k]
    late = tip[-m // 4:]
    level = float(np.mean(late))
    cross = _crossings(t, tip, level)
    if cross.size >= MIN_CROSSINGS:          # the mean over the last two periods
        T0 = float(np.mean(np.diff(cross[-3:])))
        window = t >= t1 - 2.0 * T0
        level = float(np.mean(tip[window]))
        cross = _crossings(t, tip, level)
    early, late_swing = float(np.ptp(tip[:m // 4])), float(np.ptp(late))
    if cross.size < MIN_CROSSINGS and late_swing < 1e-3 * early:
        raise NoCycleError("scene", f"the transient decays to a steady state (tip angle swing "
                                  f"{late_swing:.3g} rad in its last quarter against "
                                  f"{early:.3g} in its first): no cycle to find")
    if cross.size < MIN_CROSSINGS:
        raise InputError("warmup", f"the transient (t = 0 to {t1:.6g}) shows {cross.size} "
                                   f"oscillations (state {k}), fewer than "
                                   f"{MIN_CROSSINGS}: no cycle to start from (a longer "
                                   f"transient: warmup= with period=, or the scene's "
                                   f"duration)")
    swing = float(np.ptp(tip[t >= cross[-3]]))
    if not swing > 0.0:
        raise InputError("warmup", "the transient's tip angle does not oscillate: no cycle "
                                   "to start from")
    T0 = float(np.mean(np.diff(cross[-3:])))
    tc = cross[-1]
    j = int(np.searchsorted(t, tc)) - 1
    w = (tc - t[j]) / (t[j + 1] - t[j])
    x = (1.0 - w) * ys[j] + w * ys[j + 1]
    x[k] = level
    return x, T0, level, k


def _newton(flow: _Flow, x: np.ndarray, T: float, k: int, tol: float, maxiter: int
            ) -> tuple[np.ndarray, float, float, int, bool]:
    """Newton-GMRES on G(x, T) = phi(x, T) - x with x_k fixed: the unknowns are x without
    x_k and T/T_current (slot k); J u = M dx - dx + f(phi) T u_k, M dx by differences."""
    from scipy.sparse.linalg import LinearOperator, gmres   # scipy: not at simulate's start-up
    n = x.size
    phi = flow(x, T)
    g = phi - x
    res = float(np.max(np.abs(g)))
    it = 0
    while res > tol and it < maxiter:
        it += 1
        fphi = flow.rhs(phi)
        eps = FD_STEPS[0] * max(1.0, float(np.linalg.norm(x)))

        def matvec(u, x=x, T=T, phi=phi, fphi=fphi, eps=eps):
            u = np.asarray(u, float).ravel()
            dx = u.copy()
            dx[k] = 0.0
            nd = float(np.linalg.norm(dx))
            out = -dx + fphi * T * u[k]
            if nd > 0.0:
                out += (flow(x + (eps / nd) * dx, T) - phi) * (nd / eps)
            return out

        J = LinearOperator((n, n), matvec=matvec, dtype=float)
        try:
            u, _ = gmres(J, -g, rtol=GMRES_RTOL, atol=0.0, restart=min(n, 60), maxiter=3)
        except RuntimeError:                 # a product's integration failed: stop here
            return x, T, res, it, False
        dx = u.copy()
        dx[k] = 0.0
        dT = T * u[k]
        step = 1.0
        for _ in range(8):                   # backtracking: the residual must drop
            Tn = T + step * dT
            if Tn > 0.0:
                xn = x + step * dx
                try:
                    phin = flow(xn, Tn)
                except RuntimeError:         # the trial state left the model's range
                    phin = np.full_like(xn, np.nan)
                rn = float(np.max(np.abs(phin - xn)))
                if rn < res:                 # False for a failed trial (nan)
                    break
            step *= 0.5
        else:
            return x, T, res, it, False
        x, T, phi, res = xn, Tn, phin, rn
        g = phi - x
    return x, T, res, it, res <= tol


def _arnoldi(flow: _Flow, x: np.ndarray, T: float, phi: np.ndarray, m: int, eps_rel: float,
             start: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """m Arnoldi steps on M v = (phi(x + eps v) - phi(x))/eps: Ritz values, their
    residual estimates |h_{m+1,m} y_m|, Ritz vectors (columns)."""
    n = x.size
    m = min(m, n)
    V = np.zeros((n, m + 1))
    H = np.zeros((m + 1, m))
    V[:, 0] = start / np.linalg.norm(start)
    eps = eps_rel * max(1.0, float(np.linalg.norm(x)))
    j_end = m
    for j in range(m):
        w = (flow(x + eps * V[:, j], T) - phi) / eps
        for _ in range(2):                   # Gram-Schmidt twice: orthogonal to round-off
            c = V[:, :j + 1].T @ w
            w -= V[:, :j + 1] @ c
            H[:j + 1, j] += c
        H[j + 1, j] = np.linalg.norm(w)
        if H[j + 1, j] <= 1e-14 * max(1.0, abs(H[0, 0])):
            j_end = j + 1
            break
        V[:, j + 1] = w / H[j + 1, j]
    Hm = H[:j_end, :j_end]
    vals, vecs = np.linalg.eig(Hm)
    resid = np.abs(H[j_end, j_end - 1] * vecs[-1, :]) if j_end < m + 1 else np.zeros(j_end)
    return vals, resid, V[:, :j_end] @ vecs


def _floquet(flow: _Flow, x: np.ndarray, T: float, count: int
             ) -> tuple[complex, np.ndarray, np.ndarray, float]:
    """(trivial multiplier, non-trivial ones by modulus, their errors, trivial alignment)."""
    phi = flow(x, T)
    f = flow.rhs(x)
    rng = np.random.default_rng(0)           # a fixed start: the same products every run
    start = rng.standard_normal(x.size)
    m = min(x.size, max(2 * count + 10, 30))
    runs = [_arnoldi(flow, x, T, phi, m, e, start) for e in FD_STEPS]
    vals, resid, vecs = runs[0]
    other = runs[1][0]
    fn = f / max(np.linalg.norm(f), 1e-300)
    align = np.abs(fn @ vecs) / np.maximum(np.linalg.norm(vecs, axis=0), 1e-300)
    i0 = int(np.argmax(align))
    trivial = complex(vals[i0])
    spread = np.array([np.min(np.abs(other - v)) for v in vals])
    err = np.maximum(np.maximum(resid, spread), abs(trivial - 1.0))
    keep = [i for i in np.argsort(-np.abs(vals)) if i != i0][:count]
    return trivial, vals[keep], err[keep], float(align[i0])


def _stability(multipliers: np.ndarray, errors: np.ndarray, converged: bool,
               aligned: bool) -> str:
    if not (converged and aligned) or multipliers.size == 0:
        return "undetermined"
    mod = np.abs(multipliers)
    if np.any(mod - errors > 1.0):
        return "unstable"
    if np.all(mod + errors < 1.0):
        return "stable"
    return "undetermined"


def find_limit_cycle(params: BundleParameters, scene: Scene, *,
                     N: int = default(Numerics.N),
                     rtol: float = default(PERIODIC_TOLERANCES[0]),
                     atol: float = default(PERIODIC_TOLERANCES[1]),
                     method: str = default(Numerics.method),
                     grid: str = default(Numerics.grid),
                     grading: Optional[float] = default(Numerics.grading),
                     error_estimate: bool = default(Numerics.error_estimate),
                     tol: float = default(Shooting.tol),
                     maxiter: int = default(Shooting.maxiter),
                     warmup: Optional[int] = default(Shooting.warmup),
                     initial: Optional[ArrayLike] = default(Start.initial),
                     period: Optional[float] = None, multipliers: int = 6,
                     n_frames: int = 129,
                     numerics: Optional[Numerics] = None, shooting: Optional[Shooting] = None,
                     start: Optional[Start] = None) -> LimitCycle:
    """The limit cycle of an autonomous scene (a held bundle with motors: the ``beating``
    scene, or any undriven scene ``.using(Motors, ...)``), period unknown.

    The scene is simulated from its initial state (or ``initial``) over its own duration
    (or ``warmup`` periods of ``period``), continued up to twice more if Newton fails; the last upward crossings of the tip angle
    (or of the component swinging most) through its late mean give the period guess and the start on the section; Newton on
    (state, period) with that section as the phase condition converges
    to max |phi(x, T) - x| <= ``tol``; the Floquet multipliers follow (module docstring).

    Parameters
    ----------
    params : BundleParameters
        The bundle.
    scene : Scene
        An autonomous scene (not a driven one: that is :func:`find_periodic`'s), held
        (a swimmer's cycle is periodic in its shape only).
    N, rtol, atol, method, grid, grading :
        :class:`Numerics` (default N = 80, rtol 1e-9, atol 1e-11).
    error_estimate : bool, default False
        Also find the cycle at N/2 and N/4 (and N/4 at tenfold tighter tolerances) from
        their own transients: ``estimates`` of period, frequency and amplitude with
        their discretisation error (:mod:`.errorbars`).
    tol : float, default 1e-7
        Residual of the cycle, max |phi(x, T) - x|, in (0, 1] (Newton converges
        quadratically: the last step usually lands far below).
    maxiter : int, default 50
        Newton steps, in [1, 10000].
    warmup : int, optional
        Periods of transient before Newton (needs ``period``); default: the scene's
        duration.
    initial : array, optional
        The transient's start (default: the scene's initial state).
    period : float, optional
        A guess of the period (only with ``warmup``: the transient's length).
    multipliers : int, default 6
        Non-trivial Floquet multipliers reported, in [1, 50].
    n_frames : int, default 129
        Samples of the returned cycle over [0, T], in [9, 100000].
    numerics, shooting, start : option groups, optional
        The options above grouped (Shooting's ``tol``, ``maxiter``, ``warmup``; its
        ``solver`` is find_periodic's: the cycle is always found by Newton-GMRES).

    Returns
    -------
    LimitCycle

    Examples
    --------
    >>> from counterbend.linear import hopf
    >>> from counterbend.nonlinear import BundleParameters, Relaxation, find_limit_cycle
    >>> from counterbend.nonlinear.terms import MotorParameters, Motors
    >>> onset = hopf(100.0, 0.5)
    >>> scene = Relaxation(initial=("mode", 1, 0.05), duration=40 * 2 * 3.1416 / onset.frequency
    ...                    ).using(Motors, motors=MotorParameters(1.1 * onset.activity))
    >>> cycle = find_limit_cycle(BundleParameters(mu=100.0, gamma=0.5), scene, N=20)
    >>> cycle.converged, cycle.stability, cycle.direction == onset.direction
    (True, 'stable', True)
    """
    wall0, cpu0 = time.perf_counter(), time.process_time()
    num, _, st, sh = option_groups(given_options(locals()), numerics, None, start, shooting,
                                   tolerances=PERIODIC_TOLERANCES)
    model, x0, t1 = _checked(params, scene, num, st, sh, period, multipliers, n_frames)
    flow = _Flow(model, StiffIntegrator(num.method, *num.tolerances))
    x, T, level, k = _transient(flow, x0, t1)
    x, T, res, iters, converged = _newton(flow, x, T, k, sh.tol, int(sh.maxiter))
    for _ in range(TRANSIENT_ROUNDS - 1):     # near onset the approach is slow: go on
        if converged or iters >= int(sh.maxiter):
            break
        try:
            more = _transient(flow, x, t1)
        except InputError:                    # it decays after all: keep the failed search
            break
        x, T, level, k = more
        x, T, res, it, converged = _newton(flow, x, T, k, sh.tol, int(sh.maxiter) - iters)
        iters += it
    status = "converged" if converged else f"Newton stopped at residual {res:.3g} > tol {sh.tol:g}"
    t = np.linspace(0.0, T, int(n_frames))
    states = flow.frames(x, t)
    h = tip_harmonic(t[:-1], states[:-1], T)
    c = h[:model.N]
    amplitude = float(abs(c[-1]))
    swing = float(abs(h[k]))
    floor = 1e3 * max(sh.tol, num.tolerances[1])     # below: no oscillation (round-off)
    if converged and swing <= floor:
        converged = False
        status = (f"Newton converged to the steady state (section coordinate's amplitude "
                  f"{swing:.3g}): no cycle")
    try:
        trivial, mult, errs, align = _floquet(flow, x, T, int(multipliers))
    except RuntimeError as exc:               # a product's integration failed
        trivial, mult, errs, align = complex(math.nan), np.empty(0, complex), np.empty(0), 0.0
        status += f"; Floquet multipliers not computed ({exc})"
    stability = _stability(mult, errs, converged, align > 0.9)
    estimates = (_estimates(params, scene, num, st, sh, period, T, amplitude, converged)
                 if num.error_estimate else None)
    return LimitCycle(period=T, frequency=2.0 * math.pi / T, amplitude=amplitude,
                      tip_range=0.5 * float(np.ptp(states[:, model.N - 1])),
                      direction=(wave_direction(c) if float(np.max(np.abs(c))) > floor
                                 else 0),
                      travelling=(travelling_index(c) if float(np.max(np.abs(c))) > floor
                                  else math.nan), trivial_multiplier=trivial,
                      multipliers=mult, multiplier_errors=errs, stability=stability,
                      converged=converged, residual=res, status=status, t=t, states=states,
                      newton_iterations=iters, integrations=flow.count,
                      cpu_s=time.process_time() - cpu0, wall_s=time.perf_counter() - wall0,
                      N=int(num.N), params=params, scene=scene, section=(k, level),
                      section_amplitude=swing,
                      model=model, estimates=estimates)


def _estimates(params: BundleParameters, scene: Scene, num: Numerics, st: Start,
               sh: Shooting, period: Optional[float], T: float, amplitude: float,
               converged: bool) -> dict[str, Estimate]:
    """Period, frequency and amplitude extrapolated in N from the coarse levels' cycles."""
    N = int(num.N)
    levels = coarse_levels(N, lambda n: True)
    nan = Estimate(math.nan, math.nan, math.nan, "the cycle at N was not found", (), math.nan)
    if not converged:
        return {k: nan for k in ("period", "frequency", "amplitude")}
    if not levels:
        no = Estimate(math.nan, math.nan, math.nan, f"N = {N} is too small for coarse "
                      f"levels", (), math.nan)
        return {k: no for k in ("period", "frequency", "amplitude")}
    rtol, atol = num.tolerances
    warm = {} if period is None else dict(warmup=sh.warmup, period=period)

    def at(n, tighter=1.0):
        return find_limit_cycle(params, scene, N=n, rtol=rtol / tighter, atol=atol / tighter,
                                method=num.method, grid=num.grid, grading=num.grading,
                                tol=sh.tol / tighter, maxiter=sh.maxiter, multipliers=1,
                                n_frames=129, initial=st.initial, **warm)

    coarse = [at(n) for n in levels]
    tight = at(levels[0], 10.0)
    out = {}
    for name, fine in (("period", T), ("frequency", 2.0 * math.pi / T),
                       ("amplitude", amplitude)):
        if not all(c.converged for c in coarse + [tight]):
            out[name] = Estimate(fine, math.nan, math.nan, "a coarse level's cycle was not "
                                 "found", (), math.nan)
            continue
        vals = [getattr(c, name) for c in coarse] + [fine]
        out[name] = extrapolate(levels + [N], vals, getattr(tight, name) - vals[0])
    return out


def _checked(params: BundleParameters, scene: Scene, num: Numerics, st: Start, sh: Shooting,
             period: Optional[float], multipliers: int, n_frames: int
             ) -> tuple[Model, np.ndarray, float]:
    """find_limit_cycle's inputs checked before anything runs (InputError naming the
    field); the model, the transient's start and length."""
    if not isinstance(scene, Scene):
        raise InputError("scene", f"scene must be a counterbend.nonlinear Scene, got "
                                  f"{brief(scene)}")
    if scene.periodic:
        raise InputError("scene", f"find_limit_cycle needs an autonomous scene; the "
                                  f"{scene.kind} scene is driven (its periodic orbit is "
                                  f"find_periodic's)")
    check_inputs(params, scene, num.N, 2, num.rtol, num.atol, num.method, None, num.grid,
                 num.grading)
    if not (isinstance(sh.tol, (int, float, np.floating)) and not isinstance(sh.tol, bool)
            and 0.0 < sh.tol <= 1.0):
        raise InputError("tol", f"tol must be a number in (0, 1] rad, got {brief(sh.tol)}")
    check_count("maxiter", sh.maxiter, 1, MAX_BEATS)
    check_count("multipliers", multipliers, 1, MULTIPLIERS_MAX)
    check_count("n_frames", n_frames, 9, 100_000)
    if not isinstance(num.error_estimate, (bool, np.bool_)):
        raise InputError("error_estimate", f"error_estimate must be True or False, got "
                                           f"{brief(num.error_estimate)}")
    if sh.warmup is not None:                 # periods of the transient: at least one
        check_count("warmup", sh.warmup, 1, MAX_BEATS, " periods")
    if (sh.warmup is None) != (period is None):
        raise InputError("period", "warmup (periods of transient) and period (its guess) "
                                   "go together: give both or neither")
    if period is not None and not (isinstance(period, (int, float, np.floating))
                                   and not isinstance(period, bool)
                                   and 0.0 < period < math.inf):
        raise InputError("period", f"period must be a number in (0, inf), got {brief(period)}")
    for key in ("t_start", "restart_of"):
        if getattr(st, key) is not None:
            raise InputError(key, f"find_limit_cycle starts its transient at t = 0: {key} "
                                  f"is simulate's, got {brief(getattr(st, key))}")
    # the transient's length before the model is built (building it costs seconds)
    t1 = (float(scene.t_span[1]) - float(scene.t_span[0]) if period is None
          else float(sh.warmup or 0) * float(period))
    if not 0.0 < t1 < math.inf:              # warmup x period overflows
        raise InputError("period", f"warmup x period must be finite (the transient's "
                                   f"length), got {sh.warmup} x {period:g}"
                         if period is not None else
                         f"the scene's duration must be finite and > 0, got {t1:g}")
    N = int(num.N)
    lengths = scene_grid(scene, params, N, num.grid, num.grading)
    model = scene_model(scene, params, N, lengths)
    if model.free:
        raise InputError("scene", f"find_limit_cycle needs a held bundle: the {scene.kind} "
                                  f"scene swims (its cycle is periodic in shape only)")
    x0 = (scene_initial_state(scene, params, N, lengths) if st.initial is None
          else initial_state(st.initial, model.state_size, N, model.state_parts))
    return model, np.asarray(x0, float), t1

