"""Profile-likelihood intervals, and intervals over the range of an unidentifiable parameter.

For least squares with Gaussian noise of variance ``s2`` the deviance of a parameter
value ``v`` is ``D(v) = (min_{others} RSS(x_i = v) - RSS_min) / s2`` and its 95 % profile
interval is ``{v : D(v) <= 1.96^2}``, i.e. where the signed root
``r(v) = sign(v - x_i) sqrt(D(v))`` lies in ``[-1.96, 1.96]``.  It equals the Laplace
interval when the model is linear in the parameters and follows the residuals'
nonlinearity otherwise (asymmetric, and bounded by the range).  ``s2`` is the same
``RSS/(n - p)`` times the residual-correlation inflation ``(1 + rho)/(1 - rho)`` that the
Laplace covariance carries (:mod:`.estimator`), so the two differ only by the
nonlinearity.

The inner minimisation over the other parameters is Gauss-Newton with the Jacobian of the
optimum held fixed (each step costs one model evaluation, no new Jacobian; a step that
does not lower the RSS is halved), from the Laplace conditional mean
``x_o + C_oi / C_ii (v - x_i)``.  The endpoint ``r(v) = +-1.96`` is found by secant steps
from the Laplace endpoint (2-3 evaluations of D per side).

:func:`range_union`: when a bounded parameter (gamma) is not identifiable, the
interval of each other parameter is the union over a grid of its values
``{v : min RSS(x_i = v, gamma = g) - RSS_min <= 1.96^2 s2}`` (the profile over gamma,
each gamma refitted), so it no longer depends on where the fit happened to leave gamma.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Callable, Optional

import numpy as np

from .estimator import Z95, Estimate, LeastSquares, Stage, fit_stage
from .models import FitProblem
from .report import identifiable

__all__ = ['prof_s2', 'FixedCoordinates', 'Profile', 'profile_intervals', 'range_union', 'GAMMA_GRID',
           'INTERVAL_METHODS', 'Intervals', 'compute_intervals']

#: the interval methods of :func:`compute_intervals` (mcmc: :mod:`.mcmc`)
INTERVAL_METHODS = ("profile", "laplace", "mcmc")

#: gamma values refitted for :func:`range_union`
GAMMA_GRID = (0.0, 0.25, 0.5, 0.75, 1.0)
#: the endpoint search stops when |r - 1.96| is below this
ROOT_TOLERANCE = 0.01
#: inner Gauss-Newton stops when a step lowers the RSS by less than this times s2
GN_TOLERANCE = 1e-3
GN_MAX_STEPS = 6
#: evaluations of the deviance per interval end, at most
ENDPOINT_MAX_STEPS = 16
#: exceptions of a model evaluation that mean "no prediction here" (not a bug)
MODEL_FAILURES = (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError)


def prof_s2(stage: Stage) -> float:
    """The noise variance of a stage's Laplace covariance (with its inflation); a fit
    that reproduces the data exactly has none to scale a deviance by (ValueError)."""
    s2 = stage.rss / stage.dof * (1.0 + stage.rho) / (1.0 - stage.rho)
    if not s2 > 0:
        raise ValueError("the model reproduces the data exactly (residual sum of squares "
                         f"{stage.rss:g}): there is no noise level to set intervals by")
    return s2


class FixedCoordinates:
    """A fit problem with some fit coordinates held at given values: its residuals are a
    function of the other coordinates (same ``residuals(y, N, model)``,
    ``residuals_many``, ``bounds()`` and ``data`` as the problem, so
    :func:`.estimator.fit_stage` fits it)."""

    def __init__(self, problem: LeastSquares, fixed: dict[int, float]):
        self.problem = problem
        self.fixed = {int(k): float(v) for k, v in fixed.items()}
        n = len(problem.free)
        self.others = np.array([j for j in range(n) if j not in self.fixed], int)
        self.free = tuple(problem.free[j] for j in self.others)
        self.data = problem.data
        self.linear_uses_N = problem.linear_uses_N

    def full(self, y: np.ndarray) -> np.ndarray:
        """The full coordinate vector: ``y`` with the held coordinates put back."""
        x = np.empty(len(self.problem.free))
        for j, v in self.fixed.items():
            x[j] = v
        x[self.others] = y
        return x

    def residuals(self, y: np.ndarray, N: int, model: str) -> np.ndarray:
        """The problem's residuals at the free coordinates ``y``."""
        return self.problem.residuals(self.full(y), N, model)

    def residuals_many(self, ys: Sequence[np.ndarray], N: int, model: str) -> list[np.ndarray]:
        """residuals at many points in one batch (the problem's residuals_many)."""
        return self.problem.residuals_many([self.full(y) for y in ys], N, model)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds of the free coordinates."""
        lo, hi = self.problem.bounds()
        return lo[self.others], hi[self.others]


class Profile:
    """Deviance of held coordinates about a fitted :class:`.estimator.Stage`.

    ``problem`` is the fit problem (or a :class:`FixedCoordinates`) the stage was fitted
    to; ``rss_ref`` (default the stage's RSS) and ``s2`` (default the stage's noise
    variance times its correlation inflation) define the deviance, so profiles of a
    conditional fit (gamma held) can be measured against the global optimum."""

    def __init__(self, problem: LeastSquares, stage: Stage, rss_ref: Optional[float] = None,
                 s2: Optional[float] = None):
        self.problem, self.stage = problem, stage
        self.N, self.model = stage.N, stage.model
        self.x = np.asarray(stage.x, float)
        self.lo, self.hi = problem.bounds()
        self.rss_ref = float(stage.rss if rss_ref is None else rss_ref)
        self.s2 = float(prof_s2(stage) if s2 is None else s2)
        J = stage.jac
        if J is None:
            raise ValueError("the stage carries no Jacobian (fit it with fit_stage)")
        self.J = np.asarray(J, float)
        self.evaluations = 0
        self.points: list[tuple[dict[int, float], float]] = []  # (held dict, deviance) of every evaluated profile point

    def _rss(self, x):
        self.evaluations += 1
        try:
            r = np.asarray(self.problem.residuals(x, self.N, self.model), float)
        except MODEL_FAILURES:               # a failed model is no better than the optimum
            return math.inf, None
        rss = float(r @ r)
        return (rss if math.isfinite(rss) else math.inf), r

    def _start(self, held):
        """Laplace conditional mean of the free coordinates given the held ones."""
        x = self.x.copy()
        idx = np.array(sorted(held), int)
        v = np.array([held[j] for j in idx])
        C = self.stage.cov
        sub = C[np.ix_(idx, idx)]
        if np.all(np.isfinite(C[:, idx])) and np.all(np.isfinite(sub)):
            try:
                x = x + C[:, idx] @ np.linalg.solve(sub, v - x[idx])
            except np.linalg.LinAlgError:
                pass
        x[idx] = v
        return np.clip(x, self.lo, self.hi)

    def minimise(self, held: dict[int, float]) -> tuple[float, np.ndarray, bool]:
        """min RSS over the free coordinates with ``held`` ({index: value}) fixed, by
        frozen-Jacobian Gauss-Newton; returns (rss, x, converged)."""
        free = np.array([j for j in range(self.x.size) if j not in held], int)
        x = self._start(held)
        rss, r = self._rss(x)
        if free.size == 0:
            return rss, x, True
        Jf = self.J[:, free]
        scale = np.linalg.norm(Jf, axis=0)
        scale[scale == 0] = 1.0
        for _ in range(GN_MAX_STEPS):
            if not math.isfinite(rss):
                return rss, x, False
            dy = np.linalg.lstsq(Jf / scale, -r, rcond=1e-10)[0] / scale
            step, rn = 1.0, math.inf
            for _half in range(4):
                xn = x.copy()
                xn[free] = np.clip(x[free] + step * dy, self.lo[free], self.hi[free])
                rn, resn = self._rss(xn)
                if rn < rss:
                    break
                step *= 0.5
            if not rn < rss:
                return rss, x, False             # the frozen Jacobian leads nowhere
            gain = rss - rn
            x, rss, r = xn, rn, resn
            if gain < GN_TOLERANCE * self.s2:
                return rss, x, True
        return rss, x, False

    def deviance(self, held: dict[int, float], z: float = Z95) -> float:
        """(min RSS with ``held`` fixed - rss_ref) / s2.  A frozen-Jacobian minimum that did
        not converge is an upper bound; when it lies above z^2 (it would exclude the value)
        the others are refitted by full least squares (fresh Jacobians) to make sure."""
        rss, x, converged = self.minimise(held)
        d = (rss - self.rss_ref) / self.s2
        if not converged and d > z * z:
            sub = FixedCoordinates(self.problem, held)
            try:
                st = fit_stage(sub, self.model, self.N, x[sub.others])
                self.evaluations += st.nfev + st.nfev * sub.others.size
                d = min(d, (st.rss - self.rss_ref) / self.s2)
            except MODEL_FAILURES:
                pass
        self.points.append((dict(held), d))
        return d

    def endpoint(self, i: int, side: int, z: float = Z95, x_start: Optional[np.ndarray] = None,
                 d_start: float = 0.0, held: Optional[dict[int, float]] = None) -> float:
        """The fit coordinate ``v`` of parameter ``i`` on ``side`` (+1 or -1) of the
        optimum where the deviance reaches z^2 (with ``held`` coordinates also fixed);
        the range's bound when the deviance stays below z^2 up to it.

        The signed root r(v) = sqrt(D) is bracketed by stepping out from the Laplace
        endpoint (distances growing at most 4-fold a step), then the crossing r = z is
        found by regula falsi with bisection safeguards; an unconverged search returns the
        outer end of its bracket (the wider, honest side)."""
        held = dict(held or {})
        x0 = float(self.x[i] if x_start is None else x_start)
        bound = float(self.hi[i] if side > 0 else self.lo[i])
        sig = math.sqrt(self.stage.cov[i, i]) if self.stage.cov[i, i] >= 0 else math.inf
        if not math.isfinite(sig) or sig == 0.0:
            return bound
        inside = (x0, math.sqrt(max(d_start, 0.0)))
        outside = None
        v = x0 + side * max(z - inside[1], 0.1) * sig
        for it in range(ENDPOINT_MAX_STEPS):
            if (v - bound) * side >= 0:
                v = bound
            r = math.sqrt(max(self.deviance({**held, i: v}, z), 0.0))
            if abs(r - z) < ROOT_TOLERANCE:
                return v
            if r < z:
                if v == bound:
                    return bound
                inside = (v, r)
            else:
                outside = (v, r)
            (vi, ri) = inside
            if outside is None:
                # not bracketed yet: extrapolate the line through x0, at 1.5-4x the distance
                dist = abs(vi - x0)
                grow = (z - ri) / max(ri / max(dist, 1e-300), 1e-300) if ri > 0 else 3 * dist
                v = vi + side * min(max(grow, 0.5 * dist), 3.0 * dist + sig)
                continue
            vo, ro = outside
            v = vi + (z - ri) * (vo - vi) / (ro - ri)
            frac = (v - vi) / (vo - vi)
            if not (0.05 < frac < 0.95) or it % 3 == 2:
                v = 0.5 * (vi + vo)              # safeguard: bisect
        return outside[0] if outside is not None else bound


def profile_intervals(problem: FitProblem, stage: Stage, indices: Sequence[int],
                      z: float = Z95) -> tuple[dict[int, tuple[float, float]], Profile]:
    """{i: (lo, hi)} profile 95 % intervals in fit coordinates for the ``indices`` of
    ``stage`` (parameters with an infinite Laplace variance get their range), and the
    :class:`Profile` (its ``evaluations`` count the model evaluations)."""
    prof = Profile(problem, stage)
    out = {}
    for i in indices:
        out[i] = (prof.endpoint(i, -1, z), prof.endpoint(i, +1, z))
    return out, prof


def range_union(problem: FitProblem, stage: Stage, j: int, indices: Sequence[int],
                grid: Sequence[float] = GAMMA_GRID, z: float = Z95,
                progress: Optional[Callable[[str], None]] = None,
                profile: bool = True) -> tuple[dict[int, tuple[float, float]], dict[str, Any]]:
    """Intervals of the ``indices`` over the range of the unidentifiable coordinate ``j``:
    each grid value of ``j`` is held and the others refitted (full least squares, from
    the optimum); where that conditional optimum is within the 95 % deviance of the global
    one, each parameter's profile endpoints (``profile=False``: its Laplace endpoints
    ``x +- z sigma``) at that ``j`` join the union.  Returns
    ({i: (lo, hi)}, {"grid": [...], "deviance": [...]}) in fit coordinates."""
    say = progress or (lambda msg: None)
    base = Profile(problem, stage)
    lo = {i: float(stage.x[i]) for i in indices}
    hi = dict(lo)
    devs: list[Optional[float]] = []
    for g in grid:
        sub = FixedCoordinates(problem, {j: g})
        y0 = np.delete(np.asarray(stage.x, float), j)
        try:
            st_g = fit_stage(sub, stage.model, stage.N, y0)
        except MODEL_FAILURES as exc:
            say(f"gamma = {g}: refit failed ({exc})")
            devs.append(None)
            continue
        d_g = (st_g.rss - base.rss_ref) / base.s2
        devs.append(d_g)
        say(f"gamma = {g}: deviance {d_g:.3g}")
        if d_g > z * z:
            continue
        prof = Profile(sub, st_g, rss_ref=base.rss_ref, s2=base.s2)
        lo_g, hi_g = sub.bounds()
        for i in indices:
            k = int(np.searchsorted(sub.others, i))     # i's position among the others
            for side in (-1, +1):
                if profile:
                    v = prof.endpoint(k, side, z, d_start=d_g)
                else:       # its Laplace sigma, with the global fit's noise variance
                    sig = st_g.sigma[k] * math.sqrt(base.s2 / prof_s2(st_g))
                    v = float(np.clip(st_g.x[k] + side * z * sig, lo_g[k], hi_g[k]))
                lo[i] = min(lo[i], v)
                hi[i] = max(hi[i], v)
    return {i: (lo[i], hi[i]) for i in indices}, {"grid": list(grid), "deviance": devs}


class Intervals:
    """Statistical 95 % intervals in fit coordinates, before the discretisation error is
    added (:func:`.report.build_result` does that): ``bounds`` {name: (lo, hi)},
    ``method`` (profile, laplace or mcmc), a one-line ``description``, and ``info`` (model
    evaluations, the gamma grid's deviances, MCMC diagnostics) for the report."""

    def __init__(self, method: str, bounds: dict[str, tuple[float, float]], description: str,
                 info: Optional[dict[str, Any]] = None):
        self.method, self.bounds, self.description = method, bounds, description
        self.info = dict(info or {})


def _laplace_bounds(est, indices):
    st = est.final
    lo, hi = est.problem.bounds()
    return {i: (max(st.x[i] - Z95 * st.sigma[i], lo[i]), min(st.x[i] + Z95 * st.sigma[i], hi[i]))
            for i in indices}


def compute_intervals(est: Estimate, method: str = "profile",
                      progress: Optional[Callable[[str], None]] = None) -> Intervals:
    """The 95 % intervals of the physical parameters of an :class:`.estimator.Estimate`.

    ``profile``: profile likelihood at the final stage (:class:`Profile`); ``laplace``:
    ``x +- 1.96 sigma``.  Either way, when gamma is free but not identifiable, each other
    parameter's interval is the union over gamma's range (:func:`range_union`), not the
    interval at the fitted gamma.  (``mcmc`` is computed by :mod:`.mcmc`.)"""
    if method not in ("profile", "laplace"):
        raise ValueError(f"interval method must be one of profile, laplace, got {method!r}")
    say = progress or (lambda msg: None)
    pb, st = est.problem, est.final
    free = list(pb.free)
    phys = [i for i, n in enumerate(free) if n in pb.physical]
    finite = [i for i in phys if math.isfinite(st.sigma[i])]
    info: dict[str, Any] = {}
    if method == "profile":
        bounds, prof = profile_intervals(pb, st, finite)
        info["evaluations"] = prof.evaluations
        say(f"profile likelihood: {prof.evaluations} model evaluations")
        description = ("profile likelihood: {v : min over the other parameters of RSS(v) - "
                       "RSS_min <= 1.96^2 s^2}, s^2 = RSS/(n - p) times the residual-"
                       "correlation inflation, in the fit coordinate")
    else:
        bounds = _laplace_bounds(est, finite)
        description = ("Laplace (Jacobian): x +- 1.96 sigma in the fit coordinate, sigma from "
                       "s^2 (J^T J)^-1 times the residual-correlation inflation")
    lo, hi = pb.bounds()
    for i in phys:
        bounds.setdefault(i, (lo[i], hi[i]))
    hw = est.half_width()
    if "gamma" in free:
        j = free.index("gamma")
        g_lo, g_hi = bounds[j]
        if not (identifiable("gamma", float(hw[j])) and identifiable("gamma", 0.5 * (g_hi - g_lo))):
            others = [i for i in phys if i != j]
            if others:
                union, grid = range_union(pb, st, j, others, progress=progress,
                                          profile=method == "profile")
                for i, (a, b) in union.items():
                    bounds[i] = (min(a, bounds[i][0]), max(b, bounds[i][1]))
                info["gamma_grid"] = grid
                description += ("; gamma is not identifiable: the other parameters' intervals "
                                "are the union over gamma = " +
                                ", ".join(f"{g:g}" for g in grid["grid"]) +
                                " (each refitted)")
    named = {free[i]: (float(a), float(b)) for i, (a, b) in bounds.items()}
    return Intervals(method, named, description, info)
