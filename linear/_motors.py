r"""Dynein motors on the bundle: linear stability of the quiescent state and its Hopf onset.

Model (``linear/PHYSICS.md``, section 12; time unit ``T = zeta_perp L^4/E``,
``Delta^ = Delta/a``, shear forces in ``E/(a L^2)``):

.. math::
    F = \mu\hat\Delta - \hat f_a,\qquad
    \hat f_a = \mu_a[(n_+ - n_-) - c\,(n_+ + n_-)\,\partial_t\hat\Delta],\qquad
    \tau\,\partial_t n_\pm = \eta(1 - n_\pm) - (1-\eta)\,n_\pm\,e^{f^*(1 \mp c\,\partial_t\hat\Delta)},

with the elastic basal spring ``((1 - gamma)/gamma) mu Delta^0 = -int_0^1 F``.  About the
quiescent state ``n+- = n0 = eta/b``, ``b = eta + (1 - eta) e^{f*}``, a mode ``e^{lambda t}``
has ``tau lambda dn = -b dn + kappa lambda Delta^`` for ``dn = dn+ - dn-``
(``kappa = 2 n0 c K``, ``K = (1 - eta) e^{f*} f*``), so the motors act as the cross-link
stiffness ``chi(lambda) = 2 mu_a n0 c lambda [K/(tau lambda + b) - 1]`` and the bending modes
are those of the passive problem with ``mu_eff = mu - chi`` (``linear/_effective.py``).

Exact method: the exponential-mode determinant of that problem, complex ``mu_eff``; the
Hopf onset ``(mu_a*, omega*)`` solves its real and imaginary parts by Newton.  The whole
spectrum (to bracket the onset on a scan in ``mu_a`` and to see every mode) comes from the
Chebyshev collocation of the full system (``linear/_collocation.py``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike

from . import _basis, _collocation, _effective, _quadrature
from .checks import check_arclength, check_gamma, check_positive_int, check_scalar, number_text

__all__ = ["ACTIVITY_SCAN", "check_motor_rate", "DEGREE_MAX", "FORCE_RATIO_MAX", "HOPF_MU_MAX", "MOTOR_RATE_MAX", "MOTOR_RATE_MIN", "SCAN_DEGREE", "TIME_MAX",
           "HopfOnset", "MotorMode", "MotorSpectrum", "NoOnsetError", "hopf", "motor_spectrum",
           "motor_stiffness", "quiescent_fraction"]

#: largest force_ratio f*: e^{f*} overflows beyond 709.78 and f* e^{f*} / tau sooner; at 100
#: every product of the motor constants with the other parameters stays finite, and the
#: motor rate bound below is the binding one anyway
FORCE_RATIO_MAX = 100.0
#: largest motor rate b/tau (per T) the solver resolves: the onset frequency is of that
#: order, and the bending wavenumber (omega)^(1/4) and the collocation size grow with it
MOTOR_RATE_MAX = 1e8
#: smallest motor rate b/tau (per T): slower motors oscillate below omega_max ~ b/tau, so
#: slowly against the bending rates that a whole-spectrum eigensolver loses the digits of
#: the growth rate (the independent check holds 3e-10 at b/tau = 0.07)
MOTOR_RATE_MIN = 0.05
#: largest binding_time and sliding_time (units T)
TIME_MAX = 1e6
#: largest mu for the motor problem: the onset needs mu_a >= mu tau / (2 n0 c (K - b)) and
#: the collocation scan resolves the sliding layers 1/sqrt(mu) up to here
HOPF_MU_MAX = 1e6
#: the onset is searched for activities up to this factor above the lower bound
ACTIVITY_SCAN = 1e8
#: collocation degree of the scans; checked against SCAN_DEGREE + 16 and doubled if needed
SCAN_DEGREE = 32
#: largest collocation degree
DEGREE_MAX = 256


class NoOnsetError(ValueError):
    """The quiescent state has no Hopf onset (with a one-line reason)."""


@dataclass(frozen=True)
class _Motors:
    """Motor constants of the linearisation (module docstring)."""

    eta: float
    fstar: float
    tau: float
    c: float

    @property
    def b(self) -> float:
        return self.eta + (1.0 - self.eta) * np.exp(self.fstar)

    @property
    def n0(self) -> float:
        return self.eta / self.b

    @property
    def K(self) -> float:
        """``(1 - eta) e^{f*} f*``: the load sensitivity of the detachment."""
        return (1.0 - self.eta) * np.exp(self.fstar) * self.fstar

    @property
    def kappa(self) -> float:
        """``2 n0 c K``: ``tau lambda dn = -b dn + kappa lambda Delta^``."""
        return 2.0 * self.n0 * self.c * self.K

    def friction(self, activity: float) -> float:
        """The motors' sliding friction ``2 mu_a n0 c``."""
        return 2.0 * activity * self.n0 * self.c

    def stiffness(self, lam, activity):
        """``chi(lambda) = 2 mu_a n0 c lambda [K/(tau lambda + b) - 1]``."""
        return self.friction(activity) * lam * (self.K / (self.tau * lam + self.b) - 1.0)

    @property
    def omega_max(self) -> float:
        """``sqrt(b (K - b))/tau``: no neutral mode is faster (PHYSICS.md 12c)."""
        return float(np.sqrt(self.b * (self.K - self.b)) / self.tau)

    def activity_bound(self, mu: float, gamma: float, bending: bool) -> float:
        """Strict lower bound of ``mu_a`` at a neutral mode ``lambda = i omega`` (PHYSICS.md 12c).

        ``Re mu_eff <= -p`` with ``p = pi^2/4`` (``gamma = 0``), ``pi^2`` (bending modes
        without a basal spring), 0 otherwise, and ``Re chi(i omega)`` is largest at
        ``omega_max``: ``mu_a > (mu + p) tau / (2 n0 c (K - b))``.
        """
        if gamma == 0.0:
            p = np.pi ** 2 / 4
        elif _effective.no_spring(mu, gamma) and bending:
            p = np.pi ** 2
        else:
            p = 0.0
        return float((mu + p) * self.tau / (2.0 * self.n0 * self.c * (self.K - self.b)))


#: the motor rate b / tau in the fields' names (the messages name fields as the user writes them)
MOTOR_RATE = "motor rate (duty_ratio + (1 - duty_ratio) e^force_ratio) / binding_time"


def check_motor_rate(duty_ratio: float, force_ratio: float, binding_time: float) -> None:
    """The motor rate (eta + (1 - eta) e^f*)/tau in [MOTOR_RATE_MIN, MOTOR_RATE_MAX] per T
    (the range the solvers resolve), on checked groups; ValueError naming binding_time,
    or force_ratio when no binding_time up to TIME_MAX brings the rate into the range."""
    eta, fstar, tau = float(duty_ratio), float(force_ratio), float(binding_time)
    b = eta + (1.0 - eta) * math.exp(fstar)
    if b / MOTOR_RATE_MAX > TIME_MAX:
        top = math.log((MOTOR_RATE_MAX * TIME_MAX - eta) / (1.0 - eta))
        raise ValueError(f"force_ratio must be at most {top:.4g} for duty_ratio {eta:g} (the "
                         f"{MOTOR_RATE} must be <= {MOTOR_RATE_MAX:g} per T with binding_time "
                         f"<= {TIME_MAX:g}), got {fstar:g}")
    if not MOTOR_RATE_MIN <= b / tau <= MOTOR_RATE_MAX:
        raise ValueError(f"binding_time must be in [{b / MOTOR_RATE_MAX:.6g}, "
                         f"{min(b / MOTOR_RATE_MIN, TIME_MAX):.6g}] (units T) for duty_ratio "
                         f"{eta:g} and force_ratio {fstar:g} (the {MOTOR_RATE} in "
                         f"[{MOTOR_RATE_MIN:g}, {MOTOR_RATE_MAX:g}] per T), got "
                         f"{number_text(tau, b / MOTOR_RATE_MAX, b / MOTOR_RATE_MIN)}")


def _motors(duty_ratio: float, force_ratio: float, binding_time: float, sliding_time: float) -> _Motors:
    eta = check_scalar(duty_ratio, "duty_ratio", low=0.0, high=1.0, low_open=True, high_open=True)
    fstar = check_scalar(force_ratio, "force_ratio", low=0.0, high=FORCE_RATIO_MAX)
    tau = check_scalar(binding_time, "binding_time", low=0.0, high=TIME_MAX, low_open=True)
    c = check_scalar(sliding_time, "sliding_time", low=0.0, high=TIME_MAX)
    m = _Motors(eta, fstar, tau, c)
    check_motor_rate(eta, fstar, tau)
    return m


def _mu_gamma(mu: float, gamma: float) -> tuple[float, float]:
    mu = check_scalar(mu, "mu (sliding resistance)", low=0.0, high=HOPF_MU_MAX)
    return mu, float(check_gamma(gamma))


def _activity(activity: float) -> float:
    return check_scalar(activity, "activity", low=0.0, high=1e30)


def quiescent_fraction(duty_ratio: float=0.1, force_ratio: float=2.0) -> float:
    """Bound fraction of both motor populations at rest, ``n0 = eta/(eta + (1 - eta) e^{f*})``."""
    return _motors(duty_ratio, force_ratio, 1.0, 0.0).n0


def motor_stiffness(lam: ArrayLike, activity: float, duty_ratio: float=0.1, force_ratio: float=2.0, binding_time: float=1e-3,
                    sliding_time: float=1e-3) -> np.ndarray:
    r"""The motors' complex cross-link stiffness ``chi(lambda)`` (``mu_eff = mu - chi``).

    ``chi = 2 mu_a n0 c lambda [(1 - eta) e^{f*} f* / (tau lambda + b) - 1]``,
    ``b = eta + (1 - eta) e^{f*}``; ``lambda`` in ``1/T`` (broadcasts).
    """
    m = _motors(duty_ratio, force_ratio, binding_time, sliding_time)
    return m.stiffness(np.asarray(lam, complex), _activity(activity))


# ---------------------------------------------------------------------------------------
# exact method: the exponential-mode determinant with complex mu_eff
# ---------------------------------------------------------------------------------------
def _layout(mu_eff: complex, q: complex) -> tuple[int, complex, complex]:
    """Basis kind and root order for one point: Taylor when both roots are small, else each
    pair E when ``Re sqrt(rho) > 1`` (then far from the square root's cut) and CS otherwise
    (entire in ``rho``), the CS pair first."""
    big, small = _basis.roots(np.array([mu_eff]), np.array([q]))
    rb, rs = complex(big[0]), complex(small[0])
    if max(abs(rb), abs(rs)) <= _basis.TAYLOR_RADIUS ** 2:
        return _basis.KIND_TAYLOR, rs, rb
    e_big, e_small = np.sqrt(rb).real > 1.0, np.sqrt(rs).real > 1.0
    if e_big and e_small:
        return _basis.KIND_E_E, rs, rb
    if e_big:
        return _basis.KIND_CS_E, rs, rb
    if e_small:
        return _basis.KIND_CS_E, rb, rs
    return _basis.KIND_CS_CS, rs, rb


class _Determinant:
    """The bending determinant as an analytic function of ``(mu_a, lambda)`` near a point.

    The basis layout and the row scales are frozen at the reference point and the roots
    follow by continuity, so the function is analytic there (a relabelling or a rescaling
    would make it jump); its zeros are the modes with ``theta != 0``.
    """

    def __init__(self, mu: float, gamma: float, motors: _Motors, activity: float, lam: complex):
        self.mu, self.gamma, self.motors = mu, gamma, motors
        mu_eff = self.mu_eff(activity, lam)
        self.kind, self.rho_a, self.rho_b = _layout(mu_eff, -lam)
        M, _ = self._system(mu_eff, -lam, self.rho_a, self.rho_b)
        self.scale = np.max(np.abs(M[0]), axis=1)

    def mu_eff(self, activity: float, lam: complex) -> complex:
        return complex(self.mu - self.motors.stiffness(lam, activity))

    def _roots(self, mu_eff: complex, q: complex) -> tuple[complex, complex]:
        big, small = _basis.roots(np.array([mu_eff]), np.array([q]))
        rb, rs = complex(big[0]), complex(small[0])
        if abs(rb - self.rho_a) + abs(rs - self.rho_b) < abs(rs - self.rho_a) + abs(rb - self.rho_b):
            return rb, rs
        return rs, rb

    def _system(self, mu_eff: complex, q: complex, rho_a: complex,
                rho_b: complex) -> tuple[np.ndarray, _basis.Ends]:
        return _effective.effective_matrix(self.mu, self.gamma, np.array([mu_eff]), np.array([q]),
                                           np.array([rho_a]), np.array([rho_b]), self.kind)

    def matrix(self, activity: float, lam: complex) -> tuple[np.ndarray, _basis.Ends]:
        """The 3 x 3 system at ``(mu_a, lambda)`` and the basis' boundary values."""
        mu_eff = self.mu_eff(activity, lam)
        return self._system(mu_eff, -lam, *self._roots(mu_eff, -lam))

    def __call__(self, activity: float, lam: complex) -> complex:
        M, _ = self.matrix(activity, lam)
        return complex(np.linalg.det(M[0] / self.scale[:, None]))

    def root_in_lambda(self, activity: float, lam: complex, tol: float = 1e-14,
                       maxiter: int = 50) -> complex | None:
        """Newton on ``lambda`` at fixed activity (``None`` if it does not converge).

        Converged when the step is below ``tol`` relative, or below 1e-11 and no longer
        shrinking (the rounding floor of the determinant)."""
        last = np.inf
        for _ in range(maxiter):
            h = 1e-7 * max(abs(lam), 1.0)
            f = self(activity, lam)
            df = (self(activity, lam + h) - self(activity, lam - h)) / (2 * h)
            if df == 0:
                return None
            step = f / df
            lam = lam - step
            size = abs(step) / max(abs(lam), 1.0)
            if size <= tol or (size <= 1e-11 and size >= 0.5 * last):
                return lam
            last = size
        return None

    def hopf_point(self, activity: float, omega: float, tol: float = 1e-14,
                   maxiter: int = 60) -> tuple[float, float, bool]:
        r"""Newton on the real pair ``Re f = Im f = 0`` for ``(mu_a, omega)``, ``lambda = i omega``.

        Returns ``(mu_a, omega, converged)``; the Jacobian by central differences (the
        function is analytic in both, so this is the 2 x 2 real form of its derivative).
        """
        x = np.array([activity, omega], float)
        converged = False
        last = np.inf
        for _ in range(maxiter):
            f = self(x[0], 1j * x[1])
            ha, hw = 1e-7 * x[0], 1e-7 * x[1]
            fa = (self(x[0] + ha, 1j * x[1]) - self(x[0] - ha, 1j * x[1])) / (2 * ha)
            fw = (self(x[0], 1j * (x[1] + hw)) - self(x[0], 1j * (x[1] - hw))) / (2 * hw)
            jac = np.array([[fa.real, fw.real], [fa.imag, fw.imag]])
            try:
                step = np.linalg.solve(jac, -np.array([f.real, f.imag]))
            except np.linalg.LinAlgError:
                break
            x = x + step
            size = float(np.max(np.abs(step) / np.abs(x)))
            if size <= tol or (size <= 1e-12 and size >= 0.5 * last):     # or the rounding floor
                converged = True
                break
            last = size
        return float(x[0]), float(x[1]), converged


# ---------------------------------------------------------------------------------------
# modes
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MotorMode:
    r"""A mode ``e^{lambda t}`` of the linearised motor system, ``theta = Re{theta~(s) e^{lambda t}}``.

    Calling the mode, ``mode(s)``, gives ``theta~(s)``.  Bending modes are normalised so that
    ``theta~(1) = 1`` (unit tip angle, phase 0 at the tip); the uniform sliding mode
    (``bending`` false: ``theta~ = 0``) has ``basal_sliding = 1``.  The sliding is
    ``Delta~(s) = Delta~0 + theta~(s)`` and the antisymmetric motor fraction
    ``dn~ = dn~+ - dn~- = kappa lambda Delta~ / (tau lambda + b)`` (``dn~+ = -dn~- = dn~/2``).
    ``exact`` says whether ``eigenvalue`` and ``theta~`` come from the exact exponential-mode
    solution (else from the Chebyshev collocation, near the motors' accumulation point
    ``-b/tau``).
    """

    eigenvalue: complex
    activity: float
    bending: bool
    basal_sliding: complex
    exact: bool
    effective_mu: complex                         # mu_eff = mu - chi(lambda)
    _kappa: float = field(repr=False)
    _tau: float = field(repr=False)
    _b: float = field(repr=False)
    _fields: Callable = field(repr=False)         # (s, k) -> d^k theta~/ds^k, k = -1 the integral

    def __call__(self, s: ArrayLike) -> np.ndarray:
        """``theta~(s)``."""
        return self.theta_tilde(s)

    def theta_tilde(self, s: ArrayLike) -> np.ndarray:
        """Complex amplitude ``theta~(s)`` of the tangent angle."""
        return self._field(s, 0)

    def derivative(self, s: ArrayLike, order: int) -> np.ndarray:
        """``d^k theta~/ds^k``, ``order`` k in 0..3."""
        if order not in (0, 1, 2, 3):
            raise ValueError(f"order must be 0, 1, 2 or 3, got {order!r}")
        return self._field(s, order)

    def y_tilde(self, s: ArrayLike) -> np.ndarray:
        """Lateral displacement ``y~(s) = int_0^s theta~`` (pinned base)."""
        return self._field(s, -1)

    def sliding_tilde(self, s: ArrayLike) -> np.ndarray:
        """``Delta~(s)/a = Delta~0 + theta~(s)``."""
        return self.basal_sliding + self.theta_tilde(s)

    def motor_tilde(self, s: ArrayLike) -> np.ndarray:
        """``dn~(s) = dn~+ - dn~-`` (the symmetric part is zero in this mode)."""
        lam = self.eigenvalue
        return self._kappa * lam * self.sliding_tilde(s) / (self._tau * lam + self._b)

    def theta(self, s: ArrayLike, t: ArrayLike, amplitude: float = 1.0) -> np.ndarray:
        """``Re{amplitude theta~(s) e^{lambda t}}`` on broadcast ``s``, ``t``."""
        s_b, t_b = np.broadcast_arrays(np.asarray(s, float), np.asarray(t, float))
        return np.real(amplitude * self.theta_tilde(s_b) * np.exp(self.eigenvalue * t_b))

    def phase(self, s: ArrayLike) -> np.ndarray:
        """``arg theta~(s)``, unwrapped from the tip (where it is 0) towards the base."""
        s = np.asarray(check_arclength(s), float)
        order = np.argsort(-s.ravel())
        ph = np.unwrap(np.angle(self.theta_tilde(s.ravel()[order])))
        out = np.empty(s.size)
        out[order] = ph
        return out.reshape(s.shape)

    def phase_gradient(self, s: ArrayLike) -> np.ndarray:
        """``d arg theta~/ds = Im(conj(theta~) theta~')/|theta~|^2``."""
        th, d1 = self.theta_tilde(s), self.derivative(s, 1)
        with np.errstate(divide="ignore", invalid="ignore"):
            return (np.conj(th) * d1).imag / np.abs(th) ** 2

    @property
    def direction(self) -> int:
        r"""+1 for a wave travelling from base to tip, -1 from tip to base, 0 without one.

        ``theta = |theta~| cos(omega t + phi(s))``: a crest moves with ``ds/dt = -omega/phi'``,
        so the sign of the mean phase gradient weighted by ``|theta~|^2``,
        ``int Im(conj(theta~) theta~') ds``, decides: negative means base to tip (for
        ``omega = Im lambda > 0``).  0 for a mode without bending or a standing wave.
        """
        if not self.bending or self.eigenvalue.imag == 0:
            return 0
        width = 1.0 / np.sqrt(max(abs(self.effective_mu), 1.0))
        nodes, weights = _quadrature.graded_rule(width)
        flux = float(((np.conj(self.theta_tilde(nodes)) * self.derivative(nodes, 1)).imag) @ weights)
        if flux == 0.0:
            return 0
        return (1 if flux < 0 else -1) * (1 if self.eigenvalue.imag > 0 else -1)

    def _field(self, s, k):
        s = np.asarray(check_arclength(s), float)
        if not self.bending:
            return np.zeros(s.shape, complex)
        return self._fields(s.ravel(), k).reshape(s.shape)


def _exact_fields(det: _Determinant, activity: float, lam: complex) \
        -> tuple[Callable, np.ndarray, _basis.Ends, complex]:
    """``(fields, w)`` of the null vector of the exact system, ``theta~(1) = 1``."""
    M, E = det.matrix(activity, lam)
    w = _effective.mode_weights(M[0], E)
    w = w / np.sum(w * E.hat1[0])
    mu_eff = det.mu_eff(activity, lam)
    rho_a, rho_b = det._roots(mu_eff, -lam)
    names = {0: "hat", 1: "d1", 2: "d2", 3: "d3", -1: "Fhat"}

    def fields(s, k):
        B = _basis.evaluate_pairs([mu_eff], [-lam], [rho_a], [rho_b], s, det.kind)
        return (getattr(B, names[k])[0].T @ w)

    return fields, w, E, mu_eff


def _basal_of(mu: float, gamma: float, mu_eff: complex, w: np.ndarray, E: _basis.Ends) -> complex:
    """``Delta~0`` of a bending mode with weights ``w`` (tip force and basal balance)."""
    if gamma == 0.0:
        return 0.0j
    integral = complex(np.sum(w * E.Fhat1[0]))
    if _effective.no_spring(mu, gamma):
        return -integral
    shape1, curv1 = complex(np.sum(w * E.hat1[0])), complex(np.sum(w * E.curv1[0]))
    D = gamma * mu_eff + (1.0 - gamma) * mu
    r1, r2 = curv1 - mu_eff * shape1, -gamma * mu_eff * integral
    # least squares of mu_eff Delta0 = r1 and D Delta0 = r2: exact in both, posed also at D = 0
    return (np.conj(mu_eff) * r1 + np.conj(D) * r2) / (abs(mu_eff) ** 2 + abs(D) ** 2)


def _exact_mode(mu: float, gamma: float, motors: _Motors, det: _Determinant, activity: float,
                lam: complex) -> MotorMode:
    fields, w, E, mu_eff = _exact_fields(det, activity, lam)
    return MotorMode(complex(lam), activity, True, complex(_basal_of(mu, gamma, mu_eff, w, E)), True,
                     mu_eff, motors.kappa, motors.tau, motors.b, fields)


def _no_bending(s: np.ndarray, k: int) -> np.ndarray:
    return np.zeros(s.shape, complex)


def _uniform_mode(mu: float, motors: _Motors, activity: float, lam: complex) -> MotorMode:
    return MotorMode(complex(lam), activity, False, 1.0 + 0.0j, True,
                     complex(mu - motors.stiffness(lam, activity)), motors.kappa, motors.tau, motors.b,
                     _no_bending)


def _collocation_mode(mu: float, motors: _Motors, activity: float, lam: complex, sp: _collocation.Spectrum,
                      i: int) -> MotorMode:
    """A mode represented by the Chebyshev interpolant of its collocation values."""
    C = np.polynomial.chebyshev
    theta = sp.theta[i]
    x = 2.0 * sp.s - 1.0
    coef = C.chebfit(x, theta, sp.s.size - 1)
    tip = C.chebval(1.0, coef)
    coef = coef / tip
    derivs = {k: C.chebder(coef, k) * 2.0 ** k for k in range(4)}
    integ = C.chebint(coef, lbnd=-1) / 2.0

    def fields(s, k):
        return C.chebval(2.0 * s - 1.0, integ if k == -1 else derivs[k])

    return MotorMode(complex(lam), activity, True, complex(sp.basal[i] / tip), False,
                     complex(mu - motors.stiffness(lam, activity)), motors.kappa, motors.tau, motors.b,
                     fields)


# ---------------------------------------------------------------------------------------
# the spectrum
# ---------------------------------------------------------------------------------------
def _collocate(mu: float, gamma: float, motors: _Motors, activity: float, N: int,
              vectors: bool = True) -> _collocation.Spectrum:
    return _collocation.spectrum(N, mu, gamma,
                                 friction=motors.friction(activity), activity=activity, rate=motors.b,
                                 binding_time=motors.tau, kappa=motors.kappa, vectors=vectors)


def _is_bending(sp: _collocation.Spectrum, i: int) -> bool:
    """The uniform sliding mode has ``theta = 0`` at round-off, the others do not."""
    theta = np.max(np.abs(sp.theta[i]))
    sliding = np.max(np.abs(sp.theta[i] + sp.basal[i]))
    return bool(theta > 1e-6 * sliding)


def _uniform_roots(mu: float, motors: _Motors, activity: float) -> np.ndarray:
    r"""Roots of ``mu_eff(lambda) = 0``: the uniform sliding modes without a basal spring.

    ``2 mu_a n0 c tau lambda^2 + [mu tau - 2 mu_a n0 c (K - b)] lambda + mu b = 0``.
    """
    xi = motors.friction(activity)
    return np.roots([xi * motors.tau, mu * motors.tau - xi * (motors.K - motors.b), mu * motors.b])


@dataclass(frozen=True)
class MotorSpectrum:
    """Leading eigenvalues of the linearised motor system at one activity.

    ``eigenvalues`` are sorted by decreasing real part, one of each complex-conjugate pair
    (``Im >= 0``; the conjugate is an eigenvalue too), and ``modes`` are the matching
    :class:`MotorMode`.  Not listed: the symmetric motor relaxation
    ``dn+ = dn- , theta = 0`` at ``symmetric_rate = -b/tau``, of infinite multiplicity; and
    the bending modes accumulating at ``-b/tau`` (wavenumbers -> infinity, motors slaved to
    the sliding) beyond those the collocation resolves: the list can be shorter than asked.
    """

    mu: float
    gamma: float
    activity: float
    eigenvalues: np.ndarray
    modes: list
    symmetric_rate: float

    @property
    def growth_rate(self) -> float:
        """Largest real part."""
        return float(self.eigenvalues[0].real)


def motor_spectrum(mu: float, gamma: float, activity: float, duty_ratio: float=0.1, force_ratio: float=2.0, binding_time: float=1e-3,
                   sliding_time: float=1e-3, n_modes: int = 10) -> MotorSpectrum:
    r"""The ``n_modes`` leading eigenvalues ``lambda`` (units ``1/T``) and modes at ``activity``.

    From the full linear system ``(theta, dn+, dn-, Delta^0)`` about the quiescent state:
    the Chebyshev collocation finds them all, and each bending eigenvalue is then refined
    on the exact exponential-mode determinant with ``mu_eff = mu - chi(lambda)``
    (``MotorMode.exact``).  Without a basal spring the uniform sliding modes
    (``mu_eff(lambda) = 0``, ``theta = 0``) are among them, exactly.
    """
    mu, gamma = _mu_gamma(mu, gamma)
    motors = _motors(duty_ratio, force_ratio, binding_time, sliding_time)
    activity = _activity(activity)
    n = check_positive_int(n_modes, "n_modes (number of modes)")
    N = SCAN_DEGREE
    while True:
        # a degree at which the leading eigenvalues are resolved and have converged (each is
        # then refined); modes never resolved (the accumulation at -b/tau) end the list
        sp = _collocate(mu, gamma, motors, activity, N)
        lead = _leading(sp.eigenvalues, n)
        needed = [_degree_needed(mu, motors, activity, sp.eigenvalues[i]) for i in lead]
        resolved = next((k for k, d in enumerate(needed) if d > N), len(lead))
        if resolved < len(lead) and needed[resolved] <= DEGREE_MAX:
            N = max(needed[resolved], N + 16)
            continue
        lead = lead[:resolved]
        finer = _collocate(mu, gamma, motors, activity, N + 16, vectors=False).eigenvalues
        if N >= DEGREE_MAX or all(np.min(np.abs(finer - sp.eigenvalues[i])) <= 1e-8 * max(abs(sp.eigenvalues[i]), 1.0)
                                  for i in lead):
            break
        N = min(DEGREE_MAX, 2 * N)
    spring = not _effective.no_spring(mu, gamma)
    uniform = [] if spring or activity == 0.0 else list(_uniform_roots(mu, motors, activity))
    modes: list[MotorMode] = []
    for i in lead:
        lam = complex(sp.eigenvalues[i])
        if not spring and not _is_bending(sp, i):
            exact = complex(min(uniform, key=lambda r: abs(r - lam))) if uniform else lam
            modes.append(_uniform_mode(mu, motors, activity, exact))
            continue
        mode = None
        if abs(motors.tau * lam + motors.b) > 1e-6 * motors.b and lam != 0:
            det = _Determinant(mu, gamma, motors, activity, lam)
            root = det.root_in_lambda(activity, lam)
            taken = any(abs(m.eigenvalue - root) <= 1e-9 * abs(root) for m in modes) if root else True
            if root is not None and abs(root - lam) <= 1e-6 * abs(lam) and not taken:
                root = complex(root.real) if lam.imag == 0 else root
                mode = _exact_mode(mu, gamma, motors, det, activity, root)
        modes.append(mode if mode is not None else _collocation_mode(mu, motors, activity, lam, sp, i))
    modes.sort(key=lambda m: -m.eigenvalue.real)
    return MotorSpectrum(mu, gamma, activity, np.array([m.eigenvalue for m in modes]), modes,
                         -motors.b / motors.tau)


def _degree_needed(mu: float, motors: _Motors, activity: float, lam: complex) -> int:
    """Collocation degree resolving a mode: twice its largest wavenumber ``|r|``,
    ``r^4 - mu_eff r^2 + lambda = 0`` (the modes accumulating at ``-b/tau`` have
    ``mu_eff -> infinity`` and are never all resolved)."""
    mu_eff = mu - motors.stiffness(complex(lam), activity)
    rb, rs = _basis.roots(np.array([mu_eff]), np.array([-complex(lam)]))
    r = max(abs(np.sqrt(rb[0])), abs(np.sqrt(rs[0])))
    return int(2 * r) + 8


def _leading(lam: np.ndarray, n: int) -> list[int]:
    """Indices of the ``n`` eigenvalues of largest real part, one per conjugate pair."""
    return [i for i in range(lam.size) if lam[i].imag >= 0][:n]


# ---------------------------------------------------------------------------------------
# the Hopf onset
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HopfOnset:
    r"""The first Hopf onset of the quiescent state: ``lambda = i omega*`` at ``mu_a*``.

    ``activity`` ``mu_a*``; ``frequency`` ``omega* > 0`` (angular, ``1/T``); ``mode`` the
    critical :class:`MotorMode` (``theta~(s)`` with ``theta~(1) = 1``; the beat is
    ``Re{theta~ e^{i omega t}}``); ``bending`` whether it bends (false only for the uniform
    sliding mode of a bundle without basal spring); ``direction`` +1 base to tip, -1 tip to
    base, 0 without bending (:attr:`MotorMode.direction`).  ``stable_below``: every
    eigenvalue had a negative real part at the scanned activities below the onset (false
    when another mode went unstable first, e.g. the uniform sliding mode under
    ``bending_only``, or when uniform sliding is neutral or unstable at any activity, as
    without any basal spring at ``mu = 0``).  ``lower_bound``: the strict lower bound of any
    onset used to start the scan.
    """

    mu: float
    gamma: float
    activity: float
    frequency: float
    direction: int
    bending: bool
    mode: MotorMode
    stable_below: bool
    lower_bound: float
    duty_ratio: float = 0.1
    force_ratio: float = 2.0
    binding_time: float = 1e-3
    sliding_time: float = 1e-3

    @property
    def period(self) -> float:
        """``2 pi / omega*`` (units T)."""
        return 2.0 * np.pi / self.frequency


def _candidates(mu, gamma, motors, activity, bending_only, N):
    """Collocation eigenvalues that may cross the axis, ``0 < Im < 1.5 omega_max`` (bending
    ones under ``bending_only``), and the largest real part over all finite eigenvalues."""
    lam = _collocate(mu, gamma, motors, activity, N=N, vectors=False).eigenvalues
    g_all = float(lam[0].real)
    cand = lam[(lam.imag > 1e-9 * np.maximum(np.abs(lam), 1.0)) & (lam.imag < 1.5 * motors.omega_max)]
    if bending_only and _effective.no_spring(mu, gamma) and activity > 0:
        # the uniform sliding modes are the exact roots of mu_eff(lambda) = 0
        uniform = _uniform_roots(mu, motors, activity)
        keep = [np.min(np.abs(uniform - x)) > 1e-8 * abs(x) for x in cand]
        cand = cand[np.array(keep, bool)]
    return cand, g_all


def _growth(mu, gamma, motors, activity, bending_only, N=SCAN_DEGREE):
    cand, g_all = _candidates(mu, gamma, motors, activity, bending_only, N)
    return (float(np.max(cand.real)) if cand.size else -np.inf), g_all


def _crossing(mu, gamma, motors, lo, hi, lam_hi, tol=1e-14):
    """Activity and frequency where the eigenvalue ``lam_hi`` (at ``hi``, ``Re > 0``) crosses
    the axis in ``[lo, hi]``: regula falsi (Illinois) on ``Re lambda(mu_a)``, the eigenvalue
    followed by Newton on the exact determinant.  ``None`` if it cannot be followed."""
    det = _Determinant(mu, gamma, motors, hi, lam_hi)
    l_hi = det.root_in_lambda(hi, lam_hi)
    if l_hi is None or abs(l_hi - lam_hi) > 1e-6 * abs(lam_hi) or l_hi.real <= 0:
        return None
    l_lo = det.root_in_lambda(lo, l_hi)
    if l_lo is None or l_lo.real >= 0 or abs(l_lo - l_hi) > 0.1 * abs(l_hi):
        return None
    a, b, fa, fb, la, lb = lo, hi, l_lo.real, l_hi.real, l_lo, l_hi
    side = 0
    for _ in range(100):
        c = b - fb * (b - a) / (fb - fa)
        lc = det.root_in_lambda(c, la + (lb - la) * (c - a) / (b - a))
        if lc is None:
            return None
        fc = lc.real
        if abs(fc) <= tol * abs(lc) or abs(b - a) <= 4e-16 * b:
            return c, lc.imag, det
        if fc > 0:
            b, fb, lb = c, fc, lc
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            a, fa, la = c, fc, lc
            if side == -1:
                fb *= 0.5
            side = -1
    return None


def _first_crossing(mu, gamma, motors, lo, hi, bending_only, N):
    """The smallest crossing activity over the candidates unstable at ``hi``."""
    cand, _ = _candidates(mu, gamma, motors, hi, bending_only, N)
    best = None
    for lam in cand[cand.real > 0]:
        cross = _crossing(mu, gamma, motors, lo, hi, complex(lam))
        if cross is not None and (best is None or cross[0] < best[0]):
            best = cross
    return best


def hopf(mu: float, gamma: float, duty_ratio: float=0.1, force_ratio: float=2.0, binding_time: float=1e-3, sliding_time: float=1e-3,
         bending_only: bool = False) -> HopfOnset:
    r"""First Hopf onset of the quiescent bundle: the smallest ``mu_a`` with an eigenvalue ``i omega``.

    The full linear system ``(theta, dn+, dn-, Delta^0)`` about ``n+- = n0`` with a clamped,
    pinned base (time unit ``T = zeta_perp L^4/E``).  Method: a scan of the collocation
    spectrum in ``mu_a`` (ratio ``2^{1/8}``) from a strict lower bound of any onset, a
    bisection of the first sign change of the largest growth rate, then Newton on the real
    and imaginary parts of the exact exponential-mode determinant (``mu_eff = mu -
    chi(i omega)``) for ``(mu_a*, omega*)``.  Without a basal spring (``gamma = 1``) and
    ``mu > 0`` the first onset is the uniform sliding mode, exactly at
    ``mu_a = mu tau / (2 n0 c (K - b))``, ``omega = sqrt(b (K - b))/tau`` (``bending`` false);
    ``bending_only=True`` returns the first onset of a mode that bends.

    Raises :class:`NoOnsetError` (a ``ValueError``) when there is none: ``sliding_time = 0``
    (the motors do not feel sliding), ``(1 - eta) e^{f*} (f* - 1) <= eta`` (no negative
    friction at any frequency), or none below ``ACTIVITY_SCAN`` times the lower bound.

    Parameters
    ----------
    mu : float
        Sliding resistance of the passive cross-links, >= 0.
    gamma : float
        Basal compliance, in [0, 1].
    duty_ratio, force_ratio : float, default 0.1 and 2.0
        The motors' duty ratio eta and stall-force ratio (as :func:`motor_spectrum`'s).
    binding_time, sliding_time : float, default 1e-3
        The motors' binding and sliding times, in units of T = zeta_perp L^4/E.
    bending_only : bool, default False
        The first onset of a mode that bends (skip the uniform sliding mode).

    Returns
    -------
    HopfOnset
        ``activity`` (the critical motor activity mu_a*), ``frequency`` (omega*, 1/T), the
        critical ``mode``, ``direction`` of its travelling wave, ``stable_below``.

    Examples
    --------
    >>> from counterbend.linear import hopf
    >>> onset = hopf(mu=100, gamma=0.5)
    >>> round(onset.activity), round(onset.frequency), onset.bending
    (1066, 4988, True)
    """
    mu, gamma = _mu_gamma(mu, gamma)
    motors = _motors(duty_ratio, force_ratio, binding_time, sliding_time)
    bending_only = bool(bending_only)
    extra = dict(duty_ratio=motors.eta, force_ratio=motors.fstar, binding_time=motors.tau,
                 sliding_time=motors.c)
    if motors.c == 0.0:
        raise NoOnsetError("no Hopf onset: with sliding_time = 0 the motors do not respond to sliding "
                           "(chi = 0), the quiescent state is stable at every activity")
    if motors.K <= motors.b:
        raise NoOnsetError(f"no Hopf onset: (1 - eta) e^f* (f* - 1) = "
                           f"{motors.K - motors.b + motors.eta:.6g} <= eta = {motors.eta:g}, so the "
                           f"motors add no negative friction at any frequency (force_ratio too small)")
    if _effective.no_spring(mu, gamma) and mu > 0.0 and not bending_only:
        a0 = motors.activity_bound(mu, gamma, bending=False)
        omega = motors.omega_max
        return HopfOnset(mu, gamma, a0, omega, 0, False, _uniform_mode(mu, motors, a0, 1j * omega), True, a0,
                         **extra)
    lower = motors.activity_bound(mu, gamma, bending=True)
    N = SCAN_DEGREE
    while True:
        lo, hi, stable = _scan(mu, gamma, motors, lower, bending_only, N)
        # the same sign change at a finer degree, or the scan is redone finer
        if _growth(mu, gamma, motors, lo, bending_only, N + 16)[0] < 0 < \
                _growth(mu, gamma, motors, hi, bending_only, N + 16)[0]:
            break
        if N >= DEGREE_MAX:
            raise RuntimeError("hopf: the collocation spectrum does not converge with the degree")
        N *= 2
    best = _first_crossing(mu, gamma, motors, lo, hi, bending_only, N)
    if best is None:
        raise RuntimeError(f"hopf: no eigenvalue could be followed across the axis in "
                           f"[{lo:.9g}, {hi:.9g}]")
    a0, w0, det = best
    a_star, omega, ok = det.hopf_point(a0, w0)
    if not ok or abs(a_star - a0) > 1e-9 * a0 or abs(omega - w0) > 1e-9 * w0:
        raise RuntimeError(f"hopf: Newton on the exact determinant left the crossing "
                           f"({a0:.12g}, {w0:.12g}) -> ({a_star:.12g}, {omega:.12g})")
    mode = _exact_mode(mu, gamma, motors, det, a_star, 1j * omega)
    return HopfOnset(mu, gamma, a_star, omega, mode.direction, True, mode, stable, lower, **extra)


def _scan(mu, gamma, motors, lower, bending_only, N):
    """Bracket ``(lo, hi)`` of the first sign change of the largest growth rate of the
    candidates, on activities ``lower * 2^{k/8}``, narrowed by bisection to 1e-7; a local
    maximum of the growth rate close to the axis between samples is searched too (a mode
    that crosses and returns within one step).  Also whether every mode was stable below."""
    ratio = 2.0 ** 0.125
    stable = True
    tol = 1e-9 * motors.b / motors.tau
    samples: list[tuple[float, float]] = []
    a = lower
    while True:
        g, g_all = _growth(mu, gamma, motors, a, bending_only, N)
        if g > 0.0:
            if not samples:
                raise RuntimeError("hopf: growth at the strict lower bound of the onset; "
                                   "the collocation is under-resolved")
            lo, hi = samples[-1][0], a
            break
        stable = stable and bool(g_all < -tol)
        samples.append((a, g))
        window = _hidden_window(mu, gamma, motors, samples, bending_only, N)
        if window is not None:
            lo, hi = window
            break
        a *= ratio
        if a > ACTIVITY_SCAN * lower:
            raise NoOnsetError(f"no Hopf onset found for activity up to {samples[-1][0]:.6g}")
    while hi > lo * (1.0 + 1e-7):           # narrow: crowded modes cross close together
        mid = np.sqrt(lo * hi)
        g_mid, g_all = _growth(mu, gamma, motors, mid, bending_only, N)
        if g_mid > 0.0:
            hi = mid
        else:
            lo = mid
            stable = stable and bool(g_all < -tol)
    return lo, hi, stable


def _hidden_window(mu, gamma, motors, samples, bending_only, N):
    """If the last three samples have a local maximum of the growth rate within 5 % of the
    frequency scale of the axis, maximise it between them (golden section); a positive
    maximum brackets a crossing that the samples stepped over."""
    if len(samples) < 3:
        return None
    (a1, g1), (a2, g2), (a3, g3) = samples[-3:]
    if not (g2 > g1 and g2 > g3 and g2 > -0.05 * motors.omega_max):
        return None
    lo, hi = np.log(a1), np.log(a3)
    phi = (np.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - phi * (hi - lo), lo + phi * (hi - lo)
    f1 = _growth(mu, gamma, motors, np.exp(x1), bending_only, N)[0]
    f2 = _growth(mu, gamma, motors, np.exp(x2), bending_only, N)[0]
    for _ in range(16):
        if max(f1, f2) > 0.0:
            a = np.exp(x1 if f1 > 0 else x2)
            return a1, a
        if f1 > f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - phi * (hi - lo)
            f1 = _growth(mu, gamma, motors, np.exp(x1), bending_only, N)[0]
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + phi * (hi - lo)
            f2 = _growth(mu, gamma, motors, np.exp(x2), bending_only, N)[0]
    return None
