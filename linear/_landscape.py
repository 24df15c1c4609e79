r"""The propulsive-force landscape: extrema and zeros of ``Upsilon_x(Sp)`` and the sign map.

Paper Fig. 4 marks the local extrema of ``Upsilon_x`` for ``Sp in (0, 5]`` and its zeros;
Fig. 5 maps the sign of the extremum ``Upsilon_x(Sp_m)`` over ``(mu, gamma)`` with the
separatrix where it changes sign.  "The extremum" at a parameter point is the local
extremum of largest ``|Upsilon_x|`` in the Sp interval (for the paper's cases there is
one: a maximum where propulsion is forward, a minimum where it is reversed).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._actuation import PAPER_AMPLITUDE, propulsive_force
from .checks import check_gamma, check_mu, check_range

__all__ = ["Extremum", "SignMap", "extremum_sign_map", "force_extrema", "force_zeros"]

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class Extremum:
    """A local extremum of ``Upsilon_x(Sp)``: ``kind`` is ``"max"`` or ``"min"``."""

    Sp: float
    upsilon_x: float
    kind: str


def _check_interval(sp_range, name):
    lo, hi = (float(x) for x in sp_range)
    check_range(lo, f"{name}[0]", low=0.0)
    check_range(hi, f"{name}[1]", low=lo, low_open=True)
    return lo, hi


def _sp_grid(lo, hi, n):
    start = max(lo, 1e-3)
    return np.linspace(start, hi, n)


def force_extrema(mu: float, gamma: float, amplitude: float=PAPER_AMPLITUDE, sp_range: tuple[float, float]=(0.0, 5.0), n_grid: int=400) -> list[Extremum]:
    """Local extrema of ``Upsilon_x(Sp)`` inside ``sp_range`` (default ``(0, 5]``, Fig. 4)."""
    from scipy.optimize import minimize_scalar   # here: start-up time of the package
    mu = float(check_mu(mu)); gamma = float(check_gamma(gamma))
    lo, hi = _check_interval(sp_range, "sp_range")
    sp = _sp_grid(lo, hi, n_grid)
    u = propulsive_force(sp, mu, gamma, amplitude)
    du = np.diff(u)
    out = []
    for i in np.nonzero(np.sign(du[:-1]) * np.sign(du[1:]) < 0)[0]:
        is_max = du[i] > 0
        sign = -1.0 if is_max else 1.0
        res = minimize_scalar(lambda x: sign * propulsive_force(x, mu, gamma, amplitude),
                              bounds=(sp[i], sp[i + 2]), method="bounded",
                              options={"xatol": 1e-10 * sp[i + 1]})
        out.append(Extremum(float(res.x), float(sign * res.fun), "max" if is_max else "min"))
    return out


def force_zeros(mu: float, gamma: float, sp_range: tuple[float, float]=(0.0, 20.0), n_grid: int=800) -> list[float]:
    """Sp values in ``sp_range`` (default ``(0, 20]``) where ``Upsilon_x`` changes sign.

    The trivial zero at ``Sp = 0`` is excluded.  Independent of the amplitude.
    """
    from scipy.optimize import brentq     # here: start-up time of the package
    mu = float(check_mu(mu)); gamma = float(check_gamma(gamma))
    lo, hi = _check_interval(sp_range, "sp_range")
    sp = _sp_grid(lo, hi, n_grid)
    u = np.asarray(propulsive_force(sp, mu, gamma, 1.0))
    idx = np.nonzero(np.sign(u[:-1]) * np.sign(u[1:]) < 0)[0]
    return [brentq(lambda x: propulsive_force(x, mu, gamma, 1.0), sp[i], sp[i + 1], xtol=1e-13)
            for i in idx]


def _principal_extremum(mu, gamma, amplitude, lo, hi, n_coarse=48, n_golden=40):
    """Vectorised: value and location of the largest-|.| interior extremum per point."""
    mu = np.asarray(mu, float).ravel(); gamma = np.asarray(gamma, float).ravel()
    sp = _sp_grid(lo, hi, n_coarse)
    u = np.asarray(propulsive_force(sp[None, :], mu[:, None], gamma[:, None], 1.0))     # (P, n)
    du = np.diff(u, axis=1)
    interior = np.zeros(u.shape, bool)
    interior[:, 1:-1] = np.sign(du[:, :-1]) * np.sign(du[:, 1:]) < 0
    has = interior.any(axis=1)
    score = np.where(interior, np.abs(u), -1.0)
    k = np.clip(np.argmax(score, axis=1), 1, sp.size - 2)
    sign = np.where(u[np.arange(mu.size), k] > 0, -1.0, 1.0)    # minimise sign*u
    a, b = sp[k - 1].copy(), sp[k + 1].copy()
    c = b - _GOLDEN * (b - a); d = a + _GOLDEN * (b - a)
    fc = sign * propulsive_force(c, mu, gamma, 1.0); fd = sign * propulsive_force(d, mu, gamma, 1.0)
    for _ in range(n_golden):
        left = fc < fd
        b = np.where(left, d, b); a = np.where(left, a, c)
        d_new = np.where(left, c, a + _GOLDEN * (b - a))
        c_new = np.where(left, b - _GOLDEN * (b - a), d)
        fd_new = np.where(left, fc, np.nan); fc_new = np.where(left, np.nan, fd)
        need_c = left; need_d = ~left
        if need_c.any():
            fc_new[need_c] = sign[need_c] * propulsive_force(c_new[need_c], mu[need_c], gamma[need_c], 1.0)
        if need_d.any():
            fd_new[need_d] = sign[need_d] * propulsive_force(d_new[need_d], mu[need_d], gamma[need_d], 1.0)
        c, d, fc, fd = c_new, d_new, fc_new, fd_new
    sp_m = 0.5 * (a + b)
    val = propulsive_force(sp_m, mu, gamma, 1.0) * np.asarray(amplitude, float) ** 2
    sp_m = np.where(has, sp_m, np.nan); val = np.where(has, val, np.nan)
    return sp_m, val


@dataclass(frozen=True)
class SignMap:
    """``Upsilon_x`` at the principal extremum over a ``(mu, gamma)`` grid (Fig. 5).

    ``value[i, j]`` and ``Sp_m[i, j]`` belong to ``gamma[i], mu[j]`` (NaN where no interior
    extremum lies in the interval); ``separatrix_mu, separatrix_gamma`` trace the boundary
    of the reversed region (``value < 0``).  Between the reversed and the forward region
    a thin band can have no interior extremum (the minimum disappears before a maximum
    appears), so the boundary is located by bisection on the predicate ``value < 0``.
    """

    mu: np.ndarray
    gamma: np.ndarray
    value: np.ndarray
    Sp_m: np.ndarray
    separatrix_mu: np.ndarray
    separatrix_gamma: np.ndarray


def extremum_sign_map(mu: ArrayLike, gamma: ArrayLike, amplitude: ArrayLike=PAPER_AMPLITUDE, sp_range: tuple[float, float]=(0.0, 5.0), refine: bool=True) -> SignMap:
    """Sign map of the principal extremum of ``Upsilon_x`` over the grid ``mu x gamma``.

    The separatrix is located for every ``mu`` column between grid rows where the
    reversed/not-reversed classification changes, refined by bisection in ``gamma``
    (to ~1e-10) when ``refine`` is true.
    """
    mu = np.atleast_1d(check_mu(mu)).astype(float)
    gamma = np.atleast_1d(check_gamma(gamma)).astype(float)
    lo, hi = _check_interval(sp_range, "sp_range")
    G, M = np.meshgrid(gamma, mu, indexing="ij")
    sp_m, val = _principal_extremum(M, G, amplitude, lo, hi)
    sp_m = sp_m.reshape(G.shape); val = val.reshape(G.shape)
    reversed_ = val < 0                       # NaN (no interior extremum) counts as not reversed
    rows, cols = np.nonzero(reversed_[:-1] != reversed_[1:])
    a, b = gamma[rows].copy(), gamma[rows + 1].copy()
    if refine and rows.size:                  # bisect the predicate "extremum < 0", all at once
        ra = reversed_[rows, cols]
        for _ in range(34):
            m = 0.5 * (a + b)
            rm = _principal_extremum(mu[cols], m, 1.0, lo, hi)[1] < 0
            same = rm == ra
            a = np.where(same, m, a); b = np.where(same, b, m)
    order = np.lexsort((rows, cols))
    sep_mu, sep_g = mu[cols][order], (0.5 * (a + b))[order]
    return SignMap(mu, gamma, val, sp_m, sep_mu, sep_g)
