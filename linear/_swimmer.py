r"""Free swimmer: a bundle with a rigid head, driven by internal active sliding.

Dimensionless as the rest of the linear theory (``L = 1``, ``E = 1``, time unit ``1/omega``,
normal drag ``zeta_perp = Sp^4``).  The motors add a sliding force density ``f_a`` between
the filaments, ``f = k Delta - f_a``, with

.. math::  \hat f_a(s,t) = a L^2 f_a / E = A \sin(k s - t)

(``A`` = ``amplitude`` in units of ``E/(a L^2)``, the unit of the paper's shear force ``F``;
``k`` = ``wavenumber`` per ``L``).  The shear force, the moment and the normal force are

.. math::
    F = \mu[(\theta - \theta_0) - \gamma I] + \gamma J - \hat f_a,\quad
    I = \int_0^1 (\theta-\theta_0),\ J = \int_0^1 \hat f_a,\qquad
    m = \theta_s + \int_s^1 F,\quad n = -\theta_{ss} + F,

and the lateral balance ``Sp^4 y_t = n_s`` gives, with ``y = Re{y~ e^{-it}}``,
``f~_a = -i A e^{iks}``,

.. math:: \tilde y'''' - \mu \tilde y'' - i Sp^4 \tilde y = -\tilde f_a' = -k A e^{iks}.

Tip: ``m(1) = 0`` (``y~''(1) = 0``) and ``n(1) = 0``.  Head (centre a distance ``b`` =
``head_radius`` behind the base along the base tangent, drags ``c_par, c_perp, c_rot`` in
units of ``zeta_perp L, zeta_perp L, zeta_perp L^3``): lateral force and torque balance

.. math::
    n(0) + i Sp^4 c_\perp (\tilde y_0 - b \tilde y'_0) = 0,\qquad
    m(0) + b\,n(0) + i Sp^4 c_r \tilde y'_0 = 0,

``m(0) = y''(0) + (1-gamma)(mu I - J)``.  With no head both reduce to ``n(0) = m(0) = 0``.
Second order: the mean x-force balance gives the swimming velocity (see ``PHYSICS.md``, 10).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from numpy.typing import ArrayLike

from . import _basis, _quadrature
from .checks import check_arclength, check_gamma, check_mu, check_range, check_scalar, check_sp

__all__ = ["DEFAULT_VISCOSITY", "MAX_WAVENUMBER", "SwimmerSolution", "head_drag_coefficients",
           "swimming"]

#: Default fluid viscosity in units of the bundle's normal drag coefficient, ``eta/zeta_perp``.
#: Slender-body theory gives ``zeta_perp ~ 4 pi eta / (ln(L/r_f) + 1/2)``, about ``2 eta``
#: for a sperm flagellum (``L/r_f ~ 300``); the head's Stokes drags scale with ``eta``.
DEFAULT_VISCOSITY = 0.5

_N_SERIES = 80

#: Largest |wavenumber| (per L) accepted: 16-point panels of width ~2/k resolve the wave.
MAX_WAVENUMBER = 1e4


def _spheroid_denominators(e):
    r"""``D_par = (1+e^2) ln((1+e)/(1-e)) - 2e`` and ``D_perp = 2e + (3e^2-1) ln((1+e)/(1-e))``.

    Both vanish like ``e^3``; for ``e <= 1/2`` the series
    ``D_par = 2 sum_{n>=1} e^{2n+1} 4n/(4n^2-1)``, ``D_perp = sum_{n>=1} e^{2n+1} (6/(2n-1) - 2/(2n+1))``
    (from ``ln((1+e)/(1-e)) = 2 atanh e``) has only positive terms, so no cancellation.
    """
    if e <= 0.5:
        n = np.arange(1, _N_SERIES + 1, dtype=float)
        p = e ** (2 * n + 1)
        return float(np.sum(p * 8 * n / (4 * n * n - 1))), float(np.sum(p * (6 / (2 * n - 1) - 2 / (2 * n + 1))))
    L = 2.0 * np.arctanh(e)
    return (1 + e * e) * L - 2 * e, 2 * e + (3 * e * e - 1) * L


def head_drag_coefficients(head_radius: float, head_aspect: float=1.0, viscosity: float=DEFAULT_VISCOSITY) -> tuple[float, float, float]:
    r"""Stokes drag coefficients ``(c_par, c_perp, c_rot)`` of a prolate spheroidal head.

    ``head_radius`` = semi-major axis ``a`` (along the swimmer's axis, units of ``L``),
    ``head_aspect`` = ``a/b >= 1`` (1: a sphere of radius ``a``), ``viscosity`` = ``eta/zeta_perp``.
    Returned in units of ``zeta_perp L`` (translations) and ``zeta_perp L^3`` (rotation of
    the axis in the plane, about the centre).  With ``e = sqrt(1 - 1/aspect^2)``
    (Chwang & Wu 1975; Kim & Karrila 1991, ch. 3):

    .. math::
        \zeta_\parallel = \frac{16\pi\eta a e^3}{D_\parallel},\quad
        \zeta_\perp = \frac{32\pi\eta a e^3}{D_\perp},\quad
        \zeta_r = \frac{32\pi\eta a^3 e^3 (2-e^2)}{3 D_\parallel},

    which tend to the sphere's ``6 pi eta a`` and ``8 pi eta a^3`` as ``e -> 0``.
    """
    a = check_scalar(head_radius, "head_radius (units of L)", low=0.0, high=1e100)
    # beyond 1e6 the slender-spheroid logarithms lose their digits (arctanh(1) at 1e12)
    asp = check_scalar(head_aspect, "head_aspect (semi-major/semi-minor axis)", low=1.0, high=1e6)
    eta = check_scalar(viscosity, "viscosity (eta/zeta_perp)", low=0.0, low_open=True)
    e = float(np.sqrt(max(0.0, 1.0 - 1.0 / asp ** 2)))
    if e == 0.0:
        return 6 * np.pi * eta * a, 6 * np.pi * eta * a, 8 * np.pi * eta * a ** 3
    d_par, d_perp = _spheroid_denominators(e)
    e3 = e ** 3
    return (16 * np.pi * eta * a * e3 / d_par, 32 * np.pi * eta * a * e3 / d_perp,
            32 * np.pi * eta * a ** 3 * e3 * (2 - e * e) / (3 * d_par))


def _wave_moments(k):
    """``int_0^1 e^{iks} ds`` and ``int_0^1 s e^{iks} ds``, by series for ``|k| < 1`` (no cancellation)."""
    if abs(k) < 1.0:
        n = np.arange(40)
        terms = (1j * k) ** n / np.cumprod(np.concatenate([[1.0], np.arange(1.0, 40.0)]))   # (ik)^n/n!
        return complex(np.sum(terms / (n + 1))), complex(np.sum(terms / (n + 2)))
    e = np.exp(1j * k)
    return complex(np.expm1(1j * k) / (1j * k)), complex(e / (1j * k) + np.expm1(1j * k) / (k * k))


def _active_mean(k):
    """``(e^{ik} - 1)/(ik)``, the mean of ``e^{iks}`` over ``[0, 1]`` (1 at ``k = 0``)."""
    return _wave_moments(k)[0]


def _edges(width, k, Sp):
    """Panel edges resolving the boundary layers (graded) and the wave ``e^{iks}`` (uniform)."""
    n_uniform = int(4 + np.ceil(abs(k) / 2.0))      # the boundary layers are graded
    return np.unique(np.concatenate([_quadrature.breakpoints(width), np.linspace(0.0, 1.0, n_uniform + 1)]))


def _rule(width, k, Sp):
    e = _edges(width, k, Sp)
    a, b = e[:-1, None], e[1:, None]
    x, w = np.polynomial.legendre.leggauss(16)
    return (0.5 * (a + b) + 0.5 * (b - a) * x).ravel(), (0.5 * (b - a) * w).ravel()


@dataclass(frozen=True)
class SwimmerSolution:
    r"""First-order periodic waveform and second-order swimming of the free swimmer.

    Frame: at leading order the bundle lies along ``+x`` from its base at ``x = 0``, the head
    centre sits at ``x = -head_radius``.  ``y(s,t) = Re{y~(s) e^{-it}}`` is the lateral
    displacement of the centreline, including the head's heave and pitch
    (``y(0,t)``, ``theta(0,t)``).  ``swimming_speed`` ``U`` is the mean velocity along the
    mean heading ``-e_x`` (from the tip towards the head): ``U > 0`` means head first.
    """

    Sp: float
    mu: float
    gamma: float
    amplitude: float
    wavenumber: float
    head_radius: float
    drag_ratio: float
    head_drag: tuple
    _c: np.ndarray = field(repr=False)
    _P: complex = field(repr=False)
    _kind: int = field(repr=False)

    # -- complex amplitudes ------------------------------------------------------
    def _fields(self, s, names):
        s = np.asarray(s, float)
        flat = s.ravel()
        B = _basis.evaluate([self.mu], [1j * self.Sp ** 4], flat, [self._kind])
        k, P = self.wavenumber, self._P
        wave = P * np.exp(1j * k * flat)
        out = []
        for name in names:
            if name == "y":
                hom = B.f0[0][:, None] + B.hat[0]
                part = wave
            else:
                order = {"d1": 1, "d2": 2, "d3": 3}[name]
                hom = getattr(B, name)[0]
                part = (1j * k) ** order * wave
            out.append((self._c @ hom + part).reshape(s.shape))
        return out

    def y_tilde(self, s: ArrayLike) -> np.ndarray:
        """Complex amplitude ``y~(s)`` of the lateral displacement (head motion included)."""
        return self._fields(check_arclength(s), ["y"])[0]

    def theta_tilde(self, s: ArrayLike) -> np.ndarray:
        """Complex amplitude ``theta~(s) = y~'(s)`` of the tangent angle."""
        return self._fields(check_arclength(s), ["d1"])[0]

    def derivative(self, s: ArrayLike, order: int) -> np.ndarray:
        """``d^k y~/ds^k`` for ``order`` k in 0..3."""
        if order not in (0, 1, 2, 3):
            raise ValueError(f"order must be 0, 1, 2 or 3, got {order!r}")
        return self._fields(check_arclength(s), [("y", "d1", "d2", "d3")[order]])[0]

    def active_tilde(self, s: ArrayLike) -> np.ndarray:
        """Complex amplitude of the active sliding force ``f_a = A sin(ks - t)``: ``-i A e^{iks}``."""
        s = check_arclength(s)
        return -1j * self.amplitude * np.exp(1j * self.wavenumber * s)

    def _integrals(self):
        """``I~ = int_0^1 (theta~ - theta~(0))`` and ``J~ = int_0^1 f~_a``."""
        y0, y1 = self.y_tilde(np.array([0.0, 1.0]))
        d10 = self.theta_tilde(np.array([0.0]))[0]
        return y1 - y0 - d10, -1j * self.amplitude * _active_mean(self.wavenumber)

    def sliding_tilde(self, s: ArrayLike) -> np.ndarray:
        r"""Complex amplitude of ``Delta(s)/a = theta - theta(0) - gamma I + (gamma/mu) J``.

        The basal sliding ``Delta0/a = -gamma I + (gamma/mu) int f_a`` carries the motors'
        net force through the basal spring; it is unbounded at ``mu = 0`` with ``gamma > 0``
        (no cross-links and a compliant base), where a ``ValueError`` is raised.
        """
        s = check_arclength(s)
        I, J = self._integrals()
        if self.mu == 0.0 and self.gamma > 0.0 and J != 0:
            raise ValueError("the sliding is unbounded at mu = 0 with gamma > 0 (no cross-links, compliant base)")
        basal = -self.gamma * I + (self.gamma / self.mu * J if self.mu > 0 else 0.0)
        return self.theta_tilde(s) - self.theta_tilde(np.array([0.0]))[0] + basal

    # -- real fields -------------------------------------------------------------
    _real = staticmethod(_basis.real_harmonic)

    def y(self, s: ArrayLike, t: ArrayLike) -> np.ndarray:
        """Lateral displacement ``y(s, t)`` in the swimmer's mean frame (``x = s``)."""
        return self._real(self.y_tilde, s, t)

    def theta(self, s: ArrayLike, t: ArrayLike) -> np.ndarray:
        """Tangent angle ``theta(s, t)``; ``theta(0, t)`` is the head's angle."""
        return self._real(self.theta_tilde, s, t)

    def sliding(self, s: ArrayLike, t: ArrayLike) -> np.ndarray:
        """Sliding ``Delta(s, t)/a`` including the basal sliding."""
        return self._real(self.sliding_tilde, s, t)

    def active_force(self, s: ArrayLike, t: ArrayLike) -> np.ndarray:
        """The drive ``f_a(s, t)`` in units ``E/(a L^2)``."""
        return self._real(self.active_tilde, s, t)

    def head_heave(self, t: ArrayLike) -> np.ndarray:
        """Lateral position of the head centre ``y_c(t) = y(0,t) - b theta(0,t)``."""
        return np.real(self._head_tilde() * np.exp(-1j * np.asarray(t, float)))

    def head_angle(self, t: ArrayLike) -> np.ndarray:
        """Head (and base tangent) angle ``theta(0, t)``."""
        return self.theta(0.0, t)

    def _head_tilde(self):
        y0 = self.y_tilde(np.array([0.0]))[0]
        return y0 - self.head_radius * self.theta_tilde(np.array([0.0]))[0]

    # -- balances and second order ----------------------------------------------
    def _rule(self):
        rho_big, _ = _basis.roots(self.mu, 1j * self.Sp ** 4)
        return _rule(1.0 / np.sqrt(abs(complex(rho_big))), self.wavenumber, self.Sp)

    def net_force_and_torque(self) -> tuple[complex, complex, float]:
        r"""Complex amplitudes of the total lateral fluid force and z-torque (about the base).

        Bundle: ``i Sp^4 int y~``, ``i Sp^4 int s y~``; head: ``i Sp^4 c_perp y~_c`` and
        ``i Sp^4 (c_rot theta~_0 - b c_perp y~_c)``.  The solver imposes their vanishing
        through the basis' exact integrals; here they are summed by quadrature.
        Returns ``(force, torque, scale)``, ``scale`` the largest term or the drive ``|A|``.
        """
        s, w = self._rule()
        yt = self.y_tilde(s)
        q = 1j * self.Sp ** 4
        _, c_perp, c_rot = self.head_drag
        yc = self._head_tilde()
        th0 = self.theta_tilde(np.array([0.0]))[0]
        f_b, t_b = q * (yt @ w), q * ((s * yt) @ w)
        f_h, t_h = q * c_perp * yc, q * (c_rot * th0 - self.head_radius * c_perp * yc)
        # the internal forces that these sums cancel are ~ the drive |A| (same units, E/L^2)
        scale = max(abs(q) * (np.abs(yt) @ w), abs(f_h), abs(q * c_rot * th0), abs(self.amplitude), 1e-300)
        return f_b + f_h, t_b + t_h, scale

    @property
    def _second_order(self):
        s, w = self._rule()
        yt = self.y_tilde(s)
        th = self.theta_tilde(s)
        r = self.drag_ratio
        c_par, c_perp, c_rot = self.head_drag
        th0 = self.theta_tilde(np.array([0.0]))[0]
        yc = self._head_tilde()
        # <theta y_t> = Re(theta~ conj(-i y~))/2
        thrust_b = 0.5 * np.real(th * np.conj(-1j * yt)) @ w
        thrust_h = 0.5 * np.real(th0 * np.conj(-1j * yc))
        V = ((1 - r) * thrust_b + (c_perp - c_par) * thrust_h) / (r + c_par)
        diss = 0.5 * (np.abs(yt) ** 2 @ w) + 0.5 * c_perp * abs(yc) ** 2 + 0.5 * c_rot * abs(th0) ** 2
        return V, diss

    @property
    def mean_velocity(self) -> float:
        """Mean x-velocity ``V_x`` (units ``L omega``) in the frame above; ``U = -V_x``."""
        return float(self._second_order[0])

    @property
    def swimming_speed(self) -> float:
        r"""``U = -V_x``, the mean speed along the heading (``> 0``: head first), ``∝ A^2``."""
        return -self.mean_velocity

    @property
    def rotation_rate(self) -> float:
        """Mean rotation rate: zero at second order (and every order) by mirror symmetry."""
        return 0.0

    @property
    def power(self) -> float:
        r"""Mean power dissipated in the fluid, units ``E omega / L``:
        ``Sp^4 [<int y_t^2> + c_perp <y_c,t^2> + c_rot <theta_0,t^2>]``; equals the motors'
        mean power ``<int f_a d_t(Delta/a)>`` (tests)."""
        return float(self.Sp ** 4 * self._second_order[1])

    def motor_power(self) -> float:
        r"""Mean power of the motors ``<int_0^1 f_a d_t(Delta/a) ds>`` (units ``E omega / L``).

        Equal to :attr:`power` in the periodic state.  It is the small out-of-phase part of
        an in-phase product, so it loses relative precision like ``eps/Sp^4`` at small Sp and
        ``eps mu`` at large ``mu``; :attr:`power` has no cancellation.

        The basal term ``(gamma/mu) J`` contributes ``(gamma/mu) <J J_t> = 0`` and is left out,
        so this is defined at ``mu = 0`` too.
        """
        s, w = self._rule()
        I, _ = self._integrals()
        dl = self.theta_tilde(s) - self.theta_tilde(np.array([0.0]))[0] - self.gamma * I
        fa = self.active_tilde(s)
        return float(0.5 * np.real(fa * np.conj(-1j * dl)) @ w)

    @property
    def efficiency(self) -> float:
        r"""Lighthill efficiency ``(zeta_par L + zeta_h,par) U^2 / P``: the power needed to tow
        the straight swimmer (bundle and head) at ``U`` over the mean power ``P`` it spends;
        ``∝ A^2`` at small amplitude.  Undefined (NaN) at zero drive (amplitude 0: U = P = 0)."""
        V, diss = self._second_order
        if diss == 0.0:
            return math.nan
        c_par = self.head_drag[0]
        return float((self.drag_ratio + c_par) * V * V / diss)


def swimming(Sp: float, mu: float, gamma: float, amplitude: float, wavenumber: float, head_radius: float=0.0, drag_ratio: float=0.5,
             head_aspect: float=1.0, viscosity: float=DEFAULT_VISCOSITY, head_drag: tuple[float, float, float] | None=None) -> SwimmerSolution:
    r"""Small-amplitude free swimmer driven by ``f_a = amplitude sin(wavenumber s - t)``.

    ``Sp > 0``, ``mu >= 0``, ``gamma in [0, 1]`` as for :func:`actuation`; ``amplitude`` in
    units ``E/(a L^2)`` (any sign; positive ``f_a`` drives ``Delta > 0``, bending the bundle
    counter-clockwise); ``wavenumber`` per ``L`` (``> 0``: wave from base to tip);
    ``head_radius`` = semi-major axis of the head (units ``L``, 0 = bare bundle);
    ``head_aspect >= 1``; ``drag_ratio = zeta_par/zeta_perp`` in ``(0, 10]``;
    ``viscosity = eta/zeta_perp`` sets the head's Stokes drag (:func:`head_drag_coefficients`), or pass
    ``head_drag = (c_par, c_perp, c_rot)`` in units ``zeta_perp L, zeta_perp L, zeta_perp L^3``.

    Returns a :class:`SwimmerSolution`: the first-order waveform ``y(s, t)``,
    ``theta(s, t)``, ``sliding(s, t)``, the head's ``head_heave(t)`` and
    ``head_angle(t)``, and at second order ``swimming_speed`` (units L omega, > 0 head
    first, proportional to amplitude^2), ``power`` (E omega / L), ``efficiency``
    (Lighthill) and ``rotation_rate`` (0 by symmetry).

    Examples
    --------
    >>> import numpy as np
    >>> from counterbend.linear import swimming
    >>> sw = swimming(Sp=4, mu=100, gamma=0, amplitude=100, wavenumber=2 * np.pi,
    ...               head_radius=0.1, head_aspect=2)
    >>> round(sw.swimming_speed, 5)
    0.01467
    """
    Sp = float(check_sp(check_scalar(Sp, "Sp (sperm number)")))
    mu = float(check_mu(check_scalar(mu, "mu (sliding resistance)")))
    gamma = float(check_gamma(check_scalar(gamma, "gamma (basal compliance)")))
    A = check_scalar(amplitude, "amplitude (active force, units E/(a L^2))", low=-1e100,
                     high=1e100)                 # U ~ A^2 must stay a float
    k = check_scalar(wavenumber, "wavenumber (per L)", low=-MAX_WAVENUMBER, high=MAX_WAVENUMBER)
    b = check_scalar(head_radius, "head_radius (units of L)", low=0.0, high=1e100)
    r = check_scalar(drag_ratio, "drag_ratio (zeta_par/zeta_perp)", low=0.0, high=10.0, low_open=True)
    if head_drag is None:
        drags = head_drag_coefficients(b, head_aspect, viscosity)
    else:
        name = "head_drag (c_par, c_perp, c_rot)"
        if isinstance(head_drag, (str, bytes)) or np.size(head_drag) != 3:
            raise ValueError(f"{name} must be three numbers >= 0, got {head_drag!r}")
        arr = check_range(head_drag, name, low=0.0).ravel()
        drags = (float(arr[0]), float(arr[1]), float(arr[2]))
    c_par, c_perp, c_rot = drags
    c, P, kind = _solve(Sp, mu, gamma, A, k, b, c_perp, c_rot)
    return SwimmerSolution(Sp, mu, gamma, float(A), float(k), float(b), float(r),
                           (float(c_par), float(c_perp), float(c_rot)), c, complex(P), kind)


def _solve(Sp, mu, gamma, A, k, b, c_perp, c_rot):
    r"""Coefficients ``c`` of the four basis functions, ``P`` and the basis kind.

    Rows: the two tip conditions and, in place of the head's local force and torque
    conditions, the equivalent global balances (given the ODE and ``n(1) = 0``, ``n(0)`` is
    the fluid force on the bundle and ``m(0)`` its torque about the base):

    .. math::
        \int_0^1 \tilde y\,ds + c_\perp \tilde y_c = 0,\qquad
        \int_0^1 s\,\tilde y\,ds + c_r \tilde y'_0 - b\,c_\perp \tilde y_c = 0,

    the total lateral force and torque (about the base) of the fluid divided by ``i Sp^4``.
    The local rows set the rigid heave and pitch only through ``O(Sp^4)`` terms (relative
    error ``eps/Sp^4``); these are ``O(1)`` in them, so the solution stays exact as ``Sp -> 0``.
    """
    q = 1j * Sp ** 4
    kind = int(_basis.kinds(np.array([mu]), np.array([q]))[0])
    B = _basis.evaluate([mu], [q], [0.0, 1.0], [kind])
    f0 = B.f0[0]
    y0, y1 = f0, f0 + B.hat[0, :, 1]
    d1 = B.d1[0]; d2 = B.d2[0]; d3 = B.d3[0]
    rho_other = B.rho_other[0]
    # -f'''(1) + mu f'(1): = rho_other f'(1) for the exponential slots (no rho ~ mu cancellation)
    with np.errstate(invalid="ignore"):
        tip_lin = np.where(np.isnan(rho_other), -d3[:, 1] + mu * d1[:, 1], rho_other * d1[:, 1])
    I_h = B.hat[0, :, 1] - d1[:, 0]
    mean_h = f0 + B.Fhat[0, :, 1]                         # int_0^1 f
    first_h = 0.5 * f0 + B.Fhat[0, :, 1] - B.G[0, :, 1]     # int_0^1 s f
    # particular solution P e^{iks}
    P = -k * A / (k ** 4 + mu * k * k - q)
    e1 = np.exp(1j * k)
    J = -1j * A * _active_mean(k)
    fa0, fa1 = -1j * A, -1j * A * e1
    p = {"y0": P, "y1": P * e1, "d1_0": 1j * k * P, "d1_1": 1j * k * P * e1,
         "d2_0": -k * k * P, "d2_1": -k * k * P * e1, "d3_0": -1j * k ** 3 * P, "d3_1": -1j * k ** 3 * P * e1}
    I_p = p["y1"] - p["y0"] - p["d1_0"]
    tip_p = -p["d3_1"] + mu * (p["d1_1"] - p["d1_0"]) - mu * gamma * I_p + gamma * J - fa1
    mean_k, first_k = _wave_moments(k)
    rows = np.array([
        d2[:, 1],                                                     # m(1) = 0
        tip_lin - mu * d1[:, 0] - mu * gamma * I_h,                   # n(1) = 0
        mean_h + c_perp * (y0 - b * d1[:, 0]),                        # net force / q
        first_h + c_rot * d1[:, 0] - b * c_perp * (y0 - b * d1[:, 0]),  # net torque / q
    ])
    yc_p = p["y0"] - b * p["d1_0"]
    rhs = -np.array([p["d2_1"], tip_p, P * mean_k + c_perp * yc_p,
                     P * first_k + c_rot * p["d1_0"] - b * c_perp * yc_p])
    scale = np.max(np.abs(rows), axis=1)
    scale = np.where(scale > 0, scale, 1.0)
    c = np.linalg.solve(rows / scale[:, None], rhs / scale)
    return c, P, kind

