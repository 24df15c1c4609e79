r"""Angular actuation of the cross-linked bundle (paper: "counter travelling waves").

Dimensionless (arclength in units of ``L``, time in units of ``1/omega``):

.. math::

    Sp^4\,\theta_t = -\theta_{ssss} + \mu\,\theta_{ss},\qquad
    \theta(0,t) = A\cos t,\quad -\theta_{sss}(0) + \mu\theta_s(0) = 0,\quad
    \theta_s(1) = 0,\quad -\theta_{ss}(1) + F(1) = 0,

with the shear force ``F(s) = mu [(theta - theta(0)) - gamma int_0^1 (theta - theta(0)) ds]``.
The periodic state is ``theta = Re{theta~(s) e^{-it}}`` with
``theta~'''' - mu theta~'' - i Sp^4 theta~ = 0`` (roots of ``r^4 - mu r^2 - i Sp^4 = 0``).
Written ``theta = A(s) cos(t - Phi(s))``, the wave speed is ``v_p = 1/Phi'(s)``.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from . import _basis, _system, _quadrature
from .checks import check_amplitude, check_arclength, check_gamma, check_mu, check_sp

__all__ = ["PAPER_AMPLITUDE", "MU_SPLIT", "ActuationSolution", "actuation", "propulsive_force"]

#: Base-angle amplitude used in the paper (rad).
PAPER_AMPLITUDE = 0.4362

#: Above this mu the propulsive force uses the rigid-rotation split with quadrature
#: (~1e-13 against high-precision mpmath); below it the closed boundary form (~1e-12
#: for 1e-3 <= Sp <= 100, see tests/test_linear_actuation.py), which loses ~eps*sqrt(mu)
#: in thin boundary layers.
MU_SPLIT = 1e5


def _solve(Sp, mu, gamma, full_shape=None):
    """Unit-amplitude weights ``w (P,4)``, basis kinds and boundary values.

    ``Sp, mu`` are laid out in a shape that broadcasts to ``full_shape`` (the shape of
    ``gamma``); by default all three are flat arrays of equal length.
    """
    Sp_b, mu_b = np.broadcast_arrays(Sp, mu)
    q = 1j * Sp_b.ravel() ** 4
    kind = _basis.kinds(mu_b.ravel(), q)
    E = _basis.ends(mu_b.ravel(), q, kind)
    if full_shape is not None and tuple(full_shape) != Sp_b.shape:
        E = E.broadcast(Sp_b.shape, full_shape)
        kind = np.broadcast_to(kind.reshape(Sp_b.shape), full_shape).ravel()
        Sp_b, mu_b = (np.broadcast_to(x, full_shape) for x in (Sp_b, mu_b))
    mu_f = np.ascontiguousarray(mu_b).ravel()
    gamma_f = np.broadcast_to(gamma, Sp_b.shape).ravel()
    rows = _system.condition_rows(E, mu_f, gamma_f)
    M, b0 = _system.reduced_system(rows, E.f0)
    # Equilibrate rows: the base row scales like r^3, the tip-force row like mu.
    scale = np.maximum(np.max(np.abs(M), axis=2), np.abs(b0))
    scale = np.where(scale > 0, scale, 1.0)
    M = M / scale[:, :, None]
    b0 = b0 / scale
    c = np.linalg.solve(M, -b0[:, :, None])[:, :, 0]
    w = _system.weights_from_coefficients(c, E.f0)
    return w, kind, E


def _boundary_upsilon(Sp, mu, gamma, w, B):
    r"""Closed form of ``Upsilon_x/A^2`` from boundary values (valid and exact for all Sp).

    Using ``Sp^4 y_t = n_s`` with the normal force ``n = -theta_ss + F`` and integrating by
    parts (``n(1) = theta_s(1) = 0``)

    .. math::
        \int_0^1 y_t\theta\,ds = Sp^{-4}\Big[-n(0)\theta(0) - \tfrac12\theta_s(0)^2
            - \tfrac{\mu}{2} D^2 + \mu\gamma I D\Big],

    ``D = theta(1) - theta(0)``; time-averaging products of harmonics gives
    ``Upsilon_x = -2 pi Sp^{-2} [ -Re(n~0 conj theta~0)/2 - |theta~_s(0)|^2/4
    - mu |D~|^2/4 + mu gamma Re(I~ conj D~)/2 ]``.  The real part of the base force
    ``n~0`` is taken from the force balance ``n~0 = i Sp^4 int_0^1 y~ ds``.
    """
    d1_0 = np.sum(w * B.slope0, axis=1)
    D = np.sum(w * B.hat1, axis=1)
    I = np.sum(w * B.Fhat1, axis=1)
    # Re n~(0): from the force balance n(0) = -Sp^4 int_0^1 y_t ds, i.e.
    # n~0 = i Sp^4 int_0^1 y~ = i Sp^4 (1/2 + sum_k w_k G_k(1)); its real part comes from the
    # small deviation alone, so no cancellation against the large imaginary part.
    re_n0 = -Sp ** 4 * np.sum(w * B.G1, axis=1).imag
    bracket = (-0.5 * re_n0 - 0.25 * np.abs(d1_0) ** 2 - 0.25 * mu * np.abs(D) ** 2
               + 0.5 * mu * gamma * (I * np.conj(D)).real)
    return -2.0 * np.pi * bracket / Sp ** 2


def _split_upsilon(Sp, mu, gamma, w, kind, B):
    r"""Low-Sp form of ``Upsilon_x/A^2``, exact in relative precision as ``Sp -> 0``.

    With ``y = A s cos t + w(s,t)`` (rigid rotation plus deviation) the time average is
    ``<int y_t theta> = L + Q``, ``L = (A/2) Im int_0^1 (1 - 2s) dtheta~ ds`` (closed form,
    linear in the deviation ``dtheta~ = theta~ - A``) and
    ``Q = (1/2) Im int_0^1 w~ conj(dtheta~) ds`` (quadratic, graded Gauss quadrature);
    ``Upsilon_x = -2 pi Sp^2 (L + Q)``.
    """
    lin = 0.5 * np.sum(w * (2.0 * B.G1 - B.Fhat1), axis=1).imag
    rho_big, _ = _basis.roots(mu, 1j * Sp ** 4)
    width = 1.0 / np.sqrt(np.abs(rho_big))
    quad = np.empty(Sp.shape)
    order = np.argsort(width)
    for chunk in np.array_split(order, max(1, Sp.size // 64)):
        # one graded rule per chunk, resolving the thinnest boundary layer in it
        nodes, weights = _quadrature.graded_rule(float(width[chunk].min()))
        Bq = _basis.evaluate(mu[chunk], 1j * Sp[chunk] ** 4, nodes, kind[chunk])
        dth = _system.combine(w[chunk], Bq.hat)
        wt = _system.combine(w[chunk], Bq.Fhat)
        quad[chunk] = (0.5 * (wt * np.conj(dth)) @ weights).imag
    return -2.0 * np.pi * Sp ** 2 * (lin + quad)


def propulsive_force(Sp: ArrayLike, mu: ArrayLike, gamma: ArrayLike, amplitude: ArrayLike=PAPER_AMPLITUDE) -> np.ndarray | float:
    r"""Propulsive force scaling function ``Upsilon_x(Sp, mu, gamma)`` (broadcasts).

    Defined through the period-averaged x-force of the fluid on the bundle,

    .. math:: \bar F_x = -(\zeta_\perp - \zeta_\parallel)\,\frac{\omega}{2\pi}
              \sqrt{\frac{E}{\omega\zeta_\perp}}\;\Upsilon_x,\qquad
              \Upsilon_x = -Sp^2 \int_0^{2\pi}\!\!\int_0^1 y_t\,y_s\,ds\,dt
              = -\pi Sp^2 \int_0^1 \mathrm{Re}(-i\,\tilde y\,\overline{\tilde\theta})\,ds .

    Sign convention: ``Upsilon_x > 0`` when the fluid pushes the bundle towards its base
    (``-x``); the Euler–Bernoulli filament (``mu = 0``) gives ``Upsilon_x > 0`` at every Sp.
    ``Upsilon_x`` scales with ``amplitude**2``.  Limits: ``(7 pi/360) A^2 Sp^6`` as
    ``Sp -> 0`` at ``mu = 0``; ``pi (1 - 1/sqrt 2) A^2`` as ``Sp -> infinity``.

    Evaluated in closed form (boundary values, no quadrature) for ``mu <= MU_SPLIT``
    and by the rigid-rotation split with graded quadrature above it;
    relative accuracy ~1e-12 throughout ``1e-3 <= Sp <= 100, 0 <= mu <= 1e8``.

    Parameters
    ----------
    Sp, mu, gamma : float or array_like
        Sperm number (> 0), sliding resistance (>= 0), basal compliance (in [0, 1]);
        they broadcast against each other.
    amplitude : float or array_like, default 0.4362
        Base angle amplitude A, rad.

    Returns
    -------
    float or ndarray
        ``Upsilon_x``, dimensionless, of the broadcast shape.

    Examples
    --------
    >>> import numpy as np
    >>> from counterbend.linear import propulsive_force
    >>> round(float(propulsive_force(4, 100, 0)), 6)       # the paper's case: reversed
    -0.526154
    >>> propulsive_force(np.array([1.0, 4.0]), 0, 0).round(4)   # a plain filament pushes forward
    array([0.0115, 0.1716])
    """
    Sp = check_sp(Sp); mu = check_mu(mu); gamma = check_gamma(gamma)
    A = check_amplitude(amplitude)
    shape = np.broadcast_shapes(Sp.shape, mu.shape, gamma.shape, A.shape)
    nd = len(shape)
    Sp, mu = (x.reshape((1,) * (nd - x.ndim) + x.shape) for x in (Sp, mu))
    w, kind, B = _solve(Sp, mu, gamma, shape)
    Sp, mu, gamma, A = (np.ascontiguousarray(np.broadcast_to(x, shape), dtype=float).ravel()
                        for x in (Sp, mu, gamma, A))
    out = np.empty(Sp.shape)
    hi = mu <= MU_SPLIT
    if np.all(hi):
        out[:] = _boundary_upsilon(Sp, mu, gamma, w, B)
    elif np.any(hi):
        Bh = B.take(hi)
        out[hi] = _boundary_upsilon(Sp[hi], mu[hi], gamma[hi], w[hi], Bh)
    lo = ~hi
    if np.any(lo):
        Bl = B.take(lo)
        out[lo] = _split_upsilon(Sp[lo], mu[lo], gamma[lo], w[lo], kind[lo], Bl)
    out *= A * A
    res = out.reshape(shape)
    return float(res) if res.ndim == 0 else res


@dataclass(frozen=True)
class ActuationSolution:
    r"""Periodic linear solution for one parameter set; evaluate it on any ``s`` (and ``t``).

    ``theta(s, t) = Re{theta_tilde(s) e^{-it}} = A(s) cos(t - Phi(s))``; ``s`` and ``t``
    broadcast with numpy rules (``s[None, :], t[:, None]`` gives a space–time grid).
    """

    Sp: float
    mu: float
    gamma: float
    amplitude: float
    _w: np.ndarray = field(repr=False)
    _kind: int = field(repr=False)

    # -- complex amplitudes ------------------------------------------------------
    def _basis_at(self, s, fields=None):
        s = check_arclength(s)
        flat = s.ravel()
        B = _basis.evaluate([self.mu], [1j * self.Sp ** 4], flat, [self._kind], fields)
        return s.shape, B

    def _field(self, s, name):
        shape, B = self._basis_at(s, (name,))
        return _system.combine(self._w[None], getattr(B, name))[0].reshape(shape)

    def theta_tilde(self, s: ArrayLike) -> np.ndarray:
        """Complex amplitude ``theta~(s)`` of the tangent angle."""
        return self.amplitude * (1.0 + self._field(s, "hat"))

    def dtheta_tilde(self, s: ArrayLike) -> np.ndarray:
        """``d theta~/ds`` (complex amplitude of the curvature)."""
        return self.amplitude * self._field(s, "d1")

    def derivative(self, s: ArrayLike, order: int) -> np.ndarray:
        """``d^k theta~/ds^k`` for ``order`` k in 0..3."""
        if order not in (0, 1, 2, 3):
            raise ValueError(f"order must be 0, 1, 2 or 3, got {order!r}")
        if order == 0:
            return self.theta_tilde(s)
        return self.amplitude * self._field(s, ("d1", "d2", "d3")[order - 1])

    def y_tilde(self, s: ArrayLike) -> np.ndarray:
        """Complex amplitude of the displacement, ``y~(s) = int_0^s theta~`` (pinned base)."""
        s_arr = check_arclength(s)
        return self.amplitude * (s_arr + self._field(s_arr, "Fhat"))

    def sliding_tilde(self, s: ArrayLike) -> np.ndarray:
        """Complex amplitude of ``Delta(s)/a = Delta0/a + theta - theta(0)`` (basal part included)."""
        return self.amplitude * (self._field(s, "hat") - self.gamma * self._integral())

    def _integral(self):
        """``int_0^1 (theta~ - theta~(0)) ds`` for unit amplitude."""
        return complex(self._field(np.array([1.0]), "Fhat")[0])

    def basal_sliding_tilde(self) -> complex:
        """Complex amplitude of the basal sliding ``Delta0/a = -gamma int_0^1 (theta - theta(0))``."""
        return -self.gamma * self.amplitude * self._integral()

    # -- real fields -------------------------------------------------------------
    _real = staticmethod(_basis.real_harmonic)

    def theta(self, s: ArrayLike, t: ArrayLike) -> np.ndarray:
        """Tangent angle ``theta(s, t)``."""
        return self._real(self.theta_tilde, s, t)

    def y(self, s: ArrayLike, t: ArrayLike) -> np.ndarray:
        """Transverse displacement ``y(s, t)`` (linear theory: ``x = s``)."""
        return self._real(self.y_tilde, s, t)

    def sliding(self, s: ArrayLike, t: ArrayLike) -> np.ndarray:
        """Sliding displacement ``Delta(s, t)/a`` including the basal sliding."""
        return self._real(self.sliding_tilde, s, t)

    def basal_sliding(self, t: ArrayLike) -> np.ndarray:
        """Basal sliding ``Delta0(t)/a``."""
        return np.real(self.basal_sliding_tilde() * np.exp(-1j * np.asarray(t, float)))

    # -- amplitude, phase, wave speed ------------------------------------------
    def amplitude_profile(self, s: ArrayLike) -> np.ndarray:
        """``A(s) = |theta~(s)|``."""
        return np.abs(self.theta_tilde(s))

    def phase(self, s: ArrayLike) -> np.ndarray:
        """Unwrapped phase ``Phi(s) = arg theta~(s)`` continuous from ``Phi(0) = 0``."""
        s = check_arclength(s)
        unit = 1.0 + self._field(s, "hat")
        raw = np.angle(unit)
        ref_s, ref_phase = self._phase_reference()
        cont = np.interp(s, ref_s, ref_phase)
        return raw + 2.0 * np.pi * np.round((cont - raw) / (2.0 * np.pi))

    def _phase_reference(self):
        rho_big, _ = _basis.roots(self.mu, 1j * self.Sp ** 4)
        nodes, _ = _quadrature.graded_rule(1.0 / np.sqrt(abs(complex(rho_big))))
        n_uniform = int(min(2e5, 200 + 40 * self.Sp))
        grid = np.unique(np.concatenate([[0.0, 1.0], nodes, np.linspace(0, 1, n_uniform)]))
        ph = np.unwrap(np.angle(1.0 + self._field(grid, "hat")))
        return grid, ph

    def phase_gradient(self, s: ArrayLike) -> np.ndarray:
        """``Phi'(s) = Im(theta~'/theta~)``."""
        s = check_arclength(s)
        return np.imag(self._field(s, "d1") / (1.0 + self._field(s, "hat")))

    def wave_speed(self, s: ArrayLike) -> np.ndarray:
        """Phase velocity ``v_p = 1/Phi'(s)`` (units ``L omega``); negative values are counter-waves.

        Where ``Phi'`` vanishes (always at the torque-free tip, where ``theta~'(1) = 0``)
        ``v_p`` is infinite; values of ``|Phi'|`` below 1e-9 of its maximum count as zero.
        """
        grad = self.phase_gradient(s)
        scale = np.max(np.abs(self.phase_gradient(np.linspace(0.0, 1.0, 401))))
        grad = np.where(np.abs(grad) <= 1e-9 * scale, 0.0, grad)
        with np.errstate(divide="ignore"):
            return 1.0 / grad

    def propulsive_force(self) -> float:
        """``Upsilon_x`` of this solution (see :func:`propulsive_force`)."""
        return float(propulsive_force(self.Sp, self.mu, self.gamma, self.amplitude))


def actuation(Sp: float, mu: float, gamma: float, amplitude: float=PAPER_AMPLITUDE) -> ActuationSolution:
    """Periodic linear response to the base angle ``theta(0,t) = amplitude cos t``.

    Pinned base (``y(0,t) = 0``), free tip; arclength in units of L, time in 1/omega.

    Parameters
    ----------
    Sp : float
        Sperm number ``L (zeta_perp omega / E)^(1/4)``, > 0.
    mu : float
        Sliding resistance ``a^2 L^2 k / E``, >= 0.
    gamma : float
        Basal compliance, in [0, 1].
    amplitude : float, default 0.4362
        Base angle amplitude, rad (negative: the same motion half a period later).

    Returns
    -------
    ActuationSolution
        ``theta(s, t)``, ``y(s, t)``, ``sliding(s, t)`` (Delta/a), the first harmonic
        ``amplitude_profile(s)``, ``phase(s)``, ``wave_speed(s)``, and
        ``propulsive_force()``; ``s`` and ``t`` broadcast.

    Examples
    --------
    >>> from counterbend.linear import actuation
    >>> sol = actuation(Sp=4, mu=100, gamma=0)
    >>> round(float(sol.amplitude_profile(1.0)), 4), round(float(sol.theta(0.0, 0.0)), 4)
    (0.3949, 0.4362)
    """
    Sp_a = check_sp(Sp); mu_a = check_mu(mu); g_a = check_gamma(gamma)
    A_a = check_amplitude(amplitude)
    for name, v in (("Sp", Sp_a), ("mu", mu_a), ("gamma", g_a), ("amplitude", A_a)):
        if v.ndim != 0:
            raise ValueError(f"{name} must be a scalar for actuation(); use propulsive_force for arrays")
    w, kind = _unit_weights(float(Sp_a).hex(), float(mu_a).hex(), float(g_a).hex())
    return ActuationSolution(float(Sp_a), float(mu_a), float(g_a), float(A_a), w, kind)


@functools.lru_cache(maxsize=256)
def _unit_weights(Sp: str, mu: str, gamma: str) -> tuple[np.ndarray, int]:
    """The unit-amplitude weights (read-only) and basis kind of one parameter set, kept
    for the next call with the same parameters (a simulation's linear start, its error
    estimate's levels and its summary solve the same system); keys are the exact floats
    (``float.hex``: -0.0 is not 0.0)."""
    w, kind, _ = _solve(*(np.array([float.fromhex(x)]) for x in (Sp, mu, gamma)))
    w0 = w[0]
    w0.setflags(write=False)
    return w0, int(kind[0])
