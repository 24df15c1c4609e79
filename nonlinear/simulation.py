"""Entry points: simulate a scene, find the periodic state of an actuation."""
import math
import time

import numpy as np

from .model import BundleModel
from .parameters import BundleParameters
from .result import SimulationResult
from .scenes import Actuation, Relaxation
from .solvers import DEFAULT_METHOD, StiffIntegrator

#: samples per period for the last-period averages (trapezoid rule on a
#: periodic function converges spectrally)
PERIOD_SAMPLES = 128


def _check_inputs(params, scene, N, n_frames):
    if not isinstance(params, BundleParameters):
        raise ValueError(f"params must be a BundleParameters, got {type(params).__name__}")
    if not isinstance(scene, (Actuation, Relaxation)):
        raise ValueError(f"scene must be an Actuation or Relaxation, got {type(scene).__name__}")
    if int(N) != N or N < 2:
        raise ValueError(f"N must be an integer >= 2, got {N!r}")
    if int(n_frames) != n_frames or n_frames < 2:
        raise ValueError(f"n_frames must be an integer >= 2, got {n_frames!r}")


def build_model(params, scene, N):
    """The BundleModel a scene defines for these parameters."""
    return BundleModel(N, params.mu, params.gamma, scene.zeta_perp(params),
                       params.drag_ratio, scene.base_angle())


def first_harmonic(t, theta):
    """theta(t) ~ c0 + A cos(t - Phi) from uniform samples over one period
    (t[0] included, t[-1] = t[0] + 2 pi excluded). Returns (A, Phi)."""
    c = 2.0 * np.mean(theta * np.cos(t)[:, None], axis=0)
    s = 2.0 * np.mean(theta * np.sin(t)[:, None], axis=0)
    return np.hypot(c, s), np.unwrap(np.arctan2(s, c))


def propulsive_force(fx_mean, params):
    """Upsilon_x = -2 pi Fx_mean / ((1 - drag_ratio) Sp^2) (the normalisation
    of counterbend.linear.propulsive_force; zeta_perp = Sp^4, omega = 1)."""
    return -2.0 * math.pi * fx_mean / ((1.0 - params.drag_ratio) * params.Sp ** 2)


def spectral_rates(t, y):
    """Time derivative of uniform samples y(t_0..t_M), t_M = t_0 + 2 pi, by
    Fourier differentiation after removing the linear drift y_M - y_0 (exact
    for a periodic signal plus a linear drift). Returns rates at t_0..t_{M-1}.

    Used for the period-averaged fluid force: evaluating the stiff right-hand
    side on the integrated states amplifies the integrator's high-mode error
    by the fastest rate (~ N^4 / Sp^4), the spectral derivative does not.
    """
    M = t.size - 1
    drift = (y[-1] - y[0]) / (t[-1] - t[0])
    yp = y[:-1] - np.outer(t[:-1] - t[0], drift)
    k = np.fft.rfftfreq(M, d=1.0 / M)
    if M % 2 == 0:
        k[-1] = 0.0
    c = np.fft.rfft(yp, axis=0)
    return np.fft.irfft(1j * k[:, None] * c, n=M, axis=0) + drift


def period_mean_force(model, t, y):
    """Period average of the total fluid force, trapezoid rule on M uniform
    samples (spectrally accurate for periodic integrands), velocities from
    :func:`spectral_rates`."""
    from .kernels import drag_forces
    w = spectral_rates(t, y)
    f = np.zeros(2)
    for i in range(t.size - 1):
        fi, _ = drag_forces(y[i], w[i], model.h, model.zeta_perp, model.zeta_par)
        f += fi.sum(axis=0)
    return f / (t.size - 1)


def _frames(model, t, y):
    F = t.size
    N = model.N
    pos = np.empty((F, N + 1, 2))
    sl = np.empty((F, N))
    s0 = np.empty(F)
    eb = np.empty(F)
    es = np.empty(F)
    e0 = np.empty(F)
    force = np.empty((F, 2))
    torque = np.empty(F)
    for i in range(F):
        th = y[:, i]
        pos[i] = model.positions(th)
        sl[i], s0[i] = model.sliding(t[i], th)
        eb[i], es[i], e0[i] = model.energies(t[i], th)
        force[i], torque[i] = model.fluid_load(t[i], th)
    return dict(positions=pos, sliding=sl, basal_sliding=s0, energy_bending=eb,
                energy_sliding=es, energy_basal=e0, fluid_force=force, fluid_torque=torque)


def simulate(params, scene, N=80, rtol=1e-6, atol=1e-8, method=DEFAULT_METHOD,
             n_frames=101, initial=None):
    """Simulate ``scene`` for the bundle ``params`` with N segments.

    rtol, atol : integrator tolerances (the accuracy knob)
    method : "auto" (default: LSODA below 150 segments, ChainBDF from
        there), "LSODA", "BDF", "Radau" or "ChainBDF" (O(N) Newton solves)
    n_frames : number of uniformly spaced output frames over the time span
    initial : optional state (N angles) overriding the scene's initial shape
        (used by find_periodic and for continuation)
    Returns a SimulationResult.
    """
    _check_inputs(params, scene, N, n_frames)
    N = int(N)
    model = build_model(params, scene, N)
    if initial is None:
        y0 = scene.initial_state(params, N)
    else:
        y0 = np.asarray(initial, dtype=float)
        if y0.shape != (N,) or not np.all(np.isfinite(y0)):
            raise ValueError(f"initial must be {N} finite angles")
    t0, t1 = scene.t_span
    t_frames = np.linspace(t0, t1, int(n_frames))
    periodic = isinstance(scene, Actuation) and (t1 - t0) >= 2.0 * math.pi * (1 - 1e-12)
    if periodic:
        t_per = t1 - 2.0 * math.pi + 2.0 * math.pi * np.arange(PERIOD_SAMPLES + 1) / PERIOD_SAMPLES
        t_per[-1] = t1
        t_eval = np.union1d(t_frames, t_per)
    else:
        t_eval = t_frames
    integ = StiffIntegrator(method, rtol, atol)
    sol, stats = integ.integrate(model, (t0, t1), y0, t_eval=t_eval, dense_output=True)
    idx = np.searchsorted(sol.t, t_frames)
    idx = np.minimum(idx, sol.t.size - 1)
    t = sol.t[idx]
    y = sol.y[:, idx]
    out = _frames(model, t, y)
    res = SimulationResult(t=t, theta=y.T.copy(), stats=stats, params=params, scene=scene,
                           N=N, **out)
    if periodic:
        ip = np.searchsorted(sol.t, t_per)
        tp = sol.t[ip]
        yp = sol.y[:, ip].T
        fbar = period_mean_force(model, tp, yp)
        res.mean_fluid_force = fbar
        res.upsilon_x = (float(propulsive_force(fbar[0], params)) if params.drag_ratio != 1.0
                         else math.nan)
        res.harmonic_amplitude, res.harmonic_phase = first_harmonic(tp[:-1], yp[:-1])
        res.periodicity = float(np.max(np.abs(yp[-1] - yp[0])))
    return res


def period_map(params, scene, N, theta0, rtol=1e-8, atol=1e-10, method=DEFAULT_METHOD):
    """Integrate one beat of an actuation from t = 0: theta(2 pi; theta0)."""
    model = build_model(params, scene, N)
    integ = StiffIntegrator(method, rtol, atol)
    sol, _ = integ.integrate(model, (0.0, 2.0 * math.pi), theta0, t_eval=[2.0 * math.pi])
    return sol.y[:, -1]


def find_periodic(params, scene, N=80, rtol=1e-9, atol=1e-11, method=DEFAULT_METHOD,
                  tol=1e-7, maxiter=50, initial=None, n_frames=101, warmup=None,
                  solver="anderson"):
    """Periodic orbit of an actuation by shooting on the one-beat map P.

    Solves F(theta0) = P(theta0) - theta0 = 0 (max-norm residual <= ``tol``)
    from the scene's initial state (start="linear" is a good guess) after
    ``warmup`` plain beats (default 0 from an explicit ``initial`` or
    start="linear", 2 from rest).

    solver : "anderson" (default; scipy.optimize.anderson, Anderson-accelerated
        fixed-point iteration: P is strongly contracting except for the
        slowest relaxation modes, so this needs ~2-5 evaluations of P and no
        finite differences) or "newton_krylov" (scipy.optimize.newton_krylov,
        finite-difference Jacobian-vector products of P; measured 1.5-6x more
        evaluations and sensitive to integrator noise at large N).

    The integrator tolerance must sit below ``tol``; at large N (~1000) rtol
    below ~1e-8 fails (the stiffness ~ N^4/Sp^4 amplifies round-off).
    Returns (SimulationResult of one beat from the periodic state, info dict
    with residual (= that beat's periodicity), converged, map_evaluations,
    wall_s).
    """
    from scipy.optimize import NoConvergence, anderson, newton_krylov

    if not isinstance(scene, Actuation):
        raise ValueError("find_periodic needs an Actuation scene")
    if solver not in ("anderson", "newton_krylov"):
        raise ValueError(f"solver must be 'anderson' or 'newton_krylov', got {solver!r}")
    _check_inputs(params, scene, N, n_frames)
    N = int(N)
    x0 = scene.initial_state(params, N) if initial is None else np.asarray(initial, float)
    count = [0]
    wall0 = time.perf_counter()

    def residual(x):
        count[0] += 1
        return period_map(params, scene, N, x, rtol, atol, method) - x

    if warmup is None:
        warmup = 0 if (initial is not None or scene.start == "linear") else 2
    for _ in range(int(warmup)):
        x0 = period_map(params, scene, N, x0, rtol, atol, method)
    try:
        if solver == "anderson":
            x = anderson(residual, x0, alpha=1.0, M=5, f_tol=tol, maxiter=maxiter)
        else:
            x = newton_krylov(residual, x0, f_tol=tol, maxiter=maxiter, method="lgmres",
                              rdiff=max(1e-7, 30 * rtol), line_search="armijo")
        converged = True
    except NoConvergence as exc:
        x = np.asarray(exc.args[0])
        converged = False
    wall = time.perf_counter() - wall0
    one = Actuation(amplitude=scene.amplitude, periods=1.0, start=scene.start)
    res = simulate(params, one, N=N, rtol=rtol, atol=atol, method=method,
                   n_frames=n_frames, initial=x)
    info = dict(residual=res.periodicity, converged=converged, map_evaluations=count[0],
                wall_s=wall, solver=solver)
    return res, info
