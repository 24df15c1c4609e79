r"""The free base: a rigid head at s = 0, the swimmer force- and torque-free.

The head is a prolate spheroid (semi-major axis ``b`` = ``head_radius`` along the
swimmer's axis, units L) whose axis is the base tangent ``t(phi)``, ``phi = theta(0)``;
its centre sits a distance ``b`` behind the base joint, ``r_c = r_0 - b t(phi)``.  Its
Stokes drags (Chwang & Wu 1975, :func:`counterbend.linear.head_drag_coefficients`, in units
``zeta_perp L, zeta_perp L, zeta_perp L^3``) give the fluid force and torque (about r_c)

    F_h = -zeta_perp [c_par t t^T + c_perp n n^T] v_h,   v_h = u_0 - b phidot n,
    T_h = -zeta_perp c_rot phidot.

Nothing is prescribed at the base: the generalised coordinates are r_0, phi and the
segment angles theta_i.  Virtual work in r_0 gives the force balance of the whole swimmer,
in phi the head's torque balance about the base joint:

    F_h + P_0 = 0,               P_0 = sum_i F_i = -K_0 u_0 - b_0,
    -b n . F_h + T_h = dU/dphi,

where P_0, the fluid load of the chain, is affine in the base velocity u_0 after the
chain's tip-to-base elimination (:func:`.drag.chain_eliminate`).  So one O(N) elimination,
a 3 x 3 solve for (u_0, phidot),

    [K_0 + zeta_perp C_h        -zeta_perp b c_perp n        ] [u_0   ]   [-b_0     ]
    [-zeta_perp b c_perp n^T    zeta_perp (b^2 c_perp + c_rot)] [phidot] = [-dU/dphi],

and the base-to-tip sweep from u_0 give every rate.  The energy is invariant under a rigid
rotation (it depends on theta_i - phi only), so the torque of the fluid on the swimmer
about r_0 vanishes with the sum of the angle equations: force- and torque-free at every
instant (the frames record both sums, at round-off).

No head (``b = 0``): no drag at the base, phi has no dynamics of its own and is slaved to
the segments by ``dU/dphi = 0`` (the torque-free end, as :class:`.base.Hinged`), and the
2 x 2 force balance ``K_0 u_0 = -b_0`` gives u_0.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from counterbend.linear import head_drag_coefficients

from .._jit import njit as kernel
from .base import AngleCondition
from .drag import chain_eliminate, chain_sweep

__all__ = ["FreeBase", "Head", "free_base_rate", "head_block", "head_frame", "head_geometry",
           "head_load"]


@kernel
def head_frame(phi: float, zeta_perp: float, drag: np.ndarray) -> tuple[float, ...]:
    """(zeta_perp c_par, zeta_perp c_perp, t_x, t_y, n_x, n_y) of the head at angle phi."""
    tx = math.cos(phi)
    ty = math.sin(phi)
    return zeta_perp * drag[0], zeta_perp * drag[1], tx, ty, -ty, tx


@kernel
def head_block(phi: float, zeta_perp: float, drag: np.ndarray) -> np.ndarray:
    """The head's (u_0, phidot) block of the swimmer's resistance (3 x 3), zeta_perp
    [[C_h, -b c_perp n], [-b c_perp n^T, b^2 c_perp + c_rot]], C_h = c_par t t^T +
    c_perp n n^T (the matrix of the 3 x 3 solve in the module docstring, K_0 left out)."""
    cpar, cperp, tx, ty, nx, ny = head_frame(phi, zeta_perp, drag)
    b = drag[3]
    out = np.empty((3, 3))
    out[0, 0] = cpar * tx * tx + cperp * nx * nx
    out[0, 1] = cpar * tx * ty + cperp * nx * ny
    out[1, 0] = out[0, 1]
    out[1, 1] = cpar * ty * ty + cperp * ny * ny
    out[0, 2] = out[2, 0] = -b * cperp * nx
    out[1, 2] = out[2, 1] = -b * cperp * ny
    out[2, 2] = b * b * cperp + zeta_perp * drag[2]
    return out


@kernel
def free_base_rate(theta: np.ndarray, g: np.ndarray, phi: float, g_phi: float, h: np.ndarray,
                   zeta_perp: float, zeta_par: float, drag: np.ndarray,
                   free_angle: bool) -> tuple[np.ndarray, float, np.ndarray]:
    """(thetadot (N,), phidot, u_0 (2,)) of the free swimmer (module docstring).

    ``drag`` = (c_par, c_perp, c_rot, b) of the head; ``g`` the terms' gradient, ``g_phi``
    their dU/dphi (ignored unless ``free_angle``: phi slaved, phidot returned as 0)."""
    n = theta.shape[0]
    gg = g.reshape((n, 1))
    e, invd, nb, kmat, bvec = chain_eliminate(theta, gg, h, zeta_perp, zeta_par)
    m = head_block(phi, zeta_perp, drag)
    m00 = kmat[0] + m[0, 0]
    m01 = kmat[1] + m[0, 1]
    m11 = kmat[2] + m[1, 1]
    r0 = -bvec[0, 0]
    r1 = -bvec[1, 0]
    phidot = 0.0
    if free_angle:
        # eliminate phidot: phidot = (-g_phi - m_pu.u) / m_pp
        q = m[2, 2]
        a0 = m[0, 2]
        a1 = m[1, 2]
        m00 -= a0 * a0 / q
        m01 -= a0 * a1 / q
        m11 -= a1 * a1 / q
        r0 += a0 * g_phi / q
        r1 += a1 * g_phi / q
    det = m00 * m11 - m01 * m01
    ux = (m11 * r0 - m01 * r1) / det
    uy = (m00 * r1 - m01 * r0) / det
    if free_angle:
        phidot = -(g_phi + m[0, 2] * ux + m[1, 2] * uy) / m[2, 2]
    w = chain_sweep(theta, gg, h, e, invd, nb, np.array([ux]), np.array([uy]))
    u0 = np.empty(2)
    u0[0] = ux
    u0[1] = uy
    return w[:, 0], phidot, u0


@kernel
def head_load(phi: float, phidot: float, u0: np.ndarray, zeta_perp: float,
              drag: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """(F_h (2,), T_h about the centre, v_h (2,)): the fluid's force and torque on the head."""
    cpar, cperp, tx, ty, nx, ny = head_frame(phi, zeta_perp, drag)
    b = drag[3]
    vx = u0[0] - b * phidot * nx
    vy = u0[1] - b * phidot * ny
    vt = tx * vx + ty * vy
    vn = nx * vx + ny * vy
    f = np.empty(2)
    f[0] = -(cpar * vt * tx + cperp * vn * nx)
    f[1] = -(cpar * vt * ty + cperp * vn * ny)
    v = np.empty(2)
    v[0] = vx
    v[1] = vy
    return f, -zeta_perp * drag[2] * phidot, v


@kernel
def head_geometry(phi: float, phidot: float, u0: np.ndarray, zeta_perp: float,
                  drag: np.ndarray) -> np.ndarray:
    """d(head rows)/dphi at the current motion (3,): the explicit phi-dependence of
    C_h(phi) and n(phi) (u rows: zeta_perp [(c_par - c_perp)(n (t.v) + t (n.v))
    + c_par b phidot t]; phidot row: zeta_perp b c_perp t.v, v = v_h = u_0 - b phidot n)
    -- the head's part of the exact Newton matrix."""
    cpar, cperp, tx, ty, nx, ny = head_frame(phi, zeta_perp, drag)
    b = drag[3]
    _, _, v = head_load(phi, phidot, u0, zeta_perp, drag)
    tv = tx * v[0] + ty * v[1]
    nv = nx * v[0] + ny * v[1]
    out = np.empty(3)
    out[0] = (cpar - cperp) * (nx * tv + tx * nv) + cpar * b * phidot * tx
    out[1] = (cpar - cperp) * (ny * tv + ty * nv) + cpar * b * phidot * ty
    out[2] = b * cperp * tv
    return out


class Head:
    """A rigid prolate-spheroid head of semi-major axis ``radius`` (L) and ``aspect`` >= 1
    in a fluid of viscosity ``viscosity`` = eta/zeta_perp, drags scaled by ``zeta_perp``
    (the scene's time unit); ``radius = 0``: no head."""

    def __init__(self, radius: float, aspect: float, viscosity: float, zeta_perp: float):
        self.radius = float(radius)
        self.aspect, self.viscosity = float(aspect), float(viscosity)
        self.zeta_perp = float(zeta_perp)
        c = head_drag_coefficients(self.radius, self.aspect, self.viscosity)
        #: (c_par, c_perp, c_rot) in units zeta_perp L, zeta_perp L, zeta_perp L^3
        self.coefficients = tuple(float(x) for x in c)
        self.drag = np.array([*self.coefficients, self.radius])
        #: the head angle has a rotational drag: a state variable (else slaved)
        self.free_angle = self.coefficients[2] > 0.0

    def centre(self, r0: ArrayLike, phi: float) -> np.ndarray:
        """r_c = r_0 - b t(phi)."""
        return np.asarray(r0, float) - self.radius * np.array([math.cos(phi), math.sin(phi)])

    def block(self, phi: float) -> np.ndarray:
        """The head's (u_0, phidot) block of the KKT matrix (3 x 3, :func:`head_block`)."""
        return head_block(float(phi), self.zeta_perp, self.drag)

    def geometry(self, phi: float, phidot: float, u0: np.ndarray) -> np.ndarray:
        """d(head rows)/dphi at the current motion (3,) (:func:`head_geometry`)."""
        return head_geometry(float(phi), float(phidot), np.asarray(u0, float),
                             self.zeta_perp, self.drag)

    def load(self, phi: float, phidot: float,
             u0: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
        """(F_h, T_h about the centre, v_h) of :func:`head_load`."""
        return head_load(float(phi), float(phidot), np.asarray(u0, float), self.zeta_perp,
                         self.drag)

    def dissipation(self, phi: float, phidot: float, u0: np.ndarray) -> float:
        """Power the head dissipates, -(F_h . v_h + T_h phidot)."""
        f, tq, v = self.load(phi, phidot, u0)
        return -float(f @ v + tq * phidot)


class FreeBase(AngleCondition):
    """The free base, a base condition (module docstring): nothing is held at s = 0. The
    base joint r_0 is state; so is the head angle phi = theta_b when the head has a
    rotational drag (``head.free_angle``); without (no head) phi is slaved by dU/dphi = 0,
    as the hinged base. State (theta (N), [phi], x_0, y_0)."""

    kind = "free"

    def __init__(self, head: Head):
        self.head = head

    @property
    def slaved(self) -> bool:
        """The head angle phi is slaved by dU/dphi = 0 (no rotational drag of a head: b = 0)."""
        return not self.head.free_angle
