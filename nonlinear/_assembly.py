"""The model assembly: the right-hand side and the Newton operator, written once.

Every model -- any terms, a prescribed, hinged or free base -- is the equation of
motion of virtual work,

    R(q) q' = -grad U(q) + Q(t)          (R the resistance, U the terms' energy),

over the coordinates q = (theta (N), [r_0 (2), phi]) of a held (prescribed angle and
joint, or hinged) or free base (:mod:`.terms.base`, :class:`.terms.head.FreeBase`).
This module states it once, as plain functions over the packed model ``p``
(:mod:`._layout`), in three layers:

* **kernels** (``cache=True`` numba, arrays in, arrays out): every O(N) loop --
  the base state, the rates (the drag's chain elimination with the base's 0, 2 or 3
  bordered unknowns), the Newton factorisation and solve, the dense Jacobian's columns;
* **model kernels** (:data:`MODEL`: :func:`model_rhs`, :func:`model_linearised`,
  :func:`model_base`), compiled per program: the sums over the model's terms
  (:data:`TERM_TABLE`: gradient, state-dependent diagonal and low-rank Hessian, base
  force) through a chain of small dispatch functions, one per term class of the program
  (the model's own, :func:`program`), built from the term classes' declarations, and the
  kernels above;
* **glue** (:func:`factor`): O(1) work, the model kernels then newton_factor.

A program is, for the BDF loop (:mod:`._ndf`), the problem value m = the addresses of its
model_rhs, of the factor and newton_solve of its features and of its model_linearised and
model_base (:meth:`Program.pointers`). CompiledBDF runs the one compiled loop of every
program (:func:`._ndf.pointer_loop`), which calls them through m; ChainBDF runs the very
same loop and glue, uncompiled (:func:`._ndf.interpreted`), over a tuple of the same
compiled functions: both take the same steps.
(The granularity is measured: a call passing arrays costs a reference count per array,
and numba compiles each callee again into every caller, so small helpers are inlined and
the few functions Python calls are kernels of their own.)

**The Newton operator.** With J ~ -R^{-1} H (modified Newton; H the Hessian the terms
declare), x = (I - c J)^{-1} b = b + c z, (R + c H) z = -H b:

* inner operator A = R_theta + c H_tridiag: the chain's own tip-to-base elimination
  (:func:`.terms.drag.chain_newton_factor`) or, when it refuses (a pivot that is not
  positive) and for the exact Jacobian (``p[P_EXACT]``), the band LU of the KKT form
  with the geometry columns (:func:`.terms.drag.kkt_band_matrix`,
  :func:`.terms.drag.kkt_geometry_columns`, the explicit theta-dependence of R at the
  current motion);
* the low-rank part of H (constant: packed; state-dependent: the terms' kernels) by
  Woodbury: W = A^{-1} U, capacitance (1/(c sigma) + U^T W)^{-1};
* the base's unknowns (a free base: u_0 (2) and, with a head, phidot) bordered around
  it: [A E; E^T M] with E the chain's generalised force at a unit base velocity
  (-Q_j, :func:`.terms.drag.base_velocity_loads`; -I in the first constraint's rows of
  the KKT form) and c H_theta,phi (the summed base couplings), M the head's block
  (:func:`.terms.head.head_block`) plus the chain's A_uu, c H_bb and the head's
  geometry (exact); solved by the k x k Schur complement S = M - E^T A^{-1} E.

With c = 0 and the exact Jacobian the same operator gives J's columns
(:func:`dense_jacobian`: the dense Jacobian of the scipy methods, O(N^2)).

**Internal dissipation and internal states** (:mod:`.terms._core`). A sliding friction
xi_i (the dissipation (1/2) sum_i xi_i h_i (dDelta_i/dt)^2, Delta_i = Delta0 + theta_i -
theta_b) adds f_i = xi_i h_i to the diagonal of R and, Delta0/a being then a coordinate
(:mod:`._layout`), borders one more unknown, its rate: row f + c H_theta,Delta0, corner
sum f + c H_DD (with a head, -sum f + c H_Db against phidot). A term's internal states
n_k (state k of segment i = k mod N) with rates n_k' = r_k(theta, n, w_i), w_i =
dDelta_i/dt, and a sliding force F_i(n) (in the gradient, h_i F_i on theta_i and summed
on Delta0, friction included) linearise to n_k' = D_k n_k + Phi_k w_i and the force
h_i K_k n_k, the three blocks the term declares. In (I - c J) x = b the states are
eliminated segment by segment: x_k = (b_k + c Phi_k w_i) / (1 - c D_k), with w the
mechanics' response, which sees the friction f_i + c h_i sum_k K_k Phi_k / (1 - c D_k)
and the force h_i sum_k K_k b_k / (1 - c D_k) on its right-hand side: the same banded
operator, no new fill (the states' coupling to the mechanics is exact in it, but for
the geometry of R, as for the angles).

**What compiles** (the first run after install compiles every kernel it reaches,
``validation/bench_compile.py``). numba links a callee's whole module into each caller and
optimises and emits it there again, so a deep tree of kernels costs its leaves once per
ancestor, and an inlined function (``inline="always"``) is compiled again at every call
site. Hence three levels, each compiled once and cached on disk:

* **one for every program**: the BDF loop (:func:`._ndf.pointer_loop`), the batch's group
  loop and the observables' block rows. They call a program's functions through their
  addresses (the problem value m, :meth:`Program.pointers`; numba first-class functions
  called with numba's own calling convention, :func:`._jit.function_at`, so exceptions
  propagate), not linked in: a second program compiles none of them again. (A dispatcher
  passed as an argument would specialise the caller to it and make it uncacheable.)
* **one per feature set**: the assembly's kernels, :func:`factor` (which calls the model
  kernels and newton_factor through m, so it does not re-optimise newton_factor) and
  newton_solve. :class:`Features` prune the branches of a free base, sliding friction and
  internal states on compile-time constants; there are two sets, none (the held scenes: a
  user's first run compiles no free-base code) and all (every other model: its runtime
  tests keep each one exact), since the assembly of a feature set costs most of a compile.
* **one per program** (its term classes): the model kernels :data:`MODEL` with the term
  table's dispatch chains inlined, and the term kernels of classes no earlier program had.

Measured (``python validation/bench_compile.py --cases run swimmer run+probe run+swimmer``,
CPU s, empty cache, load 7-11; the tree before this design, 0e05e09, by the same script
with its package first on PYTHONPATH): the first ``counterbend run`` 47.6 (was 46.1), the
motor swimmer 64.1 (70.8); a second program after ``counterbend run``: the probe (other
term classes) 11.7 (24.6), the motor swimmer (every feature) 43.4 (63.0). A first run is
not smaller: it compiles each function once either way, and what bounds it now is numba's
cost per compiled function (~0.3 s each for ~150, half of it LLVM), not linking. Going
below would take fewer, larger kernels (inlining costs more: measured) or an
ahead-of-time built extension (a compiler at install time). Copies are loops (a slice
assignment compiles numba's shape-error formatting).
"""
from __future__ import annotations

import functools

import numpy as np
from numba import types
from numba.extending import is_jitted

from . import _ndf
from ._jit import function_at, jit_address
from ._layout import (ANGLE_FREE, ANGLE_PRESCRIBED, P_A0, P_A1, P_ANGLE, P_B1, P_EXACT,
                      P_FRICTION, P_HBB, P_HDB, P_HDD, P_HEAD, P_I_D0, P_I_PHI, P_I_R0,
                      P_I_S0, P_MOVING, P_N, P_NLOW, P_NSTATE, P_NTERMS, P_OFF_CPL,
                      P_OFF_DCPL, P_OFF_H, P_OFF_HDIAG, P_OFF_HOFF, P_OFF_LOW, P_OFF_RDIAG,
                      P_OFF_TABLE, P_R0, P_RDYN, P_U0, P_ZP, P_ZPAR, T_BASE_FORCE,
                      T_FRICTION, T_LOW_RANK, T_STATES, T_STIFFNESS)
from .terms import registered_kernels
from .terms.drag import (KKT_BAND, base_velocity_loads, chain_newton_factor,
                         chain_newton_solve, chain_rate, kkt_band_matrix, kkt_geometry_columns)
from .terms.head import free_base_rate, head_block, head_geometry

__all__ = ["FACTORS", "KERNELS", "MODEL", "M_BASE", "M_FACTOR", "M_LINEARISED", "M_RHS",
           "M_SOLVE", "Program", "TERM_TABLE", "dense_jacobian", "factor", "jacobian",
           "model_base", "model_linearised", "model_rhs", "newton_factor", "newton_response",
           "newton_solve", "program", "rates"]

KL = KKT_BAND


# =========================================================================================
# kernels (compiled once per process and feature set as the family "assembly", :func:`_kernels`)
# =========================================================================================
def _lengths(p):
    """h (N,)."""
    o = int(p[P_OFF_H])
    return p[o:o + int(p[P_N])]


def _hdiag0(p):
    """The constant Hessian's diagonal (N,)."""
    o = int(p[P_OFF_HDIAG])
    return p[o:o + int(p[P_N])]


def _hoff(p):
    """The constant Hessian's off-diagonal (N-1,)."""
    o = int(p[P_OFF_HOFF])
    return p[o:o + int(p[P_N]) - 1]


def _coupling(p):
    """c = sum of the terms' base couplings (N,)."""
    o = int(p[P_OFF_CPL])
    return p[o:o + int(p[P_N])]


def _rdiag(p):
    """The resistance's extra diagonal (N,): zeros without sliding friction."""
    o = int(p[P_OFF_RDIAG])
    return p[o:o + int(p[P_N])]


def _low_vector(p, ulow, k):
    """u_k of the low-rank Hessian: the constant ones (p), then the state-dependent."""
    nlow = int(p[P_NLOW])
    if k < nlow:
        n = int(p[P_N])
        o = int(p[P_OFF_LOW]) + nlow + k * n
        return p[o:o + n]
    return ulow[k - nlow]


def _low_sigma(p, slow, k):
    nlow = int(p[P_NLOW])
    if k < nlow:
        return p[int(p[P_OFF_LOW]) + k]
    return slow[k - nlow]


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


def _put(dst, src):
    """dst[:] = src[:dst.shape[0]] by a loop (a slice assignment would compile numba's
    shape-error message formatting, seconds of compile for a copy)."""
    for i in range(dst.shape[0]):
        dst[i] = src[i]


def _put2(dst, src):
    """dst[:, :] = src of two 2-D arrays of one shape, by loops (as :func:`_put`)."""
    for i in range(dst.shape[0]):
        for j in range(dst.shape[1]):
            dst[i, j] = src[i, j]


def _dot(a, b):
    """a.b by a loop (no BLAS call in the compiled loop)."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


def _dcoupling(p):
    """d2U/dtheta_i dDelta0 (N,): the basal sliding coordinate's coupling."""
    o = int(p[P_OFF_DCPL])
    return p[o:o + int(p[P_N])]


def base_state(t, y, fb, p):
    """b (:data:`.terms.BASE_SIZE`: theta_b, x_0, y_0, u_0, Delta0/a, its index, theta_b')
    at (t, y): theta_b prescribed a0 + a1 cos t + b1 sin t (and its rate), slaved
    -(c . theta + fb)/H_bb (``fb`` the terms' base force; hinged, or a free base without
    head), or a free head's phi (state); r_0 and u_0 prescribed (harmonics) or, free,
    r_0 from the state (u_0 is then an unknown: 0 here); Delta0/a from the state when it
    is a coordinate (sliding friction)."""
    b = np.zeros(8)
    mode = p[P_ANGLE]
    if mode == ANGLE_PRESCRIBED:
        b[0] = p[P_A0] + p[P_A1] * np.cos(t) + p[P_B1] * np.sin(t)
        if p[P_FRICTION] != 0.0:
            b[7] = -p[P_A1] * np.sin(t) + p[P_B1] * np.cos(t)
    elif mode == ANGLE_FREE:
        b[0] = y[int(p[P_I_PHI])]
    else:
        cpl = _coupling(p)
        s = 0.0
        for i in range(cpl.shape[0]):
            s += cpl[i] * y[i]
        b[0] = -(s + fb) / p[P_HBB]
    if p[P_I_R0] >= 0.0:
        i = int(p[P_I_R0])
        b[1] = y[i]
        b[2] = y[i + 1]
    elif p[P_MOVING] != 0.0:
        c = np.cos(t)
        s = np.sin(t)
        for j in range(2):
            b[1 + j] = (p[P_R0 + j] + p[P_U0 + j] * t + p[P_U0 + 2 + j] * s
                        + p[P_U0 + 4 + j] * (1.0 - c))
            b[3 + j] = p[P_U0 + j] + p[P_U0 + 2 + j] * c + p[P_U0 + 4 + j] * s
    b[6] = p[P_I_D0]
    if b[6] >= 0.0:
        b[5] = y[int(b[6])]
    return b


def _border_layout(p):
    """(k, iu, iphi, idd): the bordered unknowns of the Newton operator and of the rates
    with friction: a free base's u_0 (2, from iu) and, with a head, phidot (iphi), the
    basal sliding's rate when it is a coordinate (idd); -1 where absent."""
    k, iu, iphi, idd = 0, -1, -1, -1
    if p[P_I_R0] >= 0.0:
        iu = 0
        k = 2
        if p[P_I_PHI] >= 0.0:
            iphi = 2
            k = 3
    if p[P_I_D0] >= 0.0:
        idd = k
        k += 1
    return k, iu, iphi, idd


def _border(theta, c, b, hgeom, band, e, f, p):
    """E (rows, in A's space, into ``e``) and M (returned) of the bordered unknowns
    (module docstring): u_0 through the chain's generalised force at a unit base velocity
    (the KKT form: -I in the first constraint), phidot through c H_theta,phi (and the
    friction's -f), the basal sliding's rate through f + c H_theta,Delta0; ``f`` the
    friction's resistance diagonal xi_i h_i."""
    k, iu, iphi, idd = _border_layout(p)
    n = theta.shape[0]
    zp = p[P_ZP]
    m = np.zeros((k, k))
    sf = 0.0
    for i in range(n):
        sf += f[i]
    if FREE and iu >= 0:
        mh = head_block(b[0], zp, p[P_HEAD:P_HEAD + 4])
        if band:
            e[iu, 3] = -1.0
            e[iu + 1, 4] = -1.0
            for i in range(2):
                for j in range(2):
                    m[iu + i, iu + j] = mh[i, j]
        else:
            q, force = base_velocity_loads(theta, _lengths(p), zp, p[P_ZPAR])
            for j in range(2):
                for i in range(n):
                    e[iu + j, i] = -q[j, i]
            for i in range(2):
                for j in range(2):
                    m[iu + i, iu + j] = mh[i, j] - force[i, j]
        if iphi >= 0:
            cpl = _coupling(p)
            for i in range(n):
                e[iphi, _theta_index(band, i)] = c * cpl[i] - f[i]
            for i in range(2):
                m[iu + i, iphi] = mh[i, 2]
                m[iphi, iu + i] = mh[2, i]
            m[iphi, iphi] = mh[2, 2] + c * p[P_HBB]
            for i in range(2):
                m[iu + i, iphi] += c * hgeom[i]
            m[iphi, iphi] += c * hgeom[2] + sf
    if FRICTION and idd >= 0:
        dcpl = _dcoupling(p)
        for i in range(n):
            e[idd, _theta_index(band, i)] = f[i] + c * dcpl[i]
        m[idd, idd] = sf + c * p[P_HDD]
        if iphi >= 0:
            m[idd, iphi] = m[iphi, idd] = -sf + c * p[P_HDB]
    return m


def _friction_rates(t, y, b, g, f, p):
    """y' of a model with sliding friction: the resistance R + friction over theta and the
    bordered unknowns (a free base's u_0, phidot; the basal sliding's rate) solved as the
    Newton operator at c = 0 (module docstring), the friction's known part (a prescribed
    theta_b' in dDelta_i/dt = dDelta0/dt + dtheta_i/dt - theta_b') on the right."""
    n = int(p[P_N])
    theta = y[:n]
    h = _lengths(p)
    ric = np.empty((n, 6))
    chain_newton_factor(theta, 0.0, h, p[P_ZP], p[P_ZPAR], _hdiag0(p), _hoff(p), f, ric)
    k, iu, iphi, idd = _border_layout(p)
    e = np.zeros((k, n))
    mb = _border(theta, 0.0, b, np.zeros(3), False, e, f, p)
    r = np.empty(n)
    for i in range(n):
        r[i] = -g[i] + f[i] * b[7]
    if iu < 0 and p[P_MOVING] != 0.0:       # -B u_0 of a prescribed base motion
        q, _ = base_velocity_loads(theta, h, p[P_ZP], p[P_ZPAR])
        for i in range(n):
            r[i] += q[0, i] * b[3] + q[1, i] * b[4]
    rb = np.zeros(k)
    if iphi >= 0:
        for i in range(n):
            rb[iphi] += g[i]                # -dU/dphi = sum_i g_i (internal terms)
    if idd >= 0:
        sf = 0.0
        for i in range(n):
            sf += f[i]
        rb[idd] = -g[int(p[P_I_D0])] + sf * b[7]
    z = chain_newton_solve(ric, r, np.empty(n))
    zb = np.zeros((k, n))
    for j in range(k):
        _put(zb[j], chain_newton_solve(ric, e[j].copy(), np.empty(n)))
    s = np.empty((k, k))
    for i in range(k):
        for j in range(k):
            s[i, j] = mb[i, j] - _dot(e[i], zb[j])
        rb[i] -= _dot(e[i], z)
    d = _inverse(s) @ rb if k > 0 else rb
    for j in range(k):
        for i in range(n):
            z[i] -= zb[j, i] * d[j]
    out = np.zeros(y.shape[0])
    _put(out[:n], z)
    if iu >= 0:
        i = int(p[P_I_R0])
        out[i] = d[iu]
        out[i + 1] = d[iu + 1]
    if iphi >= 0:
        out[int(p[P_I_PHI])] = d[iphi]
    if idd >= 0:
        out[int(p[P_I_D0])] = d[idd]
    return out


def rates(t, y, b, g, f, p):
    """y' from the terms' gradient g at the base b: R q' = -g (-B u_0): the chain
    elimination and sweep (held: from the prescribed u_0); a free base solves its 2 or 3
    bordered unknowns between them (:func:`.terms.head.free_base_rate`), its torque
    balance with dU/dphi = -sum_i g_i (every term of a free base is internal: it depends
    on theta_i - phi only); with sliding friction (``f`` its resistance diagonal)
    :func:`_friction_rates`. (The internal states' rates follow: terms_state_rates.)"""
    if FRICTION and p[P_FRICTION] != 0.0:
        return _friction_rates(t, y, b, g, f, p)
    if FREE and p[P_I_R0] >= 0.0:
        return _free_rates(y, b, g, p)
    n = int(p[P_N])
    h = _lengths(p)
    if y.shape[0] == n:
        return chain_rate(y, g, h, p[P_ZP], p[P_ZPAR], b[3:5])
    out = np.zeros(y.shape[0])
    _put(out[:n], chain_rate(y[:n], g[:n].copy(), h, p[P_ZP], p[P_ZPAR], b[3:5]))
    return out


def _free_rates(y, b, g, p):
    """y' of a free base (:func:`rates`)."""
    n = int(p[P_N])
    h = _lengths(p)
    free = p[P_ANGLE] == ANGLE_FREE
    gt = g[:n].copy()
    g_phi = -np.sum(gt) if free else 0.0
    w, phidot, u0 = free_base_rate(y[:n], gt, b[0], g_phi, h, p[P_ZP], p[P_ZPAR],
                                   p[P_HEAD:P_HEAD + 4], free)
    out = np.zeros(y.shape[0])
    _put(out[:n], w)
    if free:
        out[int(p[P_I_PHI])] = phidot
    i = int(p[P_I_R0])
    out[i] = u0[0]
    out[i + 1] = u0[1]
    return out


def sliding_rates(b, ydot, p):
    """dDelta_i/dt (N,) of the rates ydot: dDelta0/dt + dtheta_i/dt - dtheta_b/dt (the
    basal sliding's rate 0 unless it is a coordinate; theta_b' prescribed or a free
    head's)."""
    n = int(p[P_N])
    d0 = ydot[int(p[P_I_D0])] if p[P_I_D0] >= 0.0 else 0.0
    rb = ydot[int(p[P_I_PHI])] if p[P_I_PHI] >= 0.0 else b[7]
    w = np.empty(n)
    for i in range(n):
        w[i] = d0 + ydot[i] - rb
    return w


def _band_factor(theta, c, h, zp, zpar, hdiag, hoff, rdiag, geom):
    """(ab, piv, info): band LU of the KKT matrix of R + D_r + c H_s
    (:func:`.terms.drag.kkt_band_matrix`) with c times the geometry columns added."""
    n = theta.shape[0]
    band = kkt_band_matrix(theta, c, h, zp, zpar, hdiag, hoff, rdiag)
    for i in range(n):
        for r in range(5):
            band[2 * KL + r - 2, 5 * i + 2] += c * geom[i, r]
    ab = np.ascontiguousarray(band.T)     # columns contiguous (LAPACK's layout)
    piv, info = _ndf.band_factor(ab, KL, KL)
    return ab, piv, info


def _inner_solve(ric, ab, piv, v):
    """A^{-1} v in the operator's own space (N: chain elimination; 5N: KKT band)."""
    if ab.shape[0] == 0:
        return chain_newton_solve(ric, v, np.empty(v.shape[0]))
    _ndf.band_solve(ab, KL, KL, piv, v)
    return v


def _theta_index(band, i):
    return 5 * i + 2 if band else i


# the factors are (work, ric, ab, piv): ric the chain elimination's, ab and piv the band
# LU's, and one float array ``work`` for the rest, laid out by this header (a tuple of
# a dozen arrays costs a reference count per array at every call that passes it on)
W_C, W_M, W_R, W_K, W_RDYN, W_HGEOM = 0, 1, 2, 3, 4, 5          # W_HGEOM: 3 entries
W_OFF_GEOM, W_OFF_W, W_OFF_CAP, W_OFF_HD, W_OFF_ULOW, W_OFF_SLOW, W_OFF_E, W_OFF_Z, \
    W_OFF_SINV, W_OFF_JNN = range(8, 18)
W_HEADER = 18


def _view(work, offset, rows, cols):
    """The (rows, cols) block of ``work`` at ``offset`` (the value of its slot: the slot's
    index, a constant, would make numba compile one specialisation per slot)."""
    o = int(offset)
    return work[o:o + rows * cols].reshape((rows, cols))


def _woodbury_factors(ric, ab, piv, c, ulow, slow, p, w, cap):
    """W = A^{-1} U (rows, in A's space, into ``w``) and the capacitance inverse
    (1/(c sigma) + U^T W)^{-1} (into ``cap``) of the whole low-rank part."""
    n = int(p[P_N])
    band = ab.shape[0] != 0
    r, m = w.shape[0], w.shape[1]
    for k in range(r):
        uk = _low_vector(p, ulow, k)
        v = np.zeros(m)
        for i in range(n):
            v[_theta_index(band, i)] = uk[i]
        w[k] = _inner_solve(ric, ab, piv, v)
    mat = np.zeros((r, r))
    for k in range(r):
        mat[k, k] = 1.0 / (c * _low_sigma(p, slow, k))
        uk = _low_vector(p, ulow, k)
        for j in range(r):
            s = 0.0
            for i in range(n):
                s += uk[i] * w[j, _theta_index(band, i)]
            mat[k, j] += s
    _put2(cap, _inverse(mat))


def _wood_solve(ric, ab, piv, work, ulow, p, v):
    """(A + c U Sigma U^T)^{-1} v (v in A's space, overwritten)."""
    z = _inner_solve(ric, ab, piv, v)
    r = int(work[W_R])
    if r > 0:
        n = int(p[P_N])
        band = ab.shape[0] != 0
        w = _view(work, work[W_OFF_W], r, int(work[W_M]))
        cap = _view(work, work[W_OFF_CAP], r, r)
        uz = np.empty(r)
        for k in range(r):
            uk = _low_vector(p, ulow, k)
            s = 0.0
            for i in range(n):
                s += uk[i] * z[_theta_index(band, i)]
            uz[k] = s
        for k in range(r):
            s = 0.0
            for j in range(r):
                s += cap[k, j] * uz[j]
            for i in range(z.shape[0]):
                z[i] -= s * w[k, i]
    return z


def _state_friction(f, c, js, p):
    """The friction diagonal with the internal states eliminated segment by segment
    (module docstring): f_i + c h_i sum_{k of segment i} K_k Phi_k / (1 - c D_k)."""
    ns = js.shape[1]
    if ns == 0:
        return f
    n = int(p[P_N])
    h = _lengths(p)
    out = f.copy()
    for k in range(ns):
        i = k % n
        out[i] += c * h[i] * js[2, k] * js[1, k] / (1.0 - c * js[0, k])
    return out


def _state_force(bv, work, p):
    """u_i = h_i sum_{k of segment i} K_k b_k / (1 - c D_k): the sliding force of the
    states' part b_k of the right-hand side, carried into the mechanics."""
    n = int(p[P_N])
    u = np.zeros(n)
    if p[P_I_S0] < 0.0:
        return u
    i0 = int(p[P_I_S0])
    ns = int(p[P_NSTATE]) - i0
    o = int(work[W_OFF_JNN])
    c = work[W_C]
    h = _lengths(p)
    for k in range(ns):
        i = k % n
        u[i] += h[i] * work[o + 2 * ns + k] * bv[i0 + k] / (1.0 - c * work[o + k])
    return u


def _response_sliding(z, d, band, p):
    """dDelta_i/dt (N,) of a response (z, d): z_theta_i + dDelta0 - dphi."""
    n = int(p[P_N])
    _, iu, iphi, idd = _border_layout(p)
    s = 0.0
    if idd >= 0:
        s += d[idd]
    if iphi >= 0:
        s -= d[iphi]
    w = np.empty(n)
    for i in range(n):
        w[i] = z[_theta_index(band, i)] + s
    return w


def newton_factor(t, y, c, b, hd, ulow, slow, f, js, ydot, p):
    """(factors of I - c J at (t, y), info): the inner operator, Woodbury, the border
    (module docstring). ``hd`` the Hessian's diagonal, (``ulow``, ``slow``) its
    state-dependent low-rank part, ``f`` the friction's resistance diagonal, ``js`` the
    internal states' blocks (3, n_states: D, Phi, K; module docstring), ``ydot`` the
    rates (exact Jacobian only)."""
    n = int(p[P_N])
    theta = y[:n]
    h, zp, zpar = _lengths(p), p[P_ZP], p[P_ZPAR]
    if STATES:
        f = _state_friction(f, c, js, p)
    hoff = _hoff(p)
    exact = p[P_EXACT] != 0.0
    ric = np.empty((n, 6))
    info = 1
    if not exact:
        info = chain_newton_factor(theta, c, h, zp, zpar, hd, hoff, f, ric)
    hgeom = np.zeros(3)
    ab = np.empty((0, 3 * KL + 1))
    piv = np.empty(0, dtype=np.int64)
    geom = np.zeros((0, 5))
    if info != 0:
        geom = np.zeros((n, 5))
        if exact:
            if FREE and p[P_I_R0] >= 0.0:
                i = int(p[P_I_R0])
                u0 = ydot[i:i + 2].copy()
                if p[P_I_PHI] >= 0.0:
                    hgeom = head_geometry(b[0], ydot[int(p[P_I_PHI])], u0, zp,
                                          p[P_HEAD:P_HEAD + 4])
            else:
                u0 = b[3:5].copy()
            geom = kkt_geometry_columns(theta, ydot[:n].copy(), h, zp, zpar, u0)
        ab, piv, info = _band_factor(theta, c, h, zp, zpar, hd, hoff, f, geom)
    band = ab.shape[0] != 0
    m = 5 * n if band else n
    r = int(p[P_NLOW]) + ulow.shape[0]
    if c == 0.0 or info != 0:       # c = 0: H enters the right-hand side only
        r = 0
    k = _border_layout(p)[0]
    rdyn = ulow.shape[0]
    ns = js.shape[1]
    sizes = (geom.shape[0] * 5, r * m, r * r, n, rdyn * n, rdyn, k * m, k * m, k * k, 3 * ns)
    work = np.zeros(W_HEADER + sum(sizes))
    work[W_C], work[W_M], work[W_R], work[W_K], work[W_RDYN] = c, m, r, k, rdyn
    _put(work[W_HGEOM:W_HGEOM + 3], hgeom)
    pos = W_HEADER
    for slot in range(10):
        work[W_OFF_GEOM + slot] = pos
        pos += sizes[slot]
    _put2(_view(work, work[W_OFF_GEOM], geom.shape[0], 5), geom)
    _put(work[int(work[W_OFF_HD]):int(work[W_OFF_HD]) + n], hd)
    _put2(_view(work, work[W_OFF_ULOW], rdyn, n), ulow)
    _put(work[int(work[W_OFF_SLOW]):int(work[W_OFF_SLOW]) + rdyn], slow)
    o = int(work[W_OFF_JNN])
    for j in range(3):
        for i in range(ns):
            work[o + j * ns + i] = js[j, i]
    if r > 0:
        _woodbury_factors(ric, ab, piv, c, ulow, slow, p, _view(work, work[W_OFF_W], r, m),
                          _view(work, work[W_OFF_CAP], r, r))
    if BORDER and k > 0 and info == 0:
        e = _view(work, work[W_OFF_E], k, m)
        z = _view(work, work[W_OFF_Z], k, m)
        mb = _border(theta, c, b, hgeom, band, e, f, p)
        for j in range(k):
            _put(z[j], _wood_solve(ric, ab, piv, work, ulow, p, e[j].copy()))
        s = np.empty((k, k))
        for i in range(k):
            for j in range(k):
                s[i, j] = mb[i, j] - _dot(e[i], z[j])
        _put2(_view(work, work[W_OFF_SINV], k, k), _inverse(s))
    return (work, ric, ab, piv), info


def _minus_hessian(bv, hd, ulow, slow, p):
    """-H b (theta block; b's first N entries): the tridiagonal part (diagonal ``hd``) and
    the low-rank part."""
    n = hd.shape[0]
    hoff = _hoff(p)
    r = np.empty(n)
    for i in range(n):
        r[i] = -hd[i] * bv[i]
    for i in range(n - 1):
        r[i] -= hoff[i] * bv[i + 1]
        r[i + 1] -= hoff[i] * bv[i]
    for k in range(int(p[P_NLOW]) + ulow.shape[0]):
        uk = _low_vector(p, ulow, k)
        s = 0.0
        for i in range(n):
            s += uk[i] * bv[i]
        s *= _low_sigma(p, slow, k)
        for i in range(n):
            r[i] -= s * uk[i]
    return r


def newton_response(fac, bv, p):
    """(z in A's space, d (k,)) of (R + c H) (z, d) = -H b (+ the geometry part of the
    exact operator): z's theta components and d the bordered unknowns' (u_0, phidot,
    the basal sliding's rate)."""
    work, ric, ab, piv = fac
    n = int(p[P_N])
    band = ab.shape[0] != 0
    k = int(work[W_K])
    rdyn = int(work[W_RDYN])
    o = int(work[W_OFF_HD])
    ulow = _view(work, work[W_OFF_ULOW], rdyn, n)
    o2 = int(work[W_OFF_SLOW])
    r = _minus_hessian(bv, work[o:o + n], ulow, work[o2:o2 + rdyn], p)
    bphi = 0.0
    bd0 = 0.0
    if BORDER and k > 0:
        _, iu, iphi, idd = _border_layout(p)
        if iphi >= 0:
            cpl = _coupling(p)
            bphi = bv[int(p[P_I_PHI])]
            for i in range(n):
                r[i] -= cpl[i] * bphi
        if idd >= 0:
            dcpl = _dcoupling(p)
            bd0 = bv[int(p[P_I_D0])]
            for i in range(n):
                r[i] -= dcpl[i] * bd0
    sus = 0.0
    if STATES and p[P_I_S0] >= 0.0:
        us = _state_force(bv, work, p)
        for i in range(n):
            r[i] -= us[i]
            sus += us[i]
    if band:
        geom = _view(work, work[W_OFF_GEOM], n, 5)
        rc = np.empty(5 * n)
        for i in range(n):
            for q in range(5):
                rc[5 * i + q] = -geom[i, q] * bv[i]
            rc[5 * i + 2] += r[i]
    else:
        rc = r
    z = _wood_solve(ric, ab, piv, work, ulow, p, rc)
    d = z[:0]                          # no bordered unknowns: no allocation
    if BORDER and k > 0:
        _, iu, iphi, idd = _border_layout(p)
        m = int(work[W_M])
        e = _view(work, work[W_OFF_E], k, m)
        zb = _view(work, work[W_OFF_Z], k, m)
        s_inv = _view(work, work[W_OFF_SINV], k, k)
        d = np.zeros(k)
        rb = np.zeros(k)
        if iphi >= 0:
            for i in range(2):
                rb[iu + i] = -work[W_HGEOM + i] * bphi
            rb[iphi] = (-work[W_HGEOM + 2] * bphi
                        - (_dot(_coupling(p), bv[:n]) + p[P_HBB] * bphi))
            if idd >= 0:
                rb[iphi] -= p[P_HDB] * bd0
        if idd >= 0:
            rb[idd] = -(_dot(_dcoupling(p), bv[:n]) + p[P_HDD] * bd0) - sus
            if iphi >= 0:
                rb[idd] -= p[P_HDB] * bphi
        if iphi >= 0:
            rb[iphi] += sus             # phi enters every Delta_i with -1
        for j in range(k):
            rb[j] -= _dot(e[j], z)
        for i in range(k):
            s = 0.0
            for j in range(k):
                s += s_inv[i, j] * rb[j]
            d[i] = s
        for j in range(k):
            for i in range(z.shape[0]):
                z[i] -= zb[j, i] * d[j]
    return z, d


def _scatter(x, z, d, c, band, work, p):
    """x += c (z_theta, the bordered unknowns d at their places in the state)."""
    n = int(p[P_N])
    if band:
        for i in range(n):
            x[i] += c * z[5 * i + 2]
    else:
        for i in range(n):
            x[i] += c * z[i]
    if BORDER and d.shape[0] > 0:
        _, iu, iphi, idd = _border_layout(p)
        if iu >= 0:
            i = int(p[P_I_R0])
            x[i] += c * d[iu]
            x[i + 1] += c * d[iu + 1]
        if iphi >= 0:
            x[int(p[P_I_PHI])] += c * d[iphi]
        if idd >= 0:
            x[int(p[P_I_D0])] += c * d[idd]


def _state_rows(x, bv, z, d, c, band, work, p):
    """The internal states' part of x: (b_k + c Phi_k w_i) / (1 - c D_k), w the response's
    sliding rates (module docstring)."""
    if not STATES or p[P_I_S0] < 0.0:
        return
    n = int(p[P_N])
    i0 = int(p[P_I_S0])
    ns = int(p[P_NSTATE]) - i0
    o = int(work[W_OFF_JNN])
    w = _response_sliding(z, d, band, p)
    for k in range(ns):
        x[i0 + k] = (bv[i0 + k] + c * work[o + ns + k] * w[k % n]) / (1.0 - c * work[o + k])


def newton_solve(fac, bv, p):
    """x = (I - c J)^{-1} b = b + c (z_theta, [du_0, dphidot], [dDelta0']) (r_0' = u_0),
    the internal states from the mechanics' response (module docstring)."""
    z, d = newton_response(fac, bv, p)
    work = fac[0]
    c = work[W_C]
    band = fac[2].shape[0] != 0
    x = bv.copy()
    _scatter(x, z, d, c, band, work, p)
    _state_rows(x, bv, z, d, c, band, work, p)
    return x


def dense_jacobian(fac, p):
    """The dense J (factors of the exact operator at c = 0): column j is the response to
    the unit perturbation e_j, O(N) each (r_0 enters no equation: its columns are 0);
    the internal states' rows D_k e_k + Phi_k w_i (c = 0 in :func:`_state_rows`)."""
    ns = int(p[P_NSTATE])
    band = fac[2].shape[0] != 0
    work = fac[0]
    jac = np.zeros((ns, ns))
    e = np.zeros(ns)
    col = np.zeros(ns)
    for j in range(ns):
        e[:] = 0.0
        e[j] = 1.0
        z, d = newton_response(fac, e, p)
        col[:] = 0.0
        _scatter(col, z, d, 1.0, band, work, p)
        if STATES and p[P_I_S0] >= 0.0:        # J_nn e + Phi w: the limit c -> 0 of (x - b)/c
            i0 = int(p[P_I_S0])
            o = int(work[W_OFF_JNN])
            nn = ns - i0
            w = _response_sliding(z, d, band, p)
            for k in range(nn):
                col[i0 + k] = work[o + k] * e[i0 + k] + work[o + nn + k] * w[k % int(p[P_N])]
        for i in range(ns):
            jac[i, j] = col[i]
    return jac


_KERNEL_FUNCTIONS = (newton_factor, newton_solve, dense_jacobian, _inverse, _band_factor,
                     _woodbury_factors, _border, _friction_rates)
#: the helpers: compiled once each, not inlined (numba compiles an inlined function again
#: at every call site: measured, inlining even the accessors of a few lines costs more
#: compile than a kernel each; LLVM still inlines them where it pays)
_HELPERS = (_lengths, _hdiag0, _hoff, _coupling, _rdiag, _dcoupling, _low_vector, _low_sigma,
            _dot, _theta_index, _border_layout, _view, _put, _put2, _inner_solve, _wood_solve,
            _minus_hessian, newton_response, base_state, rates, _free_rates, sliding_rates,
            _scatter, _state_friction, _state_force, _response_sliding, _state_rows)


#: the model features compiled in (:class:`Features`); the module's own functions, run by
#: Python, see them all
FREE = FRICTION = STATES = BORDER = True


class Features(tuple):
    """(free, friction, states): what a program compiles beyond a held base without sliding
    friction or internal states -- a free base's bordered unknowns, the sliding friction's
    coordinate and the internal states' elimination. The assembly's branches for a feature
    a program lacks are pruned by numba before typing (``if FRICTION:`` on a constant), so
    its kernels are never compiled into it; the runtime test beside each one keeps every
    program exact for any model it runs."""

    def __new__(cls, free=True, friction=True, states=True):
        return super().__new__(cls, (bool(free), bool(friction), bool(states)))

    def scope(self) -> dict:
        free, friction, states = self
        return dict(FREE=free, FRICTION=friction, STATES=states, BORDER=free or friction)

    @property
    def tag(self) -> str:
        return "".join(c for c, on in zip("fds", self) if on)


ALL_FEATURES = Features()


@functools.cache
def _factor(features=ALL_FEATURES):
    """:func:`factor` compiled for ``features`` (once per process, cached on disk): every
    program of the features calls it through its address."""
    scope = dict(globals(), **features.scope())
    scope.update(_kernels(features))
    return _ndf.compile_family(f"assemblyfactor{features.tag}", (factor,), scope)["factor"]


@functools.cache
def _kernels(features=ALL_FEATURES):
    """The kernels above compiled for ``features`` (once per process; cached on disk under
    names that hash them, the features and everything they call)."""
    scope = dict(globals(), **features.scope())
    tag = features.tag
    out = _ndf.compile_family(f"assemblyhelpers{tag}", _HELPERS, scope)
    out.update(_ndf.compile_family(f"assembly{tag}", _KERNEL_FUNCTIONS, scope))
    return out


#: the kernel names (the scope of the term tables and the glue)
KERNELS = tuple(f.__name__ for f in _KERNEL_FUNCTIONS + _HELPERS)


# =========================================================================================
# the term table: a dispatch chain over the registered term classes
# =========================================================================================
def _vector_link(code, t, y, b, h, q, out):
    """One link of a chain adding into a vector (the gradient, the state-dependent
    diagonal, the friction): the kernel of term class CODE, else NEXT."""
    if code == CODE:
        KERNEL(t, y, b, h, q, out)
    else:
        NEXT(code, t, y, b, h, q, out)


def _low_rank_link(code, t, y, b, h, q, u, s):
    """One link of the low-rank chain (the state-dependent low-rank Hessian)."""
    if code == CODE:
        KERNEL(t, y, b, h, q, u, s)
    else:
        NEXT(code, t, y, b, h, q, u, s)


def _base_force_link(code, t, h, q):
    """One link of the base-force chain (the t-only part of dU/dtheta_b)."""
    if code == CODE:
        return KERNEL(t, h, q)
    return NEXT(code, t, h, q)


def _state_link(code, t, y, b, h, q, w, out):
    """One link of an internal-state chain (their rates, or their Jacobian blocks)."""
    if code == CODE:
        KERNEL(t, y, b, h, q, w, out)
    else:
        NEXT(code, t, y, b, h, q, w, out)


def _end_state(code, t, y, b, h, q, w, out):
    if code >= 0:
        raise ValueError("a term code no term class of this program has")


def _end_vector(code, t, y, b, h, q, out):
    """The end of a chain: a code no registered class (with this kernel) has."""
    if code >= 0:
        raise ValueError("a term code no term class of this program has")


def _end_low_rank(code, t, y, b, h, q, u, s):
    if code >= 0:
        raise ValueError("a term code no term class of this program has")


def _end_force(code, t, h, q):
    if code >= 0:
        raise ValueError("a term code no term class of this program has")
    return 0.0


#: per operation: (link template, chain end, the TermKernels attribute)
_CHAINS = {"GRADIENT_CHAIN": (_vector_link, _end_vector, "gradient"),
           "STIFFNESS_CHAIN": (_vector_link, _end_vector, "stiffness"),
           "LOW_RANK_CHAIN": (_low_rank_link, _end_low_rank, "low_rank"),
           "BASE_FORCE_CHAIN": (_base_force_link, _end_force, "base_force"),
           "FRICTION_CHAIN": (_vector_link, _end_vector, "friction"),
           "STATE_RATES_CHAIN": (_state_link, _end_state, "state_rates"),
           "STATE_JACOBIAN_CHAIN": (_state_link, _end_state, "state_jacobian")}


def terms_gradient(t, y, b, p):
    """sum of the active terms' gradients (the state's length)."""
    out = np.zeros(y.shape[0])
    h = _lengths(p)
    pos = int(p[P_OFF_TABLE])
    for _ in range(int(p[P_NTERMS])):
        m = int(p[pos + 1])
        GRADIENT_CHAIN(int(p[pos]), t, y, b, h, p[pos + 4:pos + 4 + m], out)
        pos += 4 + m
    return out


def terms_stiffness(t, y, b, p):
    """The Hessian's diagonal: the constant one plus the state-dependent terms'."""
    out = _hdiag0(p).copy()
    h = _lengths(p)
    pos = int(p[P_OFF_TABLE])
    for _ in range(int(p[P_NTERMS])):
        m = int(p[pos + 1])
        if int(p[pos + 2]) & T_STIFFNESS:
            STIFFNESS_CHAIN(int(p[pos]), t, y, b, h, p[pos + 4:pos + 4 + m], out)
        pos += 4 + m
    return out


def terms_low_rank(t, y, b, p):
    """(u (r, N), sigma (r,)): the state-dependent low-rank Hessian of the terms."""
    n = int(p[P_N])
    r = int(p[P_RDYN])
    u = np.zeros((r, n))
    s = np.zeros(r)
    h = _lengths(p)
    pos = int(p[P_OFF_TABLE])
    k = 0
    for _ in range(int(p[P_NTERMS])):
        m = int(p[pos + 1])
        if int(p[pos + 2]) & T_LOW_RANK:
            rank = int(p[pos + 3])
            LOW_RANK_CHAIN(int(p[pos]), t, y, b, h, p[pos + 4:pos + 4 + m], u[k:k + rank],
                           s[k:k + rank])
            k += rank
        pos += 4 + m
    return u, s


def terms_base_force(t, p):
    """sum of the terms' base forces (the t-only part of dU/dtheta_b)."""
    fb = 0.0
    h = _lengths(p)
    pos = int(p[P_OFF_TABLE])
    for _ in range(int(p[P_NTERMS])):
        m = int(p[pos + 1])
        if int(p[pos + 2]) & T_BASE_FORCE:
            fb += BASE_FORCE_CHAIN(int(p[pos]), t, h, p[pos + 4:pos + 4 + m])
        pos += 4 + m
    return fb


def terms_friction(t, y, b, p):
    """The friction's resistance diagonal f_i = h_i sum_terms xi_i (the zero diagonal
    without sliding friction)."""
    if not FRICTION or p[P_FRICTION] == 0.0:
        return _rdiag(p)
    n = int(p[P_N])
    xi = np.zeros(n)
    h = _lengths(p)
    pos = int(p[P_OFF_TABLE])
    for _ in range(int(p[P_NTERMS])):
        m = int(p[pos + 1])
        if int(p[pos + 2]) & T_FRICTION:
            FRICTION_CHAIN(int(p[pos]), t, y, b, h, p[pos + 4:pos + 4 + m], xi)
        pos += 4 + m
    for i in range(n):
        xi[i] *= h[i]
    return xi


def terms_state_rates(t, y, b, ydot, p):
    """ydot with the internal states' rates written in (their terms' kernels, from the
    sliding rates of the mechanical solve)."""
    if not STATES or p[P_I_S0] < 0.0:
        return ydot
    w = sliding_rates(b, ydot, p)
    h = _lengths(p)
    pos = int(p[P_OFF_TABLE])
    for _ in range(int(p[P_NTERMS])):
        m = int(p[pos + 1])
        if int(p[pos + 2]) & T_STATES:
            STATE_RATES_CHAIN(int(p[pos]), t, y, b, h, p[pos + 4:pos + 4 + m], w, ydot)
        pos += 4 + m
    return ydot


def terms_state_jacobian(t, y, b, ydot, p):
    """The internal states' blocks (3, n_states): D (d rate / d state), Phi (d rate / d
    w of the state's segment), K (the sliding force's d F / d state) (empty without)."""
    if not STATES or p[P_I_S0] < 0.0:
        return np.zeros((3, 0))
    i0 = int(p[P_I_S0])
    full = np.zeros((3, y.shape[0]))
    w = sliding_rates(b, ydot, p)
    h = _lengths(p)
    pos = int(p[P_OFF_TABLE])
    for _ in range(int(p[P_NTERMS])):
        m = int(p[pos + 1])
        if int(p[pos + 2]) & T_STATES:
            STATE_JACOBIAN_CHAIN(int(p[pos]), t, y, b, h, p[pos + 4:pos + 4 + m], w, full)
        pos += 4 + m
    return full[:, i0:].copy()


#: the term-table functions (compiled per program, inlined into the model kernels below)
TERM_TABLE = ("terms_gradient", "terms_stiffness", "terms_low_rank", "terms_base_force",
              "terms_friction", "terms_state_rates", "terms_state_jacobian")
CODE = NEXT = KERNEL = None          # template globals of the links
GRADIENT_CHAIN = STIFFNESS_CHAIN = LOW_RANK_CHAIN = BASE_FORCE_CHAIN = None
FRICTION_CHAIN = STATE_RATES_CHAIN = STATE_JACOBIAN_CHAIN = None


def model_rhs(t, y, p):
    """y' at (t, y): the base, the terms' gradient (and friction), the rates, the internal
    states' rates."""
    b = BASE(t, y, terms_base_force(t, p), p)
    ydot = rates(t, y, b, terms_gradient(t, y, b, p), terms_friction(t, y, b, p), p)
    return terms_state_rates(t, y, b, ydot, p)


def model_linearised(t, y, ydot, p):
    """What :func:`newton_factor` needs of the terms at (t, y): (b, the Hessian's diagonal,
    its state-dependent low rank u and sigma, the friction, the internal states' blocks),
    ``ydot`` the rates (the internal states' blocks need them; empty when neither they nor
    the exact Jacobian do). (The glue :func:`factor` passes them on to newton_factor,
    which is shared by every program of the features.)"""
    b = BASE(t, y, terms_base_force(t, p), p)
    hd = terms_stiffness(t, y, b, p)
    u, s = terms_low_rank(t, y, b, p)
    return (b, hd, u, s, terms_friction(t, y, b, p), terms_state_jacobian(t, y, b, ydot, p))


def model_base(t, y, p):
    """The base state b (theta_b, x_0, y_0, u_0) at (t, y) (diagnostics)."""
    return BASE(t, y, terms_base_force(t, p), p)


#: the model kernels (compiled per program, called through their addresses: M_RHS ...)
MODEL = ("model_rhs", "model_linearised", "model_base")


# =========================================================================================
# the glue (O(1) work): run compiled by CompiledBDF, interpreted by ChainBDF
# =========================================================================================
#: a program's problem value m (:mod:`._ndf`): the addresses of its rhs (model_rhs), factor
#: (:func:`factor`, one per feature set), solve (newton_solve), then of its model kernels
#: model_linearised and model_base and of newton_factor (run interpreted: the functions
#: themselves)
M_RHS, M_FACTOR, M_SOLVE = _ndf.M_RHS, _ndf.M_FACTOR, _ndf.M_SOLVE
M_LINEARISED, M_BASE, M_NEWTON_FACTOR = 3, 4, 5
_VEC, _MAT = types.float64[::1], types.float64[:, ::1]
#: the Newton factors (work, ric, ab, piv) of :func:`newton_factor`
FACTORS = types.Tuple((_VEC, _MAT, _MAT, types.int64[::1]))
RHS_SIG, FACTOR_SIG, SOLVE_SIG = _ndf.pointer_signatures(FACTORS)
BASE_SIG = RHS_SIG
LINEARISED_SIG = types.Tuple((_VEC, _VEC, _MAT, _VEC, _VEC, _MAT))(types.float64, _VEC, _VEC,
                                                                   _VEC)
NEWTON_FACTOR_SIG = FACTOR_SIG.return_type(types.float64, _VEC, types.float64, _VEC, _VEC,
                                            _MAT, _VEC, _VEC, _MAT, _VEC, _VEC)
RHS_AT, LINEARISED_AT = function_at(RHS_SIG), function_at(LINEARISED_SIG)
NEWTON_FACTOR_AT = function_at(NEWTON_FACTOR_SIG)


def factor(m, t, y, c, p):
    """(factors of I - c J at (t, y), info): the program's model kernels, then the Newton
    operator of the features (newton_factor), each through its address in m (called,
    not linked in: numba would optimise newton_factor's whole code again in here)."""
    if p[P_EXACT] != 0.0 or p[P_I_S0] >= 0.0:
        ydot = RHS_AT(m[M_RHS])(t, y, p)
    else:
        ydot = y[:0]
    b, hd, u, s, f, js = LINEARISED_AT(m[M_LINEARISED])(t, y, ydot, p)
    return NEWTON_FACTOR_AT(m[M_NEWTON_FACTOR])(t, y, c, b, hd, u, s, f, js, ydot, p)


def jacobian(m, t, y, p):
    """The dense exact Jacobian (``p`` packed with the exact flag), O(N^2) (Python)."""
    fac, info = m[M_FACTOR](m, t, y, 0.0, p)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular chain operator (info={info})")
    return dense_jacobian(fac, p)


BASE = None      # base_state, or a Python function for a base Python must evaluate


# =========================================================================================
# programs: the assembly bound to one term table
# =========================================================================================
def _python_base(angle_fn, motion, features):
    """base_state with a prescribed angle and/or base motion evaluated by Python (the
    interpreted executor only: a callable without declared harmonics)."""
    kernel = _kernels(features)["base_state"]

    def base(t, y, fb, p):
        b = kernel(t, y, fb, p)
        if angle_fn is not None:
            b[0] = float(angle_fn(t))
        if motion is not None:
            b[1:3] = motion.position(t)
            b[3:5] = motion.velocity(t)
        return b

    return base


class Program:
    """The assembly for the term classes ``kernel_sets`` (their TermKernels, in code
    order 1, 2, ...): the dispatch chain, the term-table functions and the glue, run
    interpreted (:meth:`interpreted`) or compiled (:meth:`compiled`).

    ``not_compiled``: why the compiled executor cannot run it (a term class whose kernels
    are not numba functions), else None."""

    def __init__(self, name, kernel_sets, features=ALL_FEATURES):
        self.name = name
        self.kernel_sets = tuple(kernel_sets)
        self.features = features
        self.codes = {id(k): i + 1 for i, k in enumerate(self.kernel_sets)}
        bad = [f"{getattr(f, '__qualname__', f)}" for k in self.kernel_sets
               for f in k.functions() if not is_jitted(f)]
        self.not_compiled = (f"the term kernels {', '.join(bad)} are not numba functions"
                             if bad else None)
        self._interp = {}
        self._compiled = None
        self._pointers = None
        self._table = None

    def _scope(self):
        scope = dict(globals(), **self.features.scope())
        scope.update(_kernels(self.features))
        return scope

    def table(self, compiled):
        """The term-table functions {name: function} (compiled, or plain Python calling the
        term kernels: a program with Python kernels)."""
        if compiled and self._table is not None:
            return self._table
        scope = self._scope()
        chains = {}
        for chain, (link, end, attr) in _CHAINS.items():
            # one chain per operation, links for the classes that have the kernel; inlined
            # (a chain of separately compiled links compiles each link with every link
            # below it again: numba links callees into each caller)
            nxt = _ndf.compile_family(f"{self.name}{attr}end", (end,), dict(scope), compiled,
                                      inline=True)[end.__name__]
            for code in range(len(self.kernel_sets), 0, -1):
                kernel = getattr(self.kernel_sets[code - 1], attr)
                if kernel is None:
                    continue
                nxt = _ndf.compile_family(f"{self.name}{attr}{code}", (link,),
                                          dict(scope, CODE=code, NEXT=nxt, KERNEL=kernel),
                                          compiled, inline=True)[link.__name__]
            chains[chain] = nxt
        # the sums inlined into the model kernels (a call per sum costs at small N)
        fam = _ndf.compile_family(f"{self.name}terms", tuple(globals()[f] for f in TERM_TABLE),
                                  dict(scope, **chains), compiled, inline=True)
        scope.update(fam)
        scope["BASE"] = scope["base_state"]
        fam.update(_ndf.compile_family(self.name, tuple(globals()[f] for f in MODEL), scope,
                                       compiled))
        if compiled:
            self._table = fam
        return fam

    def interpreted(self, angle_fn=None, motion=None):
        """{rhs, factor, solve, base_of, jacobian, start, advance, problem, terms_*}: the
        glue run by Python (the model kernels compiled when the term kernels allow), for a
        base whose angle/motion Python evaluates (``angle_fn``, ``motion``) or not;
        ``problem`` the loop's problem value, a tuple of the functions (:mod:`._ndf`)."""
        key = (id(angle_fn), id(motion))
        if key not in self._interp:
            scope = self._scope()
            table = self.table(self.not_compiled is None)
            scope.update(table)
            model = {f: table[f] for f in MODEL}
            if angle_fn is not None or motion is not None:
                # the model kernels as Python, their base Python's (the sums compiled)
                scope["BASE"] = _python_base(angle_fn, motion, self.features)
                model = {f: _ndf.copy_function(globals()[f], scope) for f in MODEL}
                scope.update(model)
            scope.update(RHS_AT=_ndf.python_at, LINEARISED_AT=_ndf.python_at,
                         NEWTON_FACTOR_AT=_ndf.python_at)
            fac = _ndf.copy_function(factor, scope)
            solve = scope["newton_solve"]
            m = (model["model_rhs"], fac, solve, model["model_linearised"], model["model_base"],
                 scope["newton_factor"])
            start, advance = _ndf.interpreted()
            glue = dict(rhs=m[M_RHS], factor=functools.partial(fac, m), solve=solve,
                        base_of=m[M_BASE],
                        jacobian=functools.partial(_ndf.copy_function(jacobian, scope), m),
                        start=functools.partial(start, m),
                        advance=functools.partial(advance, m), problem=m)
            glue.update({name: table[name] for name in TERM_TABLE})
            glue["_keep"] = (angle_fn, motion)
            self._interp[key] = glue
        return self._interp[key]

    def compiled(self):
        """(rhs, factor, solve, start, advance) compiled: the program's model kernels, the
        factor and solve of its features and the one BDF loop of every program
        (:func:`._ndf.pointer_loop`), bound to the program's problem value
        (:meth:`pointers`), all cached on disk; ValueError when the kernels are not
        numba."""
        if self.not_compiled is not None:
            raise ValueError(self.not_compiled)
        if self._compiled is None:
            table = self.table(True)
            fac = _factor(self.features)
            kernels = _kernels(self.features)
            solve = kernels["newton_solve"]
            m = np.array([jit_address(table["model_rhs"], RHS_SIG),
                          jit_address(fac, FACTOR_SIG),
                          jit_address(solve, SOLVE_SIG),
                          jit_address(table["model_linearised"], LINEARISED_SIG),
                          jit_address(table["model_base"], BASE_SIG),
                          jit_address(kernels["newton_factor"], NEWTON_FACTOR_SIG)],
                         dtype=np.int64)
            start, advance = _ndf.pointer_loop(FACTORS)
            self._pointers = m
            self._compiled = (table["model_rhs"], functools.partial(fac, m), solve,
                              functools.partial(start, m), functools.partial(advance, m))
        return self._compiled

    def pointers(self):
        """The program's problem value m: the addresses of its compiled functions (M_RHS,
        M_FACTOR, M_SOLVE, M_LINEARISED, M_BASE), for the loops that take them
        (:func:`._ndf.pointer_loop`, the batch's group loop, the observables' rows)."""
        self.compiled()
        return self._pointers


_PROGRAMS: dict = {}


#: the feature sets compiled: none (a held base without sliding friction or internal
#: states, the default scenes) or all (module docstring, "What compiles": the assembly of a
#: feature set costs most of a first compile, so the other programs share one)
PLAIN = Features(False, False, False)


def program(kernel_sets, features=ALL_FEATURES) -> Program:
    """The program for a model whose active terms have these TermKernels and whose base
    and terms need these :class:`Features`: its term table holds exactly those term
    classes (in the order they were defined: a model with the same classes and features
    shares the program), so a run compiles only the terms it uses; its features are
    :data:`PLAIN` when the model needs none, else all of them. Named by the features and
    the digest of the kernels (a user's term class included)."""
    features = PLAIN if not any(features) else ALL_FEATURES
    order = {id(k): i for i, (k, _) in enumerate(registered_kernels())}
    sets = []
    for k in kernel_sets:
        if k not in sets:
            sets.append(k)
    sets.sort(key=lambda k: order.get(id(k), len(order)))
    key = (tuple(id(k) for k in sets), tuple(features))
    if key not in _PROGRAMS:
        digest = _ndf.source_digest([f for k in sets for f in k.functions()])
        _PROGRAMS[key] = Program(f"bundle{features.tag}{digest}", sets, features)
    return _PROGRAMS[key]
