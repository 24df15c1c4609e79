"""A uniform external body force: a lab-fixed force density f per unit length
(e.g. gravity less buoyancy of a sedimenting bundle), in units E/L^3.

The force on segment j (length h_j) is f h_j, its virtual work f h_j . delta r_j
with r_j the segment midpoint (exact for a uniform density on a straight segment), so

    V = -sum_j h_j f . r_j,     r_j = r_0 + sum_{k<j} h_k t_k + (h_j/2) t_j,

    dV/dtheta_i = -c_i f . n_i,     c_i = h_i (sum_{j>i} h_j + h_i/2)   (i = 1..N),

i.e. the moment of the weight carried beyond segment i (uniform: h^2 (N - i + 1/2)). Hessian (state-dependent,
diagonal, no low-rank part): d^2 V / dtheta_i^2 = c_i f . t_i. It does not see the
base angle. Its energy is stored as "load" (energy_load of the frames).
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .._jit import njit as kernel
from ._core import BaseState, Term, TermKernels

__all__ = ["BodyForce", "body_force_gradient", "body_force_levers", "body_force_stiffness",
           "body_force_term_gradient", "body_force_term_stiffness"]


@kernel
def body_force_levers(h: np.ndarray) -> np.ndarray:
    """c_i = h_i (sum_{j>i} h_j + h_i/2) (module docstring)."""
    n = h.shape[0]
    c = np.empty(n)
    beyond = 0.0
    for i in range(n - 1, -1, -1):
        c[i] = h[i] * (beyond + 0.5 * h[i])
        beyond += h[i]
    return c


@kernel
def body_force_gradient(theta: np.ndarray, h: np.ndarray, f: np.ndarray) -> np.ndarray:
    """dV/dtheta_i = -c_i f . n_i."""
    c = body_force_levers(h)
    n = theta.shape[0]
    g = np.empty(n)
    for i in range(n):
        g[i] = -c[i] * (-f[0] * np.sin(theta[i]) + f[1] * np.cos(theta[i]))
    return g


@kernel
def body_force_stiffness(theta: np.ndarray, h: np.ndarray, f: np.ndarray) -> np.ndarray:
    """d^2 V / dtheta_i^2 = c_i f . t_i (diagonal)."""
    c = body_force_levers(h)
    n = theta.shape[0]
    d = np.empty(n)
    for i in range(n):
        d[i] = c[i] * (f[0] * np.cos(theta[i]) + f[1] * np.sin(theta[i]))
    return d


@kernel(inline="always")   # a thin adapter: inlined into the term table
def body_force_term_gradient(t: float, y: np.ndarray, b: np.ndarray, h: np.ndarray, q: np.ndarray,
                             out: np.ndarray) -> None:
    """The term kernel, q = (fx, fy): out += dV/dtheta."""
    out[:h.shape[0]] += body_force_gradient(y[:h.shape[0]], h, q[:2])


@kernel(inline="always")   # a thin adapter: inlined into the term table
def body_force_term_stiffness(t: float, y: np.ndarray, b: np.ndarray, h: np.ndarray, q: np.ndarray,
                              out: np.ndarray) -> None:
    """The term's diagonal stiffness kernel: out += c_i f . t_i."""
    out += body_force_stiffness(y[:h.shape[0]], h, q[:2])


class BodyForce(Term):
    """Uniform lab-fixed force density ``density`` = (fx, fy) along the bundle."""

    kernels = TermKernels(gradient=body_force_term_gradient,
                          stiffness=body_force_term_stiffness)

    def __init__(self, N: int, density: tuple[float, float] = (0.0, -1.0),
                 lengths: Optional[np.ndarray] = None):
        super().__init__(N, lengths)
        self.density = np.array([float(v) for v in density])
        if self.density.shape != (2,) or not np.all(np.isfinite(self.density)):
            raise ValueError(f"density must be two finite numbers (fx, fy), got {density!r}")

    @property
    def is_zero(self) -> bool:
        """No force (density 0)."""
        return not np.any(self.density)

    def packed(self) -> tuple[float, ...]:
        return (self.density[0], self.density[1])

    def energies(self, theta: np.ndarray, base: BaseState) -> dict:
        theta = np.asarray(theta, float)[:self.N]
        seg = self.h[:, None] * np.stack([np.cos(theta), np.sin(theta)], axis=1)
        mid = np.cumsum(seg, axis=0) - 0.5 * seg + base.position
        return {"load": -float(np.sum(self.h * (mid @ self.density)))}
