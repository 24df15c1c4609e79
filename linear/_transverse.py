"""Linear periodic response of a bundle whose base joint is driven across it.

Base point r(0, t) = (0, A sin t), base clamped (theta(0) = 0) or hinged (no
base torque), free tip; time unit 1/omega, zeta_perp = Sp^4.

Linear theory (small A). With y_s = theta, the normal force balance
Sp^4 y_t = dN_y/ds and the moment balance N_y = -m_s, m = theta_s + mu int_s^1
Delta/a, Delta/a = y_s - y_s(0) + Delta0/a, Delta0/a = -gamma (y(1) - y(0) - y_s(0)):

    Sp^4 y_t = -y_ssss + mu y_ss.

Periodic state y = Re{y~(s) e^{-it}} (A sin t = Re{i A e^{-it}}):

    y~'''' - mu y~'' - i Sp^4 y~ = 0,  y~ = sum_k c_k exp(r_k s),
    r^4 - mu r^2 - i Sp^4 = 0  (mu = 0: y~'''' = i Sp^4 y~),

    y~(0) = i A
    clamped: y~'(0) = 0
    hinged:  y~''(0) + mu (1 - gamma) (y~(1) - y~(0) - y~'(0)) = 0   (m(0) = 0)
    tip:     y~''(1) = 0,
             y~'''(1) - mu (y~'(1) - y~'(0)) + mu gamma (y~(1) - y~(0) - y~'(0)) = 0

(mu = 0: the Euler-Bernoulli clamped-free / pinned-free conditions
y~'(0) or y~''(0) = 0, y~''(1) = y~'''(1) = 0). Solved by
:class:`LinearTransverse` (4x4 system, scaled exponentials). The propulsive
force has the normalisation of the actuation, Upsilon_x = -2 pi Fx_mean /
((1 - drag_ratio) Sp^2) = -pi Sp^2 int_0^1 Re(-i y~ conj(theta~)) ds, with
y~ now including the base motion.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["BASES", "TransverseSolution"]

BASES = ("clamped", "hinged")


class TransverseSolution:
    """Linear periodic response to the transverse base drive (module docstring).

    .y_tilde(s), .theta_tilde(s): complex amplitudes (time convention e^{-it});
    .y(s, t), .theta(s, t): real fields; .tip_amplitude, .tip_phase: the tip
    displacement y(1, t) = a cos(t - phi); .upsilon_x(): propulsive force.
    """

    #: the base conditions solved
    BASES = BASES

    def __init__(self, Sp: float, mu: float, gamma: float, amplitude: float, base: str="clamped"):
        if base not in BASES:
            raise ValueError(f"base must be one of {BASES}, got {base!r}")
        self.Sp, self.mu, self.gamma = float(Sp), float(mu), float(gamma)
        self.amplitude, self.base = float(amplitude), base
        mu, g = self.mu, self.gamma
        disc = np.sqrt(complex(mu * mu, 4.0 * self.Sp ** 4))
        r2 = np.array([(mu + disc) / 2.0, (mu - disc) / 2.0])
        r = np.sqrt(r2)
        self.r = np.concatenate([r, -r])
        self.shift = np.where(self.r.real > 0, 1.0, 0.0)   # exp(r (s - shift)) <= 1

        def D(n, s):
            return self.r ** n * np.exp(self.r * (s - self.shift))

        rows = [D(0, 0.0)]
        if base == "clamped":
            rows.append(D(1, 0.0))
        else:
            rows.append(D(2, 0.0) + mu * (1 - g) * (D(0, 1.0) - D(0, 0.0) - D(1, 0.0)))
        rows.append(D(2, 1.0))
        rows.append(D(3, 1.0) - mu * (D(1, 1.0) - D(1, 0.0))
                    + mu * g * (D(0, 1.0) - D(0, 0.0) - D(1, 0.0)))
        rhs = np.array([1j * self.amplitude, 0, 0, 0], dtype=complex)
        self.coef = np.linalg.solve(np.array(rows), rhs)
        self._D = D
        tip = self.y_tilde(1.0)
        self.tip_amplitude = float(abs(tip))
        self.tip_phase = float(np.angle(tip))

    def _eval(self, n, s):
        s = np.asarray(s, float)
        e = np.exp(np.multiply.outer(s, self.r) - self.r * self.shift)
        return e @ (self.r ** n * self.coef)

    def y_tilde(self, s: ArrayLike) -> np.ndarray:
        return self._eval(0, s)

    def theta_tilde(self, s: ArrayLike) -> np.ndarray:
        return self._eval(1, s)

    def y(self, s: ArrayLike, t: ArrayLike) -> np.ndarray:
        return np.real(self.y_tilde(s) * np.exp(-1j * np.asarray(t)))

    def theta(self, s: ArrayLike, t: ArrayLike) -> np.ndarray:
        return np.real(self.theta_tilde(s) * np.exp(-1j * np.asarray(t)))

    def theta_amplitude(self, s: ArrayLike) -> np.ndarray:
        return np.abs(self.theta_tilde(s))

    def theta_phase(self, s: ArrayLike) -> np.ndarray:
        return np.unwrap(np.angle(self.theta_tilde(s)))

    def upsilon_x(self) -> float:
        x, w = np.polynomial.legendre.leggauss(200)
        s = 0.5 * (x + 1.0)
        integrand = np.real(-1j * self.y_tilde(s) * np.conj(self.theta_tilde(s)))
        return float(-math.pi * self.Sp ** 2 * 0.5 * np.sum(w * integrand))
