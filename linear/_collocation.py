r"""Chebyshev collocation of the full linearised bundle: the whole spectrum at once.

The exponential-mode solutions of ``linear/_relaxation.py`` and ``linear/_motors.py`` are
exact but find one eigenvalue at a time; this module gives every eigenvalue of a finite
discretisation, to bracket them (and to count them).  Unknowns at the ``N + 1``
Chebyshev–Lobatto points of ``[0, 1]``: ``w = theta''``, the antisymmetric motor fraction
``dn = dn+ - dn-`` (with motors) and the basal sliding ``Delta^0``.  The clamped base
``theta(0) = 0`` and the torque-free tip ``theta'(1) = 0`` are built into
``theta = T w = J^2 w - s (J w)(1)``, ``J`` the exact integration of the interpolant from
``s = 0``, and the pinned base and the force-free tip into the normal force
``n(s) = -theta'' + F = -lambda int_s^1 y``, ``y = int_0^s theta`` (``y_t = n'``,
``n'(0) = 0``, ``n(1) = 0``).  Only integration operators appear, so the pencil stays well
conditioned (a fourth-order differentiation matrix would grow like ``N^8``).  With
``F = (mu + xi lambda) Delta^ - f_a``, ``Delta^ = Delta^0 + theta``, with the active force
``f_a = mu_a dn`` as the motor unknown (``dn`` itself is ``O(c/tau)`` small: in units of
force the pencil stays balanced when ``mu_a`` is large):

.. math::
    w - (\mu + \xi\lambda)(\hat\Delta_0 + Tw) + f_a - \lambda\,Y T w = 0,\qquad
    (\tau\lambda + b)\,f_a = \mu_a\kappa\lambda(\hat\Delta_0 + Tw),\qquad
    (1-\gamma)\mu\hat\Delta_0 + \gamma\int_0^1 F = 0,

``Y f = int_s^1 int_0^{s'} f``, linear in ``lambda``: a generalised eigenproblem
``A x = lambda B x``.  ``xi`` is the Kelvin–Voigt friction plus the motors' friction
``2 mu_a n0 c``, ``kappa = 2 n0 c (1 - eta) e^{f*} f*``.  ``gamma = 0`` imposes
``Delta^0 = 0``.  The symmetric motor fraction ``dn+ + dn-`` decouples at linear order
(``tau d/dt = -b``) and is not part of the pencil.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = ["Grid", "Spectrum", "grid", "spectrum"]


@dataclass(frozen=True)
class Grid:
    """Chebyshev–Lobatto points ``s`` (ascending, ``s[0] = 0``, ``s[-1] = 1``) and the
    value-space operators: ``J`` integrates from 0, ``T`` maps ``theta''`` to ``theta``
    (clamped base, torque-free tip), ``YT`` maps it to ``int_s^1 y``."""

    s: np.ndarray
    J: np.ndarray
    T: np.ndarray
    YT: np.ndarray


@lru_cache(maxsize=16)
def grid(N: int) -> Grid:
    """The collocation grid of degree ``N`` (cached)."""
    C = np.polynomial.chebyshev
    x = -np.cos(np.pi * np.arange(N + 1) / N)
    s = 0.5 * (x + 1.0)
    # values -> Chebyshev coefficients -> coefficients of int_0^s (ds = dx/2) -> values
    to_coef = np.linalg.inv(C.chebvander(x, N))
    # int T_k dx = T_{k+1}/(2(k+1)) - T_{k-1}/(2(k-1)) (T_0 -> T_1, T_1 -> T_2/4), then the
    # constant that makes it vanish at x = -1, and ds = dx/2
    integ = np.zeros((N + 2, N + 1))
    k = np.arange(N + 1)
    integ[k + 1, k] = 1.0 / (2.0 * (k + 1))
    integ[1, 0] = 1.0
    integ[k[2:] - 1, k[2:]] -= 1.0 / (2.0 * (k[2:] - 1))
    integ[0] = -((-1.0) ** np.arange(N + 2)) @ integ
    J = C.chebvander(x, N + 1) @ (integ / 2.0) @ to_coef
    T = J @ J - np.outer(s, J[-1])
    Y = (np.outer(np.ones(N + 1), J[-1]) - J) @ J
    return Grid(s, J, T, Y @ T)


@dataclass(frozen=True)
class Spectrum:
    """Finite eigenvalues (sorted by decreasing real part) and, per eigenvalue, the nodal
    values of ``theta``, ``dn`` (zeros without motors) and ``Delta^0``."""

    eigenvalues: np.ndarray
    theta: np.ndarray          # (M, N+1)
    dn: np.ndarray             # (M, N+1)
    basal: np.ndarray          # (M,)
    s: np.ndarray


def spectrum(N: int, mu: float, gamma: float, friction: float = 0.0, activity: float = 0.0,
             rate: float = 1.0, binding_time: float = 0.0, kappa: float = 0.0,
             vectors: bool = True) -> Spectrum:
    """Eigen-solutions of the pencil (module docstring) of degree ``N``.

    ``friction`` is the total ``xi`` (Kelvin–Voigt plus motor friction), ``activity``
    ``mu_a``, ``rate`` ``b``, ``binding_time`` ``tau`` and ``kappa`` the motors' sliding
    feedback; ``activity = 0`` drops the motor block.
    """
    import scipy.linalg         # here: the package's start-up never needs it
    g = grid(N)
    n = N + 1
    motors = activity > 0.0
    size = 2 * n + 1 if motors else n + 1
    A = np.zeros((size, size))
    B = np.zeros((size, size))
    one = np.ones(n)
    iw, ib = slice(0, n), size - 1               # theta'' block, Delta^0
    A[iw, iw] = np.eye(n) - mu * g.T
    A[iw, ib] = -mu * one
    B[iw, iw] = friction * g.T + g.YT
    B[iw, ib] = friction * one
    if motors:
        idn = slice(n, 2 * n)                    # f_a = mu_a dn
        A[iw, idn] = np.eye(n)
        A[idn, idn] = rate * np.eye(n)
        B[idn, iw] = activity * kappa * g.T
        B[idn, idn] = -binding_time * np.eye(n)
        B[idn, ib] = activity * kappa * one
    weights = g.J[-1]
    if gamma == 0.0 or (mu == 0.0 and friction == 0.0 and not motors):
        # Delta0 = 0; or nothing acts on the sliding at all (F = 0), so Delta0 is idle
        A[ib, ib] = 1.0
    else:
        # (1 - gamma) mu Delta0 + gamma [(mu + xi lambda)(Delta0 + int theta) - mu_a int dn] = 0
        A[ib, iw] = gamma * mu * (weights @ g.T)
        A[ib, ib] = mu
        B[ib, iw] = -gamma * friction * (weights @ g.T)
        B[ib, ib] = -gamma * friction
        if motors:
            A[ib, idn] = -gamma * weights
    if vectors:
        lam, V = scipy.linalg.eig(A, B)
    else:
        lam, V = scipy.linalg.eig(A, B, right=False), np.zeros((size, 0))
    finite = np.isfinite(lam)
    lam = lam[finite]
    order = np.argsort(-lam.real, kind="stable")
    lam = lam[order]
    if not vectors:
        empty = np.zeros((lam.size, 0))
        return Spectrum(lam, empty, empty, np.zeros(lam.size), g.s)
    V = V[:, finite][:, order]
    theta = (g.T @ V[iw]).T
    dn = V[n:2 * n].T / activity if motors else np.zeros_like(theta)
    return Spectrum(lam, theta, dn, V[ib], g.s)
