"""Independent spectral reference for the linearised bundle with active or visco-elastic links.

Test-only code, sharing nothing with ``counterbend.linear``: a Chebyshev *tau* method in
coefficient space for the full linear system about the straight, quiescent bundle, in its
fourth-order form with the boundary conditions as printed in ``linear/PHYSICS.md``
(sections 3, 11, 12), unknowns ``theta``, ``dn = dn+ - dn-`` and ``Delta0``:

    lambda theta = -theta'''' + F'',     F = (mu + xi lambda) Delta - mu_a dn,
    Delta = Delta0 + theta - theta(0),   (tau lambda + b) dn = kappa lambda Delta,
    theta(0) = 0,  -theta'''(0) + F'(0) = 0,  theta'(1) = 0,  -theta''(1) + F(1) = 0,
    (1 - gamma) mu Delta0 + gamma int_0^1 F = 0      (gamma = 0: Delta0 = 0),

with ``b = eta + (1 - eta) e^f``, ``n0 = eta/b``, ``xi = xi_KV + 2 mu_a n0 c`` and
``kappa = 2 (1 - eta) n0 e^f f c``.  ``theta = c0 + c1 t + c2 t^2 + c3 t^3 + J^4 u``
(``u = theta''''``) and ``dn = d0 + d1 t + J^2 v`` (``v = dn''``) with ``t = s - 1/2`` and
``J`` the integration from the midpoint (no polynomial tails at large mu); the ODE's
Chebyshev coefficients of degree ``0..N`` vanish (Lanczos tau), the motor equation holds
for every coefficient.  The operators are built in extended precision.  Linear in lambda:
a generalised eigenproblem ``A z = lambda B z``.

``spectrum(...)`` returns the finite eigenvalues; ``onset(...)`` finds where the eigenvalue
of largest real part (among those with ``Im > 0``) crosses the axis, by the secant method
on its real part, from a bracket.
"""
import numpy as np
import scipy.linalg

__all__ = ["converged", "mode", "onset", "pencil", "spectrum", "theta_norm"]

LD = np.longdouble


def _integrate_from_mid(M):
    """(M+1) x M matrix: Chebyshev coefficients (x = 2s - 1) of f -> of int_{1/2}^s f ds."""
    J = np.zeros((M + 1, M), dtype=LD)
    for k in range(M):
        if k == 0:
            J[1, 0] = 1
        elif k == 1:
            J[2, 1] = LD(1) / 4
        else:
            J[k + 1, k] += LD(1) / (2 * (k + 1))
            J[k - 1, k] -= LD(1) / (2 * (k - 1))
    # value at x = 0 (s = 1/2): T_k(0) = cos(k pi/2)
    t0 = np.array([0 if k % 2 else (-1) ** (k // 2) for k in range(M + 1)], dtype=LD)
    J[0] -= t0 @ J
    return J / 2


def _pad(a, rows):
    out = np.zeros((rows,) + a.shape[1:], dtype=a.dtype)
    out[: a.shape[0]] = a
    return out


def _setup(N):
    """Coefficient maps (length P = N + 5 vectors) of theta, dn and their derivatives."""
    P = N + 5
    Jm = _integrate_from_mid(P)[:P]         # exact for degree <= P - 2
    e0 = np.zeros(P, dtype=LD); e0[0] = 1
    tpow = [e0]                             # t^k = k! Jm^k 1
    for k in range(1, 4):
        tpow.append(k * (Jm @ tpow[-1]))
    U = _pad(np.eye(N + 1, dtype=LD), P)    # u (N+1 coefficients) embedded
    JU = [U]
    for _ in range(4):
        JU.append(Jm @ JU[-1])
    # theta and its derivatives in terms of z_th = [u_0..u_N, c0..c3]
    nth = N + 5
    th = []
    for d in range(5):
        Z = np.zeros((P, nth), dtype=LD)
        Z[:, : N + 1] = JU[4 - d]
        for k in range(d, 4):
            # d^d/dt^d t^k = k!/(k-d)! t^(k-d)
            coef = np.prod(np.arange(k - d + 1, k + 1, dtype=float)) if d else 1.0
            Z[:, N + 1 + k] = coef * tpow[k - d]
        th.append(Z)
    # dn and its first two derivatives in terms of z_dn = [v_0..v_{N+2}, d0, d1]
    ndn = N + 5
    V = _pad(np.eye(N + 3, dtype=LD), P)
    dn = []
    for d in range(3):
        Z = np.zeros((P, ndn), dtype=LD)
        Z[:, : N + 3] = np.linalg.matrix_power(Jm, 2 - d) @ V if d < 2 else V
        for k in range(d, 2):
            Z[:, N + 3 + k] = tpow[k - d]
        dn.append(Z)
    ev0 = np.array([(-1) ** k for k in range(P)], dtype=LD)      # s = 0
    ev1 = np.ones(P, dtype=LD)                                    # s = 1
    # int_0^1 f = F(1) - F(0) for F = int_{1/2}^s f (degree P, no truncation)
    ends = np.ones(P + 1, dtype=LD) - np.array([(-1) ** k for k in range(P + 1)], dtype=LD)
    integral = ends @ _integrate_from_mid(P)
    return dict(N=N, P=P, th=th, dn=dn, ev0=ev0, ev1=ev1, integral=integral, nth=nth, ndn=ndn)


_CACHE = {}


def _ops(N):
    if N not in _CACHE:
        _CACHE[N] = _setup(N)
    return _CACHE[N]


def pencil(N, mu, gamma, activity=0.0, eta=0.1, f=2.0, tau=1e-3, c=1e-3, xi_kv=0.0, full=True):
    """The pencil ``(A, B)`` (float arrays).

    ``full``: unknowns ``[theta | dn+ | dn- | Delta0]``, each population with its own kinetics
    ``tau lam dn+- = -b dn+- +- (kappa/2) lam Delta``; else ``[theta | dn | Delta0]`` with
    ``dn = dn+ - dn-`` (the symmetric part dropped).
    """
    op = _ops(N)
    P, nth, ndn = op["P"], op["nth"], op["ndn"]
    b = eta + (1 - eta) * np.exp(f)
    n0 = eta / b
    kappa = 2 * (1 - eta) * n0 * np.exp(f) * f * c
    xi = xi_kv + 2 * activity * n0 * c
    motors = activity > 0
    pops = (2 if full else 1) if motors else 0
    n = nth + pops * ndn + 1
    A = np.zeros((n, n), dtype=LD)
    B = np.zeros((n, n), dtype=LD)
    th, dn = op["th"], op["dn"]
    ith = slice(0, nth)
    # dn = dn+ - dn- (full) or dn itself: (slice, sign) per population
    blocks = [(slice(nth + k * ndn, nth + (k + 1) * ndn), 1 - 2 * k) for k in range(pops)]
    iD = n - 1
    ev0, ev1, integ = op["ev0"], op["ev1"], op["integral"]
    th0 = ev0 @ th[0]                      # theta(0) functional
    # ODE: theta'''' - (mu + xi lam) theta'' + mu_a dn'' + lam theta = 0, coefficients 0..N
    r = slice(0, N + 1)
    A[r, ith] = (th[4] - mu * th[2])[: N + 1]
    B[r, ith] = (xi * th[2] - th[0])[: N + 1]
    for blk, sign in blocks:
        A[r, blk] = sign * activity * dn[2][: N + 1]
    rows = N + 1

    def row():
        return np.zeros(n, dtype=LD), np.zeros(n, dtype=LD)

    bcs = []
    a_, b_ = row()                                                       # theta(0) = 0
    a_[ith] = th0
    bcs.append((a_, b_))
    a_, b_ = row()                                                       # -th'''(0) + F'(0) = 0
    a_[ith] = -(ev0 @ th[3]) + mu * (ev0 @ th[1])
    b_[ith] = -xi * (ev0 @ th[1])
    for blk, sign in blocks:
        a_[blk] = -sign * activity * (ev0 @ dn[1])
    bcs.append((a_, b_))
    a_, b_ = row()                                                       # theta'(1) = 0
    a_[ith] = ev1 @ th[1]
    bcs.append((a_, b_))
    a_, b_ = row()                                                       # -th''(1) + F(1) = 0
    a_[ith] = -(ev1 @ th[2]) + mu * (ev1 @ th[0] - th0)
    a_[iD] = mu
    b_[ith] = -xi * (ev1 @ th[0] - th0)
    b_[iD] = -xi
    for blk, sign in blocks:
        a_[blk] = -sign * activity * (ev1 @ dn[0])
    bcs.append((a_, b_))
    for a_, b_ in bcs:
        A[rows] = a_
        B[rows] = b_
        rows += 1
    e0 = np.zeros(P, dtype=LD)
    e0[0] = 1
    k = kappa / 2 if full else kappa
    for blk, sign in blocks:
        # (tau lam + b) dn+- -+ k lam (Delta0 + theta - theta(0)) = 0, every coefficient
        rr = slice(rows, rows + P)
        A[rr, blk] = b * dn[0]
        B[rr, blk] = -tau * dn[0]
        B[rr, ith] = sign * k * (th[0] - np.outer(e0, th0))
        B[rr, iD] = sign * k * e0
        rows += P
    # basal: (1 - gamma) mu D0 + gamma [(mu + xi lam)(D0 + int(theta - theta0)) - mu_a int dn] = 0
    if gamma == 0 or (mu == 0 and xi == 0 and not motors):
        A[rows, iD] = 1
    else:
        I_th = integ @ th[0] - th0
        A[rows, ith] = gamma * mu * I_th
        A[rows, iD] = (1 - gamma) * mu + gamma * mu
        B[rows, ith] = -gamma * xi * I_th
        B[rows, iD] = -gamma * xi
        for blk, sign in blocks:
            A[rows, blk] = -sign * gamma * activity * (integ @ dn[0])
    rows += 1
    assert rows == n
    return A.astype(float), B.astype(float)


def _balanced(A, B):
    """Equilibrate rows and columns (the boundary rows scale like mu and N^4, the motor
    unknowns like c/tau): ``(A', B', dc)`` with ``z = dc * z'``; the eigenvalues are unchanged."""
    dc = np.ones(A.shape[1])
    for _ in range(3):
        s = np.maximum(np.max(np.abs(A), axis=1), np.max(np.abs(B), axis=1))
        s[s == 0] = 1
        A, B = A / s[:, None], B / s[:, None]
        col = np.maximum(np.max(np.abs(A), axis=0), np.max(np.abs(B), axis=0))
        col[col == 0] = 1
        A, B = A / col[None, :], B / col[None, :]
        dc = dc / col
    return A, B, dc


def spectrum(N, mu, gamma, activity=0.0, eta=0.1, f=2.0, tau=1e-3, c=1e-3, xi_kv=0.0, full=False,
             vectors=False):
    """Finite eigenvalues sorted by decreasing real part (and the eigenvectors if ``vectors``)."""
    A, B, dc = _balanced(*pencil(N, mu, gamma, activity, eta, f, tau, c, xi_kv, full))
    if not vectors:
        w = scipy.linalg.eig(A, B, right=False)
        w = w[np.isfinite(w)]
        return w[np.argsort(-w.real, kind="stable")]
    w, V = scipy.linalg.eig(A, B)
    V = dc[:, None] * V
    keep = np.isfinite(w)
    w, V = w[keep], V[:, keep]
    order = np.argsort(-w.real, kind="stable")
    return w[order], V[:, order]


def converged(N, mu, gamma, activity=0.0, eta=0.1, f=2.0, tau=1e-3, c=1e-3, xi_kv=0.0, rtol=1e-9):
    """The eigenvalues at degree ``N`` that are also found, to ``rtol``, at ``N + 8`` (the
    tau method's spurious eigenvalues move with the degree; the true ones converge)."""
    w1 = spectrum(N, mu, gamma, activity, eta, f, tau, c, xi_kv)
    w2 = spectrum(N + 8, mu, gamma, activity, eta, f, tau, c, xi_kv)
    keep = [np.min(np.abs(w2 - x)) <= rtol * max(abs(x), 1.0) for x in w1]
    return w1[np.array(keep, bool)]


def _leading(N, mu, gamma, activity, motor_args, near=None, omega_max=np.inf, bending_only=False):
    if bending_only:       # drop the modes without bending (theta = 0)
        w, V = spectrum(N, mu, gamma, activity, *motor_args, full=True, vectors=True)
        bends = np.array([theta_norm(N, V[:, i]) > 1e-8 * np.max(np.abs(V[:, i])) for i in range(w.size)])
        w = w[bends]
    else:
        w = spectrum(N, mu, gamma, activity, *motor_args, full=True)
    w = w[(w.imag > 1e-6) & (w.imag < 1.5 * omega_max)]
    # drop the tau method's spurious eigenvalues: keep those also found at degree N + 8
    finer = spectrum(N + 8, mu, gamma, activity, *motor_args, full=True)
    w = w[[np.min(np.abs(finer - x)) <= 1e-8 * abs(x) for x in w]]
    if near is None:
        return w[np.argmax(w.real)]
    return w[np.argmin(np.abs(w - near))]


def onset(mu, gamma, bracket, eta=0.1, f=2.0, tau=1e-3, c=1e-3, N=48, tol=1e-13, bending_only=False):
    """``(mu_a, omega)`` where the leading complex eigenvalue of the full system crosses
    ``Re = 0`` in ``bracket = (lo, hi)`` (secant on the real part, the eigenvalue followed
    by proximity)."""
    args = (eta, f, tau, c)
    b = eta + (1 - eta) * np.exp(f)
    K = (1 - eta) * np.exp(f) * f
    wmax = np.sqrt(b * (K - b)) / tau
    lo, hi = bracket
    l_hi = _leading(N, mu, gamma, hi, args, omega_max=wmax, bending_only=bending_only)
    l_lo = _leading(N, mu, gamma, lo, args, near=l_hi, omega_max=wmax, bending_only=bending_only)
    assert l_lo.real < 0 < l_hi.real, (l_lo, l_hi)
    a0, a1, f0, f1, lam = lo, hi, l_lo.real, l_hi.real, l_hi
    for _ in range(60):
        a2 = a1 - f1 * (a1 - a0) / (f1 - f0)
        lam = _leading(N, mu, gamma, a2, args, near=lam, omega_max=wmax, bending_only=bending_only)
        a0, f0, a1, f1 = a1, f1, a2, lam.real
        if abs(a1 - a0) <= tol * a1:
            break
    return a1, lam.imag


def mode(N, mu, gamma, activity, lam_guess, eta=0.1, f=2.0, tau=1e-3, c=1e-3):
    """Eigenvalue of the full system nearest ``lam_guess``; ``theta(s)`` of its mode as a
    callable with ``theta(1) = 1``; ``Delta0`` in that normalisation."""
    w, V = spectrum(N, mu, gamma, activity, eta, f, tau, c, full=True, vectors=True)
    i = np.argmin(np.abs(w - lam_guess))
    z = V[:, i]
    op = _ops(N)
    coef = op["th"][0].astype(float) @ z[: op["nth"]]
    tip = np.polynomial.chebyshev.chebval(1.0, coef)
    coef = coef / tip
    return w[i], (lambda x: np.polynomial.chebyshev.chebval(2 * np.asarray(x) - 1, coef)), z[-1] / tip


def theta_norm(N, z):
    """Largest |Chebyshev coefficient| of theta in the eigenvector ``z`` (0 for theta = 0)."""
    op = _ops(N)
    return np.max(np.abs(op["th"][0].astype(float) @ z[: op["nth"]]))
