"""A physical ingredient of your own, from your own script: a tether.

A linear spring pulls the bundle's tip r_N towards a fixed anchor a::

    V = k/2 |r_N - a|^2,       r_N = r_0 + sum_j h_j t_j,   t_j = (cos theta_j, sin theta_j),

    dV/dtheta_i = k h_i n_i . (r_N - a),                     n_i = (-sin theta_i, cos theta_i),
    d2V/dtheta_i dtheta_j = k h_i h_j n_i . n_j - delta_ij k h_i t_i . (r_N - a):

a state-dependent diagonal plus a state-dependent rank-2 part, sum over the two components
c of k (h n_c)(h n_c)^T. The term is a ``Term`` subclass whose class declares its numba
kernels (``TermKernels``); ``scene.using(Tether, ...)`` adds it to any scene, and method
"auto" runs it compiled (CompiledBDF). The run relaxes a clamped bundle to its tethered
equilibrium, and the script checks it against an independent static solution: the
minimum of the discrete energy written out below (bending with the half-segment clamp
spring, cross-links with the slaved basal sliding, the tether), found by scipy.optimize.

Run it from any directory: ``python user_term.py``. It prints one line.
"""
import math

import numba
import numpy as np
from scipy.optimize import minimize, root

from counterbend.nonlinear import BundleParameters, Relaxation, simulate
from counterbend.nonlinear.terms import Term, TermKernels

__all__ = ["Tether", "energy", "main"]


# -- the kernels: fixed signatures (t, y, b, h, q, out); b = (theta_b, x_0, y_0, ...), q = packed()
@numba.njit(cache=True)
def _tip_offset(y, b, h, q):
    """r_N - a."""
    dx = b[1] - q[1]
    dy = b[2] - q[2]
    for j in range(h.shape[0]):
        dx += h[j] * math.cos(y[j])
        dy += h[j] * math.sin(y[j])
    return dx, dy


@numba.njit(cache=True)
def tether_gradient(t, y, b, h, q, out):
    dx, dy = _tip_offset(y, b, h, q)
    for i in range(h.shape[0]):
        out[i] += q[0] * h[i] * (-math.sin(y[i]) * dx + math.cos(y[i]) * dy)


@numba.njit(cache=True)
def tether_stiffness(t, y, b, h, q, out):
    dx, dy = _tip_offset(y, b, h, q)
    for i in range(h.shape[0]):
        out[i] -= q[0] * h[i] * (math.cos(y[i]) * dx + math.sin(y[i]) * dy)


@numba.njit(cache=True)
def tether_low_rank(t, y, b, h, q, u, s):
    for i in range(h.shape[0]):
        u[0, i] = -h[i] * math.sin(y[i])
        u[1, i] = h[i] * math.cos(y[i])
    s[0] = q[0]
    s[1] = q[0]


class Tether(Term):
    """A spring of stiffness ``stiffness`` (E/L^2) from the tip to ``anchor`` (units L)."""

    kernels = TermKernels(gradient=tether_gradient, stiffness=tether_stiffness,
                          low_rank=tether_low_rank, rank=2)

    def __init__(self, N, stiffness=10.0, anchor=(0.8, 0.4), lengths=None):
        super().__init__(N, lengths)
        self.stiffness = float(stiffness)
        self.anchor = tuple(float(v) for v in anchor)
        if not (self.stiffness >= 0.0 and math.isfinite(self.stiffness)):
            raise ValueError(f"stiffness must be in [0, inf), got {stiffness!r}")

    def packed(self):
        return (self.stiffness, *self.anchor)

    def energies(self, theta, base):
        b = np.array([base.theta_b, *base.position])
        dx, dy = _tip_offset(np.asarray(theta, float), b, self.h, np.array(self.packed()))
        return {"load": 0.5 * self.stiffness * (dx * dx + dy * dy)}


# -- the independent static solution: the discrete energy, written out once more ----------
def energy(theta, N, mu, gamma, k, anchor):
    """U_b + U_s + U_0 + V of the clamped (theta_b = 0) uniform chain, and its gradient."""
    h = 1.0 / N
    dtheta = np.diff(theta)
    ub = theta[0] ** 2 / h + 0.5 * np.sum(dtheta ** 2) / h
    integral = h * np.sum(theta)
    us = 0.5 * mu * (h * np.sum(theta ** 2) - gamma * integral ** 2)
    tip = h * np.array([np.sum(np.cos(theta)), np.sum(np.sin(theta))]) - np.asarray(anchor)
    v = 0.5 * k * tip @ tip
    g = np.zeros(N)
    g[0] += 2.0 * theta[0] / h
    g[:-1] -= dtheta / h
    g[1:] += dtheta / h
    g += mu * (h * theta - gamma * h * integral)
    g += k * h * (-np.sin(theta) * tip[0] + np.cos(theta) * tip[1])
    return ub + us + v, g


def main():
    N, mu, gamma, k, anchor = 40, 30.0, 0.5, 40.0, (0.55, 0.6)
    params = BundleParameters(mu=mu, gamma=gamma)
    scene = Relaxation(initial=("arc", 0.0), duration=4.0).using(Tether, stiffness=k,
                                                                  anchor=anchor)
    kw = dict(N=N, rtol=1e-10, atol=1e-12, n_frames=2, grid="uniform")
    auto = simulate(params, scene, method="auto", **kw)
    interp = simulate(params, scene, method="ChainBDF", **kw)
    theta = auto.theta[-1]
    # from the straight bundle, as the run: the minimum it relaxes to (BFGS on the energy,
    # then grad U = 0 to round-off: the energy's own round-off stalls BFGS near 1e-8)
    args = (N, mu, gamma, k, anchor)
    guess = minimize(energy, np.zeros(N), args=args, jac=True, method="BFGS").x
    found = root(lambda x: energy(x, *args)[1], guess, method="hybr", tol=1e-14)
    static = found.x
    residual = float(np.max(np.abs(energy(static, *args)[1])))
    agree = float(np.max(np.abs(theta - interp.theta[-1])))
    error = float(np.max(np.abs(theta - static)))
    ok = residual < 1e-10 and agree <= 1e-8 and error <= 1e-6
    print(f"method {auto.stats.method}: agrees with ChainBDF (interpreted) to {agree:.1e}, "
          f"with the static minimum of the energy (scipy.optimize) to {error:.1e} rad: "
          f"{'OK' if ok else 'FAILED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
