r"""The passive bundle problem with an effective cross-link stiffness and basal coordinate.

Visco-elastic (Kelvin–Voigt) and active (dynein) cross-links both give, for a mode
``e^{lambda t}``, a shear force ``F = mu_eff(lambda) Delta^`` that is linear in the sliding
``Delta^ = Delta/a``, while the basal spring stays elastic with the stiffness it had:
``kappa^ Delta^0 = -int_0^1 F ds`` with ``kappa^ = (1 - gamma) mu / gamma`` (dimensionless
``kappa_e a^2 L / E``).  The mode ``theta(s)`` then solves the passive problem of
``linear/_system.py`` with ``mu -> mu_eff`` in the equation and in every condition,

.. math:: \lambda\theta = -\theta'''' + \mu_{eff}\theta'',\qquad
          \theta(0) = 0,\ -\theta'''(0) + \mu_{eff}\theta'(0) = 0,\ \theta'(1) = 0,\
          -\theta''(1) + \mu_{eff}(\theta(1) + \hat\Delta_0) = 0,

and the basal balance ``D Delta^0 + gamma mu_eff I = 0``, ``D = gamma mu_eff + (1 - gamma) mu``,
``I = int_0^1 theta``: ``Delta^0 = -gamma_eff I`` with ``gamma_eff = gamma mu_eff / D``.

Eliminating ``Delta^0`` divides by ``D``, which vanishes at ``lambda`` where the basal
coordinate and the links' effective stiffness balance.  The tip-force row is therefore
multiplied by ``D``: ``D (-theta''(1) + mu_eff theta(1)) - gamma mu_eff^2 I = 0``.  The
resulting 3 x 3 determinant is exactly the 4 x 4 determinant of the system with ``Delta^0``
kept as an unknown (expand along its column), so it has no pole and no spurious zero;
``gamma = 0`` (``Delta^0 = 0``) uses ``D = 1``.  With no basal spring at all (``gamma = 1``,
or ``mu = 0`` with ``gamma > 0``: ``kappa^ = 0``) ``D = gamma mu_eff`` and the 4 x 4
determinant carries the factor ``mu_eff``: its zero is the uniform sliding mode
``theta = 0``, ``Delta^ = Delta^0``, ``F = 0``.  Callers that want the bending modes only
use ``gamma_eff = 1`` there (``no_spring``), and add the uniform mode themselves.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from . import _basis, _system

__all__ = ["basal_factor", "effective_gamma", "effective_matrix", "mode_weights", "no_spring"]


def no_spring(mu: float, gamma: float) -> bool:
    """True when nothing holds the basal sliding elastically: ``kappa^ = (1-gamma) mu/gamma = 0``."""
    return gamma > 0.0 and (gamma == 1.0 or mu == 0.0)


def basal_factor(mu: float, gamma: float, mu_eff: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``(D, G)``: the tip-force row is ``D * (elastic part) - G * I``.

    ``gamma = 0``: ``(1, 0)``; no basal spring: ``(1, mu_eff)`` (``gamma_eff = 1``, the
    uniform mode's factor ``mu_eff`` divided out); otherwise
    ``(gamma mu_eff + (1 - gamma) mu, gamma mu_eff^2)``.
    """
    mu_eff = np.asarray(mu_eff)
    if gamma == 0.0:
        return np.ones_like(mu_eff), np.zeros_like(mu_eff)
    if no_spring(mu, gamma):
        return np.ones_like(mu_eff), mu_eff
    return gamma * mu_eff + (1.0 - gamma) * mu, gamma * mu_eff * mu_eff


def effective_gamma(mu: float, gamma: float, mu_eff: ArrayLike) -> np.ndarray:
    """``gamma_eff = gamma mu_eff / (gamma mu_eff + (1 - gamma) mu)`` (1 without a spring,
    0 at ``gamma = 0``); infinite where the denominator vanishes."""
    mu_eff = np.asarray(mu_eff)
    if gamma == 0.0:
        return np.zeros_like(mu_eff)
    if no_spring(mu, gamma):
        return np.ones_like(mu_eff)
    with np.errstate(divide="ignore", invalid="ignore"):
        return gamma * mu_eff / (gamma * mu_eff + (1.0 - gamma) * mu)


def effective_matrix(mu: float, gamma: float, mu_eff: ArrayLike, q: ArrayLike, rho_a: ArrayLike, rho_b: ArrayLike, kind: ArrayLike) -> tuple[np.ndarray, _basis.Ends]:
    """The 3 x 3 systems ``M (P,3,3)`` for ``psi_j = f_j - f_j(0) phi_0`` and the ends.

    ``mu_eff`` and ``q = -lambda`` are 1-D (real or complex), ``rho_a, rho_b`` the roots of
    ``rho^2 - mu_eff rho - q = 0`` in the caller's order and ``kind`` the basis kinds
    (``_basis.evaluate_pairs``).  The tip row is scaled by the basal factor (module doc).
    """
    mu_eff = np.atleast_1d(mu_eff)
    E = _basis.ends_pairs(mu_eff, q, rho_a, rho_b, kind)
    rows = _system.condition_rows(E, mu_eff, np.zeros(mu_eff.shape))
    D, G = basal_factor(mu, gamma, mu_eff)
    rows[:, 2] = D[:, None] * rows[:, 2] - G[:, None] * E.Fhat1
    M, _ = _system.reduced_system(rows, E.f0)
    return M, E


def mode_weights(M: np.ndarray, E: _basis.Ends) -> np.ndarray:
    """Weights on the increments ``fhat_k`` of the null vector of one 3 x 3 system ``M``.

    ``theta = sum_k w_k fhat_k`` with ``theta(0) = 0``; the scale is arbitrary.
    """
    scale = np.max(np.abs(M), axis=1, keepdims=True)
    _, _, vh = np.linalg.svd(M / np.where(scale > 0, scale, 1.0))
    c = np.conj(vh[-1])
    f0 = E.f0[0]
    return np.concatenate([[-np.dot(c, f0[1:])], c]).astype(complex)
