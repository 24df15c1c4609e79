r"""Relaxation of a clamped bundle (paper: "bimodal length-dependent relaxation").

Dimensionless (arclength in units of ``L``, time in units of ``zeta_perp L^4/E``):

.. math:: \theta_t = -\theta_{ssss} + \mu\theta_{ss},\qquad
          \theta = \sum_n a_n S_n(s)\,e^{-\lambda_n^4 t},\qquad
          S'''' - \mu S'' = \lambda^4 S,

with ``S(0) = 0`` (clamped), ``-S'''(0) + mu S'(0) = 0`` (pinned), ``S'(1) = 0`` and
``-S''(1) + F_S(1) = 0`` at the free tip.  The wavenumbers are
``q_{1,2} = sqrt((sqrt(mu^2 + 4 lambda^4) -+ mu)/2)`` and the eigenvalues ``lambda_n``
are the roots of the 3x3 solvability determinant.  Because sliding only adds positive
energy, ``lambda_1(mu, gamma) >= lambda_1(0) = 1.8751...`` (cantilever).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _basis, _system
from .checks import check_arclength, check_gamma, check_mu, check_positive_int, check_range

__all__ = ["RelaxationMode", "relaxation_eigenvalues", "relaxation_mode", "relaxation_time"]

_KIND = _basis.KIND_CS_E      # q1 oscillatory (cos/sin), q2 scaled exponentials: always valid here


def _lambda4(q1, mu):
    """``lambda^4 = q1^4 + mu q1^2`` (the oscillatory wavenumber ``q1`` parametrises lambda)."""
    return q1 ** 4 + mu * q1 ** 2


def _matrix(lam4, mu, gamma):
    lam4 = np.atleast_1d(np.asarray(lam4, float))
    mu_v = np.full(lam4.shape, float(mu))
    g_v = np.full(lam4.shape, float(gamma))
    E = _basis.ends(mu_v, lam4.astype(complex), _KIND)
    rows = _system.condition_rows(E, mu_v, g_v)
    M, _ = _system.reduced_system(rows, E.f0)
    return M, E


def _determinant(q1, mu, gamma):
    """Solvability determinant (real for real lambda), as a function of ``q1``."""
    M, _ = _matrix(_lambda4(np.asarray(q1, float), mu), mu, gamma)
    # Normalise each row so the scale does not depend on mu or q1 (sign is kept).
    M = M / np.max(np.abs(M), axis=2, keepdims=True)
    return np.linalg.det(M).real


def _eigen_q1(mu, gamma, n):
    """The ``n`` smallest roots ``q1`` of the determinant, bracketed on a fine scan."""
    from scipy.optimize import brentq     # here: the simulator's start-up never needs it
    lam_min = 1.8                                 # below the cantilever value 1.8751
    q1_lo = np.sqrt((np.sqrt(mu * mu + 4 * lam_min ** 4) - mu) / 2)
    roots = []
    upper = q1_lo + (n + 2) * np.pi
    while len(roots) < n:
        grid = np.linspace(q1_lo, upper, int(200 * (upper - q1_lo)) + 2)
        d = _determinant(grid, mu, gamma)
        idx = np.nonzero(np.sign(d[:-1]) * np.sign(d[1:]) < 0)[0]
        roots = [brentq(lambda x: float(_determinant(x, mu, gamma)[0]), grid[i], grid[i + 1],
                        xtol=1e-15, rtol=1e-15, maxiter=200) for i in idx]
        roots += [grid[i] for i in np.nonzero(d == 0)[0]]
        roots = sorted(roots)
        q1_lo, upper = q1_lo, upper + n * np.pi
    return np.array(roots[:n])


def relaxation_eigenvalues(mu, gamma, n=3):
    """Eigenvalues ``lambda_1 < ... < lambda_n`` of the clamped relaxation (decay ``lambda^4``).

    ``mu = 0`` gives the Euler–Bernoulli cantilever, ``lambda_1 = 1.8751040687...``.
    Decay rates are ``lambda_n^4`` in units of ``E/(zeta_perp L^4)``.

    Parameters
    ----------
    mu : float
        Sliding resistance, >= 0.
    gamma : float
        Basal compliance, in [0, 1].
    n : int, default 3
        Number of modes.

    Returns
    -------
    ndarray, shape (n,)
        ``lambda_1 .. lambda_n``, increasing.

    Examples
    --------
    >>> from counterbend.linear import relaxation_eigenvalues
    >>> relaxation_eigenvalues(0, 0, n=2).round(6)          # the cantilever
    array([1.875104, 4.694091])
    >>> round(float(relaxation_eigenvalues(100, 0, n=1)[0] ** 4), 2)   # decay rate
    310.13
    """
    mu = float(check_mu(mu)); gamma = float(check_gamma(gamma))
    n = check_positive_int(n, "n (number of modes)")
    q1 = _eigen_q1(mu, gamma, n)
    return _lambda4(q1, mu) ** 0.25


@dataclass(frozen=True)
class RelaxationMode:
    """Mode ``S_n(s)`` of the clamped relaxation, normalised to ``max |S| = 1``, ``S(1) > 0``."""

    mu: float
    gamma: float
    n: int
    eigenvalue: float
    _w: np.ndarray = field(repr=False)     # weights on the increments fhat_k (S(0) = 0)

    @property
    def decay_rate(self):
        """``lambda_n^4`` (units ``E/(zeta_perp L^4)``)."""
        return self.eigenvalue ** 4

    @property
    def wavenumbers(self):
        """``(q1, q2)`` of the mode."""
        lam4 = self.decay_rate
        root = np.sqrt(self.mu ** 2 + 4 * lam4)
        return float(np.sqrt((root - self.mu) / 2)), float(np.sqrt((root + self.mu) / 2))

    def _field(self, s, name):
        s = check_arclength(s)
        B = _basis.evaluate([self.mu], [complex(self.decay_rate)], s.ravel(), _KIND)
        return _system.combine(self._w[None], getattr(B, name))[0].real.reshape(s.shape)

    def shape(self, s):
        """``S_n(s)``."""
        return self._field(s, "hat")

    def curvature(self, s):
        """``S_n'(s)``."""
        return self._field(s, "d1")

    def derivative(self, s, order):
        """``d^k S_n/ds^k`` for ``order`` k in 0..3."""
        if order not in (0, 1, 2, 3):
            raise ValueError(f"order must be 0, 1, 2 or 3, got {order!r}")
        return self._field(s, ("hat", "d1", "d2", "d3")[order])

    def integral(self, s):
        """``int_0^s S_n``."""
        return self._field(s, "Fhat")

    def sliding(self, s):
        """Sliding ``Delta/a = S(s) - gamma int_0^1 S`` of the mode (basal part included)."""
        return self.shape(s) - self.gamma * float(self._field(np.array([1.0]), "Fhat")[0])

    def theta(self, s, t, amplitude=1.0):
        """``amplitude * S_n(s) exp(-lambda_n^4 t)`` (``s``, ``t`` broadcast)."""
        s_b, t_b = np.broadcast_arrays(np.asarray(s, float), np.asarray(t, float))
        return amplitude * self.shape(s_b) * np.exp(-self.decay_rate * t_b)


def relaxation_mode(mu, gamma, n=1) -> RelaxationMode:
    """Mode ``n`` (1-based) of the clamped relaxation with its eigenvalue and sliding.

    Returns a :class:`RelaxationMode`: ``shape(s)`` (max |S| = 1, S(1) > 0),
    ``theta(s, t)`` = S(s) exp(-lambda^4 t), ``sliding(s)``, ``curvature(s)``,
    ``eigenvalue`` lambda_n and ``decay_rate`` lambda_n^4 (units E/(zeta_perp L^4)).

    Examples
    --------
    >>> from counterbend.linear import relaxation_mode
    >>> mode = relaxation_mode(100, 0, 1)
    >>> round(mode.decay_rate, 2), round(float(mode.shape(1.0)), 4)   # max |S| = 1 is inside
    (310.13, 0.1969)
    """
    mu = float(check_mu(mu)); gamma = float(check_gamma(gamma))
    n = check_positive_int(n, "n (mode number)")
    lam = relaxation_eigenvalues(mu, gamma, n)[-1]
    M, B = _matrix(lam ** 4, mu, gamma)
    Ms = M[0] / np.max(np.abs(M[0]), axis=1, keepdims=True)
    _, _, vh = np.linalg.svd(Ms.real)
    c = vh[-1]
    # S = sum_j c_j psi_j with psi_j = f_j - f_j(0) phi_0: weights on increments
    f0 = B.f0[0].real
    w = np.concatenate([[-np.dot(c, f0[1:])], c]).astype(complex)
    mode = RelaxationMode(mu, gamma, n, float(lam), w)
    grid = np.linspace(0.0, 1.0, 2001)
    vals = mode.shape(grid)
    scale = np.max(np.abs(vals))
    tip = vals[-1]
    sign = 1.0 if tip >= 0 else -1.0
    return RelaxationMode(mu, gamma, n, float(lam), w * (sign / scale))


def relaxation_time(L, mu0, gamma):
    r"""Fundamental relaxation time ``tau_1(L) = (L/lambda_1(mu0 L^2))^4`` and its exponent.

    ``L`` is the length in units of the reference length ``L0`` (so ``mu = mu0 L^2``);
    ``tau_1`` is in units of ``zeta_perp L0^4/E``.  Returns ``(tau1, zeta)`` where
    ``zeta = d ln tau_1 / d ln L = 4 - 8 d ln lambda_1 / d ln mu`` goes from 4 (short
    bundles) to 2 (``gamma < 1``) or 3 (``gamma = 1``) for long bundles.  Broadcasts over
    ``L``.

    Examples
    --------
    >>> from counterbend.linear import relaxation_time
    >>> [round(relaxation_time(30.0, 100, g)[1], 1) for g in (0.0, 1.0)]   # the L^2-L^3 law
    [2.0, 3.0]
    """
    L = check_range(L, "L (length / reference length)", low=0.0, low_open=True)
    mu0 = float(check_mu(mu0)); gamma = float(check_gamma(gamma))
    flat = L.ravel()
    tau = np.empty(flat.shape); zeta = np.empty(flat.shape)
    for i, Li in enumerate(flat):
        mu = mu0 * Li * Li
        lam = relaxation_eigenvalues(mu, gamma, 1)[0]
        tau[i] = (Li / lam) ** 4
        if mu == 0.0:
            zeta[i] = 4.0
            continue
        h = 1e-4
        lp = relaxation_eigenvalues(mu * np.exp(h), gamma, 1)[0]
        lm = relaxation_eigenvalues(mu * np.exp(-h), gamma, 1)[0]
        zeta[i] = 4.0 - 8.0 * (np.log(lp) - np.log(lm)) / (2 * h)
    if L.ndim == 0:
        return float(tau[0]), float(zeta[0])
    return tau.reshape(L.shape), zeta.reshape(L.shape)
