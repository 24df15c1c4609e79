"""Adapters of the bundle model to the BDF loop of :mod:`._ndf`.

**CompiledBDF** (compiled kernels, one adapter for every scene). The kernels are
driven by what the model declares, packed into one float64 parameter array by
:func:`compiled_parameters`:

* the terms, as a table of (code, parameters) rows: each term class with a compiled
  kernel is listed in :data:`COMPILED_TERMS` (bending, sliding, point load, body
  force, the active drives); the right-hand side sums their gradient kernels, the Newton
  matrix adds the diagonal stiffness of the state-dependent ones (:meth:`.model.Model.hessian_structure`);
* the base angle: prescribed, theta_b = a0 + a1 cos t + b1 sin t (the base-angle
  function declares ``harmonics()``), or slaved (hinged: theta_b = -c.theta / H_bb from
  the terms' ``base_coupling``);
* the base joint velocity u_0 = a0 + a1 cos t + b1 sin t (the motion declares
  ``velocity_harmonics()``; pinned: 0);
* the constant Hessian (tridiagonal + low-rank, :attr:`.model.Model.constant_hessian_structure`);
* the free swimmer (:class:`.model.SwimmerModel`, ``p[P_FREE]``): state (theta, phi, r_0),
  or (theta, r_0) with phi slaved by dU/dphi = 0 when there is no head; its head's drag
  (``p[P_HDRAG:]``), couplings c and H_bb. Its kernels (``swim_kernels()``: rates by
  :func:`.terms.head.free_base_rate`, the bordered Newton operator of
  :class:`.newton.FreeBaseNewton` in O(N) around the held chain's elimination) are
  specialised on first use, so a held scene never loads them.

rhs is the terms' gradients and the drag's chain solve, exactly as
:meth:`.model.Model.rhs`. The Newton matrix I - c J, J ~ -R^{-1} H (modified Newton,
as :class:`.newton.BandedNewton`) is solved in O(N): (R + c H_s) by the chain's own
tip-to-base elimination (:func:`.terms.drag.chain_newton_factor`, ~20x cheaper than the
KKT band LU), the low-rank part of H by Woodbury. ``exact_jacobian`` (and any
factorisation the elimination refuses: a pivot that is not positive) takes the KKT band
LU with the geometry columns instead.

A new physical term runs compiled after two small additions: its gradient (and, if
state-dependent, its diagonal stiffness) kernel called in :func:`_add_terms` under a new
code, and a row in :data:`COMPILED_TERMS`. A model
with anything else (a term, base angle or motion that declares no compiled form) gets a
one-line ValueError from :func:`compiled_parameters`; ``method="auto"`` then runs
**ChainBDF**: the same BDF loop interpreted by Python (:func:`._ndf.interpreted`) on the
model's own ``rhs`` and O(N) ``newton_operator`` -- any :class:`.model.ModelInterface`,
step for step the same algorithm.

Both solvers follow scipy's ``OdeSolver`` protocol (``step()``, ``t``, ``y``, ``t_old``,
``status``, ``dense_output()``): one ``step()`` is one call of the loop, up to
``chunk_steps`` integrator steps. They do not subclass it, so that ``simulate`` never
imports scipy.integrate (~0.2 s of a fresh process's start); ``counterbend.nonlinear.solvers``
gives them as ``scipy.integrate.OdeSolver`` subclasses for ``solve_ivp(method=...)``.
"""
import sys
import weakref

import numpy as np

from . import _ndf
from .terms import ActiveMoment, ActiveSliding, Bending, Hinged, PointLoad, Sliding
from .terms import active as _active
from .terms import bending as _bending
from .terms import body_force as _body_force
from .terms import drag as _drag
from .terms import head as _head
from .terms import loads as _loads
from .terms import sliding as _sliding
from ._jit import njit
from .model import Model, SwimmerModel
from .terms.active import active_force, active_gradient
from .terms.bending import bending_gradient
from .terms.body_force import BodyForce, body_force_gradient, body_force_stiffness
from .terms.drag import (KKT_BAND, base_velocity_loads, chain_newton_factor,
                         chain_newton_solve, chain_rate, kkt_band_matrix, kkt_geometry_columns)
from .terms.head import free_base_rate, head_block, head_geometry
from .terms.loads import point_load, point_load_stiffness
from .terms.sliding import add_sliding_gradient

__all__ = ["COMPILED_TERMS", "ChainBDF", "CompiledBDF", "HISTORY_FLOATS", "HistoryDense",
           "METHOD", "chain_advance", "chain_factor", "chain_parameters", "chain_rhs",
           "chain_solve", "chain_start", "compiled_parameters", "integrate", "swim_kernels"]

KL = KKT_BAND
METHOD = "CompiledBDF"
#: floats kept per call in the dense history: about 16 MB
HISTORY_FLOATS = 2_000_000

# the parameter array: scalars, then H_diag (N), H_off (N-1), coupling (N), the segment
# lengths h (N; uniform or graded, :mod:`.grid`), sigma_k (nlow), u_k (nlow x N), then the
# term table (code, m, m parameters) per term
P_N, P_ZP, P_ZPAR, P_EXACT, P_A0, P_A1, P_B1, P_HINGED, P_HBB = range(9)
P_U0 = 9            # u_0: a0 (2), a1 (2), b1 (2)
P_NLOW, P_NTERMS = 15, 16
P_FREE = 17         # the base: HELD (prescribed or hinged), or a free swimmer's
P_HDRAG = 18        # the swimmer's head: (c_par, c_perp, c_rot, b) of terms.head.Head.drag
P_HEAD = 22
#: term codes of the compiled kernels
BENDING, SLIDING, POINT_LOAD, BODY_FORCE, ACTIVE = 1, 2, 3, 4, 5
#: p[P_FREE]: held base; free swimmer with its head angle phi integrated (state theta,
#: phi, r_0) or slaved by dU/dphi = 0 (no head: theta, r_0)
HELD, FREE_ANGLE, SLAVED_ANGLE = 0.0, 1.0, 2.0


# --------------------------------------------------------------------------
# compiled kernels (arrays in, arrays out; everything per run is in p)
# --------------------------------------------------------------------------
@njit(cache=True)
def _lengths(n, p):
    return p[P_HEAD + 3 * n - 1:P_HEAD + 4 * n - 1]


@njit(cache=True)
def _low_start(n):
    return P_HEAD + 4 * n - 1


@njit(cache=True)
def _terms_start(n, p):
    return _low_start(n) + int(p[P_NLOW]) * (n + 1)


@njit(cache=True)
def _theta_b(t, y, p):
    """theta_b: prescribed a0 + a1 cos t + b1 sin t, or slaved -c.theta / H_bb."""
    if p[P_HINGED] != 0.0:
        n = y.shape[0]
        cpl = P_HEAD + 2 * n - 1
        s = 0.0
        for i in range(n):
            s += p[cpl + i] * y[i]
        return -s / p[P_HBB]
    return p[P_A0] + p[P_A1] * np.cos(t) + p[P_B1] * np.sin(t)


@njit(cache=True)
def _base_velocity(t, p):
    c = np.cos(t)
    s = np.sin(t)
    u0 = np.empty(2)
    for j in range(2):
        u0[j] = p[P_U0 + j] + p[P_U0 + 2 + j] * c + p[P_U0 + 4 + j] * s
    return u0


@njit(cache=True)
def _add_terms(t, y, tb, p, out, stiffness):
    """The term table of p: out += the terms' gradients dU/dtheta at fixed theta_b and
    time t, or (``stiffness``) the diagonal Hessian of the state-dependent terms."""
    n = y.shape[0]
    h = _lengths(n, p)
    pos = _terms_start(n, p)
    for _ in range(int(p[P_NTERMS])):
        code = int(p[pos])
        m = int(p[pos + 1])
        q = p[pos + 2:pos + 2 + m]
        if stiffness:
            if code == POINT_LOAD:
                out += point_load_stiffness(y, h, q[2], q[:2])
            elif code == BODY_FORCE:
                out += body_force_stiffness(y, h, q[:2])
        elif code == BENDING:
            out += bending_gradient(y, tb, h)
        elif code == SLIDING:
            add_sliding_gradient(y, tb, h, q[0], q[1], out)
        elif code == POINT_LOAD:
            out -= point_load(y, h, q[2], q[:2])
        elif code == BODY_FORCE:
            out += body_force_gradient(y, h, q[:2])
        elif code == ACTIVE:
            out += active_gradient(t, h, q[0], q[1], q[2])
        pos += 2 + m


@njit(cache=True)
def _inverse(a):
    """Inverse of a small dense matrix (Gauss-Jordan, partial pivoting; no LAPACK)."""
    k = a.shape[0]
    m = a.copy()
    inv = np.eye(k)
    for j in range(k):
        piv = j
        for i in range(j + 1, k):
            if abs(m[i, j]) > abs(m[piv, j]):
                piv = i
        for c in range(k):
            m[j, c], m[piv, c] = m[piv, c], m[j, c]
            inv[j, c], inv[piv, c] = inv[piv, c], inv[j, c]
        f = 1.0 / m[j, j]
        for c in range(k):
            m[j, c] *= f
            inv[j, c] *= f
        for i in range(k):
            if i != j and m[i, j] != 0.0:
                g = m[i, j]
                for c in range(k):
                    m[i, c] -= g * m[j, c]
                    inv[i, c] -= g * inv[j, c]
    return inv


@njit(cache=True)
def _tri_solve(ric, ab, piv, geom, b, r):
    """z_theta of the Newton system for the theta-part right-hand side r (and -D b in the
    band form): chain elimination (ab empty) or the KKT band LU."""
    n = r.shape[0]
    if ab.shape[0] == 0:
        return chain_newton_solve(ric, r, np.empty(n))
    z = np.zeros(5 * n)
    for i in range(n):
        for q in range(5):
            z[5 * i + q] = -geom[i, q] * b[i]
        z[5 * i + 2] += r[i]
    _ndf.band_solve(ab, KL, KL, piv, z)
    out = np.empty(n)
    for i in range(n):
        out[i] = z[5 * i + 2]
    return out


def _rhs(t, y, p):
    """thetadot = -R^{-1} (grad U(theta, theta_b) + B u_0)."""
    n = y.shape[0]
    g = np.zeros(n)
    _add_terms(t, y, _theta_b(t, y, p), p, g, False)
    return chain_rate(y, g, _lengths(n, p), p[P_ZP], p[P_ZPAR], _base_velocity(t, p))


def _factor(t, y, c, p):
    """Factors of I - c J at (t, y): (R + c H_s) by the chain elimination (or, exact
    Jacobian, the KKT band LU with the geometry columns), the low-rank part of H
    prepared for Woodbury."""
    n = y.shape[0]
    h, zp, zpar = _lengths(n, p), p[P_ZP], p[P_ZPAR]
    hdiag = p[P_HEAD:P_HEAD + n].copy()
    hoff = p[P_HEAD + n:P_HEAD + 2 * n - 1]
    _add_terms(t, y, 0.0, p, hdiag, True)
    ric = np.empty((n, 6))
    info = 1
    if p[P_EXACT] == 0.0:
        info = chain_newton_factor(y, c, h, zp, zpar, hdiag, hoff, ric)
    geom = np.zeros((n, 5))
    ab = np.empty((0, 3 * KL + 1))
    piv = np.empty(0, dtype=np.int64)
    if info != 0:
        if p[P_EXACT] != 0.0:
            geom = kkt_geometry_columns(y, _rhs(t, y, p), h, zp, zpar, _base_velocity(t, p))
        ab, piv, info = _kkt_band_factor(y, c, h, zp, zpar, hdiag, hoff, geom)
    w, cap = _low_rank_factors(ric, ab, piv, geom, c, p, n, info)
    return (ric, ab, piv, geom, w, cap, hdiag, np.array([c])), info


def _solve(fac, b, p):
    """x = (I - c J)^{-1} b = b + c z, (R + c H) z = -H b (+ the geometry part)."""
    ric, ab, piv, geom, w, cap, hdiag, sc = fac
    c = sc[0]
    n = b.shape[0]
    z = _low_rank_solve(ric, ab, piv, geom, w, cap, b, _minus_hessian(b, hdiag, p), p)
    x = np.empty(n)
    for i in range(n):
        x[i] = b[i] + c * z[i]
    return x


def _kkt_band_factor(theta, c, h, zp, zpar, hdiag, hoff, geom):
    """(ab, piv, info): band LU of the KKT matrix of R + c H_s (:func:`.terms.drag.
    kkt_band_matrix`) with c times the geometry columns (zero: modified Newton) added."""
    n = theta.shape[0]
    band = kkt_band_matrix(theta, c, h, zp, zpar, hdiag, hoff)
    for i in range(n):
        for r in range(5):
            band[2 * KL + r - 2, 5 * i + 2] += c * geom[i, r]
    ab = np.ascontiguousarray(band.T)     # columns contiguous (LAPACK's layout)
    piv, info = _ndf.band_factor(ab, KL, KL)
    return ab, piv, info


def _low_vector(p, n, k):
    """u_k of the constant Hessian's low-rank part sum_k sigma_k u_k u_k^T."""
    lo = _low_start(n) + int(p[P_NLOW])
    return p[lo + k * n:lo + (k + 1) * n]


def _low_rank_factors(ric, ab, piv, geom, c, p, n, info):
    """Woodbury's pieces for the low-rank part of H: W = (R + c H_s)^{-1} U and the
    capacitance inverse (1/(c sigma) + U^T W)^{-1} (empty without one, or info != 0)."""
    nlow = int(p[P_NLOW])
    lo = _low_start(n)
    w = np.zeros((nlow, n))
    cap = np.zeros((nlow, nlow))
    if nlow > 0 and info == 0:
        zero = np.zeros(n)
        for k in range(nlow):
            w[k] = _tri_solve(ric, ab, piv, geom, zero, _low_vector(p, n, k))
        m = np.zeros((nlow, nlow))
        for k in range(nlow):
            m[k, k] = 1.0 / (c * p[lo + k])
            uk = _low_vector(p, n, k)
            for j in range(nlow):
                s = 0.0
                for i in range(n):
                    s += uk[i] * w[j, i]
                m[k, j] += s
        cap = _inverse(m)
    return w, cap


def _minus_hessian(b, hdiag, p):
    """-H b (HessianStructure.matvec): the tridiagonal part (diagonal ``hdiag``) and the
    low-rank part of p."""
    n = b.shape[0]
    hoff = p[P_HEAD + n:P_HEAD + 2 * n - 1]
    lo = _low_start(n)
    r = np.empty(n)
    for i in range(n):
        r[i] = -hdiag[i] * b[i]
    for i in range(n - 1):
        r[i] -= hoff[i] * b[i + 1]
        r[i + 1] -= hoff[i] * b[i]
    for k in range(int(p[P_NLOW])):
        uk = _low_vector(p, n, k)
        s = 0.0
        for i in range(n):
            s += uk[i] * b[i]
        s *= p[lo + k]
        for i in range(n):
            r[i] -= s * uk[i]
    return r


def _low_rank_solve(ric, ab, piv, geom, w, cap, b, r, p):
    """z = (R + c H)^{-1} r: the tridiagonal part by :func:`_tri_solve`, the low-rank part
    by Woodbury (``b`` only for the geometry part of the exact operator)."""
    n = r.shape[0]
    nlow = int(p[P_NLOW])
    z = _tri_solve(ric, ab, piv, geom, b, r)
    if nlow > 0:
        uz = np.empty(nlow)
        for k in range(nlow):
            uk = _low_vector(p, n, k)
            s = 0.0
            for i in range(n):
                s += uk[i] * z[i]
            uz[k] = s
        for k in range(nlow):
            s = 0.0
            for j in range(nlow):
                s += cap[k, j] * uz[j]
            for i in range(n):
                z[i] -= s * w[k, i]
    return z


#: plain functions the kernels call, compiled with each specialisation
_LOW_RANK = (_kkt_band_factor, _low_vector, _low_rank_factors, _minus_hessian,
             _low_rank_solve)

# the kernels and the generic loop compiled for them (cached, named by their source and
# that of every module whose kernels they call)
chain_rhs, chain_factor, chain_solve, chain_start, chain_advance = _ndf.specialise_kernels(
    "chain", _rhs, _factor, _solve,
    depends=(_bending, _sliding, _active, _loads, _body_force, _drag, _ndf,
             sys.modules[__name__]), helpers=_LOW_RANK)


# --------------------------------------------------------------------------
# the free swimmer (model.SwimmerModel): state (theta (N), [phi], r_0 (2))
# --------------------------------------------------------------------------
def _head_angle(t, y, p):
    """phi = theta(0): integrated (y[N]), or slaved by dU/dphi = 0 (no head):
    phi = -(c.theta + sum_active (1 - gamma) J(t)) / H_bb, the terms quadratic in phi
    and the drive's base moment independent of it (SwimmerModel.head_angle)."""
    n = int(p[P_N])
    if p[P_FREE] == FREE_ANGLE:
        return y[n]
    cpl = P_HEAD + 2 * n - 1
    s = 0.0
    for i in range(n):
        s += p[cpl + i] * y[i]
    h = _lengths(n, p)
    pos = _terms_start(n, p)
    for _ in range(int(p[P_NTERMS])):
        m = int(p[pos + 1])
        if int(p[pos]) == ACTIVE:
            f = active_force(t, h, p[pos + 2], p[pos + 3])
            s += (1.0 - p[pos + 4]) * np.sum(f)
        pos += 2 + m
    return -s / p[P_HBB]


def _swim_rhs(t, y, p):
    """(thetadot, [phidot], u_0): the terms' gradients at theta_b = phi, one O(N) chain
    elimination, the 3 x 3 head solve and the sweep back (terms.head.free_base_rate)."""
    n = int(p[P_N])
    theta = y[:n]
    phi = _head_angle(t, y, p)
    g = np.zeros(n)
    _add_terms(t, theta, phi, p, g, False)
    free = p[P_FREE] == FREE_ANGLE
    g_phi = -np.sum(g) if free else 0.0     # rotation invariance: dU/dphi = -sum g
    w, phidot, u0 = free_base_rate(theta, g, phi, g_phi, _lengths(n, p), p[P_ZP], p[P_ZPAR],
                                   p[P_HDRAG:P_HDRAG + 4], free)
    m = y.shape[0]
    out = np.empty(m)
    out[:n] = w
    if free:
        out[n] = phidot
    out[m - 2] = u0[0]
    out[m - 1] = u0[1]
    return out


def _dot(a, b):
    """a.b by a loop (no BLAS call in the compiled loop)."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


def _swim_factor(t, y, c, p):
    """Factors of I - c J of the free swimmer, J ~ -R^{-1} H (modified Newton, as
    newton.FreeBaseNewton): (R + c H) z = r over (theta, u_0, [phidot]) bordered around
    the held chain's operator A = R + c H_theta (u_0 = 0; chain elimination + Woodbury).
    The chain's generalised force at a unit base velocity, Q_j = -B e_j, gives its force
    on the base P = (Q_0.y, Q_1.y) - A_uu u_0 (the resistance is symmetric); with
    Y_u = A^{-1} Q_j and y_p = A^{-1} c H_theta,phi the head unknowns solve the k x k Schur
    complement S = [[M_uu + A_uu - Q.Y_u, M_up + Q.y_p], [M_pu + c H_phi,theta.Y_u,
    M_pp + c H_phiphi - c H_phi,theta.y_p]] (M the head's block). ``exact_jacobian``:
    :func:`_swim_exact_factor`."""
    n = int(p[P_N])
    theta = y[:n]
    phi = _head_angle(t, y, p)
    h, zp, zpar = _lengths(n, p), p[P_ZP], p[P_ZPAR]
    hdiag = p[P_HEAD:P_HEAD + n].copy()
    hoff = p[P_HEAD + n:P_HEAD + 2 * n - 1]
    _add_terms(t, theta, phi, p, hdiag, True)
    ric = np.empty((n, 6))
    geom = np.zeros((n, 5))
    ab = np.empty((0, 3 * KL + 1))
    piv = np.empty(0, dtype=np.int64)
    k = 3 if p[P_FREE] == FREE_ANGLE else 2
    w5 = np.zeros((0, 5 * n))
    zb = np.zeros((0, 5 * n))
    hgeom = np.zeros(3)
    if p[P_EXACT] != 0.0:
        fac = _swim_exact_factor(t, y, c, p, phi, hdiag, hoff, k)
        return fac, int(fac[15][0])
    info = chain_newton_factor(theta, c, h, zp, zpar, hdiag, hoff, ric)
    w, cap = _low_rank_factors(ric, ab, piv, geom, c, p, n, info)
    q, force = base_velocity_loads(theta, h, zp, zpar)       # Q_j, -A_uu
    yu = np.zeros((2, n))
    yp = np.zeros(n)
    s_inv = np.zeros((k, k))
    if info == 0:
        cpl = p[P_HEAD + 2 * n - 1:P_HEAD + 3 * n - 1]
        zero = np.zeros(n)
        mh = head_block(phi, zp, p[P_HDRAG:P_HDRAG + 4])
        s = np.zeros((k, k))
        for j in range(2):
            yu[j] = _low_rank_solve(ric, ab, piv, geom, w, cap, zero, q[j], p)
        for i in range(2):
            for j in range(2):
                s[i, j] = mh[i, j] - force[i, j] - _dot(q[i], yu[j])
        if k == 3:
            yp = _low_rank_solve(ric, ab, piv, geom, w, cap, zero, c * cpl, p)
            for i in range(2):
                s[i, 2] = mh[i, 2] + _dot(q[i], yp)
                s[2, i] = mh[2, i] + c * _dot(cpl, yu[i])
            s[2, 2] = mh[2, 2] + c * p[P_HBB] - c * _dot(cpl, yp)
        s_inv = _inverse(s)
    return (ric, ab, piv, geom, w, cap, hdiag, np.array([c]), q, yu, yp, s_inv, w5, zb,
            hgeom, np.array([float(info)])), info


def _kkt_solve_full(ab, piv, w5, cap, p, n, v):
    """v <- [A + c (D + H) P]^{-1} v in the KKT rows (5N,): the band LU, the low-rank part
    of H by Woodbury (``w5`` its band solves, ``cap`` the capacitance inverse)."""
    _ndf.band_solve(ab, KL, KL, piv, v)
    nlow = w5.shape[0]
    uz = np.zeros(nlow)
    for i in range(nlow):
        ui = _low_vector(p, n, i)
        for r in range(n):
            uz[i] += ui[r] * v[5 * r + 2]
    for j in range(nlow):
        s = 0.0
        for i in range(nlow):
            s += cap[j, i] * uz[i]
        for r in range(5 * n):
            v[r] -= s * w5[j, r]
    return v


def _border_t(v, cpl, c, n, k):
    """B^T v of the free base's border: -lambda_1 (the first constraint's force on the
    base joint) and, free phi, c H_phi,theta . omega."""
    out = np.zeros(k)
    out[0] = -v[3]
    out[1] = -v[4]
    if k == 3:
        s = 0.0
        for i in range(n):
            s += cpl[i] * v[5 * i + 2]
        out[2] = c * s
    return out


def _swim_exact_factor(t, y, c, p, phi, hdiag, hoff, k):
    """The exact operator (``exact_jacobian``), as newton.FreeBaseNewton: the chain's KKT
    band with its geometry columns (the explicit theta-dependence at the current motion)
    and the head's (head_geometry) in the phi column, bordered by (u_0, [phidot]) through
    the first constraint's -I and c H_theta,phi; Schur complement S = M - B^T A^{-1} B."""
    n = int(p[P_N])
    m = y.shape[0]
    theta = y[:n]
    h, zp, zpar = _lengths(n, p), p[P_ZP], p[P_ZPAR]
    rates = _swim_rhs(t, y, p)
    u0 = rates[m - 2:].copy()
    phidot = rates[n] if k == 3 else 0.0
    geom = kkt_geometry_columns(theta, rates[:n].copy(), h, zp, zpar, u0)
    ab, piv, info = _kkt_band_factor(theta, c, h, zp, zpar, hdiag, hoff, geom)
    ric = np.empty((n, 6))
    w, cap = _low_rank_factors(ric, ab, piv, geom, c, p, n, info)
    nlow = int(p[P_NLOW])
    w5 = np.zeros((nlow, 5 * n))
    zb = np.zeros((k, 5 * n))
    s_inv = np.zeros((k, k))
    hgeom = head_geometry(phi, phidot, u0, zp, p[P_HDRAG:P_HDRAG + 4])
    cpl = p[P_HEAD + 2 * n - 1:P_HEAD + 3 * n - 1]
    if info == 0:
        for j in range(nlow):
            uk = _low_vector(p, n, j)
            for i in range(n):
                w5[j, 5 * i + 2] = uk[i]
            _ndf.band_solve(ab, KL, KL, piv, w5[j])
        zb[0, 3] = -1.0                    # B: u_0 in the first constraint, c H_theta,phi
        zb[1, 4] = -1.0
        if k == 3:
            for i in range(n):
                zb[2, 5 * i + 2] = c * cpl[i]
        for j in range(k):
            _kkt_solve_full(ab, piv, w5, cap, p, n, zb[j])
        mh = head_block(phi, zp, p[P_HDRAG:P_HDRAG + 4])
        s = np.zeros((k, k))
        for j in range(k):
            col = _border_t(zb[j], cpl, c, n, k)
            for i in range(k):
                s[i, j] = mh[i, j] - col[i]
        if k == 3:
            for i in range(3):
                s[i, 2] += c * hgeom[i]
            s[2, 2] += c * p[P_HBB]
        s_inv = _inverse(s)
    z2 = np.zeros((2, n))
    return (ric, ab, piv, geom, w, cap, hdiag, np.array([c]), z2, z2.copy(), np.zeros(n),
            s_inv, w5, zb, hgeom, np.array([float(info)]))


def _swim_solve(fac, b, p):
    """x = (I - c J)^{-1} b = b + c (z_theta, [z_phi], u): (R + c H) z = -H b with H's
    theta, phi block (the terms' Hessian, couplings c, H_bb); r_0 enters no equation."""
    ric, ab, piv, geom, w, cap, hdiag, sc, q, yu, yp, s_inv, w5, zb, hgeom, _ = fac
    c = sc[0]
    n = q.shape[1]
    k = s_inv.shape[0]
    bt = b[:n]
    r = _minus_hessian(bt, hdiag, p)
    if ab.shape[0] != 0:
        return _swim_exact_solve(fac, b, r, p)
    rhs = np.zeros(k)
    cpl = p[P_HEAD + 2 * n - 1:P_HEAD + 3 * n - 1]
    if k == 3:
        for i in range(n):
            r[i] -= cpl[i] * b[n]
    zr = _low_rank_solve(ric, ab, piv, geom, w, cap, bt, r, p)
    rhs[0] = _dot(q[0], zr)
    rhs[1] = _dot(q[1], zr)
    if k == 3:
        rhs[2] = -(_dot(cpl, bt) + p[P_HBB] * b[n]) - c * _dot(cpl, zr)
    d = np.zeros(k)
    for i in range(k):
        for j in range(k):
            d[i] += s_inv[i, j] * rhs[j]
    z = np.empty(n)
    for i in range(n):
        z[i] = zr[i] + yu[0, i] * d[0] + yu[1, i] * d[1]
        if k == 3:
            z[i] -= yp[i] * d[2]
    return _swim_update(b, z, d, c)


def _swim_update(b, z, d, c):
    """x = b + c (z_theta, [dphidot], du_0): the Newton update of the state (r_0' = u_0)."""
    n = z.shape[0]
    x = b.copy()
    for i in range(n):
        x[i] += c * z[i]
    if d.shape[0] == 3:
        x[n] += c * d[2]
    m = b.shape[0]
    x[m - 2] += c * d[0]
    x[m - 1] += c * d[1]
    return x


def _swim_exact_solve(fac, b, r, p):
    """x = (I - c J)^{-1} b with the exact factors (r = -H b_theta): FreeBaseNewton.solve."""
    ric, ab, piv, geom, w, cap, hdiag, sc, q, yu, yp, s_inv, w5, zb, hgeom, _ = fac
    c = sc[0]
    n = q.shape[1]
    k = s_inv.shape[0]
    cpl = p[P_HEAD + 2 * n - 1:P_HEAD + 3 * n - 1]
    rc = np.zeros(5 * n)
    for i in range(n):
        for j in range(5):
            rc[5 * i + j] = -geom[i, j] * b[i]
        rc[5 * i + 2] += r[i]
    rh = np.zeros(k)
    if k == 3:
        for i in range(n):
            rc[5 * i + 2] -= cpl[i] * b[n]
        for i in range(3):
            rh[i] = -hgeom[i] * b[n]
        rh[2] -= _dot(cpl, b[:n]) + p[P_HBB] * b[n]
    _kkt_solve_full(ab, piv, w5, cap, p, n, rc)
    bz = _border_t(rc, cpl, c, n, k)
    d = np.zeros(k)
    for i in range(k):
        for j in range(k):
            d[i] += s_inv[i, j] * (rh[j] - bz[j])
    z = np.empty(n)
    for i in range(n):
        z[i] = rc[5 * i + 2]
        for j in range(k):
            z[i] -= zb[j, 5 * i + 2] * d[j]
    return _swim_update(b, z, d, c)


_SWIM = []


def swim_kernels():
    """(rhs, factor, solve, start, advance) of the free swimmer compiled (cached like the
    chain's), specialised on first use: a held scene never loads them."""
    if not _SWIM:
        _SWIM.extend(_ndf.specialise_kernels(
            "swim", _swim_rhs, _swim_factor, _swim_solve,
            depends=(_bending, _sliding, _active, _loads, _body_force, _drag, _head, _ndf,
                     sys.modules[__name__]),
            helpers=_LOW_RANK + (_head_angle, _dot, _kkt_solve_full, _border_t,
                                 _swim_exact_factor, _swim_exact_solve, _swim_update)))
    return tuple(_SWIM)


# --------------------------------------------------------------------------
# the parameter array from the model's declarations
# --------------------------------------------------------------------------
#: term class -> (code, its parameters for the kernel); exact classes only (a subclass
#: may change the physics)
COMPILED_TERMS = {
    Bending: (BENDING, lambda term: ()),
    Sliding: (SLIDING, lambda term: (term.mu, term.gamma)),
    PointLoad: (POINT_LOAD, lambda term: (term.force[0], term.force[1], term.position)),
    BodyForce: (BODY_FORCE, lambda term: (term.density[0], term.density[1])),
    ActiveSliding: (ACTIVE, lambda term: (term.amplitude, term.wavenumber, term.gamma)),
    # the drive of ActiveSliding without the basal spring's share: gamma = 0
    ActiveMoment: (ACTIVE, lambda term: (term.amplitude, term.wavenumber, 0.0)),
}
_HINT = "use method 'ChainBDF' (or 'auto') for this model"
_CHECK_T = (0.37, 2.9)


def _harmonic(f, name, vector=False):
    """(a0, a1, b1) of f(t) = a0 + a1 cos t + b1 sin t, as f declares them, checked."""
    decl = getattr(f, "velocity_harmonics" if vector else "harmonics", None)
    if decl is None:
        raise ValueError(f"method {METHOD!r} needs a {name} of the form a0 + a1 cos t + "
                         f"b1 sin t (declared by harmonics()), got {type(f).__name__}; {_HINT}")
    a0, a1, b1 = (np.asarray(v, dtype=float).reshape(2 if vector else ()) for v in decl())
    for t in _CHECK_T:
        value = f.velocity(t) if vector else f(t)
        if not np.allclose(a0 + a1 * np.cos(t) + b1 * np.sin(t), value, rtol=1e-12,
                           atol=1e-14):
            raise ValueError(f"the {name} {type(f).__name__} does not match its declared "
                             f"harmonics; {_HINT}")
    return a0, a1, b1


#: model -> {exact: p or the refusal}: auto asks first, then the solver (models do not
#: change after construction)
_PACKED = weakref.WeakKeyDictionary()


def compiled_parameters(model, exact_jacobian=False):
    """The parameter array p of the compiled kernels for ``model``; ValueError (one
    line, naming what is not covered) when the model declares something they lack."""
    try:
        memo = _PACKED.setdefault(model, {})
    except TypeError:                   # not weak-referenceable: no memo
        memo = {}
    key = bool(exact_jacobian)
    if key not in memo:
        try:
            memo[key] = _pack(model, key)
        except ValueError as exc:
            memo[key] = exc
    if isinstance(memo[key], ValueError):
        raise ValueError(str(memo[key]))
    return memo[key]


def _couplings(terms, N):
    """(c, H_bb) of the terms that see the base angle (Term.base_coupling), summed."""
    coupling, hbb = np.zeros(N), 0.0
    for term in terms:
        cpl = term.base_coupling()
        if cpl is not None:
            coupling += cpl[0]
            hbb += cpl[1]
    return coupling, hbb


def _pack(model, exact_jacobian):
    N = model.N
    swimmer = type(model) is SwimmerModel
    if not swimmer:
        for name in ("rhs", "newton_operator", "hessian_structure", "base"):
            if getattr(type(model), name, None) is not getattr(Model, name):
                raise ValueError(f"method {METHOD!r} computes Model.{name} itself; "
                                 f"{type(model).__name__} overrides it; {_HINT}")
    terms = []
    for term in model.terms:
        if term.is_zero:
            continue
        entry = COMPILED_TERMS.get(type(term))
        if entry is None:
            raise ValueError(f"method {METHOD!r} has no compiled kernel for the term "
                             f"{type(term).__name__}; {_HINT}")
        code, pack = entry
        terms.append((code, tuple(float(v) for v in pack(term))))
    drag = model.drag
    head = np.zeros(P_HEAD)
    head[[P_N, P_ZP, P_ZPAR, P_EXACT]] = (N, drag.zeta_perp, drag.zeta_par,
                                          1.0 if exact_jacobian else 0.0)
    coupling = np.zeros(N)
    if swimmer:
        # free base: theta_b = phi (integrated, or slaved through c and H_bb)
        coupling, head[P_HBB] = _couplings(model.terms, N)
        head[P_FREE] = FREE_ANGLE if model.free_angle else SLAVED_ANGLE
        head[P_HDRAG:P_HDRAG + 4] = model.head.drag
        if not model.free_angle and head[P_HBB] == 0.0:
            raise ValueError(f"a swimmer without a head needs a term that couples to the "
                             f"base angle; {_HINT}")
    elif isinstance(model.angle, Hinged):
        coupling, hbb = _couplings(model.terms, N)
        if hbb == 0.0:
            raise ValueError(f"a hinged base needs a term that couples to the base angle; "
                             f"{_HINT}")
        head[P_HINGED], head[P_HBB] = 1.0, hbb
        theta = np.sin(np.arange(N) + 1.0)        # the slaved angle is linear in theta
        if not np.isclose(-coupling @ theta / hbb, model.base_tangent(0.0, theta),
                          rtol=1e-10, atol=1e-13):
            raise ValueError(f"the hinged base angle is not -c.theta / H_bb; {_HINT}")
    elif model.angle.slaved:
        raise ValueError(f"method {METHOD!r} covers prescribed and hinged base angles, got "
                         f"{type(model.angle).__name__}; {_HINT}")
    else:
        head[[P_A0, P_A1, P_B1]] = _harmonic(model.angle.prescribed(), "base angle")
    tr = model.translation
    if swimmer:
        pass                                    # r_0 is integrated
    elif tr.moving:
        motion = getattr(tr, "motion", tr)
        a0, a1, b1 = _harmonic(motion, "base motion", vector=True)
        head[P_U0:P_U0 + 6] = np.concatenate([a0, a1, b1])
    elif any(np.any(np.asarray(tr.velocity(t), float)) for t in _CHECK_T):
        raise ValueError(f"the base of {type(tr).__name__} moves but does not say so "
                         f"(moving = False); {_HINT}")
    H = model.constant_hessian_structure
    low = [(np.asarray(u, float), float(s)) for u, s in H.low if s != 0.0]
    head[P_NLOW], head[P_NTERMS] = len(low), len(terms)
    table = [v for code, q in terms for v in (code, len(q)) + q]
    parts = [head, H.diag, H.off, coupling, np.asarray(model.h, float),
             [s for _, s in low]] + [u for u, _ in low]
    return np.concatenate(parts + [np.array(table, dtype=float)]).astype(float)


def chain_parameters(model, exact_jacobian=False):
    """:func:`compiled_parameters` of a model with a held base (the chain kernels
    ``chain_*``; the batch groups by them); ValueError for the free swimmer, whose
    kernels are :func:`swim_kernels`."""
    p = compiled_parameters(model, exact_jacobian)
    if p[P_FREE] != HELD:
        raise ValueError("the free swimmer is not batched: the chain kernels hold the base, "
                         "its own (swim_kernels) run one problem per call")
    return p


# --------------------------------------------------------------------------
# ChainBDF: the same loop interpreted, on the model's Python interface
# --------------------------------------------------------------------------
class _ModelProblem:
    """The 'parameters' of the interpreted loop: the model and the Jacobian choice."""

    __slots__ = ("model", "exact")

    def __init__(self, model, exact):
        self.model, self.exact = model, bool(exact)


def _model_rhs(t, y, p):
    return p.model.rhs(t, y)


def _model_factor(t, y, c, p):
    try:
        return p.model.newton_operator(t, y, c, p.exact), 0
    except np.linalg.LinAlgError:
        return None, 1


def _model_solve(fac, b, p):
    return fac.solve(b)


model_start, model_advance = _ndf.interpreted(_model_rhs, _model_factor, _model_solve)


# --------------------------------------------------------------------------
# the solvers
# --------------------------------------------------------------------------
class _State:
    """The integrator state arrays of one run."""

    def __init__(self, start, p, t0, y0, t_bound, rtol, atol, max_step=np.inf, first_step=0.0,
                 refresh=True):
        y0 = np.ascontiguousarray(y0, dtype=float)
        if not t_bound > t0:
            raise ValueError(f"t_bound must exceed t0, got {t0!r}, {t_bound!r}")
        self.p = p
        self.st = np.zeros(_ndf.ST_SIZE)
        self.cnt = np.zeros(_ndf.CNT_SIZE, dtype=np.int64)
        self.D = np.zeros((_ndf.MAX_ORDER + 3, y0.size))
        self.yj = np.zeros(y0.size)
        start(p, float(t0), y0, float(t_bound), float(rtol), float(atol), float(max_step),
              float(first_step), self.st, self.cnt, self.D, self.yj)
        self.st[_ndf.ST_REFRESH] = 1.0 if refresh else 0.0

    @property
    def status(self):
        return int(self.cnt[_ndf.CNT_STATUS])

    @property
    def message(self):
        return _ndf.MESSAGES[self.status]


_NO_TIMES = np.zeros(0)
_NO_STATES = np.zeros((0, 1))


def _problem(model, exact_jacobian, compiled):
    if compiled:
        p = compiled_parameters(model, exact_jacobian)
        if p[P_FREE] != HELD:
            return (*swim_kernels()[3:], p)
        return chain_start, chain_advance, p
    return model_start, model_advance, _ModelProblem(model, exact_jacobian)


def integrate(model, t_span, y0, t_eval=None, rtol=1e-6, atol=1e-8, max_steps=10_000_000,
              exact_jacobian=False, first_step=0.0, compiled=True):
    """States of model at t_eval (default: t_span[1]) in one call of the loop (compiled,
    or interpreted on the model's own interface: ``compiled=False``).

    Returns a dict with t, y (n, m), success, status, message, nfev, njev, nlu, steps,
    rejected (a solve_ivp-like record)."""
    t0, t1 = (float(v) for v in t_span)
    start, advance, p = _problem(model, exact_jacobian, compiled)
    st = _State(start, p, t0, y0, t1, rtol, atol, first_step=first_step)
    times = np.array([t1] if t_eval is None else t_eval, dtype=float).ravel()
    if times.size and (times.min() < t0 or times.max() > t1 or np.any(np.diff(times) < 0)):
        raise ValueError("t_eval must be sorted and within t_span")
    y_eval = np.full((times.size, st.D.shape[1]), np.nan)
    k0 = int(np.searchsorted(times, t0, side="right"))
    y_eval[:k0] = np.asarray(y0, float)
    st.cnt[_ndf.CNT_KEVAL] = k0
    hist = np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros((0, 1, 1))
    if st.status == _ndf.RUNNING:
        advance(st.p, st.st, st.cnt, st.D, st.yj, t1, int(max_steps), times, y_eval, *hist)
    c = st.cnt
    return dict(t=times, y=y_eval.T, success=st.status == _ndf.FINISHED, status=st.status,
                message=st.message, nfev=int(c[_ndf.CNT_NFEV]), njev=int(c[_ndf.CNT_NJEV]),
                nlu=int(c[_ndf.CNT_NLU]), steps=int(c[_ndf.CNT_STEPS]),
                rejected=int(c[_ndf.CNT_REJECT]))


class HistoryDense:
    """Dense output over the steps of one call: y(t) for t in [t_old, t], (n,) for a
    scalar t, (n, m) for m times (scipy's DenseOutput interface)."""

    def __init__(self, t_old, hist_t, hist_h, hist_order, hist_D):
        self.t_old, self.t = t_old, hist_t[-1]
        self.t_min, self.t_max = t_old, hist_t[-1]
        self.hist = hist_t, hist_h, hist_order, hist_D

    def __call__(self, t):
        t = np.asarray(t)
        if t.ndim > 1:
            raise ValueError("`t` must be a float or a 1-D array.")
        out = _ndf.history_eval(self.t_min, *self.hist, np.atleast_1d(t).ravel())
        return out[0] if t.ndim == 0 else out.T


class _ConstantDense:
    """y(t) = y over a step of zero length (scipy's ConstantDenseOutput)."""

    def __init__(self, t_old, t, y):
        self.t_old, self.t, self.t_min, self.t_max = t_old, t, min(t, t_old), max(t, t_old)
        self.value = np.array(y, float)

    def __call__(self, t):
        t = np.asarray(t)
        if t.ndim > 1:
            raise ValueError("`t` must be a float or a 1-D array.")
        return self.value.copy() if t.ndim == 0 else np.repeat(self.value[:, None], t.size, 1)


class _LoopBDF:
    """scipy's OdeSolver protocol over the loop of :mod:`._ndf`. One ``step()`` is one
    call of the loop: up to ``chunk_steps`` integrator steps (default: about
    HISTORY_FLOATS / (6 N), at most 512); ``steps_taken`` is the number of the last call,
    ``dense_output()`` covers them all; ``max_steps`` fails the run after that many steps
    in all."""

    compiled = True

    def __init__(self, fun, t0, y0, t_bound, model=None, rtol=1e-3, atol=1e-6,
                 exact_jacobian=False, chunk_steps=None, max_step=np.inf, first_step=None,
                 vectorized=False, jac=None, **extraneous):
        if not callable(fun):               # Solver(model, t0, y0, t_bound, ...)
            model, fun = fun, getattr(fun, "rhs", None)
        if model is None:
            raise ValueError(f"{type(self).__name__} needs model= (the bundle model)")
        if extraneous:
            raise TypeError(f"unexpected options {sorted(extraneous)}")
        y = np.asarray(y0)
        if np.iscomplexobj(y):
            raise ValueError("`y0` is complex, but the chosen solver does not support "
                             "integration in a complex domain.")
        y = y.astype(float)
        if y.ndim != 1:
            raise ValueError("`y0` must be 1-dimensional.")
        if not np.isfinite(y).all():
            raise ValueError("All components of the initial state `y0` must be finite.")
        if not t_bound > t0:
            raise ValueError(f"t_bound must exceed t0, got {t0!r}, {t_bound!r}")
        # the OdeSolver attributes solve_ivp reads
        self.fun, self.t_old, self.t, self.y, self.t_bound = fun, None, t0, y, t_bound
        self.vectorized, self.direction, self.n = vectorized, 1.0, y.size
        self.status = "running"
        self.nfev = self.njev = self.nlu = 0
        start, self._advance, p = _problem(model, exact_jacobian, self.compiled)
        self._st = _State(start, p, t0, self.y, t_bound, rtol, atol, max_step,
                          0.0 if first_step is None else first_step)
        n = self.n
        if chunk_steps is None:
            chunk_steps = int(max(16, min(512, HISTORY_FLOATS // (6 * n))))
        self.chunk_steps = int(chunk_steps)
        self.steps_taken = 0
        #: fail after this many steps (simulate sets its own max_steps here)
        self.max_steps = 2**62
        self._dense = None
        self._sync()
        if self._st.status not in (_ndf.RUNNING, _ndf.FINISHED):
            self.status = "failed"

    @property
    def step_size(self):
        return None if self.t_old is None else abs(self.t - self.t_old)

    def step(self):
        """One call of the loop; the message on failure, else None (OdeSolver.step)."""
        if self.status != "running":
            raise RuntimeError("Attempt to step on a failed or finished solver.")
        if self.n == 0 or self.t == self.t_bound:
            self.t_old, self.t, self.status = self.t, self.t_bound, "finished"
            return None
        t = self.t
        success, message = self._step_impl()
        if not success:
            self.status = "failed"
        else:
            self.t_old = t
            if self.t >= self.t_bound:
                self.status = "finished"
        return message

    def dense_output(self):
        """The interpolant over the steps of the last ``step()`` (OdeSolver.dense_output)."""
        if self.t_old is None:
            raise RuntimeError("Dense output is available after a successful step was made.")
        if self.n == 0 or self.t == self.t_old:
            return _ConstantDense(self.t_old, self.t, self.y)
        return self._dense_output_impl()

    def _sync(self):
        c = self._st.cnt
        self.nfev = int(c[_ndf.CNT_NFEV])
        self.njev = int(c[_ndf.CNT_NJEV])
        self.nlu = int(c[_ndf.CNT_NLU])

    @property
    def n_steps(self):
        return int(self._st.cnt[_ndf.CNT_STEPS])

    def _step_impl(self):
        st = self._st
        k = self.chunk_steps
        hist_t = np.empty(k)
        hist_h = np.empty(k)
        hist_order = np.empty(k, dtype=np.int64)
        hist_D = np.empty((k, _ndf.MAX_ORDER + 1, self.n))
        t_old = self.t
        before = self.n_steps
        m = self._advance(st.p, st.st, st.cnt, st.D, st.yj, self.t_bound, int(self.max_steps),
                          _NO_TIMES, _NO_STATES, hist_t, hist_h, hist_order, hist_D)
        self.steps_taken = self.n_steps - before
        self._sync()
        self.t = float(st.st[_ndf.ST_T])
        self.y = st.D[0].copy()
        # copies: a kept dense output must not pin the whole buffer
        self._dense = HistoryDense(t_old, hist_t[:m].copy(), hist_h[:m].copy(),
                                   hist_order[:m].copy(), hist_D[:m].copy()) if m else None
        if st.status == _ndf.MAX_STEPS:
            return False, f"took more than {self.max_steps} steps (stalled at t = {self.t:.6g})"
        if st.status not in (_ndf.RUNNING, _ndf.FINISHED):
            return False, st.message
        return True, None

    def _dense_output_impl(self):
        if self._dense is None:
            raise RuntimeError("dense output is available after a successful step")
        return self._dense


class CompiledBDF(_LoopBDF):
    """The variable-order BDF with its whole stepping loop and the bundle's kernels
    compiled (:func:`compiled_parameters` tells which models it covers):
    ``CompiledBDF(model, t0, y0, t_bound, rtol=..., atol=...)``; for ``solve_ivp``,
    ``solve_ivp(model.rhs, span, y0, method=solvers.CompiledBDF, model=model)``."""

    compiled = True


class ChainBDF(_LoopBDF):
    """The same BDF, step for step, run by the Python interpreter on the model's own
    ``rhs`` and O(N) ``newton_operator`` (:class:`.newton.BandedNewton`): any model,
    including terms without compiled kernels. nlu counts factorisations, njev Jacobian
    updates; ``exact_jacobian=True`` uses the exact Jacobian in the Newton matrix."""

    compiled = False
