"""Discrete bundle model: assembles the ODE thetadot = f(t, theta) and its
Jacobian from the kernels, plus diagnostics (energies, sliding, fluid loads).

Equation of motion (virtual work, overdamped)::

    R(theta) thetadot = -grad U(theta, theta_b(t))

with R the symmetric positive definite RFT resistance of the pinned chain,
never formed: the right-hand side uses the O(N) recursion
:func:`kernels.chain_solve`, the exact Jacobian the same recursion with N
right-hand sides (O(N^2)), and the ChainBDF integrator the banded KKT form
:func:`kernels.kkt_band_matrix` (O(N)). :func:`resistance_matrix_dense` is
the O(N^3) reference used by the tests.
"""
import numpy as np

from . import kernels as _k


def elastic_hessian(N, mu, gamma):
    """Hessian of U = U_b + U_s + U_0 with respect to theta (constant).

    Bending: tridiagonal, diag = 2/h (interior), 3/h (i = 1), 1/h (i = N),
    off-diagonal -1/h. Sliding: mu h I - mu gamma h^2 1 1^T (rank-one term
    from the slaved basal sliding Delta0).
    """
    h = 1.0 / N
    H = np.zeros((N, N))
    idx = np.arange(N - 1)
    H[idx, idx] += 1.0 / h
    H[idx + 1, idx + 1] += 1.0 / h
    H[idx, idx + 1] -= 1.0 / h
    H[idx + 1, idx] -= 1.0 / h
    H[0, 0] += 2.0 / h
    if mu != 0.0:
        H += mu * h * np.eye(N)
        if gamma != 0.0:
            H -= mu * gamma * h * h
    return H


def resistance_matrix_dense(theta, zeta_perp, zeta_par):
    """Dense R(theta) = sum_i h J_i^T Z_i J_i + zeta_perp h^3/12 I (reference
    only, O(N^3) to use; J_i = d v_i / d thetadot)."""
    theta = np.asarray(theta, float)
    N = theta.size
    h = 1.0 / N
    nvec = np.stack([-np.sin(theta), np.cos(theta)], axis=1)
    tvec = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    R = zeta_perp * h**3 / 12.0 * np.eye(N)
    for i in range(N):
        J = np.zeros((2, N))
        J[:, :i] = h * nvec[:i].T
        J[:, i] = 0.5 * h * nvec[i]
        Z = zeta_perp * np.outer(nvec[i], nvec[i]) + zeta_par * np.outer(tvec[i], tvec[i])
        R += h * J.T @ Z @ J
    return R


class BundleModel:
    """Right-hand side of the discrete bundle for one parameter set.

    Parameters
    ----------
    N : number of segments
    mu, gamma : sliding resistance, basal compliance
    zeta_perp : normal drag in the chosen time unit (Sp^4 for actuation with
        time unit 1/omega, 1 for relaxation with time unit zeta_perp L^4/E)
    drag_ratio : zeta_par / zeta_perp
    base_angle : callable t -> theta_b(t)
    """

    def __init__(self, N, mu, gamma, zeta_perp, drag_ratio, base_angle):
        self.N = int(N)
        self.h = 1.0 / self.N
        self.mu = float(mu)
        self.gamma = float(gamma)
        self.zeta_perp = float(zeta_perp)
        self.zeta_par = float(drag_ratio) * self.zeta_perp
        self.base_angle = base_angle
        self.hessian = elastic_hessian(self.N, self.mu, self.gamma)

    # -- ODE ---------------------------------------------------------------
    def rhs(self, t, theta):
        """thetadot = -R^{-1} grad U, O(N)."""
        return _k.angular_rate(theta, float(self.base_angle(t)), self.h, self.mu,
                               self.gamma, self.zeta_perp, self.zeta_par)

    def jac(self, t, theta):
        """Exact d thetadot / d theta, O(N^2)."""
        return _k.angular_rate_jacobian(theta, float(self.base_angle(t)), self.hessian,
                                        self.h, self.mu, self.gamma, self.zeta_perp,
                                        self.zeta_par)

    def gradient(self, t, theta):
        return _k.elastic_gradient(theta, float(self.base_angle(t)), self.h, self.mu,
                                   self.gamma)

    # -- diagnostics (one state) ---------------------------------------------
    def positions(self, theta):
        """Joint positions r_0..r_N, shape (N+1, 2)."""
        r = np.zeros((self.N + 1, 2))
        r[1:, 0] = np.cumsum(self.h * np.cos(theta))
        r[1:, 1] = np.cumsum(self.h * np.sin(theta))
        return r

    def energies(self, t, theta):
        """(bending, sliding, basal) energies."""
        tb = float(self.base_angle(t))
        ub = _k.bending_energy(theta, tb, self.h)
        if self.mu == 0.0:
            return ub, 0.0, 0.0
        us, u0 = _k.sliding_energy(theta, tb, self.h, self.mu, self.gamma)
        return ub, us, u0

    def sliding(self, t, theta):
        """(Delta_i/a per segment, Delta0/a)."""
        return _k.sliding_displacement(theta, float(self.base_angle(t)), self.gamma)

    def fluid_load(self, t, theta):
        """Total fluid force on the bundle (2,) and torque about the base."""
        w = self.rhs(t, theta)
        f, tq = _k.drag_forces(theta, w, self.h, self.zeta_perp, self.zeta_par)
        r = self.positions(theta)
        mid = 0.5 * (r[:-1] + r[1:])
        torque = np.sum(mid[:, 0] * f[:, 1] - mid[:, 1] * f[:, 0]) + np.sum(tq)
        return f.sum(axis=0), torque
