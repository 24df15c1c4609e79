"""External loads: a lab-fixed point force on a material point.

A constant force F = (Fx, Fy) (units E/L^2) acts at arclength s_p in (0, 1].
On segments of lengths h_j (joints s_j = h_1 + ... + h_j) the load point
r_p = r_0 + sum_{j<k} h_j t_j + l t_k lies on segment k (0-based, the one
containing s_p) at lever l = s_p - s_k in [0, h_k]. Potential and generalised
force (virtual work, delta r_0 = 0)::

    V = -F . r_p,     Q_i = F . dr_p/dtheta_i = c_i F . n_i,
    c_i = h_i (i < k), l (i = k), 0 (i > k)

so gradient = -Q. Hessian (state-dependent, diagonal, no low-rank part):
d^2 V / dtheta_i^2 = c_i F . t_i. The load does not see the base angle.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .._jit import njit as kernel
from ._core import BaseState, Term, TermKernels

__all__ = ["PointLoad", "load_point", "load_segment", "point_load", "point_load_stiffness",
           "point_load_term_gradient", "point_load_term_stiffness"]


@kernel
def load_segment(h: np.ndarray, s_p: float) -> tuple[int, float]:
    """(k, l): 0-based segment k containing arclength s_p in (0, 1] (the first
    with s_p <= s_{k+1}) and the lever l = s_p - s_k in [0, h_k] along it."""
    n = h.shape[0]
    start = 0.0
    k = 0
    while k < n - 1 and s_p > start + h[k]:
        start += h[k]
        k += 1
    lever = min(max(s_p - start, 0.0), h[k])
    return k, lever


@kernel
def load_point(theta: np.ndarray, h: np.ndarray, s_p: float) -> tuple[float, float]:
    """r_p - r_0 = sum_{j<k} h_j t_j + l t_k (point at arclength s_p)."""
    k, lever = load_segment(h, s_p)
    x = 0.0
    y = 0.0
    for j in range(k):
        x += h[j] * np.cos(theta[j])
        y += h[j] * np.sin(theta[j])
    x += lever * np.cos(theta[k])
    y += lever * np.sin(theta[k])
    return x, y


@kernel
def point_load(theta: np.ndarray, h: np.ndarray, s_p: float, force: np.ndarray) -> np.ndarray:
    """Q_i = c_i F . n_i (module docstring)."""
    n = theta.shape[0]
    k, lever = load_segment(h, s_p)
    q = np.zeros(n)
    for j in range(k + 1):
        c = h[j] if j < k else lever
        q[j] = c * (-force[0] * np.sin(theta[j]) + force[1] * np.cos(theta[j]))
    return q


@kernel
def point_load_stiffness(theta: np.ndarray, h: np.ndarray, s_p: float,
                         force: np.ndarray) -> np.ndarray:
    """d^2(-F.r_p)/dtheta_i^2 = c_i F . t_i (diagonal)."""
    n = theta.shape[0]
    k, lever = load_segment(h, s_p)
    d = np.zeros(n)
    for j in range(k + 1):
        c = h[j] if j < k else lever
        d[j] = c * (force[0] * np.cos(theta[j]) + force[1] * np.sin(theta[j]))
    return d


@kernel(inline="always")   # a thin adapter: inlined into the term table
def point_load_term_gradient(t: float, y: np.ndarray, b: np.ndarray, h: np.ndarray, q: np.ndarray,
                             out: np.ndarray) -> None:
    """The term kernel, q = (Fx, Fy, s_p): out -= Q."""
    out[:h.shape[0]] -= point_load(y[:h.shape[0]], h, q[2], q[:2])


@kernel(inline="always")   # a thin adapter: inlined into the term table
def point_load_term_stiffness(t: float, y: np.ndarray, b: np.ndarray, h: np.ndarray, q: np.ndarray,
                              out: np.ndarray) -> None:
    """The term's diagonal stiffness kernel: out += c_i F . t_i."""
    out += point_load_stiffness(y[:h.shape[0]], h, q[2], q[:2])


class PointLoad(Term):
    """A lab-fixed point force ``force`` = (Fx, Fy) at arclength ``position`` in (0, 1]."""

    kernels = TermKernels(gradient=point_load_term_gradient,
                          stiffness=point_load_term_stiffness)

    def __init__(self, N: int, force: tuple[float, float] = (0.0, 0.0), position: float = 1.0,
                 lengths: Optional[np.ndarray] = None):
        super().__init__(N, lengths)
        fx, fy = (float(v) for v in force)
        if not (np.isfinite(fx) and np.isfinite(fy)):
            raise ValueError(f"point_force must be finite, got {force!r}")
        sp = float(position)
        if not (0.0 < sp <= 1.0):
            raise ValueError(f"force_position must be in (0, 1], got {position!r}")
        self.force = np.array([fx, fy])
        self.position = sp

    @property
    def is_zero(self) -> bool:
        """No force (F = 0)."""
        return not np.any(self.force)

    def packed(self) -> tuple[float, ...]:
        return (self.force[0], self.force[1], self.position)

    def point(self, theta: np.ndarray, base: BaseState) -> np.ndarray:
        """Position r_p of the loaded material point, (2,)."""
        x, y = load_point(np.asarray(theta, float)[:self.N], self.h, self.position)
        return np.array([x, y]) + base.position

    def segment(self) -> tuple[int, float]:
        """(k, l) of :func:`load_segment`."""
        return load_segment(self.h, self.position)

    def energies(self, theta: np.ndarray, base: BaseState) -> dict:
        if self.is_zero:
            return {"load": 0.0}
        r = self.point(theta, base)                # F . r_p written out: no BLAS
        return {"load": -float(self.force[0] * r[0] + self.force[1] * r[1])}
