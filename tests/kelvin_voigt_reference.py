"""Independent reference for the relaxation of a bundle with Kelvin-Voigt cross-links.

The continuum linear problem (physics.md, round 3), theta ~ e^{sigma t}, time unit
zeta_perp L^4 / E, the shear force F = mu Delta^ + xi dDelta^/dt:

    sigma theta = -theta'''' + mu_eff theta'',          mu_eff = mu + xi sigma,
    theta(0) = 0,  -theta'''(0) + mu_eff theta'(0) = 0,  theta'(1) = 0,
    -theta''(1) + mu_eff (Delta0 + theta(1) - theta(0)) = 0,
    (1 - gamma) mu Delta0 + gamma mu_eff (Delta0 + int_0^1 (theta - theta(0)) ds) = 0

(the basal spring elastic; gamma = 0 pins Delta0 = 0). It is linear in sigma once the
basal sliding Delta0 is kept as an unknown, so with lam4 = -sigma (a decay rate) it is
the generalised eigenproblem

    (T4 - mu T2) z = lam4 (T0 - xi T2) z  (+ the boundary rows),

solved on the Chebyshev integral (tau) formulation of :mod:`chebyshev_reference` (the
same operators; its elastic pencil is the case xi = 0). Written apart from the simulator
and from counterbend.linear: the tests and validation/kelvin_voigt.py hold the
simulator's rates to it. The spectrum accumulates at lam4 = mu/xi (mu_eff -> 0: the
cross-links' own relaxation, at which the sliding decouples from bending).
"""
import numpy as np
import scipy.linalg

from chebyshev_reference import _ops, default_npts_eig

__all__ = ["kelvin_voigt_rates"]


def _pencil(mu, gamma, xi, N):
    """(A, B) over z = (u_0..u_N, c0..c3, Delta0): A z = lam4 B z."""
    op = _ops(N)
    T0, T1, T2, T3, T4 = (np.asarray(op[k], dtype=float) for k in ("T0", "T1", "T2", "T3",
                                                                    "T4"))
    ev0, ev1, intop = (np.asarray(op[k], dtype=float) for k in ("ev0", "ev1", "intop"))
    nz = T0.shape[1]
    n = nz + 1

    def row(v, delta=0.0):
        r = np.zeros(n)
        r[:nz] = v
        r[nz] = delta
        return r

    th0 = ev0 @ T0
    rows_a = [np.hstack([(T4 - mu * T2)[:N + 1], np.zeros((N + 1, 1))])]
    rows_b = [np.hstack([(T0 - xi * T2)[:N + 1], np.zeros((N + 1, 1))])]
    slide = row(ev1 @ T0 - th0, 1.0)                      # Delta0 + theta(1) - theta(0)
    basal = row(intop @ T0 - th0, 1.0)                    # Delta0 + int (theta - theta(0))
    bc_a = [row(th0),
            row(-(ev0 @ T3) + mu * (ev0 @ T1)),
            row(ev1 @ T1),
            row(-(ev1 @ T2)) + mu * slide]
    bc_b = [np.zeros(n), row(xi * (ev0 @ T1)), np.zeros(n), xi * slide]
    if gamma == 0.0:
        bc_a.append(row(np.zeros(nz), 1.0))
        bc_b.append(np.zeros(n))
    else:
        bc_a.append((1.0 - gamma) * mu * row(np.zeros(nz), 1.0) + gamma * mu * basal)
        bc_b.append(gamma * xi * basal)
    A = np.vstack(rows_a + [np.array(bc_a)])
    B = np.vstack(rows_b + [np.array(bc_b)])
    scale = 1.0 / np.maximum(np.abs(A).max(axis=1), 1e-300)
    return A * scale[:, None], B * scale[:, None]


def kelvin_voigt_rates(mu, gamma, xi, n, npts=None):
    """The n slowest decay rates lam4 = -sigma > 0 (ascending) of the Kelvin-Voigt
    bundle, and all the finite real rates found (for the accumulation at mu/xi)."""
    N = default_npts_eig(mu, n) if npts is None else int(npts)
    A, B = _pencil(float(mu), float(gamma), float(xi), N)
    w = scipy.linalg.eig(A, B, right=False)
    ok = np.isfinite(w)
    ok[ok] &= (np.abs(w[ok].imag) <= 1e-8 * np.abs(w[ok])) & (w[ok].real > 0)
    rates = np.sort(w[ok].real)
    if rates.size < n:
        raise RuntimeError("not enough rates found; increase npts")
    return rates[:n], rates
