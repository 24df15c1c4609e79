"""Cross-link sliding with the basal spring, on segments of lengths h_i.

Sliding per segment, in units of the filament spacing a, relative to the base
tangent theta_b (phi_i = theta_i - theta_b), with I = sum_i h_i phi_i (the
midpoint rule for int_0^1 (theta - theta_b) ds; uniform grid: I = mean(phi)):

    Delta0/a = -gamma I,       Delta_i/a = Delta0/a + phi_i

(the basal sliding Delta0 is slaved: it minimises the energy). Energies

    U_s = (mu / 2) sum_i h_i (Delta_i/a)^2                (cross-links)
    U_0 = (mu / 2) gamma (1 - gamma) I^2                   (basal spring)

so (sum_i h_i = 1) U_s + U_0 = (mu / 2) [sum_i h_i phi_i^2 - gamma I^2] and

    d(U_s + U_0)/dtheta_i = mu h_i Delta_i/a.

Hessian (constant): mu diag(h) - mu gamma h h^T (rank one, from the slaved Delta0).
Base coupling: c_i = -mu (1 - gamma) h_i, H_bb = mu (1 - gamma),
dU/dtheta_b = -mu (1 - gamma) I.
"""
from __future__ import annotations

import numpy as np

from .._jit import njit as kernel
from ._core import BaseState, HessianStructure, Term, TermKernels

__all__ = ["Sliding", "add_sliding_gradient", "sliding_displacement", "sliding_energy",
           "sliding_gradient", "sliding_integral", "sliding_term_gradient"]


@kernel
def sliding_integral(theta, theta_b, h):
    """I = sum_i h_i (theta_i - theta_b)."""
    s = 0.0
    for i in range(theta.shape[0]):
        s += h[i] * (theta[i] - theta_b)
    return s


@kernel
def sliding_displacement(theta, theta_b, h, gamma):
    """(Delta_i/a (N,), Delta0/a)."""
    n = theta.shape[0]
    d0 = -gamma * sliding_integral(theta, theta_b, h)
    d = np.empty(n)
    for i in range(n):
        d[i] = d0 + theta[i] - theta_b
    return d, d0


@kernel
def sliding_energy(theta, theta_b, h, mu, gamma):
    """(U_s, U_0)."""
    d, _ = sliding_displacement(theta, theta_b, h, gamma)
    us = 0.0
    for i in range(d.shape[0]):
        us += h[i] * d[i] * d[i]
    us *= 0.5 * mu
    big_i = sliding_integral(theta, theta_b, h)
    return us, 0.5 * mu * gamma * (1.0 - gamma) * big_i * big_i


@kernel
def sliding_gradient(theta, theta_b, h, mu, gamma):
    """mu h_i Delta_i/a."""
    d, _ = sliding_displacement(theta, theta_b, h, gamma)
    return mu * h * d


@kernel
def add_sliding_gradient(theta, theta_b, h, mu, gamma, out):
    """out += mu h_i Delta_i/a (in place)."""
    d, _ = sliding_displacement(theta, theta_b, h, gamma)
    for i in range(d.shape[0]):
        out[i] += mu * h[i] * d[i]


@kernel(inline="always")   # a thin adapter: inlined into the term table
def sliding_term_gradient(t, y, b, h, q, out):
    """The term kernel (:class:`~._core.TermKernels`), q = (mu, gamma): out += mu h_i
    Delta_i/a."""
    add_sliding_gradient(y[:h.shape[0]], b[0], h, q[0], q[1], out)


class Sliding(Term):
    """Elastic cross-links (sliding resistance mu) and the basal spring (compliance gamma)."""

    kernels = TermKernels(gradient=sliding_term_gradient)
    internal = True

    @property
    def is_zero(self) -> bool:
        return self.mu == 0.0

    def __init__(self, N: int, mu: float, gamma: float, lengths=None):
        super().__init__(N, lengths)
        self.mu, self.gamma = float(mu), float(gamma)
        low = ()
        if self.mu != 0.0 and self.gamma != 0.0:
            low = ((self.h.copy(), -self.mu * self.gamma),)
        self._hessian = HessianStructure(self.mu * self.h, np.zeros(self.N - 1), low)

    def displacement(self, theta, theta_b):
        """(Delta_i/a, Delta0/a)."""
        return sliding_displacement(theta, theta_b, self.h, self.gamma)

    def packed(self):
        return (self.mu, self.gamma)

    def energies(self, theta, base: BaseState) -> dict:
        if self.mu == 0.0:
            return {"sliding": 0.0, "basal": 0.0}
        us, u0 = sliding_energy(theta[:self.N], base.theta_b, self.h, self.mu, self.gamma)
        return {"sliding": float(us), "basal": float(u0)}

    def constant_hessian(self) -> HessianStructure:
        return self._hessian

    def base_coupling(self):
        if self.mu * (1.0 - self.gamma) == 0.0:
            return None
        return -self.mu * (1.0 - self.gamma) * self.h, self.mu * (1.0 - self.gamma)
