"""Resistive force theory (RFT) drag of the pinned chain of segments of lengths h_i.

Kinematics (base joint r_0 moving at the prescribed velocity u_0)::

    t_i = (cos theta_i, sin theta_i),   n_i = (-sin theta_i, cos theta_i)
    u_i = u_{i-1} + h_i thetadot_i n_i            (joint velocities)
    v_i = u_{i-1} + (h_i/2) thetadot_i n_i        (segment midpoint velocities)

Local drag integrated exactly over a rigid segment::

    F_i = -h_i Z_i v_i,    Z_i = zeta_par I + (zeta_perp - zeta_par) n_i n_i^T
    T_i = -zeta_perp h_i^3/12 thetadot_i         (torque about the midpoint)

Generalised force (virtual work, delta r_0 = 0)::

    Q_j = h_j n_j . (sum_{i>j} F_i + F_j / 2) + T_j = -(R(theta) thetadot + B u_0)_j

Every kernel takes ``h`` as the array (N,) of segment lengths (uniform: all 1/N);
each segment's equations use its own h_i, nothing else changes.

with R symmetric positive definite, never formed on the default path: the
model solves R W = -G - B u_0 by the O(N) recursion :func:`chain_solve`, the
Newton operator uses the banded KKT form (:func:`kkt_band_matrix`,
:func:`kkt_geometry_columns`), the dense reference Jacobian the explicit angle
derivative :func:`drag_angle_derivative`, and :meth:`RFTDrag.resistance_dense`
builds R column by column from :func:`generalised_force` (tests only).
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .._jit import njit as kernel
from ._core import HessianStructure, segment_lengths

__all__ = ["KKT_BAND", "RFTDrag", "base_velocity_loads", "chain_eliminate", "chain_elimination",
           "chain_newton_factor", "chain_newton_solve", "chain_rate", "chain_solve",
           "chain_sweep", "chain_sweeps", "drag_angle_derivative", "drag_forces",
           "generalised_force", "kkt_band_matrix", "kkt_geometry_columns",
           "midpoint_velocities", "segment_drag", "total_drag_forces"]

#: lower = upper bandwidth of the KKT matrix (unknowns u_i (2), y_i, lambda_i (2) per segment)
KKT_BAND = 9
#: the fixed base: u_0 = 0
_AT_REST = np.zeros(2)


@kernel
def chain_solve(theta: np.ndarray, g: np.ndarray, h: np.ndarray, zeta_perp: float, zeta_par: float,
                u0: np.ndarray) -> np.ndarray:
    """Solve R(theta) W = -G for a pinned-base overdamped chain in O(N M),
    the base joint moving at the prescribed velocity u_0 (2,).

    ``g`` has shape (N, M) (M right-hand sides); returns W of shape (N, M).

    Generalised-force balance of segment k (virtual work)::

        h_k n_k . (P_k + F_k / 2) + T_k = g_k,   P_k = sum_{i>k} F_i

    Tip-to-base elimination: the load of the distal sub-chain on joint k is
    affine in that joint's velocity, P_k = -K_k u_k - b_k, with K_N = 0,
    b_N = 0 and, writing (h = h_k) e_k = h (K_k + h/2 Z_k) n_k and
    D_k = h^2 n_k.K_k n_k + zeta_perp h^3 / 3,

        thetadot_k = -(g_k + h n_k.b_k + e_k.u_{k-1}) / D_k
        K_{k-1} = K_k + h Z_k - e_k e_k^T / D_k
        b_{k-1} = b_k - e_k (g_k + h n_k.b_k) / D_k.

    Then a base-to-tip sweep from u_0 gives thetadot. The elimination holds
    for any u_{k-1}, so a prescribed base velocity (transverse drive) only
    changes the start of that sweep (u_0 = 0: pinned fixed base). The drag
    then sees v_i = u_0 + ...: every column uses the same u_0 (pass 0 for
    derivative solves such as the Jacobian's).
    K, e, D do not depend on g; b is linear in g (hence M columns).
    """
    e, invd, nb, kmat, bvec = chain_eliminate(theta, g, h, zeta_perp, zeta_par)
    m = g.shape[1]
    return chain_sweep(theta, g, h, e, invd, nb, np.full(m, u0[0]), np.full(m, u0[1]))


@kernel
def chain_eliminate(theta: np.ndarray, g: np.ndarray, h: np.ndarray, zeta_perp: float,
                    zeta_par: float) -> tuple[np.ndarray, ...]:
    """Tip-to-base elimination of :func:`chain_solve`: (e (N, 2), 1/D (N,), n_k.b_k (N, M),
    K_0 as (K00, K01, K11), b_0 (2, M)); the load of the whole chain on the base joint is
    P_0 = -K_0 u_0 - b_0 (a free base solves its balance with it)."""
    work, kmat = chain_elimination(theta, h, zeta_perp, zeta_par)
    n = theta.shape[0]
    m = g.shape[1]
    nb = np.empty((n, m))
    b0 = np.zeros(m)
    b1 = np.zeros(m)
    for k in range(n - 1, -1, -1):
        wk = work[k]
        cx = wk[0] * wk[4]
        cy = wk[1] * wk[4]
        nbk = nb[k]
        gk = g[k]
        for j in range(m):
            nbj = wk[5] * b0[j] + wk[6] * b1[j]
            nbk[j] = nbj
            r = gk[j] + wk[7] * nbj
            b0[j] -= cx * r
            b1[j] -= cy * r
    bvec = np.empty((2, m))
    bvec[0] = b0
    bvec[1] = b1
    return work[:, :2].copy(), work[:, 4].copy(), nb, kmat, bvec


@kernel
def chain_elimination(theta: np.ndarray, h: np.ndarray, zeta_perp: float,
                      zeta_par: float) -> tuple[np.ndarray, np.ndarray]:
    """The g-independent part of :func:`chain_eliminate`: ((N, 8) rows (e_k (2), h_k n_k (2),
    1/D_k, n_k (2), h_k), K_0 as (K00, K01, K11)) from the tip-to-base recursion of K_k."""
    n = theta.shape[0]
    dz = zeta_perp - zeta_par
    work = np.empty((n, 8))
    k00 = 0.0
    k01 = 0.0
    k11 = 0.0
    for k in range(n - 1, -1, -1):
        hk = h[k]
        nx = -np.sin(theta[k])
        ny = np.cos(theta[k])
        knx = k00 * nx + k01 * ny
        kny = k01 * nx + k11 * ny
        inv_d = 1.0 / (hk * hk * (nx * knx + ny * kny) + zeta_perp * hk * hk * hk / 3.0)
        ex = hk * (knx + 0.5 * hk * zeta_perp * nx)
        ey = hk * (kny + 0.5 * hk * zeta_perp * ny)
        wk = work[k]
        wk[0] = ex
        wk[1] = ey
        wk[2] = -hk * np.sin(theta[k])
        wk[3] = hk * ny
        wk[4] = inv_d
        wk[5] = nx
        wk[6] = ny
        wk[7] = hk
        k00 += hk * (zeta_par + dz * nx * nx) - ex * ex * inv_d
        k01 += hk * (dz * nx * ny) - ex * ey * inv_d
        k11 += hk * (zeta_par + dz * ny * ny) - ey * ey * inv_d
    return work, np.array([k00, k01, k11])


@kernel
def chain_sweeps(work: np.ndarray, g: np.ndarray, u0: np.ndarray, out: np.ndarray) -> np.ndarray:
    """W = -R^{-1} (g + B u_0) for one column g from :func:`chain_elimination`: the
    tip-to-base sweep of b_k, then base to tip from u_0; written into ``out`` (the
    one-column form of chain_eliminate + chain_sweep: the right-hand side's hot path)."""
    n = g.shape[0]
    nb = np.empty(n)
    b0 = 0.0
    b1 = 0.0
    for k in range(n - 1, -1, -1):
        wk = work[k]
        nbj = wk[5] * b0 + wk[6] * b1
        nb[k] = nbj
        r = g[k] + wk[7] * nbj
        b0 -= wk[0] * wk[4] * r
        b1 -= wk[1] * wk[4] * r
    ua = u0[0]
    ub = u0[1]
    for k in range(n):
        wk = work[k]
        wj = -(g[k] + wk[7] * nb[k] + wk[0] * ua + wk[1] * ub) * wk[4]
        out[k] = wj
        ua += wk[2] * wj
        ub += wk[3] * wj
    return out


@kernel
def chain_sweep(theta: np.ndarray, g: np.ndarray, h: np.ndarray, e: np.ndarray, invd: np.ndarray,
                nb: np.ndarray, ua: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Base-to-tip sweep of :func:`chain_solve` from the base joint velocity (ua, ub)
    (one per column, arrays of length M); returns W (N, M)."""
    n = theta.shape[0]
    m = g.shape[1]
    ua = ua.copy()
    ub = ub.copy()
    w = np.empty((n, m))
    for k in range(n):
        hk = h[k]
        hnx = -hk * np.sin(theta[k])
        hny = hk * np.cos(theta[k])
        ex = e[k, 0]
        ey = e[k, 1]
        inv_d = invd[k]
        wk = w[k]
        gk = g[k]
        nbk = nb[k]
        for j in range(m):
            wj = -(gk[j] + hk * nbk[j] + ex * ua[j] + ey * ub[j]) * inv_d
            wk[j] = wj
            ua[j] += hnx * wj
            ub[j] += hny * wj
    return w


@kernel
def midpoint_velocities(theta: np.ndarray, omega: np.ndarray, h: np.ndarray,
                        u0: np.ndarray) -> np.ndarray:
    """v_i = u_{i-1} + (h_i/2) omega_i n_i, u_i = u_{i-1} + h_i omega_i n_i, from the
    base velocity u_0 (2,)."""
    n = theta.shape[0]
    v = np.empty((n, 2))
    ux = u0[0]
    uy = u0[1]
    for i in range(n):
        hi = h[i]
        nx = -np.sin(theta[i])
        ny = np.cos(theta[i])
        v[i, 0] = ux + 0.5 * hi * omega[i] * nx
        v[i, 1] = uy + 0.5 * hi * omega[i] * ny
        ux += hi * omega[i] * nx
        uy += hi * omega[i] * ny
    return v


@kernel
def segment_drag(c: float, s: float, hi: float, wi: float, ux: float, uy: float,
                 zeta_perp: float, zeta_par: float) -> tuple[float, float, float, float, float]:
    """One segment's drag, (F_x, F_y, T, u'_x, u'_y): the fluid force on segment i of
    tangent t_i = (c, s), length h_i and angular rate w_i whose first joint moves at
    u_{i-1} = (ux, uy), F_i = -h_i [zeta_perp (n_i.v_i) n_i + zeta_par (t_i.v_i) t_i] at
    its midpoint velocity v_i = u_{i-1} + (h_i/2) w_i n_i, the torque about its midpoint
    T_i = -zeta_perp h_i^3/12 w_i, and the velocity u_i = u_{i-1} + h_i w_i n_i of its
    second joint (the chain's recursion; the one place of the drag law per segment)."""
    nx = -s
    vx = ux + 0.5 * hi * wi * nx
    vy = uy + 0.5 * hi * wi * c
    vn = -s * vx + c * vy
    vt = c * vx + s * vy
    fx = -hi * (zeta_perp * vn * (-s) + zeta_par * vt * c)
    fy = -hi * (zeta_perp * vn * c + zeta_par * vt * s)
    return (fx, fy, -zeta_perp * hi * hi * hi / 12.0 * wi, ux + hi * wi * nx,
            uy + hi * wi * c)


@kernel
def drag_forces(theta: np.ndarray, omega: np.ndarray, h: np.ndarray, zeta_perp: float,
                zeta_par: float, u0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fluid force on each segment, F_i = -h_i [zeta_perp (n_i.v_i) n_i
    + zeta_par (t_i.v_i) t_i], and torque about its midpoint,
    T_i = -zeta_perp h_i^3/12 omega_i, the base joint moving at u_0 (2,)
    (:func:`segment_drag` along the chain). Returns (F (N,2), T (N,))."""
    n = theta.shape[0]
    f = np.empty((n, 2))
    tq = np.empty(n)
    ux = u0[0]
    uy = u0[1]
    for i in range(n):
        f[i, 0], f[i, 1], tq[i], ux, uy = segment_drag(
            np.cos(theta[i]), np.sin(theta[i]), h[i], omega[i], ux, uy, zeta_perp, zeta_par)
    return f, tq


@kernel
def total_drag_forces(theta: np.ndarray, omega: np.ndarray, h: np.ndarray, zeta_perp: float,
                      zeta_par: float, u0: np.ndarray) -> np.ndarray:
    """sum_i F_i (:func:`drag_forces`) for each of M states: theta, omega (M, N), base
    velocities u0 (M, 2); returns (M, 2) (period averages without a Python loop)."""
    m, n = theta.shape
    out = np.zeros((m, 2))
    for k in range(m):
        ux = u0[k, 0]
        uy = u0[k, 1]
        for i in range(n):
            fx, fy, _, ux, uy = segment_drag(np.cos(theta[k, i]), np.sin(theta[k, i]), h[i],
                                             omega[k, i], ux, uy, zeta_perp, zeta_par)
            out[k, 0] += fx
            out[k, 1] += fy
    return out


@kernel
def drag_angle_derivative(theta: np.ndarray, omega: np.ndarray, h: np.ndarray, zeta_perp: float,
                          zeta_par: float, u0: np.ndarray) -> np.ndarray:
    """dQ_j/dtheta_k at fixed velocities, Q the fluid generalised force.

    Q_j = h_j n_j . S_j + T_j with S_j = sum_{i>j} F_i + F_j / 2. Using
    dn/dtheta = -t, dZ/dtheta = -(zeta_perp - zeta_par)(t n^T + n t^T) and
    dv_i/dtheta_k = -c_ik h_k omega_k t_k (c_ik = 1, 1/2, 0 for k <, =, > i)::

        dQ_j/dtheta_k = -h_j delta_jk t_j.S_j + h_j n_j . dS_j/dtheta_k
        dS_j/dtheta_k = -h_k [k>j] Z'_k v_k - (h_j/2) delta_jk Z'_j v_j
                        + h_k omega_k M_jk t_k
        M_jk = C_j + h_j Z_j/2 (k<j),  C_j + h_j Z_j/4 (k=j),  C_k + h_k Z_k/2 (k>j)

    with C_j = sum_{i>j} h_i Z_i. The base velocity u_0 enters
    only through v (it does not depend on theta). O(N^2) work. Returns an
    (N, N) array.
    """
    n = theta.shape[0]
    dz = zeta_perp - zeta_par
    v = midpoint_velocities(theta, omega, h, u0)
    tx = np.cos(theta)
    ty = np.sin(theta)
    nx = -ty
    ny = tx
    # Z_i entries, suffix sums C_j (sum over i > j of h_i Z_i), Z'_i v_i, S_j
    z00 = zeta_par + dz * nx * nx
    z01 = dz * nx * ny
    z11 = zeta_par + dz * ny * ny
    c00 = np.zeros(n)
    c01 = np.zeros(n)
    c11 = np.zeros(n)
    zvx = np.empty(n)
    zvy = np.empty(n)
    sx = np.empty(n)
    sy = np.empty(n)
    a00 = 0.0
    a01 = 0.0
    a11 = 0.0
    px = 0.0
    py = 0.0
    for i in range(n - 1, -1, -1):
        hi = h[i]
        c00[i] = a00
        c01[i] = a01
        c11[i] = a11
        a00 += hi * z00[i]
        a01 += hi * z01[i]
        a11 += hi * z11[i]
        vn = nx[i] * v[i, 0] + ny[i] * v[i, 1]
        vt = tx[i] * v[i, 0] + ty[i] * v[i, 1]
        zvx[i] = -dz * (tx[i] * vn + nx[i] * vt)
        zvy[i] = -dz * (ty[i] * vn + ny[i] * vt)
        fx = -hi * (z00[i] * v[i, 0] + z01[i] * v[i, 1])
        fy = -hi * (z01[i] * v[i, 0] + z11[i] * v[i, 1])
        sx[i] = px + 0.5 * fx
        sy[i] = py + 0.5 * fy
        px += fx
        py += fy
    # y_k = (C_k + h_k Z_k/2) t_k (used for k > j), per column
    ykx = np.empty(n)
    yky = np.empty(n)
    for k in range(n):
        m00 = c00[k] + 0.5 * h[k] * z00[k]
        m01 = c01[k] + 0.5 * h[k] * z01[k]
        m11 = c11[k] + 0.5 * h[k] * z11[k]
        ykx[k] = m00 * tx[k] + m01 * ty[k]
        yky[k] = m01 * tx[k] + m11 * ty[k]
    out = np.empty((n, n))
    for j in range(n):
        hj = h[j]
        # k < j: M = C_j + h_j Z_j/2
        m00 = c00[j] + 0.5 * hj * z00[j]
        m01 = c01[j] + 0.5 * hj * z01[j]
        m11 = c11[j] + 0.5 * hj * z11[j]
        for k in range(j):
            yx = m00 * tx[k] + m01 * ty[k]
            yy = m01 * tx[k] + m11 * ty[k]
            out[j, k] = hj * h[k] * omega[k] * (nx[j] * yx + ny[j] * yy)
        # k = j
        m00 = c00[j] + 0.25 * hj * z00[j]
        m01 = c01[j] + 0.25 * hj * z01[j]
        m11 = c11[j] + 0.25 * hj * z11[j]
        yx = m00 * tx[j] + m01 * ty[j]
        yy = m01 * tx[j] + m11 * ty[j]
        dsx = -0.5 * hj * zvx[j] + hj * omega[j] * yx
        dsy = -0.5 * hj * zvy[j] + hj * omega[j] * yy
        out[j, j] = (-hj * (tx[j] * sx[j] + ty[j] * sy[j])
                     + hj * (nx[j] * dsx + ny[j] * dsy))
        # k > j
        for k in range(j + 1, n):
            dsx = -h[k] * zvx[k] + h[k] * omega[k] * ykx[k]
            dsy = -h[k] * zvy[k] + h[k] * omega[k] * yky[k]
            out[j, k] = hj * (nx[j] * dsx + ny[j] * dsy)
    return out


@kernel
def kkt_band_matrix(theta: np.ndarray, c: float, h: np.ndarray, zeta_perp: float, zeta_par: float,
                    hdiag: np.ndarray, hoff: np.ndarray, rdiag: np.ndarray) -> np.ndarray:
    """LAPACK band storage (2 kl + ku + 1, 5N), kl = ku = 9, of the KKT matrix
    of  min_y  1/2 y.R y + c/2 y.H_s y - q.y  with the chain constraints.

    Unknowns per segment i, in order: joint velocity u_i (2), y_i (1),
    internal force lambda_i (2). With v_i = u_i - (h/2) n_i y_i (h = h_i), rows are

        u_i:      h Z_i v_i + lambda_i - lambda_{i+1} = 0
        y_i:      -(h/2) n_i . h Z_i v_i + zeta_perp h^3/12 y_i + c (H_s y)_i
                  - h n_i . lambda_i = q_i
        lambda_i: u_i - u_{i-1} - h n_i y_i = 0          (u_0 = 0)

    Eliminating u and lambda leaves (R + D_r + c H_s) y = q exactly; H_s is the
    tridiagonal part of the model's Hessian (diagonal ``hdiag``, off-diagonal
    ``hoff``, assembled from the terms; its low-rank part is handled by
    Woodbury outside), D_r = diag(``rdiag``) a resistance of each segment's own rate
    (the sliding friction's xi_i h_i; zeros without).
    """
    n = theta.shape[0]
    kl = 9
    ku = 9
    m = 5 * n
    ab = np.zeros((2 * kl + ku + 1, m))
    dz = zeta_perp - zeta_par
    off = kl + ku

    for i in range(n):
        hi = h[i]
        cr = zeta_perp * hi * hi * hi / 12.0
        nx = -np.sin(theta[i])
        ny = np.cos(theta[i])
        z00 = zeta_par + dz * nx * nx
        z01 = dz * nx * ny
        z11 = zeta_par + dz * ny * ny
        iu = 5 * i
        iy = iu + 2
        il = iu + 3
        # u_i rows / columns: h Z_i block
        ab[off, iu] += hi * z00
        ab[off - 1, iu + 1] += hi * z01      # (row iu, col iu+1)
        ab[off + 1, iu] += hi * z01          # (row iu+1, col iu)
        ab[off, iu + 1] += hi * z11
        # u_i <-> y_i : -(h^2/2) Z_i n_i = -(h^2/2) zeta_perp n_i
        a0 = -0.5 * hi * hi * zeta_perp * nx
        a1 = -0.5 * hi * hi * zeta_perp * ny
        ab[off + iu - iy, iy] += a0
        ab[off + iy - iu, iu] += a0
        ab[off + (iu + 1) - iy, iy] += a1
        ab[off + iy - (iu + 1), iu + 1] += a1
        # u_i <-> lambda_i : identity
        ab[off + iu - il, il] += 1.0
        ab[off + il - iu, iu] += 1.0
        ab[off + (iu + 1) - (il + 1), il + 1] += 1.0
        ab[off + (il + 1) - (iu + 1), iu + 1] += 1.0
        # y_i <-> y_i: zeta_perp h^3/4 + c_r + c (H_s)_ii
        ab[off, iy] += 0.25 * hi * hi * hi * zeta_perp + cr + c * hdiag[i] + rdiag[i]
        # y_i <-> lambda_i : -h n_i
        ab[off + iy - il, il] += -hi * nx
        ab[off + il - iy, iy] += -hi * nx
        ab[off + iy - (il + 1), il + 1] += -hi * ny
        ab[off + (il + 1) - iy, iy] += -hi * ny
        if i + 1 < n:
            # y_i <-> y_{i+1}: c (H_s)_{i,i+1}
            jy = iy + 5
            ab[off + iy - jy, jy] += c * hoff[i]
            ab[off + jy - iy, iy] += c * hoff[i]
            # u_i <-> lambda_{i+1}: -I  (and lambda_{i+1} row: -u_i)
            jl = il + 5
            ab[off + iu - jl, jl] += -1.0
            ab[off + jl - iu, iu] += -1.0
            ab[off + (iu + 1) - (jl + 1), jl + 1] += -1.0
            ab[off + (jl + 1) - (iu + 1), iu + 1] += -1.0
    return ab


@kernel
def kkt_geometry_columns(theta: np.ndarray, omega: np.ndarray, h: np.ndarray, zeta_perp: float,
                         zeta_par: float, u0: np.ndarray) -> np.ndarray:
    """d(chain equations of segment i)/d theta_i at the current motion.

    The chain equations of the KKT system above, with the motion
    (u, omega, lambda) of the state theta (lambda_i = sum_{j>=i} F_j), depend
    on theta_i only through n_i and Z_i. With (h = h_i) v = u_i - (h/2) n_i omega_i,
    n' = -t, Z' = -(zeta_perp - zeta_par)(t n^T + n t^T), v' = (h/2) t omega:

        u_i rows:      h Z' v + h Z v'
        omega_i row:   (h/2) t.(h Z v) - (h/2) n.(h Z' v) - (h/2) n.(h Z v')
                       + h t.lambda_i
        lambda_i rows: h t omega_i

    Returns (N, 5): the entries of column omega_i in the rows of block i
    (order u_x, u_y, omega, lambda_x, lambda_y). Linearising the motion,
    A dz + D x + H x = 0 (x = d theta), so these columns make the banded
    Newton matrix exact. A prescribed base velocity u_0 shifts every u_i
    (the linearisation keeps du_0 = 0).
    """
    n = theta.shape[0]
    dz = zeta_perp - zeta_par
    out = np.empty((n, 5))
    # joint velocities u_i and internal forces lambda_i = sum_{j >= i} F_j
    ux = np.empty(n)
    uy = np.empty(n)
    ax = u0[0]
    ay = u0[1]
    for i in range(n):
        hi = h[i]
        ax += -hi * omega[i] * np.sin(theta[i])
        ay += hi * omega[i] * np.cos(theta[i])
        ux[i] = ax
        uy[i] = ay
    lx = 0.0
    ly = 0.0
    for i in range(n - 1, -1, -1):
        hi = h[i]
        tx = np.cos(theta[i])
        ty = np.sin(theta[i])
        nx = -ty
        ny = tx
        vx = ux[i] - 0.5 * hi * nx * omega[i]
        vy = uy[i] - 0.5 * hi * ny * omega[i]
        z00 = zeta_par + dz * nx * nx
        z01 = dz * nx * ny
        z11 = zeta_par + dz * ny * ny
        # hZv and fluid force F_i = -hZv
        fzx = hi * (z00 * vx + z01 * vy)
        fzy = hi * (z01 * vx + z11 * vy)
        lx += -fzx
        ly += -fzy
        vn = nx * vx + ny * vy
        vt = tx * vx + ty * vy
        # h Z' v = -h dz (t (n.v) + n (t.v))
        zpx = -hi * dz * (tx * vn + nx * vt)
        zpy = -hi * dz * (ty * vn + ny * vt)
        # h Z v' with v' = (h/2) t omega
        s = 0.5 * hi * omega[i]
        zvx = hi * (z00 * tx + z01 * ty) * s
        zvy = hi * (z01 * tx + z11 * ty) * s
        out[i, 0] = zpx + zvx
        out[i, 1] = zpy + zvy
        out[i, 2] = (0.5 * hi * (tx * fzx + ty * fzy) - 0.5 * hi * (nx * zpx + ny * zpy)
                     - 0.5 * hi * (nx * zvx + ny * zvy) + hi * (tx * lx + ty * ly))
        out[i, 3] = hi * tx * omega[i]
        out[i, 4] = hi * ty * omega[i]
    return out


@kernel
def chain_rate(theta: np.ndarray, g: np.ndarray, h: np.ndarray, zeta_perp: float, zeta_par: float,
               u0: np.ndarray) -> np.ndarray:
    """:func:`chain_solve` for one right-hand side g (N,) (the right-hand side's kernel)."""
    work, _ = chain_elimination(theta, h, zeta_perp, zeta_par)
    return chain_sweeps(work, g, u0, np.empty(theta.shape[0]))


@kernel
def chain_newton_factor(theta: np.ndarray, c: float, h: np.ndarray, zeta_perp: float,
                        zeta_par: float, hdiag: np.ndarray, hoff: np.ndarray, rdiag: np.ndarray,
                        fac: np.ndarray) -> int:
    """Factorise M = R(theta) + D_r + c H_s (H_s = tridiag(hoff, hdiag, hoff), D_r =
    diag(``rdiag``), a resistance of each segment's own rate) in O(N) by the
    chain's own tip-to-base elimination (a specialised block-tridiagonal LU of the KKT
    form :func:`kkt_band_matrix`, an order of magnitude fewer operations than its band LU).

    (R + c H_s) y = q minimises sum_k [h_k v_k.Z_k v_k / 2 + c_r,k y_k^2 / 2]
    + c y.H_s y / 2 - q.y over y, v_k = u_{k-1} + (h_k/2) n_k y_k, u_k = u_{k-1} + h_k n_k y_k,
    u_0 = 0. The optimum over the distal segments k+1..N is a quadratic in (u_k, y_k)
    (y_k enters through H_{k,k+1}) with matrix [[K, e], [e^T, s]] (K 2x2), K = e = s = 0
    at the tip; eliminating y_k from segment k's quadratic in (u_{k-1}, y_{k-1}, y_k)
    (h = h_k)::

        m_k = (h^2/2) zeta_perp n_k + h K n_k + e,   w_k = c H_{k-1,k}
        D_k = zeta_perp h^3/3 + c H_kk + D_r,kk + h^2 n_k.K n_k + 2 h n_k.e + s
        K <- K + h Z_k - m_k m_k^T / D_k,   e <- -m_k w_k / D_k,   s <- -w_k^2 / D_k

    (c = 0: :func:`chain_solve`'s recursion). ``fac`` (N, 6) receives
    (m_k (2), 1/D_k, w_k, h_k n_k (2)); returns 0, or k + 1 when pivot D_k is not positive
    and finite (M not positive definite: the caller takes the pivoting band LU).
    """
    n = theta.shape[0]
    dz = zeta_perp - zeta_par
    k00 = 0.0
    k01 = 0.0
    k11 = 0.0
    ex = 0.0
    ey = 0.0
    s = 0.0
    for k in range(n - 1, -1, -1):
        hk = h[k]
        nx = -np.sin(theta[k])
        ny = np.cos(theta[k])
        knx = k00 * nx + k01 * ny
        kny = k01 * nx + k11 * ny
        mx = 0.5 * hk * hk * zeta_perp * nx + hk * knx + ex
        my = 0.5 * hk * hk * zeta_perp * ny + hk * kny + ey
        d = (zeta_perp * hk * hk * hk / 3.0 + c * hdiag[k] + rdiag[k]
             + hk * hk * (nx * knx + ny * kny) + 2.0 * hk * (nx * ex + ny * ey) + s)
        if not (d > 0.0 and d < np.inf):
            return k + 1
        inv = 1.0 / d
        w = c * hoff[k - 1] if k > 0 else 0.0
        fac[k, 0] = mx
        fac[k, 1] = my
        fac[k, 2] = inv
        fac[k, 3] = w
        fac[k, 4] = hk * nx
        fac[k, 5] = hk * ny
        k00 += hk * (zeta_par + dz * nx * nx) - mx * mx * inv
        k01 += hk * dz * nx * ny - mx * my * inv
        k11 += hk * (zeta_par + dz * ny * ny) - my * my * inv
        ex = -mx * w * inv
        ey = -my * w * inv
        s = -w * w * inv
    return 0


@kernel
def chain_newton_solve(fac: np.ndarray, q: np.ndarray, out: np.ndarray) -> np.ndarray:
    """y = (R + c H_s)^{-1} q with the factors of :func:`chain_newton_factor`, into ``out``
    (may be q): the tip-to-base sweep of the linear terms (b, beta), then base to tip
    y_k = (q_k + h_k n_k.b + beta - m_k.u_{k-1} - w_k y_{k-1}) / D_k."""
    n = fac.shape[0]
    bx = 0.0
    by = 0.0
    beta = 0.0
    for k in range(n - 1, -1, -1):
        r = (q[k] + fac[k, 4] * bx + fac[k, 5] * by + beta) * fac[k, 2]
        out[k] = r
        bx -= fac[k, 0] * r
        by -= fac[k, 1] * r
        beta = -fac[k, 3] * r
    ux = 0.0
    uy = 0.0
    yp = 0.0
    for k in range(n):
        y = out[k] - (fac[k, 0] * ux + fac[k, 1] * uy + fac[k, 3] * yp) * fac[k, 2]
        out[k] = y
        ux += fac[k, 4] * y
        uy += fac[k, 5] * y
        yp = y
    return out


@kernel
def base_velocity_loads(theta: np.ndarray, h: np.ndarray, zeta_perp: float,
                        zeta_par: float) -> tuple[np.ndarray, np.ndarray]:
    """The chain at rest (thetadot = 0), its base joint moving at the unit velocity e_j
    (j = x, y): every segment moves at v_i = e_j, F_i = -h_i Z_i e_j. Returns the
    generalised forces Q_jk = h_k n_k . (sum_{i>k} F_i + F_k / 2) (2, N), i.e. -B e_j of
    R thetadot + B u_0 (:func:`generalised_force` at omega = 0, both columns at once), and
    the total force P_j = sum_i F_i (2, 2), column j (= -A_uu e_j: the free base's own
    resistance, sum_i h_i Z_i)."""
    n = theta.shape[0]
    dz = zeta_perp - zeta_par
    q = np.empty((2, n))
    total = np.zeros((2, 2))
    for k in range(n - 1, -1, -1):
        hk = h[k]
        nx = -np.sin(theta[k])
        ny = np.cos(theta[k])
        # F_k = -h Z_k e_j, columns j: -h (zeta_par I + dz n n^T)
        f00 = -hk * (zeta_par + dz * nx * nx)
        f01 = -hk * dz * nx * ny
        f11 = -hk * (zeta_par + dz * ny * ny)
        q[0, k] = hk * (nx * (total[0, 0] + 0.5 * f00) + ny * (total[1, 0] + 0.5 * f01))
        q[1, k] = hk * (nx * (total[0, 1] + 0.5 * f01) + ny * (total[1, 1] + 0.5 * f11))
        total[0, 0] += f00
        total[0, 1] += f01
        total[1, 0] += f01
        total[1, 1] += f11
    return q, total


@kernel
def generalised_force(theta: np.ndarray, omega: np.ndarray, h: np.ndarray, zeta_perp: float,
                      zeta_par: float, u0: np.ndarray) -> np.ndarray:
    """Q_j = h_j n_j . (sum_{i>j} F_i + F_j / 2) + T_j at the angular rates omega."""
    f, tq = drag_forces(theta, omega, h, zeta_perp, zeta_par, u0)
    n = theta.shape[0]
    q = np.empty(n)
    px = 0.0
    py = 0.0
    for j in range(n - 1, -1, -1):
        sx = px + 0.5 * f[j, 0]
        sy = py + 0.5 * f[j, 1]
        q[j] = h[j] * (-np.sin(theta[j]) * sx + np.cos(theta[j]) * sy) + tq[j]
        px += f[j, 0]
        py += f[j, 1]
    return q


class RFTDrag:
    """Resistive force theory with normal and tangential coefficients
    zeta_perp, zeta_par (in the scene's time unit) on N segments.

    The drag protocol: the model assembly (:mod:`.._assembly`) solves this drag's
    equations with the chain kernels of this module; a drag class declares that it is
    this law by ``assembly = "rft"`` in its own class body. A subclass that does not
    (it may change the law) is refused by the model in one line, as any other drag:
    no executor would integrate it as plain RFT.
    """

    #: the drag law the assembly's kernels solve (declared per class, never inherited)
    assembly = "rft"

    def __init__(self, N: int, zeta_perp: float, zeta_par: float,
                 lengths: Optional[np.ndarray] = None):
        self.N = int(N)
        #: segment lengths h_i (N,)
        self.h = segment_lengths(self.N, lengths)
        self.zeta_perp = float(zeta_perp)
        self.zeta_par = float(zeta_par)

    def solve(self, theta: np.ndarray, g: np.ndarray, u0: np.ndarray = _AT_REST) -> np.ndarray:
        """W with R(theta) W = -G - B u_0; ``g`` (N,) or (N, M) (then every column sees
        the same u_0: pass the default 0 for derivative solves)."""
        if g.ndim == 1:
            return chain_rate(theta, g, self.h, self.zeta_perp, self.zeta_par, u0)
        return chain_solve(theta, g, self.h, self.zeta_perp, self.zeta_par, u0)

    def rate(self, theta: np.ndarray, g: np.ndarray, u0: np.ndarray = _AT_REST) -> np.ndarray:
        """W with R(theta) W = -g - B u_0 for one right-hand side g (N,)."""
        return chain_rate(theta, g, self.h, self.zeta_perp, self.zeta_par, u0)

    def forces(self, theta: np.ndarray, omega: np.ndarray,
               u0: np.ndarray = _AT_REST) -> tuple[np.ndarray, np.ndarray]:
        """(F (N, 2), T (N,)): fluid force on each segment and torque about its midpoint."""
        return drag_forces(theta, omega, self.h, self.zeta_perp, self.zeta_par, u0)

    def total_forces(self, theta: np.ndarray, omega: np.ndarray, u0: np.ndarray) -> np.ndarray:
        """Total fluid force (M, 2) of M states (M, N) with base velocities u0 (M, 2)."""
        theta, omega, u0 = (np.ascontiguousarray(a, dtype=float) for a in (theta, omega, u0))
        # the kernel reads M rows of each without bounds checks: a short one is garbage
        if not (theta.ndim == 2 and theta.shape[1] == self.N and omega.shape == theta.shape
                and u0.shape == (theta.shape[0], 2)):
            raise ValueError(f"total_forces needs theta and omega of shape (M, {self.N}) and "
                             f"u0 of shape (M, 2), got {theta.shape}, {omega.shape}, {u0.shape}")
        return total_drag_forces(theta, omega, self.h, self.zeta_perp, self.zeta_par, u0)

    def angle_derivative(self, theta: np.ndarray, omega: np.ndarray,
                         u0: np.ndarray = _AT_REST) -> np.ndarray:
        """dQ/dtheta at fixed rates, dense (N, N) (reference Jacobian only)."""
        return drag_angle_derivative(theta, omega, self.h, self.zeta_perp, self.zeta_par, u0)

    def kkt_band(self, theta: np.ndarray, c: float, hessian: HessianStructure,
                 rdiag: Optional[np.ndarray] = None) -> np.ndarray:
        """Band storage of the KKT form of R + D_r + c H_tridiag (``hessian`` a
        HessianStructure, ``rdiag`` the diagonal D_r, default none)."""
        rdiag = np.zeros(self.N) if rdiag is None else np.asarray(rdiag, float)
        return kkt_band_matrix(theta, c, self.h, self.zeta_perp, self.zeta_par,
                               hessian.diag, hessian.off, rdiag)

    def kkt_geometry(self, theta: np.ndarray, omega: np.ndarray,
                     u0: np.ndarray = _AT_REST) -> np.ndarray:
        """Explicit theta-derivative of the chain equations, (N, 5)."""
        return kkt_geometry_columns(theta, omega, self.h, self.zeta_perp, self.zeta_par, u0)

    def resistance_dense(self, theta: np.ndarray) -> np.ndarray:
        """R(theta) = -dQ/dthetadot (N x N, O(N^2); tests only)."""
        theta = np.asarray(theta, float)
        eye = np.eye(self.N)
        return -np.array([generalised_force(theta, eye[k], self.h, self.zeta_perp,
                                            self.zeta_par, _AT_REST) for k in range(self.N)]).T
