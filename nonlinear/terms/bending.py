"""Bending of the bundle, with the half-segment base spring, on segments of lengths h_i.

Segment i (i = 1..N) has length h_i and its angle theta_i lives at its midpoint
c_i = h_1 + ... + h_{i-1} + h_i/2. Joint j sits between segments j and j+1, a
distance d_j = (h_j + h_{j+1})/2 = c_{j+1} - c_j from midpoint to midpoint, and
the base tangent theta_b = theta(0) is a distance d_0 = h_1/2 from c_1:

    U_b = 1/2 sum_{j=1}^{N-1} (theta_{j+1} - theta_j)^2 / d_j
          + 1/2 (theta_1 - theta_b)^2 / d_0

(uniform grid: d_j = h, d_0 = h/2). The second term imposes theta(0) = theta_b to
second order; no term beyond the free tip (zero moment at s = 1). Joint moments
M_0 = (theta_1 - theta_b)/d_0, M_j = (theta_{j+1} - theta_j)/d_j, M_N = 0, and

    dU_b/dtheta_i = M_{i-1} - M_i.

On a grid that is a smooth image s = g(sigma) of a uniform one (h_{j+1} - h_j =
O(h^2)) M_j is theta_s at s_j to O(h^2) and the scheme stays second order.

Hessian (constant, tridiagonal): diag 1/d_{i-1} + 1/d_i (1/d_N = 0), off-diagonal
-1/d_i. Base coupling: c = -(1/d_0) e_1, H_bb = 1/d_0.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .._jit import njit as kernel
from ._core import BaseState, HessianStructure, Term, TermKernels

__all__ = ["Bending", "bending_energy", "bending_gradient", "bending_term_gradient",
           "joint_spacings"]


@kernel
def joint_spacings(h: np.ndarray) -> np.ndarray:
    """d_0 = h_1/2, d_j = (h_j + h_{j+1})/2 (j = 1..N-1): (N,)."""
    n = h.shape[0]
    d = np.empty(n)
    d[0] = 0.5 * h[0]
    for j in range(1, n):
        d[j] = 0.5 * (h[j - 1] + h[j])
    return d


@kernel
def bending_energy(theta: np.ndarray, theta_b: float, h: np.ndarray) -> float:
    """U_b (module docstring)."""
    u = 0.5 * (theta[0] - theta_b) ** 2 / (0.5 * h[0])
    for i in range(theta.shape[0] - 1):
        d = theta[i + 1] - theta[i]
        u += 0.5 * d * d / (0.5 * (h[i] + h[i + 1]))
    return u


@kernel
def bending_gradient(theta: np.ndarray, theta_b: float, h: np.ndarray) -> np.ndarray:
    """dU_b/dtheta (module docstring)."""
    n = theta.shape[0]
    g = np.zeros(n)
    g[0] = (theta[0] - theta_b) / (0.5 * h[0])
    for i in range(n - 1):
        m = (theta[i + 1] - theta[i]) / (0.5 * (h[i] + h[i + 1]))
        g[i] -= m
        g[i + 1] += m
    return g


@kernel(inline="always")   # a thin adapter: inlined into the term table
def bending_term_gradient(t: float, y: np.ndarray, b: np.ndarray, h: np.ndarray, q: np.ndarray,
                          out: np.ndarray) -> None:
    """The term kernel (:class:`~._core.TermKernels`): out += dU_b/dtheta."""
    out[:h.shape[0]] += bending_gradient(y[:h.shape[0]], b[0], h)


class Bending(Term):
    """Elastic bending of the filaments (bending stiffness E = 1)."""

    kernels = TermKernels(gradient=bending_term_gradient)
    internal = True

    def __init__(self, N: int, lengths: Optional[np.ndarray] = None):
        super().__init__(N, lengths)
        inv = 1.0 / joint_spacings(self.h)          # 1/d_0 .. 1/d_{N-1}
        diag = inv.copy()
        diag[:-1] += inv[1:]
        self._hessian = HessianStructure(diag, -inv[1:], ())

    def energies(self, theta: np.ndarray, base: BaseState) -> dict:
        return {"bending": float(bending_energy(theta[:self.N], base.theta_b, self.h))}

    def constant_hessian(self, coordinate: bool = False) -> HessianStructure:
        return self._hessian

    def base_coupling(self, coordinate: bool = False) -> Optional[tuple]:
        c = np.zeros(self.N)
        c[0] = -1.0 / (0.5 * self.h[0])
        return c, 1.0 / (0.5 * self.h[0])
