"""The README's worked example of a new physical ingredient: a uniform body force
(nonlinear/terms/body_force.py), used through a scene of its own."""
from dataclasses import dataclass

import numpy as np
import pytest

from dense_reference import hessian

from counterbend.nonlinear import BundleParameters, Relaxation, simulate
from counterbend.nonlinear.grid import segment_grid
from counterbend.nonlinear.model import Model
from counterbend.nonlinear.terms import Bending, Clamped, RFTDrag, Sliding
from counterbend.nonlinear.terms.body_force import BodyForce


@dataclass(frozen=True)
class Sedimenting(Relaxation):
    """A clamped bundle relaxing under its own weight (force density -weight e_y)."""

    weight: float = 0.01
    kind = "sedimenting"

    def build_model(self, params, N, lengths=None):   # lengths: the segment grid
        zp = self.zeta_perp(params)
        return Model(N, [Bending(N, lengths), Sliding(N, params.mu, params.gamma, lengths),
                         BodyForce(N, (0.0, -self.weight), lengths)],
                     RFTDrag(N, zp, params.drag_ratio * zp, lengths), Clamped(self.clamp_angle))


@pytest.mark.parametrize("graded", [False, True])
# mu = 0 (no Sliding term) is a program of its own: the slow step (tests/conftest.py)
@pytest.mark.parametrize("mu,gamma", [pytest.param(0.0, 0.0, marks=pytest.mark.slow), (50.0, 0.5)])
def test_body_force_gradient_hessian_jacobian(mu, gamma, graded):
    N = 11
    lengths = segment_grid(N, "graded", 500.0, 6.0) if graded else None
    m = Sedimenting(weight=0.7).build_model(BundleParameters(mu=mu, gamma=gamma), N, lengths)
    th = np.random.default_rng(3).normal(size=N) * 0.5 + np.linspace(0, 1, N)
    U = lambda x: sum(m.energies(0.0, x)) + m.load_potential(0.0, x)
    eps = 1e-6
    E = np.eye(N)
    g = m.gradient(0.0, th)
    assert np.allclose(g, [(U(th + eps * e) - U(th - eps * e)) / (2 * eps) for e in E],
                       atol=1e-7 * np.abs(g).max())
    Hfd = np.array([(m.gradient(0.0, th + eps * e) - m.gradient(0.0, th - eps * e)) / (2 * eps)
                    for e in E]).T
    assert np.allclose(hessian(m, 0.0, th), Hfd, atol=1e-6 * np.abs(Hfd).max())
    J = m.jac(0.0, th)
    Jfd = np.array([(m.rhs(0.0, th + eps * e) - m.rhs(0.0, th - eps * e)) / (2 * eps)
                    for e in E]).T
    assert np.linalg.norm(J - Jfd) <= 1e-6 * np.linalg.norm(J)
    b = np.ones(N)
    x = m.newton_operator(0.0, th, 0.01, True).solve(b)
    assert np.allclose(x, np.linalg.solve(np.eye(N) - 0.01 * J, b), rtol=1e-9)


@pytest.mark.slow      # no cross-links: a program of its own; the body force runs by default
@pytest.mark.parametrize("grid", ["uniform", "graded"])
def test_sedimenting_cantilever_matches_beam_theory(grid):
    """Small weight, no cross-links: the static cantilever theta(s) = -w (1 - (1 - s)^3)/6
    (tip slope w L^3 / 6 E), reached at second order in h (on a graded grid too, compared
    at its true midpoints); U + energy_load never rises."""
    w = 1e-3
    errs = []
    for N in (20, 40):
        res = simulate(BundleParameters(mu=0.0, gamma=0.0), Sedimenting(weight=w, duration=3.0,
                                                                        initial=("arc", 0.0)),
                       N=N, rtol=1e-9, atol=1e-13, n_frames=31, observables=("energies",),
                       grid=grid)
        s = res.s
        ref = -w * (1 - (1 - s) ** 3) / 6
        errs.append(np.max(np.abs(res.theta[-1] - ref)) / (w / 6))
        P = res.energy + res.energy_load
        assert np.all(np.diff(P) <= 1e-12 * np.abs(P).max())
    assert errs[1] < 2e-3 and errs[0] / errs[1] > 3.0          # O(h^2)
