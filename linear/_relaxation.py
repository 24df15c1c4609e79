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
from numpy.typing import ArrayLike

from . import _basis, _effective, _system
from .checks import (check_arclength, check_gamma, check_mu, check_positive_int, check_range,
                     check_scalar)

__all__ = ["XI_MAX", "RelaxationMode", "relaxation_eigenvalues", "relaxation_mode", "relaxation_rates",
           "relaxation_time"]

#: largest Kelvin–Voigt friction xi (units of zeta_perp L^2 in T = zeta_perp L^4/E): beyond,
#: the slowest rates ~ 1/xi of a bundle without sliding stiffness fall below 1e-12
XI_MAX = 1e12
_CANTILEVER_1 = 1.8751040687119611      # first Euler–Bernoulli cantilever eigenvalue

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
    roots: list[float] = []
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


def _check_friction(sliding_friction: float) -> float:
    return check_scalar(sliding_friction, "sliding_friction (Kelvin-Voigt xi)", low=0.0, high=XI_MAX)


# ---------------------------------------------------------------------------------------
# Kelvin–Voigt cross-links (linear/PHYSICS.md, section 11)
# ---------------------------------------------------------------------------------------
def _kv_branch(q1, mu, xi):
    r"""``sigma, mu_eff, q2^2`` of the Kelvin–Voigt mode with oscillatory wavenumber ``q1``.

    The roots of ``rho^2 - mu_eff rho + sigma = 0`` are ``-q1^2`` and ``q2^2``; with
    ``mu_eff = mu + xi sigma`` that makes ``sigma = -q1^2 (q1^2 + mu)/(1 + xi q1^2)`` (the
    bulk dispersion relation, monotone in ``q1``), ``mu_eff = (mu - xi q1^4)/(1 + xi q1^2)``
    and ``q2^2 = (mu + q1^2)/(1 + xi q1^2) > 0``.
    """
    x = np.asarray(q1, float) ** 2
    den = 1.0 + xi * x
    return -x * (x + mu) / den, (mu - xi * x * x) / den, (mu + x) / den


def _kv_q1_from_rate(rate, mu, xi):
    """The ``q1 > 0`` with ``-sigma(q1) = rate`` (inverse of :func:`_kv_branch`)."""
    p = mu - xi * rate                     # x^2 + p x - rate = 0
    root = np.sqrt(p * p + 4.0 * rate)
    x = 2.0 * rate / (p + root) if p >= 0 else (root - p) / 2.0
    return float(np.sqrt(x))


def _kv_layout(q1, mu, xi):
    """Basis layout along the ``q1`` scan: ``-q1^2`` always in the CS pair, ``q2^2`` in the E
    pair when ``q2 > 1``; Taylor when both wavenumbers are <= 1.5.  Every change of layout
    multiplies the determinant by a positive factor, so sign changes are roots."""
    sigma, mu_eff, q2sq = _kv_branch(q1, mu, xi)
    x = np.asarray(q1, float) ** 2
    kind = np.where(q2sq > 1.0, _basis.KIND_CS_E, _basis.KIND_CS_CS)
    kind = np.where((x <= _basis.TAYLOR_RADIUS ** 2) & (q2sq <= _basis.TAYLOR_RADIUS ** 2),
                    _basis.KIND_TAYLOR, kind)
    return sigma, mu_eff, -x, q2sq, kind


def _kv_matrix(q1, mu, gamma, xi):
    sigma, mu_eff, rho_a, rho_b, kind = _kv_layout(np.atleast_1d(q1), mu, xi)
    return _effective.effective_matrix(mu, gamma, mu_eff, -sigma, rho_a, rho_b, kind)


def _kv_determinant(q1, mu, gamma, xi):
    """Real determinant of the Kelvin–Voigt mode problem along the ``q1`` branch."""
    M, _ = _kv_matrix(q1, mu, gamma, xi)
    M = M / np.max(np.abs(M), axis=2, keepdims=True)
    return np.linalg.det(M).real


def _kv_q1_lower(mu, gamma, xi):
    r"""A lower bound of ``q1`` over all modes, from a lower bound of the decay rate.

    The Rayleigh quotient ``-sigma = (int theta'^2 + mu int Delta^2 + kappa Delta0^2) /
    (int y^2 + xi int Delta^2)`` with ``int theta'^2 >= lambda_EB^4 int y^2`` (cantilever,
    ``lambda_EB^4 = 12.36``) gives ``-sigma >= min(lambda_EB^4, mu/xi)``; at ``mu = 0`` (where
    that is 0) ``int Delta^2 <= (4/pi^2) int theta'^2`` (``Delta^ = theta`` or its zero-mean
    part) gives ``-sigma >= lambda_EB^4 / (1 + (4/pi^2) lambda_EB^4 xi)``.
    """
    eb = _CANTILEVER_1 ** 4
    bound = min(eb, mu / xi) if mu > 0 else eb / (1.0 + 4.0 / np.pi ** 2 * eb * xi)
    return _kv_q1_from_rate(0.98 * bound, mu, xi)


def _kv_q1_roots(mu, gamma, xi, n):
    """The ``n`` smallest ``q1`` of bending modes, bracketed on a fine scan of the sign."""
    from scipy.optimize import brentq     # here: the simulator's start-up never needs it
    lo = _kv_q1_lower(mu, gamma, xi)
    upper = lo + (n + 2) * np.pi
    while True:
        grid = np.linspace(lo, upper, int(200 * (upper - lo)) + 2)
        d = _kv_determinant(grid, mu, gamma, xi)
        idx = np.nonzero(np.sign(d[:-1]) * np.sign(d[1:]) < 0)[0]
        roots = [brentq(lambda x: float(_kv_determinant(x, mu, gamma, xi)[0]), grid[i], grid[i + 1],
                        xtol=1e-15, rtol=1e-15, maxiter=200) for i in idx]
        roots = sorted(roots + [grid[i] for i in np.nonzero(d == 0)[0]])
        if len(roots) >= n:
            return np.array(roots[:n])
        upper += n * np.pi


def _kv_spectrum(mu, gamma, xi, n, bending_only):
    """``(sigma_n, q1_n)`` of the ``n`` slowest modes; ``q1 = nan`` marks the uniform mode."""
    q1 = _kv_q1_roots(mu, gamma, xi, n)
    sigma = _kv_branch(q1, mu, xi)[0]
    if _effective.no_spring(mu, gamma) and not bending_only:
        # uniform sliding, theta = 0: mu Delta0 + xi dDelta0/dt = 0, invisible to the
        # bending determinant (it is the factor mu_eff of the 4 x 4 one)
        sigma = np.append(sigma, -mu / xi + 0.0)
        q1 = np.append(q1, np.nan)
        order = np.argsort(-sigma, kind="stable")
        sigma, q1 = sigma[order][:n], q1[order][:n]
    return sigma, q1


def relaxation_rates(mu: float, gamma: float, sliding_friction: float=0.0, n_modes: int = 3,
                     bending_only: bool = False) -> np.ndarray:
    r"""Rates ``sigma_1 > sigma_2 > ...`` (all ``<= 0``) of the clamped relaxation, ``theta ~ e^{sigma t}``.

    Time in units ``zeta_perp L^4/E``.  ``sliding_friction = xi`` makes the cross-links
    Kelvin–Voigt, ``F = mu Delta^ + xi dDelta^/dt`` (the basal spring stays elastic); then a
    mode is the passive one with ``mu_eff = mu + xi sigma`` and
    ``gamma_eff = gamma mu_eff/(gamma mu_eff + (1 - gamma) mu)``, a nonlinear eigenproblem
    in ``sigma`` solved along its oscillatory wavenumber ``q1``, on which ``sigma`` is
    monotone: the modes come out ordered from the slowest, and none is skipped (PHYSICS.md
    section 11).  ``xi = 0`` gives ``-relaxation_eigenvalues(mu, gamma, n_modes)**4``.

    With ``xi > 0`` the modes crowd from above towards ``sigma = -mu/xi`` (where
    ``mu_eff = 0``) when ``mu xi >> 1``; this is not an accumulation point: the spectrum is
    discrete and ``sigma_n ~ -(n pi)^2/xi`` beyond it.  Without a basal spring (``gamma = 1``,
    or ``mu = 0 < gamma``) the list includes the uniform sliding mode ``theta = 0``,
    ``sigma = -mu/xi``, unless ``bending_only``; ``relaxation_mode(...).bending`` tells which.

    Parameters
    ----------
    mu : float
        Sliding resistance, >= 0.
    gamma : float
        Basal compliance, in [0, 1].
    sliding_friction : float, default 0.0
        xi of Kelvin-Voigt cross-links, >= 0 (time unit zeta_perp L^4/E).
    n_modes : int, default 3
        How many rates, from the slowest.
    bending_only : bool, default False
        Leave out the uniform sliding mode (no basal spring).

    Returns
    -------
    ndarray
        ``(n_modes,)`` rates sigma_n <= 0, units E/(zeta_perp L^4), slowest first.

    Examples
    --------
    >>> from counterbend.linear import relaxation_rates
    >>> relaxation_rates(100, 0, n_modes=2).round(2)                   # -lambda_n^4
    array([ -310.13, -3192.17])
    >>> relaxation_rates(100, 0, sliding_friction=0.1, n_modes=2).round(2)   # slower: mu_eff < mu
    array([-243.54, -875.34])
    """
    mu = float(check_mu(mu)); gamma = float(check_gamma(gamma))
    xi = _check_friction(sliding_friction)
    n = check_positive_int(n_modes, "n_modes (number of modes)")
    if xi == 0.0:
        return -(_lambda4(_eigen_q1(mu, gamma, n), mu))
    return _kv_spectrum(mu, gamma, xi, n, bool(bending_only))[0]


def relaxation_eigenvalues(mu: float, gamma: float, n: int=3, sliding_friction: float=0.0) -> np.ndarray:
    """Eigenvalues ``lambda_1 < ... < lambda_n`` of the clamped relaxation (decay ``lambda^4``).

    ``mu = 0`` gives the Euler–Bernoulli cantilever, ``lambda_1 = 1.8751040687...``.
    Decay rates are ``lambda_n^4`` in units of ``E/(zeta_perp L^4)``.  With
    ``sliding_friction = xi > 0`` (Kelvin–Voigt cross-links) ``lambda_n = (-sigma_n)^(1/4)``
    of :func:`relaxation_rates`, the same modes in the same order.

    Parameters
    ----------
    mu : float
        Sliding resistance, >= 0.
    gamma : float
        Basal compliance, in [0, 1].
    n : int, default 3
        Number of modes.
    sliding_friction : float, default 0
        Kelvin–Voigt friction ``xi >= 0`` of the cross-links, in the relaxation time unit
        (0: elastic cross-links, the paper's model).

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
    xi = _check_friction(sliding_friction)
    if xi == 0.0:
        q1 = _eigen_q1(mu, gamma, n)
        return _lambda4(q1, mu) ** 0.25
    return (-_kv_spectrum(mu, gamma, xi, n, False)[0]) ** 0.25


@dataclass(frozen=True)
class RelaxationMode:
    """Mode ``S_n(s)`` of the clamped relaxation, normalised to ``max |S| = 1``, ``S(1) > 0``.

    Decays as ``e^{sigma t}``, ``sigma = rate = -eigenvalue^4``.  With Kelvin–Voigt
    cross-links (``sliding_friction > 0``) the shape is that of the passive problem at
    ``effective_mu = mu + xi sigma`` and ``effective_gamma``; the uniform sliding mode
    (``bending`` false, no basal spring) has ``S = 0`` and ``basal_sliding = 1``.
    """

    mu: float
    gamma: float
    n: int
    eigenvalue: float
    _w: np.ndarray = field(repr=False)     # weights on the increments fhat_k (S(0) = 0)
    sliding_friction: float = 0.0
    #: Kelvin–Voigt: (mu_eff, q, rho_a, rho_b, kind, sigma, Delta0) of the normalised mode
    _kv: tuple | None = field(default=None, repr=False)

    @property
    def decay_rate(self) -> float:
        """``lambda_n^4 = -sigma`` (units ``E/(zeta_perp L^4)``)."""
        if self._kv is not None:
            return -self._kv[5]
        return self.eigenvalue ** 4

    @property
    def rate(self) -> float:
        """``sigma_n = -decay_rate`` (``theta ~ e^{sigma t}``)."""
        return -self.decay_rate

    @property
    def effective_mu(self) -> float:
        """``mu_eff = mu + xi sigma``: the passive problem's stiffness for this mode."""
        return self.mu if self._kv is None else float(self._kv[0])

    @property
    def effective_gamma(self) -> float:
        """``gamma_eff = gamma mu_eff / (gamma mu_eff + (1 - gamma) mu)`` (inf where ``D = 0``)."""
        if self._kv is None:
            return self.gamma
        return float(_effective.effective_gamma(self.mu, self.gamma, self._kv[0]))

    @property
    def bending(self) -> bool:
        """False for the uniform sliding mode (``theta = 0``) of a bundle with no basal spring."""
        return bool(np.any(self._w != 0))

    @property
    def basal_sliding(self) -> float:
        """``Delta^0`` of the normalised mode (``-gamma_eff int_0^1 S``)."""
        if self._kv is not None:
            return float(self._kv[6])
        return -self.gamma * float(self._field(np.array([1.0]), "Fhat")[0])

    @property
    def wavenumbers(self) -> tuple[float, float]:
        """``(q1, q2)`` of the mode."""
        if self._kv is not None:
            return float(np.sqrt(-self._kv[2].real)), float(np.sqrt(self._kv[3].real))
        lam4 = self.decay_rate
        root = np.sqrt(self.mu ** 2 + 4 * lam4)
        return float(np.sqrt((root - self.mu) / 2)), float(np.sqrt((root + self.mu) / 2))

    def _field(self, s, name):
        s = check_arclength(s)
        if self._kv is None:
            B = _basis.evaluate([self.mu], [complex(self.decay_rate)], s.ravel(), _KIND)
        else:
            mu_eff, q, rho_a, rho_b, kind = self._kv[:5]
            B = _basis.evaluate_pairs([mu_eff], [q], [rho_a], [rho_b], s.ravel(), kind)
        return _system.combine(self._w[None], getattr(B, name))[0].real.reshape(s.shape)

    def shape(self, s: ArrayLike) -> np.ndarray:
        """``S_n(s)``."""
        return self._field(s, "hat")

    def curvature(self, s: ArrayLike) -> np.ndarray:
        """``S_n'(s)``."""
        return self._field(s, "d1")

    def derivative(self, s: ArrayLike, order: int) -> np.ndarray:
        """``d^k S_n/ds^k`` for ``order`` k in 0..3."""
        if order not in (0, 1, 2, 3):
            raise ValueError(f"order must be 0, 1, 2 or 3, got {order!r}")
        return self._field(s, ("hat", "d1", "d2", "d3")[order])

    def integral(self, s: ArrayLike) -> np.ndarray:
        """``int_0^s S_n``."""
        return self._field(s, "Fhat")

    def sliding(self, s: ArrayLike) -> np.ndarray:
        """Sliding ``Delta/a = S(s) + Delta^0`` of the mode (``Delta^0 = -gamma_eff int_0^1 S``)."""
        if self._kv is not None:
            return self.shape(s) + self._kv[6]
        return self.shape(s) - self.gamma * float(self._field(np.array([1.0]), "Fhat")[0])

    def theta(self, s: ArrayLike, t: ArrayLike, amplitude: ArrayLike=1.0) -> np.ndarray:
        """``amplitude * S_n(s) exp(sigma_n t)`` (``s``, ``t`` broadcast)."""
        s_b, t_b = np.broadcast_arrays(np.asarray(s, float), np.asarray(t, float))
        return amplitude * self.shape(s_b) * np.exp(-self.decay_rate * t_b)


def _normalised(mode: RelaxationMode) -> tuple[float, float]:
    """``(sign/scale)`` making ``max |S| = 1`` and ``S(1) > 0`` on a fine grid."""
    vals = mode.shape(np.linspace(0.0, 1.0, 2001))
    scale = np.max(np.abs(vals))
    return (1.0 if vals[-1] >= 0 else -1.0), scale


def _kv_mode(mu: float, gamma: float, xi: float, n: int) -> RelaxationMode:
    sigma, q1 = _kv_spectrum(mu, gamma, xi, n, False)
    sig, q = float(sigma[-1]), float(q1[-1])
    lam = (-sig) ** 0.25
    if np.isnan(q):                                      # uniform sliding: theta = 0
        zero = np.zeros(4, complex)
        return RelaxationMode(mu, gamma, n, lam, zero, xi,
                              (0.0, -sig, 0.0, -sig, _basis.KIND_TAYLOR, sig, 1.0))
    sig_a, mu_eff, rho_a, rho_b, kind = _kv_layout(np.array([q]), mu, xi)
    M, E = _effective.effective_matrix(mu, gamma, mu_eff, -sig_a, rho_a, rho_b, kind)
    w = _effective.mode_weights(M[0].real, E)
    spec = (float(mu_eff[0]), float(-sig_a[0]), complex(rho_a[0]), complex(rho_b[0]), int(kind[0]))
    trial = RelaxationMode(mu, gamma, n, lam, w, xi, spec + (sig, 0.0))
    sign, scale = _normalised(trial)
    w = w * (sign / scale)
    shape1 = float(np.sum(w * E.hat1[0]).real)
    curv1 = float(np.sum(w * E.curv1[0]).real)
    integral = float(np.sum(w * E.Fhat1[0]).real)
    me = spec[0]
    if gamma == 0.0:
        basal = 0.0
    elif _effective.no_spring(mu, gamma):
        basal = -integral
    else:
        # least squares of the tip force (mu_eff Delta0 = S''(1) - mu_eff S(1)) and the basal
        # balance (D Delta0 = -gamma mu_eff I): exact in both, well posed also where D = 0
        D = gamma * me + (1.0 - gamma) * mu
        r1, r2 = curv1 - me * shape1, -gamma * me * integral
        basal = (me * r1 + D * r2) / (me * me + D * D)
    return RelaxationMode(mu, gamma, n, lam, w, xi, spec + (sig, basal))


def relaxation_mode(mu: float, gamma: float, n: int=1, sliding_friction: float=0.0) -> RelaxationMode:
    """Mode ``n`` (1-based) of the clamped relaxation with its eigenvalue and sliding.

    ``sliding_friction = xi > 0``: Kelvin–Voigt cross-links (mode ``n`` of
    :func:`relaxation_rates`, which may be the uniform sliding mode without a basal spring).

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
    xi = _check_friction(sliding_friction)
    if xi > 0.0:
        return _kv_mode(mu, gamma, xi, n)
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


def relaxation_time(L: ArrayLike, mu0: float, gamma: float) -> tuple[float, float] | tuple[np.ndarray, np.ndarray]:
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
