r"""Active sliding: dynein motors drive the filaments past each other.

The motors add a sliding force density between the filaments, so the shear force per
length becomes ``f = k Delta - f_a``, with the travelling wave (units ``E/(a L^2)``, those
of the shear force; ``k`` = ``wavenumber`` per L, time in ``1/omega``)

    f_a(s, t) = A sin(k s - t)

(as :func:`counterbend.linear.swimming`; ``linear/PHYSICS.md`` section 10).  Positive
``f_a`` drives ``Delta > 0``.  It is a generalised force, linear in theta (no energy):
the virtual work of the motors is ``int f_a delta(Delta/a) ds``.  On the discrete chain
of segments of lengths h_i (midpoints s_i), with ``Delta_i/a = Delta0/a + theta_i -
theta_b`` constant over segment i, its segment integral is exact,

    F_i = int_{s_i - h_i/2}^{s_i + h_i/2} f_a ds = h_i A sin(k s_i - t) sinc(k h_i / 2),

and the basal sliding ``Delta0`` is slaved to the basal balance with the motors
included, ``Delta0/a = -gamma I + (gamma/mu) J``, ``I = sum_i h_i (theta_i - theta_b)``,
``J = sum_i F_i`` (the motors' net force, carried by the basal spring).  By the envelope
theorem the generalised force on theta_i is then

    Q_i = F_i - gamma h_i J,      gradient = -Q,      Hessian = 0,

and on the base angle ``dU/dtheta_b = -sum_i gradient_i = (1 - gamma) J`` (the motors'
moment on the base, the ``-(1 - gamma) J`` of the continuum ``m(0)``).  At ``gamma = 1``
a uniform drive is taken up by the basal spring entirely and moves nothing.

:class:`ActiveMoment` is the option of an active moment density ``m_a(s, t) =
amplitude sin(k s - t)`` (units E/L^2, a moment per length: ``a f_a`` of motors whose
reaction is borne at the base, not by the basal spring): the moment becomes
``m = theta_s + int_s^1 (mu [(theta - theta(0)) - gamma I] - m_a) ds'`` (no ``gamma J``
term: the drive without the basal shift),

    Q_i = M_i = int_seg m_a ds,     dU/dtheta_b = sum_i M_i,

the same as active sliding at gamma = 0 (a test), different where the base slides.
"""
from __future__ import annotations

import math

from typing import Optional

import numpy as np

from .._jit import njit as kernel
from ._core import Term, TermKernels

__all__ = ["ActiveMoment", "ActiveSliding", "active_base_force", "active_force",
           "active_gradient", "active_term_gradient"]


@kernel
def active_force(t: float, h: np.ndarray, amplitude: float, wavenumber: float) -> np.ndarray:
    """F_i = h_i A sin(k s_i - t) sinc(k h_i/2): f_a integrated over segment i of length
    h_i (midpoint s_i), (N,)."""
    n = h.shape[0]
    f = np.empty(n)
    s0 = 0.0
    for i in range(n):
        x = 0.5 * wavenumber * h[i]
        sinc = 1.0 if x == 0.0 else math.sin(x) / x
        f[i] = h[i] * amplitude * sinc * math.sin(wavenumber * (s0 + 0.5 * h[i]) - t)
        s0 += h[i]
    return f


@kernel
def active_gradient(t: float, h: np.ndarray, amplitude: float, wavenumber: float,
                    gamma: float) -> np.ndarray:
    """-(F_i - gamma h_i J), J = sum F_i (module docstring)."""
    f = active_force(t, h, amplitude, wavenumber)
    j = 0.0
    for i in range(f.shape[0]):
        j += f[i]
    for i in range(f.shape[0]):
        f[i] = gamma * h[i] * j - f[i]
    return f


@kernel(inline="always")   # a thin adapter: inlined into the term table
def active_term_gradient(t: float, y: np.ndarray, b: np.ndarray, h: np.ndarray, q: np.ndarray,
                         out: np.ndarray) -> None:
    """The term kernel, q = (A, k, gamma): out += -(F_i - gamma h_i J)."""
    out[:h.shape[0]] += active_gradient(t, h, q[0], q[1], q[2])


@kernel(inline="always")   # a thin adapter: inlined into the term table
def active_base_force(t: float, h: np.ndarray, q: np.ndarray) -> float:
    """dU/dtheta_b = (1 - gamma) J: the motors' moment on the base (module docstring)."""
    return (1.0 - q[2]) * np.sum(active_force(t, h, q[0], q[1]))


class ActiveSliding(Term):
    """The motors' travelling wave of sliding force ``amplitude sin(wavenumber s - t)``."""

    kernels = TermKernels(gradient=active_term_gradient, base_force=active_base_force)
    internal = True

    def __init__(self, N: int, amplitude: float, wavenumber: float, gamma: float,
                 lengths: Optional[np.ndarray] = None):
        super().__init__(N, lengths)
        self.amplitude, self.wavenumber = float(amplitude), float(wavenumber)
        self.gamma = float(gamma)

    @property
    def is_zero(self) -> bool:
        """No drive (amplitude 0)."""
        return self.amplitude == 0.0

    def forces(self, t: float) -> np.ndarray:
        """F_i, the drive integrated over each segment (units E/(a L))."""
        return active_force(float(t), self.h, self.amplitude, self.wavenumber)

    def packed(self) -> tuple[float, ...]:
        return (self.amplitude, self.wavenumber, self.gamma)

    def basal_shift(self, t: float, mu: float) -> float:
        """(gamma/mu) J: the motors' part of Delta0/a (inf at mu = 0 with gamma J != 0)."""
        j = float(np.sum(self.forces(t)))
        if self.gamma * j == 0.0:
            return 0.0
        return self.gamma * j / mu if mu > 0 else math.copysign(math.inf, self.gamma * j)

    def power(self, t: float, rate_of_sliding: np.ndarray) -> float:
        """Motor power sum_i F_i d(Delta_i/a)/dt (units E omega / L)."""
        return float(self.forces(t) @ rate_of_sliding)


class ActiveMoment(ActiveSliding):
    """An active moment density ``amplitude sin(wavenumber s - t)`` (module docstring): the
    drive of :class:`ActiveSliding` with no part carried by the basal spring."""

    def __init__(self, N: int, amplitude: float, wavenumber: float,
                 lengths: Optional[np.ndarray] = None):
        super().__init__(N, amplitude, wavenumber, 0.0, lengths)

    def basal_shift(self, t: float, mu: float) -> float:
        return 0.0

    def power(self, t: float, rate_of_bending: np.ndarray) -> float:
        """Motor power sum_i M_i d(theta_i - theta_b)/dt (units E omega / L)."""
        return float(self.forces(t) @ rate_of_bending)
