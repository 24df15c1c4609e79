"""Linear static shape of a clamped bundle under a small point force (the probe scene).

Linear static solution (small F, theta_b = 0; only Fy enters at first order):
differentiating theta_s + mu int_s^1 (theta - gamma I) = Fy (s_p - s)_+,
I = int_0^1 theta, gives

    theta'' - mu theta = -mu gamma I - Fy H(s_p - s),  theta(0) = 0, theta'(1) = 0,

theta, theta' continuous at s_p (the shear theta''' - mu theta' jumps by Fy).
Solved by :func:`linear_probe_shape` (exponentials, a 4x4 system).  The exponential
form cancels terms of size Fy/mu, so below ``MU_SERIES`` it loses ~1e-16/mu of accuracy
(1e-2 at mu = 1e-14); there theta is interpolated linearly in mu between the exact
mu = 0 parabola and the mu = MU_SERIES solution (theta is analytic in mu: error
~ mu (MU_SERIES - mu) |theta_mumu| / 2 < 1e-9 Fy).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["probe_shape", "MU_SERIES"]

#: below this mu the shape is interpolated in mu (the exponential form cancels there)
MU_SERIES = 1e-4


def probe_shape(mu: float, gamma: float, position: float, force_y: float) -> Callable[[ArrayLike], np.ndarray]:
    """Linear static theta(s) (theta_b = 0) under a small transverse force Fy at
    s_p (module docstring). Returns a callable theta(s). Exponentials in
    sqrt(mu) s are formed directly (fine for mu up to ~1e5).

    Parameters
    ----------
    mu : float
        Sliding resistance, >= 0.
    gamma : float
        Basal compliance, in [0, 1].
    position : float
        Arclength s_p of the point force, in (0, 1] (units of L).
    force_y : float
        The transverse force F_y, units E/L^2 (small: the theory is linear in it).

    Returns
    -------
    callable
        theta(s), rad, for s in [0, 1] (array_like in, array out).

    Examples
    --------
    >>> from counterbend.linear import probe_shape
    >>> theta = probe_shape(mu=100, gamma=0, position=0.5, force_y=1e-3)
    >>> float(theta(0.5)) > 0 and abs(float(theta(1.0))) < 1e-6     # counterbend beyond s_p
    True
    """
    sp = float(position)
    Fy = float(force_y)
    if 0.0 < mu < MU_SERIES:
        t0, t1 = probe_shape(0.0, gamma, sp, Fy), probe_shape(MU_SERIES, gamma, sp, Fy)
        w = mu / MU_SERIES
        return lambda s: (1.0 - w) * t0(s) + w * t1(s)
    if mu == 0.0:
        def cantilever(s: ArrayLike) -> np.ndarray:
            s = np.asarray(s, float)
            return np.where(s < sp, Fy * (sp * s - 0.5 * s * s), 0.5 * Fy * sp * sp)
        return cantilever
    q = math.sqrt(mu)
    ch, sh = math.cosh(q * sp), math.sinh(q * sp)
    ch1, sh1 = math.cosh(q * (1 - sp)), math.sinh(q * (1 - sp))
    # unknowns (A, B, C, I): theta = gamma I + Fy/mu + A cosh(qs) + B sinh(qs)  (s < s_p)
    #                        theta = gamma I + C cosh(q (1 - s))                  (s > s_p)
    M = np.array([
        [1.0, 0.0, 0.0, gamma],                         # theta(0) = 0
        [ch, sh, -ch1, 0.0],                            # theta continuous
        [q * sh, q * ch, q * sh1, 0.0],                 # theta' continuous
        [sh / q, (ch - 1.0) / q, sh1 / q, gamma - 1.0], # I = int theta
    ])
    rhs = np.array([-Fy / mu, -Fy / mu, 0.0, -Fy * sp / mu])
    A, B, C, I = np.linalg.solve(M, rhs)

    def theta(s):
        s = np.asarray(s, float)
        left = gamma * I + Fy / mu + A * np.cosh(q * s) + B * np.sinh(q * s)
        right = gamma * I + C * np.cosh(q * (1.0 - s))
        return np.where(s < sp, left, right)
    return theta
