"""Independent continuum reference for the NONLINEAR free swimmer (any amplitude).

Derived from the model of linear/PHYSICS.md (sections 1 and 10, and the team's physics note)
alone; it shares no code with the simulator (``counterbend.nonlinear`` is imported only to
run it for the comparison below): no segments, no time stepping, no chain elimination.
The periodic swimming state is solved for directly, as one nonlinear algebraic system, by
space-time spectral collocation (Chebyshev-Lobatto in s, Fourier in t, the operators of
``continuum_reference.py``) in the HEAD's frame, where everything is periodic:

    psi(s, t) = theta(s, t) - phi(t)              shape relative to the head axis, psi(0) = 0
    u0(t)   = R(-phi) dr0/dt,  omega(t) = dphi/dt  base-joint velocity (head frame), spin

Equations (L = E = 1, time unit 1/omega_drive, zeta_perp = Sp^4, zeta_par = drag_ratio Sp^4;
t = (cos psi, sin psi), n = (-sin psi, cos psi) in the head frame):

    f_a = A sin(k s - t),   J = int_0^1 f_a = A (cos t - cos(k - t)) / k
    F = mu [psi - gamma I] + gamma J - f_a - m_a,   I = int_0^1 psi   (f = k Delta - f_a, basal
        spring; m_a = B sin(k s - t) the optional active moment, its reaction at the base)
    v(s) = u0 + int_0^s (omega + psi_t) n ds'                       (lab velocity, head components)
    f = -Sp^4 [(n.v) n + drag_ratio (t.v) t],   N(s) = int_s^1 f    (RFT; free tip N(1) = 0)
    psi_ss - F + cos(psi) N_y - sin(psi) N_x = 0                    (m_s + t x N = 0, interior)
    psi(0) = 0,   psi_s(1) = 0                                      (gauge; m(1) = 0)
    head centre at -b e_x, u_c = u0 - b omega e_y,
    F_h = -Sp^4 (c_par u_cx, c_perp u_cy),   T_h = -Sp^4 c_rot omega (Chwang & Wu drags)
    int_0^1 f ds + F_h = 0,   int_0^1 (r - r0) x f ds - b F_hy + T_h = 0   (force-, torque-free)

so the base moment m(0) = psi_s(0) + int F and the head's torque balance follow from the
interior equation (not imposed: their residual is a convergence check).  ``head_radius = 0``
is a bare free bundle (zero head drags).  Newton's method, with the exact Jacobian built
from time-local complex steps (the residual at t_i depends on psi(t_k) only through
psi_t = D_t psi), from psi = 0, continued in amplitude when needed.

Observables of the periodic state: phi_p(t) = int (omega - <omega>) dt (zero mean), the lab
velocity of the head centre V = R(phi_p) u_c, the mean heading -(<cos phi_p>, <sin phi_p>);
``swimming_speed`` U = <V> along it (> 0: head first), ``rotation_rate`` <omega>, ``power``
P = -<int f.v + F_h.u_c + T_h omega> (dissipation, E omega / L), the motors' power
<int (f_a + m_a) psi_t - gamma J I_t> (equal to P: a check), ``efficiency`` (zeta_par L + zeta_h,par) U^2 / P.

``Transient`` integrates the same continuum equations in time (method of lines, scipy BDF)
for the start-up from rest, which fixes the heading and the path the periodic state leaves
free; ``transient_compare`` sets the simulator's head path and angle against it.

Runs (the tables of the README's free-swimmer section; the simulator extrapolated from
N = 160, 320 at second order, rtol 1e-10; ~1.5-5 min on a shared 2-core machine):

    python validation/swimmer_reference.py [--quick] [-o validation/figures/swimmer_reference.md]
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np
from numpy.polynomial import chebyshev as C
from scipy.integrate import solve_ivp

from threadpoolctl import threadpool_limits

from counterbend.linear import swimming
from counterbend.nonlinear import BundleParameters, simulate
from counterbend.nonlinear.scenes import Swimmer
from counterbend.validation.continuum_reference import _cheb_ops, _fourier_diff
from counterbend.validation._record import add_write_option, write_results

__all__ = ["CASES", "TRANSIENT_CASES", "SwimmerState", "Transient", "compare", "transient_compare",
           "transient_table", "converged", "head_drags", "main", "periodic_swimmer",
           "simulator_run", "table"]


def head_drags(head_radius, head_aspect=1.0, viscosity=0.5):
    """(c_par, c_perp, c_rot) = prolate-spheroid Stokes drags / zeta_perp (units L, L, L^3).

    Chwang & Wu (1975): with e = sqrt(1 - aspect^-2), Lg = ln((1+e)/(1-e)),
    zeta_par = 16 pi eta b e^3 / ((1+e^2) Lg - 2e), zeta_perp = 32 pi eta b e^3 / (2e + (3e^2-1) Lg),
    zeta_rot = 32 pi eta b^3 e^3 (2 - e^2) / (3 ((1+e^2) Lg - 2e)); eta = viscosity zeta_perp.
    For e <= 1/2 the denominators are summed as their series (no 0/0 at the sphere):
    (1+e^2) Lg - 2e = 2 sum_{n>=1} 4n/(4n^2-1) e^(2n+1), 2e + (3e^2-1) Lg = 2 sum 4(n+1)/(4n^2-1) e^(2n+1).
    """
    b = float(head_radius)
    if b == 0.0:
        return 0.0, 0.0, 0.0
    e = math.sqrt(1.0 - 1.0 / head_aspect ** 2)
    if e <= 0.5:
        n = np.arange(1, 60)
        d_par_e3 = 2.0 * np.sum(4 * n / (4 * n ** 2 - 1) * e ** (2 * n - 2))     # D_par / e^3
        d_perp_e3 = 2.0 * np.sum(4 * (n + 1) / (4 * n ** 2 - 1) * e ** (2 * n - 2))
    else:
        lg = math.log((1 + e) / (1 - e))
        d_par_e3 = ((1 + e * e) * lg - 2 * e) / e ** 3
        d_perp_e3 = (2 * e + (3 * e * e - 1) * lg) / e ** 3
    eta = viscosity
    return (16 * math.pi * eta * b / d_par_e3, 32 * math.pi * eta * b / d_perp_e3,
            32 * math.pi * eta * b ** 3 * (2 - e * e) / (3 * d_par_e3))


class _Swimmer:
    """The collocation problem on K times x M Chebyshev points; unknowns per time
    [psi (M), u0x, u0y, omega]."""

    def __init__(self, Sp, mu, gamma, amplitude, wavenumber, head_radius, head_aspect,
                 viscosity, drag_ratio, M, K, active_moment=0.0):
        self.Sp4, self.mu, self.gamma, self.rho = Sp ** 4, mu, gamma, drag_ratio
        self.A, self.k, self.b, self.B = amplitude, wavenumber, head_radius, active_moment
        self.c = head_drags(head_radius, head_aspect, viscosity)
        self.M, self.K = M, K
        self.s, self.D1, self.D2, self.Q, self.w = _cheb_ops(M)
        self.t = 2.0 * np.pi * np.arange(K) / K
        self.Dt = _fourier_diff(K)
        self.fa, self.J = self.drive(self.t)

    def drive(self, t):
        """f_a + m_a on the Chebyshev points (..., M) and J(t) = int_0^1 f_a (...) at times t.

        The active moment density m_a = B sin(k s - t) (its reaction borne at the base, not
        by the basal spring) adds its virtual work int m_a d psi: it enters F as f_a does,
        without a share in J."""
        t = np.asarray(t, float)
        fa = (self.A + self.B) * np.sin(self.k * self.s - t[..., None])
        return fa, self.A * self.wave_integral(t)

    def wave_integral(self, t, rate=False):
        """int_0^1 sin(k s - t) ds (or its time derivative), exact."""
        if self.k == 0:
            return -np.cos(t) if rate else -np.sin(t)
        if rate:
            return -(np.sin(t) + np.sin(self.k - t)) / self.k
        return (np.cos(t) - np.cos(self.k - t)) / self.k

    # -- the physics, local in time: arrays (..., K, M) and (..., K) --------------------
    def kinematics(self, psi, psit, ux, uy, om):
        c, sn = np.cos(psi), np.sin(psi)
        rate = om[..., None] + psit
        vx = ux[..., None] + (-rate * sn) @ self.Q.T
        vy = uy[..., None] + (rate * c) @ self.Q.T
        vn = -sn * vx + c * vy
        vt = c * vx + sn * vy
        fx = -self.Sp4 * (-vn * sn + self.rho * vt * c)
        fy = -self.Sp4 * (vn * c + self.rho * vt * sn)
        cpar, cperp, crot = self.c
        ucx, ucy = ux, uy - self.b * om
        Fh = (-self.Sp4 * cpar * ucx, -self.Sp4 * cperp * ucy)
        Th = -self.Sp4 * crot * om
        return c, sn, vx, vy, fx, fy, (ucx, ucy), Fh, Th

    def residual_local(self, psi, psit, ux, uy, om, fa=None, J=None):
        """(shape rows (..., K, M), balance rows (..., K, 3)), scaled O(1); the drive fa, J
        of the collocation times unless given (any shapes broadcasting with psi, ux)."""
        fa = self.fa if fa is None else fa
        J = self.J if J is None else J
        c, sn, vx, vy, fx, fy, uc, Fh, Th = self.kinematics(psi, psit, ux, uy, om)
        F = self.mu * (psi - self.gamma * (psi @ self.w)[..., None]) + self.gamma * np.asarray(J)[..., None] - fa
        qx, qy = fx @ self.Q.T, fy @ self.Q.T
        Nx, Ny = qx[..., -1:] - qx, qy[..., -1:] - qy
        r = psi @ self.D2.T - F + c * Ny - sn * Nx
        r[..., 0] = psi[..., 0]
        r[..., -1] = psi @ self.D1[-1]
        X, Y = c @ self.Q.T, sn @ self.Q.T                  # r - r0
        g = np.stack([qx[..., -1] + Fh[0], qy[..., -1] + Fh[1],
                      (X * fy - Y * fx) @ self.w - self.b * Fh[1] + Th], axis=-1) / self.Sp4
        return r, g

    # -- global system ------------------------------------------------------------------
    def split(self, x):
        x = x.reshape(self.K, self.M + 3)
        return x[:, :self.M], x[:, self.M], x[:, self.M + 1], x[:, self.M + 2]

    def residual(self, x):
        psi, ux, uy, om = self.split(x)
        r, g = self.residual_local(psi, self.Dt @ psi, ux, uy, om)
        return np.concatenate([r, g], axis=1).ravel()

    def jacobian(self, x):
        """Exact: d R_i / d x_k = A_i delta_ik + B_i Dt[i, k] (B: the psi_t dependence)."""
        psi, ux, uy, om = self.split(x)
        psit = self.Dt @ psi
        M, K, h = self.M, self.K, 1e-30
        P = psi.astype(complex)[None].repeat(M, 0)
        idx = np.arange(M)
        P[idx, :, idx] += 1j * h                    # column j perturbed at every time
        Pt = psit.astype(complex)[None].repeat(M, 0)
        Pt[idx, :, idx] += 1j * h
        U = [np.asarray(v, complex)[None].repeat(3, 0) for v in (ux, uy, om)]
        for j in range(3):
            U[j][j] += 1j * h
        A = np.zeros((K, M + 3, M + 3))
        B = np.zeros((K, M + 3, M))
        for (r, g), target in (
                (self.residual_local(P, psit, ux, uy, om), ("A", 0)),
                (self.residual_local(psi, Pt, ux, uy, om), ("B", 0)),
                (self.residual_local(psi.astype(complex)[None].repeat(3, 0), psit, *U), ("A", M))):
            col = np.concatenate([r, g], axis=2).imag / h          # (ncols, K, M+3)
            dst = A if target[0] == "A" else B
            dst[:, :, target[1]:target[1] + col.shape[0]] = col.transpose(1, 2, 0)
        Jac = np.zeros((K, M + 3, K, M + 3))
        Jac[np.arange(K), :, np.arange(K), :] = A
        Jac[:, :, :, :M] += B[:, :, None, :] * self.Dt[:, None, :, None]
        n = K * (M + 3)
        return Jac.reshape(n, n)


class SwimmerState:
    """The periodic state on the (K, M) grid and its observables (see the module doc)."""

    def __init__(self, prob, x, residual, iterations):
        self.problem, self.x, self.residual, self.iterations = prob, x, residual, iterations
        self.psi, self.ux, self.uy, self.omega = prob.split(x)
        self.s, self.t = prob.s, prob.t
        p = prob
        self.psit = p.Dt @ self.psi
        (_, _, vx, vy, fx, fy, self.uc, self.Fh, self.Th) = p.kinematics(
            self.psi, self.psit, self.ux, self.uy, self.omega)
        self._v, self._f = (vx, vy), (fx, fy)
        self.rotation_rate = float(np.mean(self.omega))
        # head angle oscillation: Fourier integral of omega - <omega>
        wk = np.fft.rfft(self.omega - self.rotation_rate)
        kk = np.arange(wk.size)
        ph = np.zeros_like(wk)
        ph[1:] = wk[1:] / (1j * kk[1:])                # x(t) = sum c_k e^{ikt}
        if p.K % 2 == 0:
            ph[-1] = 0.0                                   # Nyquist mode: no integral
        self.phi = np.fft.irfft(ph, n=p.K)
        c, sn = np.cos(self.phi), np.sin(self.phi)
        Vx = c * self.uc[0] - sn * self.uc[1]
        Vy = sn * self.uc[0] + c * self.uc[1]
        self.mean_velocity = np.array([np.mean(Vx), np.mean(Vy)])
        head = -np.array([np.mean(c), np.mean(sn)])
        self.heading = head / np.linalg.norm(head)
        self.swimming_speed = float(self.mean_velocity @ self.heading)
        self.lateral_speed = float(self.mean_velocity @ np.array([-self.heading[1], self.heading[0]]))
        diss = -(fx * vx + fy * vy) @ p.w - (self.Fh[0] * self.uc[0] + self.Fh[1] * self.uc[1]) \
            - self.Th * self.omega
        self.power = float(np.mean(diss))
        I_t = self.psit @ p.w
        self.motor_power = float(np.mean(p.fa * self.psit @ p.w - p.gamma * p.J * I_t))
        self.efficiency = (p.rho + p.c[0]) * p.Sp4 * self.swimming_speed ** 2 / self.power
        # head torque balance from the base moment (not imposed; a convergence check)
        F = p.mu * (self.psi - p.gamma * (self.psi @ p.w)[:, None]) + p.gamma * p.J[:, None] - p.fa
        m0 = self.psi @ p.D1[0] + F @ p.w
        self.head_torque_residual = float(np.max(np.abs(m0 - p.b * self.Fh[1] + self.Th)))

    def psi_at(self, s, t):
        """psi by Chebyshev x trigonometric interpolation at arclengths s (n,) and times t (m,):
        (m, n)."""
        return _trig_eval(_cheb_interp(self.psi, s), np.asarray(t))

    def phi_at(self, t):
        return _trig_eval(self.phi[:, None], np.asarray(t))[:, 0]


def _cheb_interp(vals, s):
    """Values (F, M) on the Chebyshev-Lobatto points of [0, 1] interpolated at s (n,): (F, n)."""
    M = vals.shape[-1]
    x = -np.cos(np.pi * np.arange(M) / (M - 1))
    coef = np.linalg.solve(C.chebvander(x, M - 1), vals.T)          # (M, F)
    return C.chebval(2 * np.asarray(s) - 1, coef)


def _trig_eval(vals, t):
    """Trigonometric interpolant of samples vals (K, ...) on t_k = 2 pi k / K at times t."""
    K = vals.shape[0]
    ck = np.fft.fft(vals, axis=0) / K
    freq = np.fft.fftfreq(K, 1.0 / K)
    if K % 2 == 0:
        ck[K // 2] *= 0.5
        ck = np.concatenate([ck, ck[K // 2:K // 2 + 1]], axis=0)
        freq = np.concatenate([freq, [K // 2]])
    E = np.exp(1j * np.outer(t, freq))
    return np.real(E @ ck)


def periodic_swimmer(Sp, mu, gamma, amplitude, wavenumber=2 * math.pi, head_radius=0.0,
                     head_aspect=1.0, viscosity=0.5, drag_ratio=0.5, M=32, K=32, tol=1e-11,
                     maxiter=40, initial=None, steps=None, active_moment=0.0):
    """The periodic swimming state by Newton's method; raises RuntimeError when it fails.
    ``steps``: amplitude continuation stages (default: 1, more if Newton stalls);
    ``initial``: a SwimmerState on the same grid to start from."""
    with threadpool_limits(1):
        prob = _Swimmer(Sp, mu, gamma, amplitude, wavenumber, head_radius, head_aspect,
                        viscosity, drag_ratio, M, K, active_moment)
        if initial is not None:
            return _newton(prob, np.array(initial.x), tol, maxiter)
        x = np.zeros(K * (M + 3))
        for n in ([steps] if steps else [1, 4, 16]):
            try:
                for j in range(1, n + 1):
                    sub = _Swimmer(Sp, mu, gamma, amplitude * j / n, wavenumber, head_radius,
                                   head_aspect, viscosity, drag_ratio, M, K, active_moment * j / n)
                    st = _newton(sub, x, tol, maxiter)
                    x = st.x
                return SwimmerState(prob, x, st.residual, st.iterations)
            except RuntimeError:
                x = np.zeros(K * (M + 3))
        raise RuntimeError(f"swimmer reference: Newton failed at A = {amplitude} (M = {M}, K = {K})")


def _newton(prob, x, tol, maxiter):
    scale = abs(prob.A) + abs(prob.B) or 1.0              # the residual of psi = 0
    err = np.inf
    for it in range(maxiter):
        r = prob.residual(x)
        err = float(np.max(np.abs(r)))
        if not np.isfinite(err):
            break
        if err < tol * scale:
            return SwimmerState(prob, x, err, it)
        dx = np.linalg.solve(prob.jacobian(x), r)
        step = 1.0
        while step > 1e-3:                                 # damped when far
            xn = x - step * dx
            en = float(np.max(np.abs(prob.residual(xn))))
            if en < err:
                break
            step /= 2
        else:
            break
        x = xn
    raise RuntimeError(f"swimmer reference: Newton did not converge (residual {err:.2e})")


class Transient:
    """The same continuum swimmer integrated in time (method of lines, scipy BDF), for the
    start-up from any shape: the lab-frame path and heading, which the periodic state does
    not fix.  State: psi at the interior Chebyshev points (psi(0) = 0 and psi_s(1) = 0 give
    the end values), the head angle phi and the base joint r0 (lab frame).  The rates solve
    the collocation rows, which are affine in (psi_t, u0, omega): M + 3 equations (interior
    rows, psi_t(0) = 0, d/dt psi_s(1) = 0, the force and torque balances; for a bare
    swimmer the torque row is replaced by d/dt m(0) = 0, see ``rates``); then
    dphi/dt = omega, dr0/dt = R(phi) u0.  Jacobian by complex steps."""

    def __init__(self, Sp, mu, gamma, amplitude, wavenumber=2 * math.pi, head_radius=0.0,
                 head_aspect=1.0, viscosity=0.5, drag_ratio=0.5, M=24, active_moment=0.0):
        self.p = _Swimmer(Sp, mu, gamma, amplitude, wavenumber, head_radius, head_aspect,
                          viscosity, drag_ratio, M, 2, active_moment)
        self.M = M
        d = self.p.D1[-1]
        self._tip = -d[:-1] / d[-1]               # psi(1) from the others (psi_s(1) = 0)

    def base_moment(self, t, psi):
        """m(0) = psi_s(0) + int F of shapes psi (..., M) at time t (zero for a bare swimmer)."""
        p = self.p
        W = p.wave_integral(t)
        return psi @ p.D1[0] + (1 - p.gamma) * (p.mu * (psi @ p.w) - p.A * W) - p.B * W

    def full_psi(self, inner):
        z = np.zeros(inner.shape[:-1] + (1,), inner.dtype)
        body = np.concatenate([z, inner], axis=-1)
        return np.concatenate([body, (body @ self._tip)[..., None]], axis=-1)

    def rates(self, t, y):
        """dy/dt for states y (..., M + 1) (complex allowed); also (u0, omega)."""
        p, M = self.p, self.M
        psi = self.full_psi(y[..., :M - 2])
        fa, J = p.drive(np.full(y.shape[:-1], t))
        lead = y.shape[:-1]
        # affine in z = (psi_t (M), ux, uy, omega): evaluate at z = 0 and at the unit vectors
        E = np.eye(M + 3)
        Z = np.broadcast_to(E, lead + (M + 3, M + 3))
        zero = np.zeros(lead + (1, M + 3))
        Zs = np.concatenate([zero, Z], axis=-2)                     # (..., M + 4, M + 3)
        P = np.broadcast_to(psi[..., None, :], lead + (M + 4, M))
        r, g = p.residual_local(P, Zs[..., :M], Zs[..., M], Zs[..., M + 1], Zs[..., M + 2],
                                fa[..., None, :], J[..., None])
        if p.b:
            last = g
        else:
            # bare: the torque row is the integral of the interior rows, i.e. the end's
            # moment m(0) = psi_s(0) + (1 - gamma)(mu I - J) = 0, a condition on the shape
            # alone; its time derivative replaces it (index reduction)
            Wt = p.wave_integral(t, rate=True)
            pt = Zs[..., :M]
            m0t = (pt @ p.D1[0] + (1 - p.gamma) * (p.mu * (pt @ p.w) - p.A * Wt) - p.B * Wt)
            last = np.concatenate([g[..., :2], m0t[..., None]], axis=-1)
        rows = np.concatenate([r[..., 1:M - 1], Zs[..., :1], Zs[..., :M] @ p.D1[-1][:, None], last],
                              axis=-1)                              # (..., M + 4, M + 3)
        c = rows[..., 0, :]
        A = np.swapaxes(rows[..., 1:, :] - c[..., None, :], -1, -2)
        z = np.linalg.solve(A, -c[..., None])[..., 0]
        psit, ux, uy, om = z[..., 1:M - 1], z[..., M], z[..., M + 1], z[..., M + 2]
        phi = y[..., M - 2]
        cp, sp = np.cos(phi), np.sin(phi)
        dy = np.concatenate([psit, om[..., None], (cp * ux - sp * uy)[..., None],
                             (sp * ux + cp * uy)[..., None]], axis=-1)
        return dy

    def jac(self, t, y):
        n, h = y.size, 1e-30
        Y = np.repeat(y.astype(complex)[None], n, 0)
        Y[np.arange(n), np.arange(n)] += 1j * h
        return (self.rates(t, Y).imag / h).T

    def run(self, t_eval, phi0=0.0, r0=(0.0, 0.0), psi0=None, rtol=1e-10, atol=1e-12):
        """Integrate from t_eval[0]; returns dict t, psi (F, M) on self.p.s, phi (F,),
        head centre (F, 2)."""
        M = self.M
        y0 = np.zeros(M + 1)
        if psi0 is not None:
            y0[:M - 2] = psi0(self.p.s[1:M - 1])
        y0[M - 2], y0[M - 1], y0[M] = phi0, *r0
        if not self.p.b and abs(self.base_moment(t_eval[0], self.full_psi(y0[:M - 2]))) > 1e-9:
            raise ValueError("a bare swimmer's start must carry no base moment "
                             "(psi_s(0) + (1 - gamma)(mu I - J(t0)) - int m_a = 0)")
        with threadpool_limits(1):
            sol = solve_ivp(lambda t, y: self.rates(t, y), (t_eval[0], t_eval[-1]), y0,
                            method="BDF", jac=self.jac, t_eval=t_eval, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"swimmer reference (transient): {sol.message}")
        Y = sol.y.T
        phi = Y[:, M - 2]
        b = self.p.b
        centre = Y[:, M - 1:] - b * np.stack([np.cos(phi), np.sin(phi)], axis=-1)
        return {"t": sol.t, "psi": self.full_psi(Y[:, :M - 2]), "phi": phi, "centre": centre,
                "nfev": sol.nfev}


OBSERVABLES = ("swimming_speed", "efficiency", "power", "rotation_rate")


def converged(Sp, mu, gamma, amplitude, M=(32, 40), K=(32, 40), **kw):
    """(finer SwimmerState, {name: (value, |change between the two resolutions|)})."""
    a = periodic_swimmer(Sp, mu, gamma, amplitude, M=M[0], K=K[0], **kw)
    b = periodic_swimmer(Sp, mu, gamma, amplitude, M=M[1], K=K[1], **kw)
    return b, {n: (getattr(b, n), abs(getattr(b, n) - getattr(a, n))) for n in OBSERVABLES}


# -- the comparison with the simulator ---------------------------------------------------

# (label, mu, gamma, amplitude, wavenumber, head_radius, head_aspect[, other compare() keys])
CASES = (
    ("shipped scene", 100.0, 0.0, 100.0, 2 * math.pi, 0.1, 2.0),
    ("study A=20", 0.0, 0.0, 20.0, 2 * math.pi, 0.05, 1.67),
    ("study A=40", 0.0, 0.0, 40.0, 2 * math.pi, 0.05, 1.67),
    ("mu0 g0 bare", 0.0, 0.0, 40.0, 3 * math.pi, 0.0, 1.0),
    ("mu0 g1 bare", 0.0, 1.0, 40.0, 3 * math.pi, 0.0, 1.0),
    ("mu0 g1 head", 0.0, 1.0, 40.0, 3 * math.pi, 0.1, 2.0),
    ("mu100 g0 bare", 100.0, 0.0, 200.0, 3 * math.pi, 0.0, 1.0),
    ("mu100 g1 bare", 100.0, 1.0, 200.0, 3 * math.pi, 0.0, 1.0),
    ("mu100 g1 head", 100.0, 1.0, 200.0, 3 * math.pi, 0.1, 2.0),
    # elsewhere in parameter space: a tip-to-base wave (swims tail first), another Sp and
    # drag ratio; a short wave with zeta_par > zeta_perp (tail first); a nearly held head
    ("Sp2 rho0.7 k<0", 10.0, 0.5, 30.0, -2 * math.pi, 0.1, 1.0, {"Sp": 2.0, "drag_ratio": 0.7}),
    ("rho2 k=5pi", 10.0, 0.3, 80.0, 5 * math.pi, 0.2, 5.0, {"drag_ratio": 2.0}),
    ("sphere head 3L", 100.0, 1.0, 200.0, 2 * math.pi, 3.0, 1.0, {"periods": 10}),
    # the active moment option (no linear theory; the simulator from rest, 8 beats); at
    # gamma = 0.5 and k = 3 pi (J != 0) it differs from the same sliding force
    ("active moment 40", 30.0, 0.5, 20.0, 3 * math.pi, 0.1, 2.0,
     {"active_moment": 40.0, "periods": 8}),
    # stiff cross-links: the simulator's graded grid (grid="auto" from mu > 100), the
    # reference's boundary layers of width mu^-1/2 want more Chebyshev points
    ("mu1000 graded", 1000.0, 0.5, 1500.0, 2 * math.pi, 0.1, 2.0, {"M": (40, 56), "K": (32, 40)}),
    # a uniform drive (k = 0): only the basal spring's share (1 - gamma) J bends the bundle
    ("k=0 uniform drive", 10.0, 0.0, 40.0, 0.0, 0.1, 2.0),
)
QUICK = ("shipped scene", "study A=40", "mu100 g1 head")
SP, RHO, VISC = 4.0, 0.5, 0.5


def simulator_run(mu, gamma, amplitude, wavenumber, head_radius, head_aspect, N, periods=5,
                  rtol=1e-10, atol=1e-13, frames_per_beat=40, Sp=SP, drag_ratio=RHO,
                  viscosity=VISC, active_moment=0.0):
    """The simulator's observables and its last-beat shape psi_i = theta_i - phi at the
    segment midpoints (dict)."""
    p = BundleParameters(mu=mu, gamma=gamma, Sp=Sp, drag_ratio=drag_ratio)
    sc = Swimmer(amplitude=amplitude, wavenumber=wavenumber, periods=periods,
                 head_radius=head_radius, head_aspect=head_aspect if head_radius else 1.0,
                 viscosity=viscosity, active_moment=active_moment,
                 start="rest" if active_moment else "linear")
    res = simulate(p, sc, N=N, rtol=rtol, atol=atol, n_frames=periods * frames_per_beat + 1)
    o = res.scene_output
    last = slice(-frames_per_beat - 1, -1)                      # one beat, end excluded
    phi = np.asarray(res.head_orientation)[last, 0]
    out = {n: float(o[n]) for n in OBSERVABLES}
    out.update(periodicity=float(o["periodicity"]), lateral_speed=float(o["lateral_speed"]),
               t=np.asarray(res.t)[last], phi=phi - phi.mean(),
               psi=np.asarray(res.theta)[last] - phi[:, None],
               s=np.asarray(res.s))                       # segment midpoints (graded or not)
    return out


def compare(label, mu, gamma, amplitude, wavenumber, head_radius, head_aspect, Ns=(160, 320),
            M=(32, 40), K=(32, 48), Sp=SP, drag_ratio=RHO, viscosity=VISC, periods=5,
            active_moment=0.0):
    """One row: reference (with its resolution change) against the simulator at each N and
    extrapolated at second order from the last two."""
    phys = dict(Sp=Sp, drag_ratio=drag_ratio, viscosity=viscosity, periods=periods,
                active_moment=active_moment)
    ref, change = converged(Sp, mu, gamma, amplitude, M=M, K=K, wavenumber=wavenumber,
                            head_radius=head_radius, head_aspect=head_aspect,
                            viscosity=viscosity, drag_ratio=drag_ratio, active_moment=active_moment)
    sims = [simulator_run(mu, gamma, amplitude, wavenumber, head_radius, head_aspect, N, **phys)
            for N in Ns]
    row = {"label": label, "Sp": Sp, "drag_ratio": drag_ratio, "viscosity": viscosity, "mu": mu, "gamma": gamma, "A": amplitude, "k": wavenumber,
           "head": head_radius, "max_psi": float(np.abs(ref.psi).max()),
           "periodicity": max(s["periodicity"] for s in sims),
           "ref_motor_vs_power": ref.motor_power / ref.power - 1}
    for n in OBSERVABLES:
        vals = [s[n] for s in sims]
        ext = (4 * vals[-1] - vals[-2]) / 3
        row[n] = {"ref": change[n][0], "ref_change": change[n][1], "sim": vals, "ext": ext}
    # waveform: max |psi_sim - psi_ref| over the last beat (rad), per N; head pitch likewise
    row["psi_err"] = [float(np.abs(s["psi"] - ref.psi_at(s["s"], s["t"])).max()) for s in sims]
    row["phi_err"] = [float(np.abs(s["phi"] - ref.phi_at(s["t"])).max()) for s in sims]
    row["phi_amp"] = float(np.abs(ref.phi).max())
    lin = swimming(Sp, mu, gamma, amplitude, wavenumber, head_radius=head_radius,
                   drag_ratio=drag_ratio, head_aspect=head_aspect, viscosity=viscosity)
    # no linear theory of the active moment
    row["U_over_linear"] = math.nan if active_moment else ref.swimming_speed / lin.swimming_speed
    row["eff_over_linear"] = math.nan if active_moment else ref.efficiency / lin.efficiency
    return row


def linear_limit(theta_max=1e-3, wavenumber=3 * math.pi, M=24, K=16):
    """Rows (mu, gamma, head, U/U_lin - 1 at theta_max and theta_max/2, efficiency and power
    likewise at theta_max, max |psi - psi_lin| / max |psi_lin|): the reference against
    counterbend.linear.swimming; the differences are the O(theta^2) nonlinear corrections
    (they fall 4x when the amplitude halves)."""
    rows = []
    for mu in (0.0, 100.0):
        for gamma in (0.0, 1.0):
            for head, aspect in ((0.0, 1.0), (0.1, 2.0)):
                kw = dict(head_radius=head, drag_ratio=RHO, head_aspect=aspect, viscosity=VISC)
                unit = swimming(SP, mu, gamma, 1.0, wavenumber, **kw)
                ss = np.linspace(0, 1, 41)
                A0 = theta_max / np.abs(unit.theta_tilde(ss) - unit.theta_tilde(0.0)).max()
                res = []
                for A in (A0, A0 / 2):
                    st = periodic_swimmer(SP, mu, gamma, A, wavenumber, M=M, K=K, **kw)
                    lin = swimming(SP, mu, gamma, A, wavenumber, **kw)
                    tt = st.t
                    psi_lin = (np.asarray(lin.theta(st.s[None, :], tt[:, None]))
                               - np.asarray(lin.head_angle(tt))[:, None])
                    res.append((st.swimming_speed / lin.swimming_speed - 1,
                                st.efficiency / lin.efficiency - 1, st.power / lin.power - 1,
                                float(np.abs(st.psi - psi_lin).max() / np.abs(psi_lin).max())))
                rows.append((mu, gamma, head, res[0][0], res[1][0], *res[0][1:]))
    return rows


TRANSIENT_CASES = (
    ("shipped scene", 100.0, 0.0, 100.0, 2 * math.pi, 0.1, 2.0),
    ("study A=40", 0.0, 0.0, 40.0, 2 * math.pi, 0.05, 1.67),
    ("mu0 g1 bare", 0.0, 1.0, 40.0, 3 * math.pi, 0.0, 1.0),
    ("mu100 g1 head", 100.0, 1.0, 200.0, 3 * math.pi, 0.1, 2.0),
    ("active moment 40", 30.0, 0.5, 20.0, 3 * math.pi, 0.1, 2.0, {"active_moment": 40.0}),
)


def transient_compare(label, mu, gamma, amplitude, wavenumber, head_radius, head_aspect,
                      Ns=(160, 320), M=(24, 32), periods=2, frames_per_beat=40, active_moment=0.0):
    """From rest (straight, at the simulator's initial head position and angle): max over
    the frames of the head-centre path error |r_c,sim - r_c,ref|, the head-angle error and
    the shape error, per N and for the path and angle extrapolated at second order."""
    aspect = head_aspect if head_radius else 1.0
    sims = []
    for N in Ns:
        p = BundleParameters(mu=mu, gamma=gamma, Sp=SP, drag_ratio=RHO)
        sc = Swimmer(amplitude=amplitude, wavenumber=wavenumber, periods=periods,
                     head_radius=head_radius, head_aspect=aspect, viscosity=VISC, start="rest",
                     active_moment=active_moment)
        r = simulate(p, sc, N=N, rtol=1e-10, atol=1e-13, n_frames=periods * frames_per_beat + 1)
        phi = np.asarray(r.head_orientation)[:, 0]
        sims.append({"t": np.asarray(r.t), "centre": np.asarray(r.path), "phi": phi,
                     "psi": np.asarray(r.theta) - phi[:, None], "s": np.asarray(r.s)})
    s0 = sims[0]
    if np.abs(s0["psi"][0]).max() > 1e-14:
        raise RuntimeError("the simulator's rest start is not straight")
    phi0 = float(s0["phi"][0])
    r0 = s0["centre"][0] + head_radius * np.array([math.cos(phi0), math.sin(phi0)])
    refs = [Transient(SP, mu, gamma, amplitude, wavenumber, head_radius, aspect, VISC, RHO, M=m,
                      active_moment=active_moment)
            .run(s0["t"], phi0=phi0, r0=r0) for m in M]
    ref = refs[-1]

    def err(a, b):
        return float(np.abs(a - b).max())

    ext = {q: (4 * sims[-1][q] - sims[-2][q]) / 3 for q in ("centre", "phi")}
    return {"label": label, "mu": mu, "gamma": gamma, "A": amplitude, "k": wavenumber,
            "head": head_radius, "periods": periods,
            "distance": float(np.linalg.norm(ref["centre"][-1] - ref["centre"][0])),
            "turn": float(abs(ref["phi"][-1] - ref["phi"][0])),
            "ref_change": max(err(refs[0]["centre"], ref["centre"]), err(refs[0]["phi"], ref["phi"])),
            "centre_err": [err(s["centre"], ref["centre"]) for s in sims] + [err(ext["centre"], ref["centre"])],
            "phi_err": [err(s["phi"], ref["phi"]) for s in sims] + [err(ext["phi"], ref["phi"])],
            "psi_err": [err(s["psi"], _cheb_interp(ref["psi"], s["s"])) for s in sims]}


def transient_table(rows, Ns):
    hdr = ("| case (from rest) | μ | γ | A | k/π | head | beats | distance swum (L) | heading turned (rad) "
           "| path error N=%d, N=%d, extrap. (L) | heading error N=%d, N=%d, extrap. (rad) "
           "| ψ error N=%d (rad) | reference change M=24→32 |" % (*Ns, *Ns, Ns[-1]))
    lines = [hdr, "|" + "---|" * (hdr.count("|") - 1)]
    for r in rows:
        lines.append(
            f"| {r['label']} | {r['mu']:g} | {r['gamma']:g} | {r['A']:g} | {r['k'] / math.pi:g} | "
            f"{r['head']:g} | {r['periods']:g} | {r['distance']:.4f} | {r['turn']:.4f} | "
            + ", ".join(f"{x:.1e}" for x in r["centre_err"]) + " | "
            + ", ".join(f"{x:.1e}" for x in r["phi_err"]) + f" | {r['psi_err'][-1]:.1e} | "
            f"{r['ref_change']:.0e} |")
    return "\n".join(lines)


def _ratio(r):
    if math.isnan(r["U_over_linear"]):
        return "—"                          # no linear theory (the active moment)
    return f"{r['U_over_linear']:.2f}, {r['eff_over_linear']:.2f}"


def _rel(x, ref):
    return (x - ref) / abs(ref) if ref else x - ref


def table(rows, Ns):
    hdr = ("| case | Sp, ζ∥/ζ⊥ | μ | γ | A | k/π | head | max ψ (rad) | U/U_lin, η/η_lin | U ref | U: sim N=%d, N=%d, extrap. (rel. to ref) "
           "| efficiency: extrap. | power: extrap. | rotation rate ref / sim N=%d | ψ error N=%d, %d (rad) "
           "| head pitch error N=%d (of amplitude) |" % (Ns[-2], Ns[-1], Ns[-1], Ns[-2], Ns[-1], Ns[-1]))
    lines = [hdr, "|" + "---|" * (hdr.count("|") - 1)]
    for r in rows:
        U, E, P, W = (r[n] for n in OBSERVABLES)
        lines.append(
            f"| {r['label']} | {r['Sp']:g}, {r['drag_ratio']:g} | {r['mu']:g} | {r['gamma']:g} | {r['A']:g} | {r['k'] / math.pi:g} | "
            f"{r['head']:g} | {r['max_psi']:.2f} | {_ratio(r)} | "
            f"{U['ref']:.8f} | "
            + ", ".join(f"{_rel(x, U['ref']):+.1e}" for x in (*U['sim'][-2:], U['ext'])) + " | "
            f"{_rel(E['ext'], E['ref']):+.1e} | {_rel(P['ext'], P['ref']):+.1e} | "
            f"{W['ref']:.0e} / {W['sim'][-1]:.0e} | "
            f"{r['psi_err'][-2]:.1e}, {r['psi_err'][-1]:.1e} | "
            f"{r['phi_err'][-1] / max(r['phi_amp'], 1e-300):.1e} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help=f"the cases {', '.join(QUICK)}; N = 80, 160")
    ap.add_argument("-o", "--output", help="write the markdown table here (default: print only)")
    add_write_option(ap, "swimmer_reference")
    a = ap.parse_args(argv)
    Ns = (80, 160) if a.quick else (160, 320)
    cases = [c for c in CASES if c[0] in QUICK] if a.quick else CASES
    rows = []
    for c in cases:
        t0 = time.perf_counter()
        rows.append(compare(*c[:7], Ns=Ns, **(c[7] if len(c) > 7 else {})))
        r = rows[-1]
        print(f"{c[0]}: U ref {r['swimming_speed']['ref']:.8f} (resolution change "
              f"{r['swimming_speed']['ref_change']:.1e}), sim {r['swimming_speed']['sim']}, "
              f"periodicity {r['periodicity']:.1e}, motors-dissipation {r['ref_motor_vs_power']:.1e}, "
              f"{time.perf_counter() - t0:.0f} s", flush=True)
    text = table(rows, Ns)
    lines = ["", "Linear limit (reference against counterbend.linear.swimming, max psi = 1e-3, k = 3 pi, "
             "M, K = 24, 16):", "",
             "| μ | γ | head | U/U_lin − 1 | same at half amplitude | η/η_lin − 1 | P/P_lin − 1 "
             "| ψ error / max ψ |", "|---|---|---|---|---|---|---|---|"]
    for r in linear_limit():
        lines.append("| %g | %g | %g | %+.2e | %+.2e | %+.2e | %+.2e | %.1e |" % r)
    text += "\n" + "\n".join(lines)
    trows = []
    for c in TRANSIENT_CASES:
        if a.quick and c[0] not in QUICK:
            continue
        trows.append(transient_compare(*c[:7], Ns=Ns, **(c[7] if len(c) > 7 else {})))
        print(f"{c[0]} from rest: path error {trows[-1]['centre_err']}", flush=True)
    text += "\n\n" + transient_table(trows, Ns)
    print(text)
    settings = (f"viscosity {VISC:g}; simulator 5 beats (10 for the 3 L head) from the "
                f"linear start (8 from rest with the active moment), rtol 1e-10, the last "
                f"beat; reference "
                f"M, K = 40, 48 (56, 40 at mu = 1000; change from 32, 32 in the log); from rest: 2 beats, "
                f"reference M = 32 (change from 24 in the table)")
    if a.output:
        with open(a.output, "w") as fh:
            fh.write(f"python validation/swimmer_reference.py{' --quick' if a.quick else ''}\n\n"
                     + settings + "\n\n" + text + "\n")
    if a.write:
        write_results(a.write, "Free swimmer against an independent continuum reference",
                      script=__file__, argv=argv, settings=settings, body=text,
                      data=dict(rows=rows, transient=trows))


if __name__ == "__main__":
    main(sys.argv[1:])
