"""A variable-order BDF (orders 1-5) whose whole stepping loop runs in compiled code.

Problem-agnostic: this module knows nothing of bundles.  It is scipy's ``BDF``
(scipy/integrate/_ivp/bdf.py; Shampine & Reichelt 1997, "The MATLAB ODE Suite",
the NDF/BDF quasi-constant step formulas with the kappa of the NDFs) ported to numba
step for step: the same backward-difference array D, the same error constants,
Newton iteration (at most 4 iterations, convergence-rate test), step rejection,
order selection from the error estimates of orders k - 1, k, k + 1 and dense output
by the interpolating polynomial of the differences. scipy's licence (below) covers the
ported parts.

A problem is a value ``m`` and three functions (module-level, taking arrays, no closures
over run parameters):

    rhs(m, t, y, p) -> ydot (n,)
    factor(m, t, y, c, p) -> (fac, info)  # factorise I - c J(t, y); info != 0: singular
    solve(m, fac, b, p) -> x (n,)         # x = (I - c J)^{-1} b

``p`` is a float64 array of the problem's parameters; ``fac`` any tuple of arrays.
:func:`specialise` compiles the generic loop for three such functions: they become the
globals RHS, FACTOR, SOLVE of a copy of :func:`_bdf_start` / :func:`_bdf_advance`,
named after the problem and a hash of the kernels' source (:func:`source_digest`, which
follows every function they call), cached like every kernel.
:func:`pointer_loop` is that loop for problems given by the *addresses* of their compiled
functions (``m`` an int64 array, :func:`._jit.function_at`): one loop, compiled and cached
once, runs every problem whose factors have the same type, where a loop specialised to a
problem's kernels would compile them into it again for each problem (numba links every
callee into its caller and optimises it there). (Passing the kernels as dispatcher
*arguments* is the textbook numba way, but a dispatcher value is typed by its identity and
lowered as a process address, and numba then refuses to cache the caller: "uses dynamic
globals", i.e. a recompile in every process.)  :func:`interpreted` gives the same loop run
by the Python interpreter over a problem of Python callables (ChainBDF), every O(n) piece
of a step still a compiled kernel: the same algorithm step for step.

The integrator state lives in arrays owned by the caller (``st``, ``cnt``, ``D``,
``yj``), so Python is touched once per call of :func:`_bdf_advance` (its specialisation), which runs until
t_stop, until its history buffer (dense output of every step) is full, or until a
failure; states at requested times (``t_eval``) are filled on the way.
"""
# The BDF formulas, constants and step control are ported from SciPy
# (scipy/integrate/_ivp/bdf.py, SciPy 1.17), distributed under this licence:
#
# Copyright (c) 2001-2002 Enthought, Inc. 2003, SciPy Developers.
# All rights reserved.
#
# Redistribution and use in source and binary forms, with or without
# modification, are permitted provided that the following conditions
# are met:
#
# 1. Redistributions of source code must retain the above copyright
#    notice, this list of conditions and the following disclaimer.
#
# 2. Redistributions in binary form must reproduce the above
#    copyright notice, this list of conditions and the following
#    disclaimer in the documentation and/or other materials provided
#    with the distribution.
#
# 3. Neither the name of the copyright holder nor the names of its
#    contributors may be used to endorse or promote products derived
#    from this software without specific prior written permission.
#
# THIS SOFTWARE IS PROVIDED BY THE COPYRIGHT HOLDERS AND CONTRIBUTORS
# "AS IS" AND ANY EXPRESS OR IMPLIED WARRANTIES, INCLUDING, BUT NOT
# LIMITED TO, THE IMPLIED WARRANTIES OF MERCHANTABILITY AND FITNESS FOR
# A PARTICULAR PURPOSE ARE DISCLAIMED. IN NO EVENT SHALL THE COPYRIGHT
# OWNER OR CONTRIBUTORS BE LIABLE FOR ANY DIRECT, INDIRECT, INCIDENTAL,
# SPECIAL, EXEMPLARY, OR CONSEQUENTIAL DAMAGES (INCLUDING, BUT NOT
# LIMITED TO, PROCUREMENT OF SUBSTITUTE GOODS OR SERVICES; LOSS OF USE,
# DATA, OR PROFITS; OR BUSINESS INTERRUPTION) HOWEVER CAUSED AND ON ANY
# THEORY OF LIABILITY, WHETHER IN CONTRACT, STRICT LIABILITY, OR TORT
# (INCLUDING NEGLIGENCE OR OTHERWISE) ARISING IN ANY WAY OUT OF THE USE
# OF THIS SOFTWARE, EVEN IF ADVISED OF THE POSSIBILITY OF SUCH DAMAGE.
import hashlib
import inspect
import types

import numpy as np
from numba import types as nbtypes

from ._jit import function_at, njit

__all__ = ["CNT_KEVAL", "CNT_NFEV", "CNT_NJEV", "CNT_NLU", "CNT_REJECT", "CNT_SIZE", "CNT_STATUS",
           "CNT_STEPS", "FINISHED", "MAX_ORDER", "MAX_STEPS", "MESSAGES", "RUNNING", "ST_SIZE",
           "ST_CHUNK", "ST_REFRESH", "ST_STATIC", "ST_T", "STOPPED", "band_factor", "fill_frames", "band_solve", "compile_family", "copy_function",
           "dense_eval", "history_eval", "interpreted", "M_FACTOR", "M_RHS", "M_SOLVE",
           "pointer_loop", "pointer_signatures", "python_at", "source_digest", "specialise"]

MAX_ORDER = 5
#: the first step when the automatic choice fails (its probe's derivative not finite)
FALLBACK_FIRST_STEP = 1e-9
NEWTON_MAXITER = 4
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
EPS = np.finfo(float).eps

_KAPPA = np.array([0.0, -0.1850, -1.0 / 9.0, -0.0823, -0.0415, 0.0])
GAMMA = np.concatenate(([0.0], np.cumsum(1.0 / np.arange(1, MAX_ORDER + 1))))
ALPHA = (1.0 - _KAPPA) * GAMMA
ERROR_CONST = _KAPPA * GAMMA + 1.0 / np.arange(1, MAX_ORDER + 2)

# st (float64 state), indices. ST_STATIC > 0: stop (STOPPED) after the first step with
# max |y'| below it (a static state), checked in the loop. ST_CHUNK: the steps are taken in
# chunks of ST_CHUNK steps, each starting with a fresh factorisation (0: one chunk from the
# start, e.g. a single call); a call that returns inside a chunk (at t_stop) leaves the factorisation's c
# (ST_CLU) and the loop's flags (ST_LU_VALID, ST_EVERY_STEP) in st, and the next call
# resumes with the same factorisation: the steps do not depend on where the calls end.
ST_T, ST_H, ST_ORDER, ST_NEQ, ST_TJ, ST_RTOL, ST_ATOL, ST_MAXSTEP, ST_NEWTON_TOL, \
    ST_TBOUND, ST_TOLD, ST_REFRESH, ST_STATIC, ST_CHUNK, ST_CLU, ST_LU_VALID, \
    ST_EVERY_STEP = range(17)
ST_SIZE = 17
# cnt (int64 counters), indices; CNT_CHUNK_POS: steps taken in the current chunk
CNT_NFEV, CNT_NJEV, CNT_NLU, CNT_STEPS, CNT_STATUS, CNT_KEVAL, CNT_REJECT, \
    CNT_CHUNK_POS = range(8)
CNT_SIZE = 8
# status codes
RUNNING, FINISHED, STOPPED, TOO_SMALL_STEP, MAX_STEPS, NOT_FINITE = 0, 1, 2, -1, -2, -3
MESSAGES = {RUNNING: "running", FINISHED: "The solver successfully reached the end of the "
            "integration interval.",
            STOPPED: "a static state: max |y'| below the stop threshold",
            TOO_SMALL_STEP: "Required step size is less than spacing between numbers.",
            MAX_STEPS: "maximum number of steps reached",
            NOT_FINITE: "the right-hand side or the initial state is not finite"}


# --------------------------------------------------------------------------
# banded LU with partial pivoting (LAPACK dgbtf2 / dgbtrs, no transpose), for
# problems whose Newton matrix is banded
# --------------------------------------------------------------------------
@njit(cache=True)
def band_factor(abt, kl, ku):
    """LU with partial pivoting of a band matrix (in place), in LAPACK's band storage
    transposed so that each column is contiguous (as LAPACK's Fortran order):

    ``abt`` has shape (n, 2 kl + ku + 1), element (i, j) at abt[j, kl + ku + i - j],
    entries 0..kl-1 of each row zero on entry (room for the fill-in).  Returns (piv, info),
    info = j + 1 when the pivot of column j is zero (as LAPACK)."""
    n = abt.shape[0]
    kv = kl + ku
    piv = np.empty(n, dtype=np.int64)
    info = 0
    ju = 0
    for j in range(n):
        km = min(kl, n - 1 - j)
        jp = 0
        big = abs(abt[j, kv])
        for i in range(1, km + 1):
            a = abs(abt[j, kv + i])
            if a > big:
                big = a
                jp = i
        piv[j] = j + jp
        if abt[j, kv + jp] == 0.0:
            if info == 0:
                info = j + 1
            continue
        ju = max(ju, min(j + ku + jp, n - 1))
        if jp != 0:
            for c in range(j, ju + 1):
                tmp = abt[c, kv + j - c]
                abt[c, kv + j - c] = abt[c, kv + j + jp - c]
                abt[c, kv + j + jp - c] = tmp
        inv = 1.0 / abt[j, kv]
        for i in range(1, km + 1):
            abt[j, kv + i] *= inv
        for c in range(j + 1, ju + 1):
            f = abt[c, kv + j - c]
            if f != 0.0:
                for i in range(1, km + 1):
                    abt[c, kv + j + i - c] -= abt[j, kv + i] * f
    return piv, info


@njit(cache=True)
def band_solve(abt, kl, ku, piv, b):
    """Solve A x = b with the factors of :func:`band_factor`; b is overwritten and
    returned."""
    n = abt.shape[0]
    kv = kl + ku
    for j in range(n - 1):
        km = min(kl, n - 1 - j)
        l = piv[j]
        if l != j:
            tmp = b[l]
            b[l] = b[j]
            b[j] = tmp
        bj = b[j]
        if bj != 0.0:
            for i in range(1, km + 1):
                b[j + i] -= abt[j, kv + i] * bj
    for j in range(n - 1, -1, -1):
        b[j] /= abt[j, kv]
        bj = b[j]
        if bj != 0.0:
            for i in range(max(0, j - kv), j):
                b[i] -= abt[j, kv + i - j] * bj
    return b


# --------------------------------------------------------------------------
# BDF building blocks (scipy's bdf.py)
# --------------------------------------------------------------------------
@njit(cache=True)
def _compute_r(order, factor, m):
    m[:order + 1, :order + 1] = 0.0
    m[0, :order + 1] = 1.0
    for i in range(1, order + 1):
        for j in range(1, order + 1):
            m[i, j] = (i - 1 - factor * j) / i
    for i in range(1, order + 1):
        for j in range(order + 1):
            m[i, j] *= m[i - 1, j]


@njit(cache=True)
def change_d(D, order, factor, work):
    """Rescale the difference array in place for a step size change by ``factor``
    (``work``: scratch of at least (MAX_ORDER + 1) rows and D's columns)."""
    k = MAX_ORDER + 1
    r = np.empty((k, k))
    u = np.empty((k, k))
    _compute_r(order, factor, r)
    _compute_r(order, 1.0, u)
    ru = np.zeros((k, k))          # R U by loops: no BLAS call in the loop
    for i in range(order + 1):
        for q in range(order + 1):
            for j in range(order + 1):
                ru[i, j] += r[i, q] * u[q, j]
    n = D.shape[1]
    for i in range(order + 1):
        for j in range(n):
            s = 0.0
            for q in range(order + 1):
                s += ru[q, i] * D[q, j]
            work[i, j] = s
    for i in range(order + 1):
        for j in range(n):
            D[i, j] = work[i, j]


@njit(cache=True)
def dense_eval(t_end, h, order, Dk, t, out):
    """y(t) from one step's interpolant: step ending at t_end, size h, order, Dk
    (at least order + 1 rows, n) (scipy's BdfDenseOutput); written into out (n,)."""
    for i in range(out.shape[0]):       # loops, not slice copies: numba's shape-error
        out[i] = Dk[0, i]               # formatting would cost seconds of compile
    prod = 1.0
    for j in range(order):
        prod *= (t - (t_end - h * j)) / (h * (1 + j))
        for i in range(out.shape[0]):
            out[i] += Dk[j + 1, i] * prod


@njit(cache=True)
def history_eval(t_first, hist_t, hist_h, hist_order, hist_D, times):
    """States at ``times`` (sorted or not) from a history of steps: step j covers
    (hist_t[j-1], hist_t[j]] (step 0 from t_first).  Returns (m, n)."""
    m = times.shape[0]
    nsteps = hist_t.shape[0]
    out = np.empty((m, hist_D.shape[2]))
    for q in range(m):
        lo = 0                          # the first step with hist_t[j] >= t (searchsorted)
        hi = nsteps
        while lo < hi:
            mid = (lo + hi) // 2
            if hist_t[mid] < times[q]:
                lo = mid + 1
            else:
                hi = mid
        j = min(lo, nsteps - 1)
        dense_eval(hist_t[j], hist_h[j], hist_order[j], hist_D[j], times[q], out[q])
    return out


@njit(cache=True)
def fill_frames(t_new, h, order, D, t_eval, y_eval, k):
    """The states at t_eval[k], t_eval[k + 1], ... <= t_new from the interpolant of the
    step that ended at t_new (size h, order, differences D), into y_eval's rows; returns
    the index of the first time not reached (the step's end itself: D[0] exactly)."""
    while k < t_eval.shape[0] and t_eval[k] <= t_new:
        if t_eval[k] == t_new:
            _copy(D[0], y_eval[k])
        else:
            dense_eval(t_new, h, order, D, t_eval[k], y_eval[k])
        k += 1
    return k


@njit(cache=True)
def _copy(src, dst):
    """dst = src (a loop: no slice copy, see dense_eval)."""
    for i in range(dst.shape[0]):
        dst[i] = src[i]


@njit(cache=True)
def _copy_rows(src, rows, dst):
    """dst[:rows] = src[:rows] of two 2-D arrays."""
    for r in range(rows):
        for i in range(dst.shape[1]):
            dst[r, i] = src[r, i]


@njit(cache=True)
def _step_from(y0, h, f0):
    """y0 + h f0 (a new array)."""
    out = np.empty(y0.shape[0])
    for i in range(y0.shape[0]):
        out[i] = y0[i] + h * f0[i]
    return out


@njit(cache=True)
def _difference_norm(f1, f0, scale):
    """The scaled rms norm of f1 - f0."""
    s = 0.0
    for i in range(f1.shape[0]):
        v = (f1[i] - f0[i]) / scale[i]
        s += v * v
    return np.sqrt(s / f1.shape[0])


@njit(cache=True)
def _start_differences(D, y0, f0, h):
    """D = 0, D_0 = y0, D_1 = h f0."""
    for r in range(D.shape[0]):
        for i in range(D.shape[1]):
            D[r, i] = 0.0
    for i in range(D.shape[1]):
        D[0, i] = y0[i]
        D[1, i] = f0[i] * h


@njit(cache=True)
def _static(f, tolerance):
    """max |f| < tolerance (False for a value that is not finite)."""
    for i in range(f.shape[0]):
        a = abs(f[i])
        if not a < tolerance:
            return False
    return True


# the O(n) pieces of a step, as kernels: the loop below is then free of array
# temporaries when compiled, and fast when interpreted (ChainBDF)
@njit(cache=True)
def _predict(D, order, y_predict, psi):
    """y_predict = sum_{k<=order} D_k, psi = sum_{k=1..order} gamma_k D_k / alpha_order."""
    n = D.shape[1]
    a = 1.0 / ALPHA[order]
    for i in range(n):
        s = 0.0
        q = 0.0
        for k in range(order + 1):
            s += D[k, i]
            q += GAMMA[k] * D[k, i]
        y_predict[i] = s
        psi[i] = q * a


@njit(cache=True)
def _set_scale(scale, y, atol, rtol):
    for i in range(y.shape[0]):
        scale[i] = atol + rtol * abs(y[i])


@njit(cache=True)
def _all_finite(f):
    for i in range(f.shape[0]):
        if not np.isfinite(f[i]):
            return False
    return True


@njit(cache=True)
def _newton_residual(c, f, psi, d, out):
    """out = c f - psi - d."""
    for i in range(f.shape[0]):
        out[i] = c * f[i] - psi[i] - d[i]
    return out


@njit(cache=True)
def _scaled_norm(x, scale):
    s = 0.0
    for i in range(x.shape[0]):
        v = x[i] / scale[i]
        s += v * v
    return np.sqrt(s / x.shape[0])


@njit(cache=True)
def _newton_update(y_new, d, dy):
    for i in range(dy.shape[0]):
        y_new[i] += dy[i]
        d[i] += dy[i]


@njit(cache=True)
def _start_newton(y_new, y_predict, d):
    for i in range(d.shape[0]):
        y_new[i] = y_predict[i]
        d[i] = 0.0


@njit(cache=True)
def _accept_differences(D, d, order):
    """D_{order+2} = d - D_{order+1}, D_{order+1} = d, D_i += D_{i+1} (i = order..0)."""
    n = d.shape[0]
    for j in range(n):
        D[order + 2, j] = d[j] - D[order + 1, j]
        D[order + 1, j] = d[j]
        for i in range(order, -1, -1):
            D[i, j] += D[i + 1, j]


def _bdf_start(m, p, t0, y0, t_bound, rtol, atol, max_step, first_step, st, cnt, D, yj):
    """Initialise the state arrays (scipy's BDF.__init__ and select_initial_step).
    first_step <= 0: chosen automatically.  Returns the status."""
    n = y0.shape[0]
    f0 = RHS(m, t0, y0, p)
    cnt[:] = 0
    cnt[CNT_NFEV] = 1
    st[ST_T] = t0
    st[ST_TOLD] = t0
    st[ST_TBOUND] = t_bound
    st[ST_RTOL] = rtol
    st[ST_ATOL] = atol
    st[ST_MAXSTEP] = max_step
    st[ST_NEWTON_TOL] = max(10.0 * EPS / rtol, min(0.03, np.sqrt(rtol)))
    if not (_all_finite(f0) and _all_finite(y0)):
        cnt[CNT_STATUS] = NOT_FINITE
        return NOT_FINITE
    interval = abs(t_bound - t0)
    if first_step > 0.0:
        h_abs = min(first_step, interval)
    else:
        scale = np.empty(n)
        _set_scale(scale, y0, atol, rtol)
        d0 = _scaled_norm(y0, scale)
        d1 = _scaled_norm(f0, scale)
        if d0 < 1e-5 or d1 < 1e-5:
            h0 = 1e-6
        else:
            h0 = 0.01 * d0 / d1
        h0 = min(h0, interval)
        f1 = RHS(m, t0 + h0, _step_from(y0, h0, f0), p)
        cnt[CNT_NFEV] += 1
        d2 = _difference_norm(f1, f0, scale) / h0
        if d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** 0.5
        h_abs = min(100.0 * h0, h1, interval, max_step)
        if not h_abs > 0.0:
            # the probe's derivative is not finite (rates that overflow off the initial
            # state): a small first step, which the error control then grows
            h_abs = min(FALLBACK_FIRST_STEP, interval, max_step)
    st[ST_H] = h_abs
    st[ST_ORDER] = 1.0
    st[ST_NEQ] = 0.0
    st[ST_TJ] = t0
    _start_differences(D, y0, f0, h_abs)
    _copy(y0, yj)
    cnt[CNT_NJEV] = 1
    cnt[CNT_STATUS] = FINISHED if interval == 0.0 else RUNNING
    return cnt[CNT_STATUS]


def _bdf_advance(m, p, st, cnt, D, yj, t_stop, max_steps, t_eval, y_eval,
                 hist_t, hist_h, hist_order, hist_D):
    """Step until t >= t_stop, the history buffer (length of hist_t; 0: no history) is
    full, cnt[CNT_STEPS] reaches max_steps, a static state (st[ST_STATIC] > 0: max |y'|
    below it after a step, status STOPPED) or a failure.  States at t_eval[k] for
    k = cnt[CNT_KEVAL].. are written to y_eval[k] as the steps pass them (on entry, those
    the last step of the previous call passed: its interpolant is the state arrays').
    Returns the number of steps recorded in the history; cnt[CNT_STATUS] tells why it
    returned."""
    n = D.shape[1]
    rtol = st[ST_RTOL]
    atol = st[ST_ATOL]
    newton_tol = st[ST_NEWTON_TOL]
    t_bound = st[ST_TBOUND]
    cap = hist_t.shape[0]
    n_hist = 0
    t_j = st[ST_TJ]
    refresh = st[ST_REFRESH] != 0.0
    static = st[ST_STATIC]
    chunk = int(st[ST_CHUNK])
    pos = cnt[CNT_CHUNK_POS]
    cnt[CNT_KEVAL] = fill_frames(st[ST_T], st[ST_H], int(st[ST_ORDER]), D, t_eval, y_eval,
                                 cnt[CNT_KEVAL])
    if pos == 0 or (chunk > 0 and pos >= chunk):
        # a chunk begins with a fresh factorisation (of the first step's c)
        c_lu = min(st[ST_H], st[ST_MAXSTEP], t_bound - st[ST_T]) / ALPHA[int(st[ST_ORDER])]
        fac, info = FACTOR(m, t_j, yj, c_lu, p)
        cnt[CNT_NLU] += 1
        st[ST_CLU] = c_lu
        lu_valid = True
        every_step = False
        pos = 0
    else:
        # resumed inside a chunk: the same factorisation again (not a new one: not
        # counted) and the loop's flags, as if the last call had gone on
        fac, info = FACTOR(m, t_j, yj, st[ST_CLU], p)
        lu_valid = st[ST_LU_VALID] != 0.0
        every_step = st[ST_EVERY_STEP] != 0.0
    # scratch, reused by every step
    scale = np.empty(n)
    y_new = np.empty(n)
    d = np.zeros(n)
    y_predict = np.empty(n)
    psi = np.empty(n)
    res = np.empty(n)
    work = np.empty((MAX_ORDER + 1, n))
    while cnt[CNT_STATUS] == RUNNING:
        if st[ST_T] >= t_stop or (cap > 0 and n_hist >= cap):
            break
        if chunk > 0 and pos >= chunk:
            # the next chunk begins (ST_CHUNK): as on entry
            c_lu = min(st[ST_H], st[ST_MAXSTEP], t_bound - st[ST_T]) / ALPHA[int(st[ST_ORDER])]
            fac, info = FACTOR(m, t_j, yj, c_lu, p)
            cnt[CNT_NLU] += 1
            st[ST_CLU] = c_lu
            lu_valid = True
            every_step = False
            pos = 0
        if cnt[CNT_STEPS] >= max_steps:
            cnt[CNT_STATUS] = MAX_STEPS
            break
        t = st[ST_T]
        order = int(st[ST_ORDER])
        max_step = st[ST_MAXSTEP]
        min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
        h_abs = st[ST_H]
        if h_abs > max_step:
            change_d(D, order, max_step / h_abs, work)
            h_abs = max_step
            st[ST_NEQ] = 0.0
        elif h_abs < min_step:
            change_d(D, order, min_step / h_abs, work)
            h_abs = min_step
            st[ST_NEQ] = 0.0
        current_jac = False
        if every_step:
            lu_valid = False
        accepted = False
        failed = False
        n_iter = 0
        error_norm = 0.0
        t_new = t
        while not accepted:
            if h_abs < min_step:
                cnt[CNT_STATUS] = TOO_SMALL_STEP
                failed = True
                break
            t_new = t + h_abs
            if t_new - t_bound > 0.0:
                t_new = t_bound
                change_d(D, order, abs(t_new - t) / h_abs, work)
                st[ST_NEQ] = 0.0
                lu_valid = False
            h = t_new - t
            h_abs = abs(h)
            _predict(D, order, y_predict, psi)
            _set_scale(scale, y_predict, atol, rtol)
            c = h / ALPHA[order]
            converged = False
            while not converged:
                if not lu_valid:
                    if refresh and not current_jac:
                        # a factorisation costs about one right-hand side: take the
                        # Jacobian at the prediction too (st[ST_REFRESH], module docstring)
                        t_j = t_new
                        _copy(y_predict, yj)
                        cnt[CNT_NJEV] += 1
                        current_jac = True
                    fac, info = FACTOR(m, t_j, yj, c, p)
                    cnt[CNT_NLU] += 1
                    st[ST_CLU] = c
                    lu_valid = True
                if info == 0:
                    # Newton iteration (scipy's solve_bdf_system)
                    _start_newton(y_new, y_predict, d)
                    dy_norm_old = -1.0
                    for k in range(NEWTON_MAXITER):
                        f = RHS(m, t_new, y_new, p)
                        cnt[CNT_NFEV] += 1
                        if not _all_finite(f):
                            break
                        dy = SOLVE(m, fac, _newton_residual(c, f, psi, d, res), p)
                        dy_norm = _scaled_norm(dy, scale)
                        rate = -1.0
                        if dy_norm_old >= 0.0:
                            rate = dy_norm / dy_norm_old
                        if rate >= 0.0 and (rate >= 1.0 or rate ** (NEWTON_MAXITER - k)
                                            / (1.0 - rate) * dy_norm > newton_tol):
                            n_iter = k + 1
                            break
                        _newton_update(y_new, d, dy)
                        n_iter = k + 1
                        if dy_norm == 0.0 or (rate >= 0.0 and rate / (1.0 - rate) * dy_norm
                                              < newton_tol):
                            converged = True
                            break
                        dy_norm_old = dy_norm
                if not converged:
                    if current_jac:
                        break
                    # a Jacobian one step old failed: from now on take a fresh one every
                    # step (large N: the Newton matrix is that sensitive to the state)
                    every_step = refresh
                    t_j = t_new
                    _copy(y_predict, yj)
                    cnt[CNT_NJEV] += 1
                    lu_valid = False
                    current_jac = True
            if not converged:
                h_abs *= 0.5
                change_d(D, order, 0.5, work)
                st[ST_NEQ] = 0.0
                lu_valid = False
                cnt[CNT_REJECT] += 1
                continue
            safety = 0.9 * (2 * NEWTON_MAXITER + 1) / (2 * NEWTON_MAXITER + n_iter)
            _set_scale(scale, y_new, atol, rtol)
            error_norm = ERROR_CONST[order] * _scaled_norm(d, scale)
            if error_norm > 1.0:
                factor_h = max(MIN_FACTOR, safety * error_norm ** (-1.0 / (order + 1)))
                h_abs *= factor_h
                change_d(D, order, factor_h, work)
                st[ST_NEQ] = 0.0
                cnt[CNT_REJECT] += 1
            else:
                accepted = True
        if failed:
            break
        cnt[CNT_STEPS] += 1
        pos += 1
        st[ST_NEQ] += 1.0
        st[ST_TOLD] = t
        st[ST_T] = t_new
        st[ST_H] = h_abs
        st[ST_TJ] = t_j
        _accept_differences(D, d, order)
        if st[ST_NEQ] >= order + 1:
            if order > 1:
                error_m_norm = ERROR_CONST[order - 1] * _scaled_norm(D[order], scale)
            else:
                error_m_norm = np.inf
            if order < MAX_ORDER:
                error_p_norm = ERROR_CONST[order + 1] * _scaled_norm(D[order + 2], scale)
            else:
                error_p_norm = np.inf
            best = -1.0
            delta = 0
            for q in range(3):
                e = (error_m_norm, error_norm, error_p_norm)[q]
                fq = np.inf if e == 0.0 else e ** (-1.0 / (order + q))
                if fq > best:
                    best = fq
                    delta = q - 1
            order += delta
            st[ST_ORDER] = order
            factor_h = min(MAX_FACTOR, safety * best)
            st[ST_H] = h_abs * factor_h
            change_d(D, order, factor_h, work)
            st[ST_NEQ] = 0.0
            lu_valid = False
        h_dense = st[ST_H]
        # dense output of this step: states at the requested times in (t, t_new]
        cnt[CNT_KEVAL] = fill_frames(t_new, h_dense, order, D, t_eval, y_eval, cnt[CNT_KEVAL])
        if cap > 0:
            hist_t[n_hist] = t_new
            hist_h[n_hist] = h_dense
            hist_order[n_hist] = order
            _copy_rows(D, order + 1, hist_D[n_hist])
            n_hist += 1
        if t_new >= t_bound:
            cnt[CNT_STATUS] = FINISHED
        elif static > 0.0 and _static(RHS(m, t_new, D[0], p), static):
            cnt[CNT_STATUS] = STOPPED
    cnt[CNT_CHUNK_POS] = pos
    st[ST_LU_VALID] = 1.0 if lu_valid else 0.0
    st[ST_EVERY_STEP] = 1.0 if every_step else 0.0
    return n_hist


# placeholders: each specialisation binds the problem's kernels to these names
RHS = FACTOR = SOLVE = None

#: modules whose functions a digest does not follow (libraries, not our kernels)
_LIBRARIES = ("numpy", "numba", "llvmlite", "scipy", "math", "cmath", "builtins")
_SOURCE: dict = {}                      # id(function) -> (function, sha1 of its own source)


def _own_source(f) -> bytes:
    hit = _SOURCE.get(id(f))
    if hit is None or hit[0] is not f:
        try:
            text = inspect.getsource(f).encode()
        except (OSError, TypeError):     # no source (e.g. a zipped install): the bytecode
            text = f.__code__.co_code + repr(f.__code__.co_consts).encode()
        hit = _SOURCE[id(f)] = (f, hashlib.sha1(text).digest())
    return hit[1]


def _names(code) -> set:
    """The global and attribute names a code object (and its nested ones) uses."""
    out = set(code.co_names)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            out |= _names(c)
    return out


def _library(obj) -> bool:
    mod = getattr(obj, "__module__", None) or getattr(obj, "__name__", "")
    return str(mod).split(".")[0] in _LIBRARIES


def _follow(name, value, names, digest, seen):
    if hasattr(value, "py_func") or isinstance(value, types.FunctionType):
        if not _library(value):
            _walk(value, digest, seen)
    elif isinstance(value, types.ModuleType):
        if not _library(value) and id(value) not in seen:
            seen.add(id(value))
            for attr in sorted(names):
                if attr in vars(value):
                    _follow(attr, vars(value)[attr], set(), digest, seen)
    elif isinstance(value, (bool, int, float, str, tuple)):
        digest.update(f"{name}={value!r};".encode())
    elif isinstance(value, np.ndarray):
        digest.update(name.encode() + hashlib.sha1(value.tobytes()).digest())


def _walk(f, digest, seen):
    f = getattr(f, "py_func", f)
    if id(f) in seen:
        return
    seen.add(id(f))
    digest.update(f.__qualname__.encode() + _own_source(f))
    if f.__defaults__:
        digest.update(repr(f.__defaults__).encode())
    names = _names(f.__code__)
    g = f.__globals__
    for name in sorted(names):
        if name in g:
            _follow(name, g[name], names, digest, seen)


def source_digest(funcs) -> str:
    """10 hex digits of sha1 over the functions' source and everything they reach: the
    functions and numba dispatchers they name as globals (through module attributes too,
    ``module.kernel``), followed recursively, and the constants they read. It names a
    specialisation: numba's on-disk cache checks only the file of the function it
    compiles, so a callee edited in another file must change the caller's name, or the
    cache would keep the stale callee compiled into it."""
    digest = hashlib.sha1()
    seen: set = set()
    for f in funcs:
        _walk(f, digest, seen)
    return digest.hexdigest()[:10]


def copy_function(f, scope: dict, name: str | None = None):
    """A copy of the plain function ``f`` whose globals are ``scope`` (the trick that binds
    a problem's kernels into a template: they are globals, never arguments)."""
    g = types.FunctionType(f.__code__, scope, name or f.__name__, f.__defaults__)
    g.__qualname__ = g.__name__
    g.__doc__ = f.__doc__
    return g


def compile_family(name: str, funcs, scope: dict, compiled: bool = True,
                   inline: bool = False) -> dict:
    """{function name: copy} of plain functions that call each other (and the kernels of
    ``scope``) by name, all bound in ``scope``: compiled (numba, cached, each named
    ``<function>_<name>_<digest of the family>``; ``inline``: inlined into their compiled
    callers, never compiled on their own unless Python calls them) or, ``compiled``
    False, plain Python copies (an interpreted problem calling the same kernels)."""
    copies = {f.__name__: copy_function(f, scope) for f in funcs}
    scope.update(copies)
    if not compiled:
        return copies
    tag = f"{name}_{source_digest(copies.values())}"
    out = {}
    for key, g in copies.items():
        g.__name__ = g.__qualname__ = f"{key}_{tag}"
        out[key] = njit(cache=True, inline="always")(g) if inline else njit(cache=True)(g)
    scope.update(out)
    return out


def specialise(name, rhs, factor, solve):
    """(start, advance): :func:`_bdf_start` and :func:`_bdf_advance` compiled for the
    problem functions rhs, factor, solve (numba dispatchers, each taking the problem value
    ``m`` first), cached on disk.

    start(m, p, t0, y0, t_bound, rtol, atol, max_step, first_step, st, cnt, D, yj)
    advance(m, p, st, cnt, D, yj, t_stop, max_steps, t_eval, y_eval,
            hist_t, hist_h, hist_order, hist_D)

    Their names carry :func:`source_digest` of the kernels (and of all they call), so an
    edited kernel or callee gives a new cache entry, never a stale one.
    """
    tag = f"{name}_{source_digest((rhs, factor, solve, _bdf_start, _bdf_advance))}"
    scope = dict(globals(), RHS=rhs, FACTOR=factor, SOLVE=solve)
    out = []
    for f in (_bdf_start, _bdf_advance):
        out.append(njit(cache=True)(copy_function(f, scope, f"{f.__name__}_{tag}")))
    return tuple(out)


# --------------------------------------------------------------------------
# problems given by the addresses of their functions: one loop for all of them
# --------------------------------------------------------------------------
#: the problem value m: the addresses (int64) of its rhs, factor and solve (a problem may
#: keep more of its own after them, e.g. the kernels its factor calls)
M_RHS, M_FACTOR, M_SOLVE = 0, 1, 2


def _rhs_at(m, t, y, p):
    return RHS_AT(m[M_RHS])(t, y, p)


def _factor_at(m, t, y, c, p):
    return FACTOR_AT(m[M_FACTOR])(m, t, y, c, p)


def _solve_at(m, fac, b, p):
    return SOLVE_AT(m[M_SOLVE])(fac, b, p)


RHS_AT = FACTOR_AT = SOLVE_AT = None     # bound per factors type (pointer_loop)


def pointer_signatures(factors):
    """The signatures of a problem's functions called through their addresses, for
    factors of numba type ``factors``:

    rhs(t, y, p) -> y' ; factor(m, t, y, c, p) -> (factors, info) ; solve(fac, b, p) -> x

    (t, c floats; y, p, b, x C-contiguous float64 vectors; m the int64 addresses)."""
    vec = nbtypes.float64[::1]
    return (vec(nbtypes.float64, vec, vec),
            nbtypes.Tuple((factors, nbtypes.int64))(nbtypes.int64[::1], nbtypes.float64,
                                                    vec, nbtypes.float64, vec),
            vec(factors, vec, vec))


_POINTER_LOOPS: dict = {}


def pointer_loop(factors):
    """(start, advance) as :func:`specialise` gives, for every problem whose factors have
    the numba type ``factors``: its functions are called through the addresses in ``m``
    (``m[M_RHS]``, ``m[M_FACTOR]``, ``m[M_SOLVE]``, :func:`._jit.jit_address`, compiled for
    :func:`pointer_signatures`), so the loop is compiled once (and cached) for all of them,
    not once per problem."""
    key = str(factors)
    if key not in _POINTER_LOOPS:
        rhs_sig, factor_sig, solve_sig = pointer_signatures(factors)
        scope = dict(globals(), RHS_AT=function_at(rhs_sig), FACTOR_AT=function_at(factor_sig),
                     SOLVE_AT=function_at(solve_sig))
        # the name hashes the factors' type and the intrinsic (not followed by the digest)
        tag = hashlib.sha1(key.encode() + _own_source(function_at)).hexdigest()[:8]
        fam = compile_family(f"pointer{tag}", (_rhs_at, _factor_at, _solve_at), scope,
                             inline=True)
        _POINTER_LOOPS[key] = specialise(f"pointer{tag}", fam["_rhs_at"], fam["_factor_at"],
                                         fam["_solve_at"])
    return _POINTER_LOOPS[key]


def python_at(f):
    """The interpreted stand-in for a function called at its address
    (:func:`._jit.function_at`): the problem value holds the callable itself."""
    return f


def interpreted():
    """(start, advance) as :func:`pointer_loop` gives, but run by the Python interpreter
    over a problem ``m`` that is a tuple of Python callables (rhs, factor, solve, ...) in
    the places of their addresses: the same algorithm, step for step; every O(n) piece of
    the loop is still a compiled kernel."""
    scope = dict(globals(), RHS_AT=python_at, FACTOR_AT=python_at, SOLVE_AT=python_at)
    glue = {f.__name__: copy_function(f, scope) for f in (_rhs_at, _factor_at, _solve_at)}
    scope.update(RHS=glue["_rhs_at"], FACTOR=glue["_factor_at"], SOLVE=glue["_solve_at"])
    return tuple(copy_function(f, scope) for f in (_bdf_start, _bdf_advance))
