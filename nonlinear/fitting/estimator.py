"""Least-squares estimation with Laplace intervals that include the discretisation error.

1. Start: a coarse grid with the linear model (:meth:`FitProblem.start`), then
   :func:`scipy.optimize.least_squares` (trust-region reflective, bounds in the fit
   coordinates of :mod:`.models`) with the linear model.
2. ``model="auto"``: the nonlinear simulator's prediction at the linear estimate is
   compared with the linear one; if they differ by less than a fifth of the noise
   (residual rms), the linear fit stands, otherwise the fit is redone with the simulator
   from the linear estimate.  ``"linear"`` / ``"nonlinear"`` force the choice.
3. Discretisation: the simulator (and the discrete linear relaxation model) is fitted at
   N, then again at 2N from that estimate, ... until the estimates move by less than a
   half of their statistical standard error, or N reaches ``N_max``.  The change between
   the last two levels, ``delta`` (about three times the error of the finer one for the
   model's second-order convergence), is reported as ``discretisation_error`` and added
   in quadrature to the 95 % half-width: ``w = sqrt((1.96 sigma)^2 + delta^2)``.
4. Laplace: ``cov = s^2 (J^T J)^-1`` at the optimum, ``s^2 = RSS/(n - p)``, from the
   finite-difference Jacobian in fit coordinates (its columns computed in one batch of
   simulator runs, :meth:`.models.FitProblem.predict_many`; scaled pseudo-inverse: a direction the
   data do not constrain gives an infinite standard error for the parameters in it),
   times ``(1 + rho)/(1 - rho)`` with rho the residuals' lag-1 autocorrelation along s
   (:func:`residual_correlation`: 1 for white noise, larger for a systematic misfit).
   The interval ``x +- w`` in fit coordinates is clipped to the parameter's range and
   mapped back (asymmetric in mu, time_scale, Sp).

A parameter is ``identifiable`` when its 95 % interval is narrower than half of gamma's
range [0, 1], or within a factor of 10 either side for mu (in 1 + mu), time_scale and Sp.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
import time
from collections.abc import Sequence
from typing import Callable, Optional, Protocol

import numpy as np
from scipy.optimize import least_squares

from numpy.typing import ArrayLike

from .data import ShapeData
from .models import FitProblem, transform

__all__ = [
    'Stage',
    'laplace_covariance',
    'fit_stage',
    'residual_correlation',
    'Estimate',
    'estimate',
]

Z95 = 1.959963984540054
#: the N refinement stops when every physical estimate moves less than this many sigma
CONVERGED_SIGMAS = 0.5
#: ... or less than this in fit coordinates (0.1 % of mu, time_scale, Sp; 0.001 of gamma)
ABS_TOLERANCE = 1e-3
#: auto: the linear model is kept when the nonlinear prediction differs by less than this
#: fraction of the residual rms
AUTO_FRACTION = 0.2


class LeastSquares(Protocol):
    """What :func:`fit_stage` fits: a :class:`.models.FitProblem`, or one with coordinates
    held (:class:`.profile.FixedCoordinates`)."""

    @property
    def data(self) -> ShapeData:
        """The observations fitted."""

    @property
    def free(self) -> tuple[str, ...]:
        """Names of the fitted coordinates, in order."""

    @property
    def linear_uses_N(self) -> bool:
        """Whether the linear model is discrete (then converged in N too)."""

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds of the fit coordinates."""

    def residuals(self, x: np.ndarray, N: int, model: str) -> np.ndarray:
        """Model minus data (rad) at fit coordinates ``x``, on N segments with ``model``."""

    def residuals_many(self, xs: Sequence[np.ndarray], N: int,
                       model: str) -> list[np.ndarray]:
        """:meth:`residuals` at many points (a Jacobian's columns) at once."""


@dataclass
class Stage:
    """One least-squares fit (model, N) and its Laplace covariance in fit coordinates."""

    model: str
    N: int
    x: np.ndarray
    cov: np.ndarray
    rss: float
    n: int
    nfev: int
    status: str
    wall_s: float
    residuals: Optional[np.ndarray] = field(repr=False, default=None)
    rho: float = 0.0             # residual lag-1 autocorrelation (covariance inflated by it)
    jac: Optional[np.ndarray] = field(repr=False, default=None)   # Jacobian at x (profile intervals)

    @property
    def dof(self) -> int:
        """Degrees of freedom of the residuals (observations minus coordinates, >= 1)."""
        return max(self.n - self.x.size, 1)

    @property
    def sigma(self) -> np.ndarray:
        """Standard errors of the fit coordinates (square roots of the covariance diagonal)."""
        return np.sqrt(np.diag(self.cov))


def laplace_covariance(J: np.ndarray, rss: float, n: int) -> np.ndarray:
    """s^2 (J^T J)^-1 by a column-scaled pseudo-inverse; parameters on (near-)null
    directions get infinite variance."""
    p = J.shape[1]
    s2 = rss / max(n - p, 1)
    scale = np.linalg.norm(J, axis=0)
    scale[scale == 0] = 1.0
    Js = J / scale
    U, sv, Vt = np.linalg.svd(Js, full_matrices=False)
    cut = sv > 1e-9 * max(sv.max(initial=0.0), 1e-300)
    inv = (Vt[cut].T / sv[cut] ** 2) @ Vt[cut]
    cov = s2 * inv / np.outer(scale, scale)
    null = Vt[~cut]
    if null.size:
        loose = np.any(np.abs(null) > 1e-3, axis=0)
        cov[loose, :] = 0.0
        cov[:, loose] = 0.0
        cov[loose, loose] = math.inf
    zero_col = np.linalg.norm(J, axis=0) == 0
    cov[zero_col, zero_col] = math.inf
    return cov


class _Objective:
    """Residuals with a forward-difference Jacobian of ABSOLUTE steps
    ``step * max(1, |x_i|)`` (scipy's relative ``diff_step`` shrinks to nothing at an
    estimate near 0, e.g. gamma = 0), stepping inward at the upper bound; the value at x
    is cached so each Jacobian costs one evaluation per parameter."""

    def __init__(self, fun, step, upper, fun_many=None):
        self.fun, self.step, self.upper = fun, step, np.asarray(upper, float)
        # the Jacobian's columns in one call (a batch of simulator runs)
        self.fun_many = fun_many or (lambda xs: [self.fun(x) for x in xs])
        self.last = (None, None)

    def __call__(self, x):
        x = np.array(x, float)
        if self.last[0] is not None and np.array_equal(self.last[0], x):
            return self.last[1]
        f = np.asarray(self.fun(x), float)
        self.last = (x, f)
        return f

    def jacobian(self, x):
        x = np.array(x, float)
        f0 = self(x)
        J = np.empty((f0.size, x.size))
        steps, points = [], []
        for i in range(x.size):
            h = self.step * max(1.0, abs(x[i]))
            if x[i] + h > self.upper[i]:
                h = -h
            xi = x.copy()
            xi[i] += h
            steps.append(h)
            points.append(xi)
        for i, (h, fi) in enumerate(zip(steps, self.fun_many(points))):
            J[:, i] = (np.asarray(fi, float) - f0) / h
        self.last = (x, f0)
        return J


def fit_stage(problem: LeastSquares, model: str, N: int, x0: ArrayLike,
              max_nfev: Optional[int] = None) -> Stage:
    """least_squares on the problem's residuals from x0 (fit coordinates)."""
    lo, hi = problem.bounds()
    x0 = np.clip(np.asarray(x0, float), lo, hi)
    t0 = time.perf_counter()
    # finite-difference step: above the integrator's noise (rtol 1e-9), below the curvature
    step = 1e-6 if model == "linear" and not problem.linear_uses_N else 1e-5
    obj = _Objective(lambda x: problem.residuals(x, N, model), step, hi,
                     lambda xs: problem.residuals_many(xs, N, model))
    res = least_squares(obj, x0, jac=obj.jacobian, bounds=(lo, hi), method="trf",
                        x_scale="jac", max_nfev=max_nfev or 60 * (x0.size + 1),
                        xtol=1e-8, ftol=1e-10, gtol=1e-10)
    r = res.fun
    rss = float(r @ r)
    rho = residual_correlation(r, problem.data.frames)
    cov = laplace_covariance(res.jac, rss, r.size) * ((1.0 + rho) / (1.0 - rho))
    return Stage(model, int(N), res.x, cov, rss, r.size, int(res.nfev), res.message,
                 time.perf_counter() - t0, r, rho, res.jac)


def residual_correlation(r: np.ndarray, frames: Sequence[np.ndarray]) -> float:
    """Lag-1 autocorrelation of the residuals along s within frames, clipped to [0, 0.95].

    White noise gives ~0.  A systematic misfit (the data's own solver or unit conversion,
    the model's interpolation) gives smooth, correlated residuals: their information is
    worth n (1 - rho)/(1 + rho) independent points, so the covariance is inflated by
    (1 + rho)/(1 - rho) (AR(1) effective sample size) rather than trusting them as white."""
    num = den = 0.0
    for idx in frames:
        ri = r[idx]
        num += float(ri[:-1] @ ri[1:])
        den += float(ri @ ri)
    if den <= 0:
        return 0.0
    return float(min(max(num / den, 0.0), 0.95))


@dataclass
class Estimate:
    """The result of :func:`estimate` (see :mod:`.report` for the JSON form)."""

    problem: FitProblem
    final: Stage
    stages: list
    delta: np.ndarray            # discretisation error per free parameter (fit coords)
    converged_N: bool
    linear: Optional[Stage] = None         # the linear-model fit (auto/nonlinear), for the bias

    def half_width(self) -> np.ndarray:
        """95 % half-widths of the fit coordinates: the Laplace interval and the discretisation
        error in quadrature."""
        return np.sqrt((Z95 * self.final.sigma) ** 2 + self.delta ** 2)


def estimate(problem: FitProblem, model: str = "auto", N: int = 32, N_max: int = 256,
             progress: Optional[Callable[[str], None]] = None) -> Estimate:
    """Fit ``problem`` (a :class:`.models.FitProblem`); returns an :class:`Estimate`."""
    if model not in ("auto", "linear", "nonlinear"):
        raise ValueError(f"model must be one of auto, linear, nonlinear, got {model!r}")
    if isinstance(N, bool) or int(N) != N or N < 8:
        raise ValueError(f"N must be an integer >= 8, got {N!r}")
    if int(N_max) < int(N):
        raise ValueError(f"N_max must be >= N = {N}, got {N_max!r}")
    if int(N_max) < 2 * int(N) and (model != "linear" or problem.linear_uses_N):
        raise ValueError(f"N_max must be >= 2 N = {2 * int(N)} (the discretisation error is "
                         f"measured by refitting at 2N), got {N_max!r}")
    say = progress or (lambda msg: None)
    n_free = len(problem.free)
    if problem.data.n <= n_free + 1:
        raise ValueError(f"{problem.data.path}: too few points: {problem.data.n} data points "
                         f"for {n_free} fitted parameters")
    x0 = problem.to_x(problem.start())
    say(f"start {problem.to_p(x0)}")
    lin = fit_stage(problem, "linear", N, x0)
    say(f"linear fit: rms {math.sqrt(lin.rss / lin.n):.3g}, {lin.nfev} evaluations")
    kind = model
    if model == "auto":
        p = problem.to_p(lin.x)
        try:
            diff = problem.predict(p, N, "nonlinear") - problem.predict(p, N, "linear")
            rms_diff = float(np.sqrt(np.mean(diff ** 2)))
        except (RuntimeError, ValueError):
            rms_diff = math.inf
        noise = math.sqrt(lin.rss / lin.dof)
        kind = "linear" if rms_diff < AUTO_FRACTION * noise else "nonlinear"
        say(f"auto: nonlinear - linear prediction rms {rms_diff:.3g} vs noise {noise:.3g}: {kind}")
    discrete = kind == "nonlinear" or problem.linear_uses_N
    stages = [lin]
    if kind == "nonlinear":
        stages.append(fit_stage(problem, kind, N, lin.x))
        say(f"nonlinear fit at N = {N}: {stages[-1].nfev} evaluations, {stages[-1].wall_s:.1f} s")
    if not discrete:
        return Estimate(problem, lin, stages, np.zeros(n_free), True, None)
    n_phys = len([n for n in problem.free if n in problem.physical])
    converged = False
    delta = np.zeros(n_free)
    n_cur = int(N)
    while 2 * n_cur <= N_max:
        n_cur *= 2
        prev = stages[-1]
        nxt = fit_stage(problem, kind, n_cur, prev.x)
        stages.append(nxt)
        delta = np.abs(nxt.x - prev.x)
        sig = nxt.sigma
        say(f"N = {n_cur}: {nxt.nfev} evaluations, {nxt.wall_s:.1f} s, moved {delta[:n_phys]} (sigma {sig[:n_phys]})")
        finite = np.isfinite(sig[:n_phys])
        small = np.maximum(CONVERGED_SIGMAS * sig[:n_phys], ABS_TOLERANCE)
        if np.all(delta[:n_phys][finite] <= small[finite]):
            converged = True
            break
    return Estimate(problem, stages[-1], stages, delta, converged,
                    lin if kind == "nonlinear" else None)
