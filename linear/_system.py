r"""The boundary-value system shared by actuation and relaxation.

A solution with ``theta(0) = A`` is written ``theta = A phi_0 + sum_{j=1}^3 c_j psi_j``
with ``psi_j = f_j - f_j(0) phi_0`` (so ``psi_j(0) = 0``).  The three remaining
conditions are (dimensionless, ``F(s) = mu [(theta - theta(0)) - gamma I]``,
``I = int_0^1 (theta - theta(0)) ds``):

* pinned base  ``-theta'''(0) + mu theta'(0) = 0``   (``y_t(0) = 0``),
* torque-free tip ``theta'(1) = 0``,
* force-free tip  ``-theta''(1) + F(1) = 0``  (non-local through ``gamma``).

They give ``M c = -A b0`` (actuation, ``q = i Sp^4``) and ``det M(lambda) = 0``
(relaxation, ``A = 0``, ``q = lambda^4``).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from . import _basis

__all__ = ["combine", "condition_rows", "reduced_system", "weights_from_coefficients"]


def _real_or_complex(x: ArrayLike) -> np.ndarray:
    x = np.asarray(x)
    return x.astype(complex if np.iscomplexobj(x) else float)


def condition_rows(E: _basis.Ends, mu: ArrayLike, gamma: ArrayLike) -> np.ndarray:
    """The three boundary rows for each of the four basis functions, shape ``(P, 3, 4)``.

    For exponential-type slots the tip force uses ``-f'' + mu fhat = (mu - rho) f - mu f(0)``,
    which avoids subtracting ``rho ~ mu`` from ``mu`` when the boundary layer is thin.
    ``mu`` and ``gamma`` may be complex (effective values of visco-elastic or active links).
    """
    mu = _real_or_complex(mu)[:, None]
    gamma = _real_or_complex(gamma)[:, None]
    direct = -E.curv1 + mu * E.hat1
    with np.errstate(invalid="ignore"):
        identity = E.rho_other * (E.hat1 + E.f0) - mu * E.f0
    tip_elastic = np.where(np.isnan(E.rho_other), direct, identity)
    tip_force = tip_elastic - mu * gamma * E.Fhat1
    return np.stack([E.base_row, E.slope1, tip_force], axis=1)


def reduced_system(rows: np.ndarray, f0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Columns for ``psi_j = f_j - f_j(0) phi_0``: returns ``M (P,3,3)`` and ``b0 (P,3)``."""
    b0 = rows[:, :, 0]
    M = rows[:, :, 1:] - f0[:, None, 1:] * b0[:, :, None]
    return M, b0


def weights_from_coefficients(c: np.ndarray, f0: np.ndarray) -> np.ndarray:
    """Weights ``w`` (P,4) with ``theta - theta(0) = A sum_k w_k fhat_k`` for unit A."""
    w = np.empty((c.shape[0], 4), complex)
    w[:, 0] = 1.0 - np.sum(c * f0[:, 1:], axis=1)
    w[:, 1:] = c
    return w


def combine(w: np.ndarray, field: np.ndarray) -> np.ndarray:
    """``sum_k w_k field_k(s)`` for a basis field of shape (P, 4, ns) → (P, ns)."""
    return np.einsum("pk,pks->ps", w, field)
