"""Independent references of the model assembly (tests only).

The package states the right-hand side and the Newton operator once
(nonlinear/_assembly.py); these are other ways to the same numbers, written apart from
it, that the tests hold it to:

* dense algebra: the resistance R from the drag's generalised force column by column
  (:func:`resistance`), the Hessian from the terms' own declarations (:func:`hessian`,
  the hinged Schur complement included), the exact Jacobian R J = dQ/dtheta - H from the
  drag's explicit angle derivative (:func:`exact_jacobian`), the modified-Newton
  operator (I + c R^{-1} H)^{-1} (:func:`modified_newton_solve`);
* the former O(N) operators on scipy's LAPACK band LU: :class:`BandedNewton` (a held
  base) and :class:`FreeBaseNewton` (the free base bordered by the head's unknowns), with
  :func:`banded_newton` and :func:`free_base_newton` building them from a model.
"""
import numpy as np

from counterbend.nonlinear.model import Model
from counterbend.nonlinear.terms import Bending, HessianStructure, Hinged, Sliding
from counterbend.nonlinear.terms.base import base_couplings, slaved_correction
from counterbend.nonlinear.terms.drag import KKT_BAND, RFTDrag

__all__ = ["BandedNewton", "FreeBaseNewton", "banded_newton", "elastic_hessian",
           "exact_jacobian", "free_base_newton", "hessian", "modified_newton_solve",
           "resistance"]


def resistance(theta, zeta_perp, zeta_par, lengths=None):
    """Dense R(theta) = -dQ/dthetadot, column by column from the generalised force."""
    theta = np.asarray(theta, float)
    return RFTDrag(theta.size, zeta_perp, zeta_par, lengths).resistance_dense(theta)


def structure(model, t, y):
    """The Hessian from the terms' declarations (constant parts, stiffness and low-rank
    kernels) and the base condition (hinged / a free base without head: the Schur
    complement of the reduced energy), written apart from the packed one."""
    y = np.asarray(y, float)
    N = model.N
    base = model.base(t, y)
    active = [term for term in model.terms if not term.is_zero]
    H = HessianStructure.zeros(N)
    for term in active:
        H = H + term.hessian(y[:N], base)
    if model.angle.slaved:
        c, hbb, coupled = base_couplings(active, N)
        if coupled:
            H = H + slaved_correction(c, hbb, N)
    return H


def hessian(model, t, y):
    """The dense N x N Hessian d gradient / d theta at (t, y)."""
    return structure(model, t, y).dense()


def elastic_hessian(N, mu, gamma, hinged=False, lengths=None):
    """Dense Hessian of U = U_b + U_s + U_0 (hinged: the reduced energy), from the terms."""
    N = int(N)
    model = Model(N, (Bending(N, lengths), Sliding(N, mu, gamma, lengths)),
                  RFTDrag(N, 1.0, 0.5, lengths), Hinged() if hinged else None)
    return hessian(model, 0.0, np.zeros(N))


def exact_jacobian(model, t, theta):
    """d thetadot / d theta of a held base, dense: R J = dQ/dtheta - H (the drag's
    explicit angle derivative at the current rates)."""
    theta = np.asarray(theta, float)
    base = model.base(t, theta)
    drag = model.drag
    w = drag.solve(theta, model.gradient(t, theta), base.velocity)
    dq = drag.angle_derivative(theta, w, base.velocity)
    return drag.solve(theta, hessian(model, t, theta) - dq)


def modified_newton_solve(model, t, theta, c, b):
    """x = (I - c J)^{-1} b with J = -R^{-1} H (held base), dense."""
    theta = np.asarray(theta, float)
    R = resistance(theta, model.zeta_perp, model.zeta_par, model.h)
    J = -np.linalg.solve(R, hessian(model, t, theta))
    return np.linalg.solve(np.eye(theta.size) - c * J, b)


def banded_newton(model, t, theta, c, exact=False):
    """The held model's (I - c J)^{-1} on LAPACK's band LU (:class:`BandedNewton`)."""
    theta = np.asarray(theta, float)
    H = structure(model, t, theta)
    if not exact:
        return BandedNewton(model.drag, theta, H, c)
    base = model.base(t, theta)
    w = model.drag.solve(theta, model.gradient(t, theta), base.velocity)
    return BandedNewton(model.drag, theta, H, c, w, base.velocity)


def free_base_newton(model, t, y, c, exact=False):
    """A free-base model's (I - c J)^{-1} on LAPACK's band LU (:class:`FreeBaseNewton`)."""
    y = np.asarray(y, float)
    N = model.N
    theta = y[:N]
    phi = model.head_angle(t, y)
    H = structure(model, t, y)
    active = [term for term in model.terms if not term.is_zero]
    cpl, hbb, _ = base_couplings(active, N)
    cpl = cpl if model.free_angle else None
    if not exact:
        return FreeBaseNewton(model.drag, theta, H, c, model.head, phi, cpl, hbb)
    rates = model.rhs(t, y)
    phidot = rates[N] if model.free_angle else 0.0
    return FreeBaseNewton(model.drag, theta, H, c, model.head, phi, cpl, hbb, rates[:N],
                          phidot, rates[-2:])


class BandedNewton:
    """Solves (I - c J) x = b in O(N (1 + rank)), J = d thetadot / d theta at (t, theta).

    ``drag``: the model's RFTDrag; ``hessian``: its HessianStructure at (t, theta);
    ``omega``, ``u0``: the rates and base velocity at (t, theta) (exact operator only;
    omega None gives the modified-Newton operator).
    """

    def __init__(self, drag, theta, hessian, c, omega=None, u0=None):
        self.c = c
        self.N = N = theta.shape[0]
        self.hessian = hessian
        k = KKT_BAND
        ab = drag.kkt_band(theta, c, hessian)
        self.geom = None
        if omega is not None:
            self.geom = drag.kkt_geometry(theta, omega, u0)
            cols = 5 * np.arange(N) + 2
            for r in range(5):          # rows 5i + r of column 5i + 2
                ab[2 * k + r - 2, cols] += c * self.geom[:, r]
        # scipy.linalg here, not at the top: the compiled solver never needs it (start-up)
        from scipy.linalg import lapack
        self.lu, self.piv, info = lapack.dgbtrf(ab, k, k, overwrite_ab=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"singular chain Newton matrix (info={info})")
        low = hessian.low if c != 0 else ()     # c = 0: H only on the right-hand side
        self.low = low
        if low:
            self.low_u = np.array([u for u, _ in low])
            low_s = np.array([s for _, s in low], dtype=float)
            E = np.zeros((5 * N, len(low)))
            E[2::5] = self.low_u.T
            self.W = self._band_solve(E)
            self.cap = np.linalg.inv(np.diag(1.0 / (c * low_s)) + self.low_u @ self.W[2::5])

    def _band_solve(self, rhs):
        from scipy.linalg import lapack
        x, info = lapack.dgbtrs(self.lu, KKT_BAND, KKT_BAND, rhs, self.piv)
        return x

    def rhs_of(self, b):
        """-(D + H) b in the KKT rows (5N,): the right-hand side of the Newton system."""
        rhs = np.zeros((self.N, 5))
        rhs[:, 2] = -self.hessian.matvec(b)
        if self.geom is not None:
            rhs -= self.geom * b[:, None]
        return rhs.ravel()

    def kkt_solve(self, rhs):
        """dz = [A + c (D + H) P]^{-1} rhs, rhs (5N,) or (5N, M)."""
        z = self._band_solve(rhs)
        if self.low:
            z = z - self.W @ (self.cap @ (self.low_u @ z[2::5]))
        return z

    def solve(self, b):
        """x = (I - c J)^{-1} b."""
        return b + self.c * self.kkt_solve(self.rhs_of(b))[2::5]


class FreeBaseNewton:
    """(I - c J)^{-1} of the free swimmer in O(N): the chain's banded operator
    (:class:`BandedNewton`, base joint velocity u_0 now an unknown) bordered by the head's
    k = 3 unknowns (u_0, phidot) (k = 2, u_0 only, when phi is slaved).

    State y = (theta (N), [phi], r_0 (2)). The linearised motion couples the chain's KKT
    rows to the head through the first constraint u_1 - u_0 - h n_1 omega_1 = 0 (-I in
    the lambda_1 rows) and, for a free phi, through the Hessian column H_{theta phi}
    (``coupling``, the terms' base couplings); the head rows are ``head.block`` (drag),
    c (D_h + H_phiphi) in the phidot column. The bordered system

        [M_cc  B ] [dz_c]   [r_c]
        [B^T   M_hh] [d   ] = [r_h]

    is solved by the Schur complement S = M_hh - B^T M_cc^{-1} B (k x k); then
    x_theta = b_theta + c dz_omega, x_phi = b_phi + c dphidot, x_r0 = b_r0 + c du_0
    (r_0 enters no equation: its rate is u_0). With c = 0 (:meth:`jacobian`) it gives
    the exact J = dy'/dy column by column.
    """

    def __init__(self, drag, theta, hessian, c, head, phi, coupling=None, hbb=0.0,
                 omega=None, phidot=0.0, u0=None):
        self.c = c
        self.N = N = theta.shape[0]
        self.k = k = 3 if coupling is not None else 2
        exact = omega is not None
        self.inner = BandedNewton(drag, theta, hessian, c, omega, u0) if exact else \
            BandedNewton(drag, theta, hessian, c)
        B = np.zeros((5 * N, k))
        B[3, 0] = B[4, 1] = -1.0
        self.coupling = coupling
        self.hbb = float(hbb)
        M = head.block(phi)[:k, :k]
        self.geom = head.geometry(phi, phidot, u0) if exact else np.zeros(3)
        if k == 3:
            B[2::5, 2] = c * coupling
            M[:, 2] += c * self.geom
            M[2, 2] += c * self.hbb
        self.B = B
        self.Zb = self.inner.kkt_solve(B)
        S = M - B.T @ self.Zb
        self.S_inv = np.linalg.inv(S)

    def _response(self, b):
        """(dz_c, d) for the state perturbation b (N + k - 2 + 2,)."""
        N, k = self.N, self.k
        bt = b[:N]
        rc = self.inner.rhs_of(bt)
        rh = np.zeros(k)
        if k == 3:
            bp = b[N]
            rc[2::5] -= self.coupling * bp
            rh -= self.geom * bp
            rh[2] -= self.coupling @ bt + self.hbb * bp
        z0 = self.inner.kkt_solve(rc)
        d = self.S_inv @ (rh - self.B.T @ z0)
        return z0 - self.Zb @ d, d

    def solve(self, b):
        """x = (I - c J)^{-1} b."""
        z, d = self._response(b)
        N, k = self.N, self.k
        x = np.array(b, dtype=float)
        x[:N] += self.c * z[2::5]
        if k == 3:
            x[N] += self.c * d[2]
        x[-2:] += self.c * d[:2]
        return x

    def jacobian(self):
        """The dense exact J (an operator built with c = 0), O(N^2)."""
        n = self.N + self.k
        J = np.zeros((n, n))
        eye = np.eye(n)
        for j in range(n - 2):          # the r_0 columns are zero
            z, d = self._response(eye[j])
            J[:self.N, j] = z[2::5]
            if self.k == 3:
                J[self.N, j] = d[2]
            J[-2:, j] = d[:2]
        return J
