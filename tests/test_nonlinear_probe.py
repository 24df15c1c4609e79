"""Probe scene: point force on a clamped bundle, static equilibrium and counterbend."""
import functools

import numpy as np
import pytest
from scipy.integrate import trapezoid     # np.trapezoid needs numpy >= 2

from counterbend.nonlinear import BundleParameters, simulate
from counterbend.nonlinear.model import BundleModel
from counterbend.nonlinear.grid import segment_grid
from counterbend.nonlinear.terms import loads as K
from dense_reference import hessian
from dense_reference import resistance as resistance_matrix_dense
from counterbend.nonlinear.scenes.probe import (Probe, balance_residual, linear_probe_shape,
                                         newton_equilibrium)

KW = dict(rtol=1e-8, atol=1e-10, n_frames=21)


@functools.lru_cache(maxsize=None)
def run(mu, gamma, force, position=0.5, N=40, polish=True, method="LSODA"):
    p = BundleParameters(mu=mu, gamma=gamma)
    scene = Probe(force=force, position=position, polish=polish)
    res = simulate(p, scene, N=N, method=method, **KW)
    return res, scene.build_model(p, N)


@pytest.mark.parametrize("kw,match", [
    (dict(position=1.5), r"position must be in \(0, 1\], got 1.5"),
    (dict(position=0.0), r"position must be in \(0, 1\]"),
    (dict(force=(1.0,)), r"force must be a pair"),
    (dict(force=(np.nan, 1.0)), r"force Fx must be finite"),
    (dict(duration=-1.0), r"duration must be in \(0, 10000\]"),
    (dict(tolerance=2.0), r"tolerance must be in \[1e-12, 1\)"),
    (dict(clamp_angle="x"), r"clamp_angle must be a real number"),
])
def test_probe_validation(kw, match):
    with pytest.raises(ValueError, match=match):
        Probe(**kw)


def test_scene_interface():
    s = Probe(force=(0.3, -2.0), position=0.7, tolerance=1e-6)
    assert s.kind == "probe" and s.needs == ("mu", "gamma", "drag_ratio")
    assert np.isclose(s.stop_tolerance, 1e-6 * np.hypot(0.3, 2.0))
    assert s.zeta_perp(BundleParameters()) == 1.0 and s.t_span == (0.0, s.duration)
    assert np.all(s.initial_state(BundleParameters(), 7) == 0.0)


# mu = 0 (no Sliding term) is a program of its own: the slow step (tests/conftest.py)
@pytest.mark.parametrize("mu,gamma", [pytest.param(0.0, 0.0, marks=pytest.mark.slow),
                                      (60.0, 0.0), (30.0, 0.7)])
@pytest.mark.parametrize("sp", [0.37, 0.5, 1.0])
def test_load_gradient_hessian_and_jacobian(mu, gamma, sp):
    """grad and Hessian of U - F.r_p against finite differences of the energy
    (load_potential), the exact Jacobian against finite differences of rhs."""
    N = 11
    m = BundleModel(N, mu, gamma, 1.0, 0.5, lambda t: 0.1, point_force=(0.7, -1.3),
                    force_position=sp)
    th = np.random.default_rng(1).normal(size=N) * 0.6 + np.linspace(0, 1.2, N)
    U = lambda x: sum(m.energies(0.0, x)) + m.load_potential(0.0, x)
    eps = 1e-6
    E = np.eye(N)
    g = m.potential_gradient(0.0, th)
    gfd = np.array([(U(th + eps * e) - U(th - eps * e)) / (2 * eps) for e in E])
    assert np.allclose(g, gfd, atol=1e-7 * np.abs(g).max())
    Hfd = np.array([(m.potential_gradient(0.0, th + eps * e)
                     - m.potential_gradient(0.0, th - eps * e)) / (2 * eps) for e in E]).T
    assert np.allclose(hessian(m, 0.0, th), Hfd, atol=1e-6 * np.abs(Hfd).max())
    w = m.rhs(0.0, th)
    R = resistance_matrix_dense(th, 1.0, 0.5)
    assert np.allclose(w, np.linalg.solve(R, -g), rtol=1e-10, atol=1e-12 * np.abs(w).max())
    J = m.jac(0.0, th)
    Jfd = np.array([(m.rhs(0.0, th + eps * e) - m.rhs(0.0, th - eps * e)) / (2 * eps)
                    for e in E]).T
    assert np.linalg.norm(J - Jfd) <= 1e-6 * np.linalg.norm(J)


@pytest.mark.parametrize("graded", [False, True])
def test_load_point_and_generalised_force(graded):
    N = 8
    th = np.linspace(0.1, 1.0, N)
    h = segment_grid(N, "graded", 300.0, 5.0) if graded else np.full(N, 1.0 / N)
    joints = np.concatenate([[0.0], np.cumsum(h)])
    for sp in (0.3, 0.5, 1.0):
        x, y = K.load_point(th, h, sp)
        # r_p by integrating the piecewise-constant tangent up to s_p
        s = np.linspace(0, sp, 20001)
        seg = np.minimum(np.searchsorted(joints, s, side="right") - 1, N - 1)
        ref = trapezoid(np.stack([np.cos(th[seg]), np.sin(th[seg])]), s, axis=1)
        assert np.allclose([x, y], ref, atol=1e-4)
        F = np.array([0.4, -0.9])
        Q = K.point_load(th, h, sp, F)
        eps = 1e-7
        Qfd = [(F @ np.array(K.load_point(th + eps * e, h, sp))
                - F @ np.array(K.load_point(th - eps * e, h, sp))) / (2 * eps) for e in np.eye(N)]
        assert np.allclose(Q, Qfd, atol=1e-8)
        k = int(np.searchsorted(joints, sp - 1e-12)) - 1
        # (a load exactly on a joint may sit on the next segment at a round-off lever)
        assert np.all(np.abs(Q[k + 1:]) <= 1e-14) and Q[k] != 0.0


def test_potential_energy_never_increases_and_run_stops():
    res, m = run(100.0, 0.0, (0.5, 2.0))
    assert res.status.startswith("stopped")
    out = res.scene_output
    assert out["converged"] and out["static_residual"] < Probe().stop_tolerance * np.hypot(0.5, 2)
    P = np.array([sum(m.energies(t, th)) + m.load_potential(t, th)
                  for t, th in zip(res.t, res.theta)])
    assert np.isclose(P[0], -0.5 * 0.5) and P[-1] < P[0]     # -F.r_p of the straight bundle
    assert np.all(np.diff(P) <= 1e-10 * abs(P[-1]))


@pytest.mark.parametrize("mu,gamma,sp", [(100.0, 0.0, 0.5), (100.0, 1.0, 0.5), (30.0, 0.5, 0.73),
                                         pytest.param(0.0, 0.0, 1.0, marks=pytest.mark.slow)])
def test_static_balance_identity(mu, gamma, sp):
    """At the equilibrium, for every joint j:
    M_j + mu sum_{i>=j} h Delta_i = ((r_p - r_j) x F)_z before s_p, 0 beyond
    (exact in the discrete model; module docstring of counterbend.nonlinear.probe).
    The polished equilibrium satisfies it to round-off, the integrated state
    to the stop tolerance."""
    F = (0.8, 2.5)
    res, m = run(mu, gamma, F, sp)
    out = res.scene_output
    assert out["newton_polished"] and out["balance_residual"] < 1e-11
    raw, _ = run(mu, gamma, F, sp, polish=False)
    th = raw.scene_output["equilibrium_theta"]
    r, scale = balance_residual(m, th)
    assert np.max(np.abs(r)) / scale < 1e-4
    # polishing moves the integrated state by no more than the stop criterion allows
    assert out["newton_correction"] < 1e-5
    assert np.allclose(out["equilibrium_theta"], th, atol=1e-5)
    # contact force: the fluid carries nothing at rest, total moment about the base
    assert abs(r[0]) / scale < 1e-4


@pytest.mark.parametrize("mu,gamma,sp", [(0.0, 0.0, 0.5), (100.0, 0.0, 0.5),
                                         (100.0, 1.0, 0.5), (40.0, 0.5, 0.8)])
def test_small_force_matches_linear_static_solution_at_second_order(mu, gamma, sp):
    """theta'' - mu theta = -mu gamma I - Fy H(s_p - s), theta(0) = 0, theta'(1) = 0."""
    Fy = 1e-4
    lin = linear_probe_shape(mu, gamma, sp, Fy)
    errs = []
    for N in (20, 40, 80):
        res, _ = run(mu, gamma, (0.0, Fy), sp, N=N)
        s = res.s
        errs.append(np.max(np.abs(res.scene_output["equilibrium_theta"] - lin(s)))
                    / np.max(np.abs(lin(s))))
    errs = np.array(errs)
    # measured at N = 80: 1e-5 (mu = 0) .. 1e-3 (mu = 100, gamma = 0)
    assert errs[-1] < 3e-3, errs
    ratios = errs[:-1] / errs[1:]
    # N = 20 is pre-asymptotic for mu = 100 (cross-link length = two segments):
    # measured 3.27 then 3.65
    assert ratios[0] > 3.0 and ratios[-1] > 3.5 and np.all(ratios < 4.8), ratios


def test_large_force_converges_at_second_order():
    """Self-convergence of the load point and tip positions at a large load."""
    F = (1.0, 60.0)   # mu = 100: max angle 0.47 rad, a counterbent distal half
    pts = []
    for N in (20, 40, 80, 160):
        res, _ = run(100.0, 0.0, F, 0.5, N=N, method="auto")
        out = res.scene_output
        pts.append(np.concatenate([out["tip_position"], out["load_point"]]))
    pts = np.array(pts)
    d = np.max(np.abs(np.diff(pts, axis=0)), axis=1)
    ratios = d[:-1] / d[1:]
    assert np.all(ratios > 3.3) and np.all(ratios < 4.7), ratios
    # genuinely nonlinear: angles well beyond the linear regime
    assert np.max(res.scene_output["equilibrium_theta"]) > 0.3
    assert res.scene_output["counterbend"]


def test_counterbend_beyond_a_mid_length_probe():
    """mu = 100: the part beyond the probe bends back. Strong without basal
    sliding (gamma = 0), much weaker relative to the loaded bending with free
    basal sliding (gamma = 1), absent for a tip force (measured N = 40: turning
    ratios 0.986 and 0.102, N = 80: 0.987 and 0.103; reversed / peak curvature 0.50 and
    0.09)."""
    F = (0.0, 2.0)
    strong = run(100.0, 0.0, F, 0.5)[0].scene_output
    weak = run(100.0, 1.0, F, 0.5)[0].scene_output
    tip = run(100.0, 0.0, F, 1.0)[0].scene_output
    eb = run(0.0, 0.0, F, 0.5)[0].scene_output
    assert strong["counterbend"] and weak["counterbend"]
    assert strong["counterbend_ratio"] > 0.5 and weak["counterbend_ratio"] < 0.2
    # the turning ratio is a converged number, not a discretisation artefact
    fine = run(100.0, 0.0, F, 0.5, N=80)[0].scene_output
    assert abs(fine["counterbend_ratio"] - strong["counterbend_ratio"]) < 2e-3
    assert weak["reversed_curvature_ratio"] < 0.3 * strong["reversed_curvature_ratio"]
    assert not tip["counterbend"] and tip["curvature_sign_changes"].size == 0
    assert np.all(tip["curvature"] > 0)
    # Euler-Bernoulli: straight beyond the probe, no reversal
    assert not eb["counterbend"] and eb["reversed_curvature"] == 0.0
    # one sign change, before the probe (the reversal starts inside the loaded part)
    sc = strong["curvature_sign_changes"]
    assert sc.size == 1 and 0.0 < sc[0] < 0.5
    assert strong["curvature"].shape == (39,) and strong["equilibrium_positions"].shape == (41, 2)
    assert strong["equilibrium_sliding"].shape == (40,)


def test_mirror_and_methods():
    a = run(50.0, 0.5, (0.3, 1.5), 0.6, N=30)[0].scene_output
    b = run(50.0, 0.5, (0.3, -1.5), 0.6, N=30)[0].scene_output
    assert np.allclose(a["equilibrium_theta"], -b["equilibrium_theta"], atol=1e-10)
    c = run(50.0, 0.5, (0.3, 1.5), 0.6, N=30, method="ChainBDF")[0]
    assert c.stats.method == "ChainBDF" and c.status.startswith("stopped")
    assert np.allclose(c.scene_output["equilibrium_theta"], a["equilibrium_theta"], atol=1e-10)


def test_newton_equilibrium_from_the_straight_state_small_force():
    m = Probe(force=(0.0, 1e-3)).build_model(BundleParameters(mu=10.0), 20)
    th, ok, it = newton_equilibrium(m, np.zeros(20))
    assert ok and np.max(np.abs(m.potential_gradient(0.0, th))) < 1e-15


def test_probe_frames_record_the_load_potential():
    """U - F.r_p is the Lyapunov function of the probe run: recorded per frame, it never increases."""
    p = BundleParameters(mu=100.0, gamma=0.0)
    res = simulate(p, Probe(force=(0.0, 2.0), position=0.5, duration=0.1), N=30, n_frames=41,
                   rtol=1e-9, atol=1e-12)
    total = res.energy + res.energy_load
    assert res.energy_load[0] == pytest.approx(0.0, abs=1e-12) and res.energy_load[-1] < 0
    assert np.all(np.diff(total) <= 1e-9 * np.abs(total).max())
