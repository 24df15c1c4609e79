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

**Viscoelastic (Kelvin-Voigt) cross-links**, ``friction`` = xi > 0 (physics.md, round 3:
F = mu Delta^ + xi dDelta^/dt, the basal spring elastic; xi in the scene's time unit).
The friction acts on every sliding rate, the basal one included, so Delta0/a is a
coordinate of the state, no longer slaved:

    U = U_b + (mu/2) sum_i h_i Delta_i^2 + (mu (1 - gamma) / (2 gamma)) Delta0^2,
    Delta_i = Delta0 + theta_i - theta_b,
    D = (xi/2) sum_i h_i (dDelta_i/dt)^2        (the dissipation),

(gamma = 0 pins Delta0 = 0: no coordinate, the slaved form above with gamma = 0;
gamma = 1: no spring). Virtual work with the dissipation adds xi [[diag(h), h], [h^T,
sum h]] to the resistance over (theta, Delta0) (a prescribed theta_b(t) gives the known
forcing xi h theta_b'; a free head's phi enters Delta_i with -1). The gradient, the
coordinate's Hessian and its couplings:

    dU/dtheta_i = mu h_i Delta_i,    dU/dDelta0 = mu sum_i h_i Delta_i + mu (1-gamma)/gamma Delta0,
    d2U/dtheta^2 = mu diag(h)  (no low-rank part),  d2U/dtheta_i dDelta0 = mu h_i,
    d2U/dDelta0^2 = mu sum h + mu (1-gamma)/gamma,  d2U/dDelta0 dtheta_b = -mu sum h,
    base coupling c_i = -mu h_i, H_bb = mu sum h.

xi = 0 is exactly the elastic term above (same kernels, same packing).
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .._jit import njit as kernel
from ._core import BaseState, HessianStructure, Term, TermKernels

__all__ = ["Sliding", "add_sliding_coordinate_gradient", "add_sliding_gradient",
           "sliding_displacement", "sliding_energy", "sliding_gradient", "sliding_integral",
           "sliding_term_friction", "sliding_term_gradient"]


@kernel
def sliding_integral(theta: np.ndarray, theta_b: float, h: np.ndarray) -> float:
    """I = sum_i h_i (theta_i - theta_b)."""
    s = 0.0
    for i in range(theta.shape[0]):
        s += h[i] * (theta[i] - theta_b)
    return s


@kernel
def sliding_displacement(theta: np.ndarray, theta_b: float, h: np.ndarray,
                         gamma: float) -> tuple[np.ndarray, float]:
    """(Delta_i/a (N,), Delta0/a)."""
    n = theta.shape[0]
    d0 = -gamma * sliding_integral(theta, theta_b, h)
    d = np.empty(n)
    for i in range(n):
        d[i] = d0 + theta[i] - theta_b
    return d, d0


@kernel
def sliding_energy(theta: np.ndarray, theta_b: float, h: np.ndarray, mu: float,
                   gamma: float) -> tuple[float, float]:
    """(U_s, U_0)."""
    d, _ = sliding_displacement(theta, theta_b, h, gamma)
    us = 0.0
    for i in range(d.shape[0]):
        us += h[i] * d[i] * d[i]
    us *= 0.5 * mu
    big_i = sliding_integral(theta, theta_b, h)
    return us, 0.5 * mu * gamma * (1.0 - gamma) * big_i * big_i


@kernel
def sliding_gradient(theta: np.ndarray, theta_b: float, h: np.ndarray, mu: float,
                     gamma: float) -> np.ndarray:
    """mu h_i Delta_i/a."""
    d, _ = sliding_displacement(theta, theta_b, h, gamma)
    return mu * h * d


@kernel
def add_sliding_gradient(theta: np.ndarray, theta_b: float, h: np.ndarray, mu: float, gamma: float,
                         out: np.ndarray) -> None:
    """out += mu h_i Delta_i/a (in place)."""
    d, _ = sliding_displacement(theta, theta_b, h, gamma)
    for i in range(d.shape[0]):
        out[i] += mu * h[i] * d[i]


@kernel
def add_sliding_coordinate_gradient(theta: np.ndarray, theta_b: float, delta0: float,
                                    h: np.ndarray, mu: float, gamma: float, out: np.ndarray,
                                    i0: int) -> None:
    """out += dU/dtheta_i = mu h_i Delta_i, out[i0] += dU/dDelta0 (Delta0 a coordinate)."""
    s = 0.0
    for i in range(theta.shape[0]):
        f = mu * h[i] * (delta0 + theta[i] - theta_b)
        out[i] += f
        s += f
    out[i0] += s + mu * (1.0 - gamma) / gamma * delta0


@kernel(inline="always")   # a thin adapter: inlined into the term table
def sliding_term_gradient(t: float, y: np.ndarray, b: np.ndarray, h: np.ndarray, q: np.ndarray,
                          out: np.ndarray) -> None:
    """The term kernel (:class:`~._core.TermKernels`), q = (mu, gamma, xi): out += mu h_i
    Delta_i/a (and dU/dDelta0 when Delta0 is a coordinate, b[6] its index)."""
    if b[6] < 0.0:
        add_sliding_gradient(y[:h.shape[0]], b[0], h, q[0], q[1], out)
    else:
        add_sliding_coordinate_gradient(y[:h.shape[0]], b[0], b[5], h, q[0], q[1], out,
                                        int(b[6]))


@kernel(inline="always")
def sliding_term_friction(t: float, y: np.ndarray, b: np.ndarray, h: np.ndarray, q: np.ndarray,
                          out: np.ndarray) -> None:
    """The friction kernel: out[i] += xi (the cross-links' viscosity, uniform)."""
    for i in range(out.shape[0]):
        out[i] += q[2]


class Sliding(Term):
    """Cross-links (sliding resistance mu; with ``friction`` xi > 0 viscoelastic,
    Kelvin-Voigt) and the basal spring (compliance gamma), module docstring."""

    kernels = TermKernels(gradient=sliding_term_gradient, friction=sliding_term_friction)
    internal = True

    @property
    def is_zero(self) -> bool:
        """No cross-links and no cross-link friction (mu = 0, xi = 0)."""
        return self.mu == 0.0 and self.friction == 0.0

    @property
    def frictional(self) -> bool:
        """The cross-links are viscoelastic (xi > 0)."""
        return self.friction > 0.0

    @property
    def pins_basal_sliding(self) -> bool:
        """A rigid basal spring (gamma = 0) holds Delta0 at 0."""
        return self.gamma == 0.0

    def __init__(self, N: int, mu: float, gamma: float, lengths: Optional[np.ndarray] = None,
                 friction: float = 0.0):
        super().__init__(N, lengths)
        self.mu, self.gamma = float(mu), float(gamma)
        #: xi: the cross-links' viscosity (Kelvin-Voigt), in the scene's time unit
        self.friction = float(friction)
        if not (self.friction >= 0.0 and np.isfinite(self.friction)):
            raise ValueError(f"sliding_friction must be in [0, inf), got {friction!r}")
        low: tuple[tuple[np.ndarray, float], ...] = ()
        if self.mu != 0.0 and self.gamma != 0.0:
            low = ((self.h.copy(), -self.mu * self.gamma),)
        self._hessian = HessianStructure(self.mu * self.h, np.zeros(self.N - 1), low)

    def displacement(self, theta: np.ndarray, theta_b: float,
                     delta0: Optional[float] = None) -> tuple[np.ndarray, float]:
        """(Delta_i/a, Delta0/a): slaved, or of the coordinate ``delta0``."""
        if delta0 is None:
            return sliding_displacement(theta, theta_b, self.h, self.gamma)
        return float(delta0) + np.asarray(theta, float)[:self.N] - theta_b, float(delta0)

    def packed(self) -> tuple[float, ...]:
        return (self.mu, self.gamma, self.friction)

    def energies(self, theta: np.ndarray, base: BaseState) -> dict:
        if self.mu == 0.0:
            return {"sliding": 0.0, "basal": 0.0}
        if base.sliding is None:
            us, u0 = sliding_energy(theta[:self.N], base.theta_b, self.h, self.mu, self.gamma)
            return {"sliding": float(us), "basal": float(u0)}
        d, d0 = self.displacement(theta, base.theta_b, base.sliding)
        return {"sliding": 0.5 * self.mu * float((self.h * d) @ d),
                "basal": 0.5 * self.mu * (1.0 - self.gamma) / self.gamma * d0 * d0}

    def constant_hessian(self, coordinate: bool = False) -> HessianStructure:
        if coordinate:
            return HessianStructure(self.mu * self.h, np.zeros(self.N - 1), ())
        return self._hessian

    def base_coupling(self, coordinate: bool = False) -> Optional[tuple]:
        if coordinate:
            return -self.mu * self.h, self.mu * float(self.h.sum())
        if self.mu * (1.0 - self.gamma) == 0.0:
            return None
        return -self.mu * (1.0 - self.gamma) * self.h, self.mu * (1.0 - self.gamma)

    def sliding_coupling(self) -> Optional[tuple]:
        if self.gamma == 0.0:
            return None
        hs = float(self.h.sum())
        return (self.mu * self.h, self.mu * hs + self.mu * (1.0 - self.gamma) / self.gamma,
                -self.mu * hs)
