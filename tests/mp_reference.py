"""High-precision (mpmath) closed-form reference for the linear actuation problem.

Independent of ``counterbend.linear``: plain exponentials ``exp(r_j s)`` with 4x4 boundary
system solved at ~80 digits (enough for the ``cosh`` growth up to ``mu ~ 1e4``), and the
propulsive-force integral done analytically term by term.
"""
import mpmath as mp


def _solution(Sp, mu, gamma, A, dps):
    mp.mp.dps = dps
    Sp, mu, gamma, A = mp.mpf(Sp), mp.mpf(mu), mp.mpf(gamma), mp.mpf(A)
    q = 1j * Sp ** 4
    disc = mp.sqrt(mu ** 2 + 4 * q)
    rho = [(mu + disc) / 2, (mu - disc) / 2]
    r = [mp.sqrt(rho[0]), -mp.sqrt(rho[0]), mp.sqrt(rho[1]), -mp.sqrt(rho[1])]
    # theta = sum C_j e^{r_j s}; I = int_0^1 (theta - theta(0)) ds
    def integral_row(rj):
        return (mp.exp(rj) - 1) / rj - 1
    rows = []
    rows.append([1 for rj in r])                                     # theta(0) = A
    rows.append([-rj ** 3 + mu * rj for rj in r])                    # pinned base
    rows.append([rj * mp.exp(rj) for rj in r])                       # theta'(1) = 0
    rows.append([-rj ** 2 * mp.exp(rj) + mu * (mp.exp(rj) - 1) - mu * gamma * integral_row(rj)
                 for rj in r])                                        # force-free tip
    M = mp.matrix(rows)
    C = mp.lu_solve(M, mp.matrix([A, 0, 0, 0]))
    return r, [C[j] for j in range(4)]


def theta_tilde(Sp, mu, gamma, A, s, dps=80):
    r, C = _solution(Sp, mu, gamma, A, dps)
    return complex(sum(C[j] * mp.exp(r[j] * mp.mpf(s)) for j in range(4)))


def upsilon_x(Sp, mu, gamma, A=1.0, dps=80):
    """-pi Sp^2 int_0^1 Re(-i y~ conj(theta~)) ds, y~ = int_0^s theta~, exactly."""
    r, C = _solution(Sp, mu, gamma, A, dps)
    def E(alpha):  # int_0^1 e^{alpha s} ds
        return (mp.exp(alpha) - 1) / alpha if abs(alpha) > mp.mpf(10) ** (-dps // 2) else mp.mpf(1)
    total = 0
    for j in range(4):          # y~ = sum_j C_j (e^{r_j s} - 1)/r_j
        for k in range(4):      # conj(theta~) = sum_k conj(C_k) e^{conj(r_k) s}
            ck = mp.conj(C[k]); rk = mp.conj(r[k])
            total += C[j] / r[j] * ck * (E(r[j] + rk) - E(rk))
    val = -mp.pi * mp.mpf(Sp) ** 2 * mp.re(-1j * total)
    return float(val)
