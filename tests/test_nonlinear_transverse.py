"""Transverse base drive y(0, t) = A sin t: moving-base and hinged-base model,
linear theory, periodic state vs the linear solution."""
import functools
import math

import numpy as np
import pytest

from counterbend.nonlinear import BundleParameters, find_periodic, simulate
from dense_reference import hessian
from dense_reference import resistance as resistance_matrix_dense

from counterbend.nonlinear.model import BundleModel, Model
from counterbend.nonlinear.terms import (Bending, Clamped, DrivenAngle, Pinned, PointLoad,
                                         RFTDrag, Sliding)
from counterbend.nonlinear.terms import drag as D
from counterbend.nonlinear.scenes.transverse import (LinearTransverse, TransverseBase,
                                              TransverseDrive, transverse_analysis)

SP = 4.0
NS = (20, 40, 80)


def _state(N, seed=0):
    return np.random.default_rng(seed).normal(size=N) * 0.7 + np.linspace(0, 1.5, N)


def _drag_coupling(th, zp, zpar, u0):
    """B u0 of R thetadot + B u0 = -grad U (dense reference)."""
    N = th.size
    h = 1.0 / N
    nv = np.stack([-np.sin(th), np.cos(th)], 1)
    tv = np.stack([np.cos(th), np.sin(th)], 1)
    out = np.zeros(N)
    for i in range(N):
        J = np.zeros((2, N))
        J[:, :i] = h * nv[:i].T
        J[:, i] = 0.5 * h * nv[i]
        Z = zp * np.outer(nv[i], nv[i]) + zpar * np.outer(tv[i], tv[i])
        out += h * J.T @ Z @ u0
    return out


# --------------------------------------------------------------------------
# model extensions
# --------------------------------------------------------------------------
def test_bundle_model_is_the_sum_of_its_terms():
    """BundleModel is Model(bending + sliding + load, RFT drag, base conditions): the
    same rhs and Jacobian bit for bit; a zero load or a pinned base changes nothing."""
    N = 17
    th = _state(N)
    for mu, gamma in [(0.0, 0.0), (50.0, 0.4)]:
        m = BundleModel(N, mu, gamma, 3.0, 0.5, lambda t: 0.2)
        g = Model(N, [Bending(N), Sliding(N, mu, gamma)], RFTDrag(N, 3.0, 1.5), Clamped(0.2))
        gz = Model(N, [Sliding(N, mu, gamma), PointLoad(N, (0.0, 0.0)), Bending(N)],
                   RFTDrag(N, 3.0, 1.5), DrivenAngle(lambda t: 0.2), Pinned())
        for other in (g, gz):
            assert np.array_equal(m.rhs(0.3, th), other.rhs(0.3, th))
            assert np.array_equal(m.jac(0.3, th), other.jac(0.3, th))
    m = BundleModel(N, 50.0, 0.4, 3.0, 0.5, lambda t: 0.2)
    assert np.array_equal(m.joint_positions(0.3, th), m.positions(th))
    # the default path never forms an N x N matrix (N = 10^6 would need 8 TB)
    big = BundleModel(10**6, 50.0, 0.4, 3.0, 0.5, lambda t: 0.2)
    y = np.full(10**6, 0.1)
    big.newton_operator(0.0, y, 1e-3).solve(big.rhs(0.0, y))
    assert "hessian" not in big.__dict__


@pytest.mark.parametrize("hinged", [False, True])
@pytest.mark.parametrize("mu,gamma", [(0.0, 0.0), (60.0, 0.0), (30.0, 0.6), (10.0, 1.0)])
def test_moving_and_hinged_base_against_dense_algebra(mu, gamma, hinged):
    """rhs = R^{-1}(-grad U - B u0) (dense), exact Jacobian vs finite differences,
    gradient and reduced Hessian vs the energy, ChainBDF's Newton solve vs dense."""
    N, zp, t = 12, 5.0, 0.9
    m = BundleModel(N, mu, gamma, zp, 0.5, lambda t: 0.2, hinged=hinged,
                    base_motion=TransverseBase(0.3))
    th = _state(N, 2)
    u0 = np.array([0.0, 0.3 * math.cos(t)])
    assert np.allclose(m.base_velocity(t), u0)
    g = m.gradient(t, th)
    R = resistance_matrix_dense(th, zp, 0.5 * zp)
    w = m.rhs(t, th)
    ref = np.linalg.solve(R, -g - _drag_coupling(th, zp, 0.5 * zp, u0))
    assert np.allclose(w, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
    eps = 1e-6
    E = np.eye(N)
    J = m.jac(t, th)
    Jfd = np.array([(m.rhs(t, th + eps * e) - m.rhs(t, th - eps * e)) / (2 * eps) for e in E]).T
    assert np.linalg.norm(J - Jfd) <= 1e-6 * np.linalg.norm(J)
    U = lambda x: sum(m.energies(t, x))
    gfd = np.array([(U(th + eps * e) - U(th - eps * e)) / (2 * eps) for e in E])
    assert np.allclose(g, gfd, atol=1e-7 * np.abs(g).max())
    Hfd = np.array([(m.gradient(t, th + eps * e) - m.gradient(t, th - eps * e)) / (2 * eps)
                    for e in E]).T
    assert np.allclose(hessian(m, t, th), Hfd, atol=1e-6 * np.abs(hessian(m, t, th)).max())
    b = np.random.default_rng(4).normal(size=N)
    for exact in (True, False):
        Jx = J if exact else -np.linalg.solve(R, hessian(m, t, th))
        x_dense = np.linalg.solve(np.eye(N) - 0.013 * Jx, b)
        x = m.newton_operator(t, th, 0.013, exact).solve(b)
        assert np.allclose(x, x_dense, rtol=1e-9, atol=1e-9 * np.abs(x_dense).max())


@pytest.mark.parametrize("mu,gamma", [(0.0, 0.0), (100.0, 0.0), (40.0, 0.5)])
def test_hinged_base_angle_carries_no_moment(mu, gamma):
    """Slaved theta_b: dU/dtheta_b = 0, i.e. the discrete m(0) = 0:
    2 (theta_1 - theta_b)/h + mu sum_i h Delta_i/a = 0; rigid rotations cost
    nothing (zero mode of the reduced Hessian)."""
    N = 15
    m = BundleModel(N, mu, gamma, 1.0, 0.5, None, hinged=True)
    th = _state(N, 5)
    tb = m.base_tangent(0.0, th)
    d, _ = m.sliding(0.0, th)
    assert abs(2 * (th[0] - tb) * N + mu * d.sum() / N) < 1e-10
    H = hessian(m, 0.0, th)
    assert np.allclose(H @ np.ones(N), 0.0, atol=1e-9 * np.abs(H).max())
    assert np.allclose(m.gradient(0.0, th + 0.4), m.gradient(0.0, th), atol=1e-10)
    if mu == 0.0:
        assert tb == th[0]


def test_power_balance_with_moving_base():
    """Virtual work with a moving base: sum F_i.(v_i - u0) + T.thetadot
    = grad U . thetadot, i.e. fluid power = u0 . F_total + dU/dt (the base
    supplies -F_total at velocity u0)."""
    N, t = 14, 0.4
    m = BundleModel(N, 80.0, 0.5, 2.0, 0.5, lambda t: 0.0, base_motion=TransverseBase(0.2))
    th = _state(N, 7)
    w = m.rhs(t, th)
    f, tq = m.drag_forces(t, th, w)
    u0 = m.base_velocity(t)
    v = D.midpoint_velocities(th, w, m.h, u0)
    power = np.sum(f * v) + np.sum(tq * w)      # fluid power on the bundle
    # virtual work: sum F_i . (v_i - u0) + T.w = grad U . w (balance of each theta)
    assert np.isclose(power - u0 @ f.sum(axis=0), m.gradient(t, th) @ w, rtol=1e-10)


# --------------------------------------------------------------------------
# linear theory
# --------------------------------------------------------------------------
@pytest.mark.parametrize("base", ["clamped", "hinged"])
@pytest.mark.parametrize("mu,gamma", [(0.0, 0.0), (100.0, 0.0), (100.0, 1.0), (30.0, 0.4)])
def test_linear_solution_satisfies_ode_and_boundary_conditions(mu, gamma, base):
    A = 0.05
    lin = LinearTransverse(SP, mu, gamma, A, base)
    s = np.linspace(0, 1, 41)
    D = lambda n, x: lin._eval(n, x)
    scale = np.max(np.abs(D(4, s)))
    assert np.max(np.abs(D(4, s) - mu * D(2, s) - 1j * SP**4 * D(0, s))) < 1e-10 * scale
    # derivatives are consistent (finite differences of y~)
    e = 1e-5
    assert np.allclose((D(0, s[1:-1] + e) - D(0, s[1:-1] - e)) / (2 * e), D(1, s[1:-1]),
                       atol=1e-8)
    c = D(0, 1.0) - D(0, 0.0) - D(1, 0.0)
    assert abs(D(0, 0.0) - 1j * A) < 1e-14
    if base == "clamped":
        assert abs(D(1, 0.0)) < 1e-12
    else:
        assert abs(D(2, 0.0) + mu * (1 - gamma) * c) < 1e-10 * scale
    assert abs(D(2, 1.0)) < 1e-10 * scale
    assert abs(D(3, 1.0) - mu * (D(1, 1.0) - D(1, 0.0)) + mu * gamma * c) < 1e-10 * scale
    # real fields: base motion y(0, t) = A sin t
    t = np.linspace(0, 2 * np.pi, 7)
    assert np.allclose(lin.y(0.0, t), A * np.sin(t), atol=1e-14)


def test_linear_low_frequency_limits():
    """Sp -> 0, mu = 0: the clamped bundle translates rigidly with its base;
    the hinged one is a rigid rod whose drag torque about the base vanishes,
    int_0^1 s (u0 + omega s) ds = 0, omega = -3 u0/2: y = A sin t (1 - 3 s/2),
    tip amplitude A/2 in antiphase. Upsilon_x -> 0 in both."""
    A = 0.1
    lin = LinearTransverse(0.05, 0.0, 0.0, A, "clamped")
    assert np.isclose(lin.tip_amplitude, A, rtol=1e-4)
    assert np.isclose(lin.tip_phase, np.pi / 2, atol=1e-4)   # A sin t = A cos(t - pi/2)
    assert abs(lin.upsilon_x()) < 1e-6
    lin = LinearTransverse(0.05, 0.0, 0.0, A, "hinged")
    s = np.linspace(0, 1, 11)
    assert np.allclose(lin.y(s, 0.7), A * np.sin(0.7) * (1 - 1.5 * s), atol=1e-4 * A)
    assert np.isclose(lin.tip_amplitude, A / 2, rtol=1e-4)
    assert np.isclose(lin.tip_phase, -np.pi / 2, atol=1e-4)
    assert abs(lin.upsilon_x()) < 1e-6


# --------------------------------------------------------------------------
# nonlinear periodic state vs the linear theory
# --------------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def periodic(mu, gamma, base, N, A):
    p = BundleParameters(mu=mu, gamma=gamma, Sp=SP)
    scene = TransverseDrive(amplitude=A, base=base, periods=1, start="linear")
    res, info = find_periodic(p, scene, N=N, tol=1e-8 * A, rtol=1e-9, atol=1e-9 * A)
    return res, info


def errors(res, lin):
    out = res.scene_output
    s = res.s
    th = out["harmonic_amplitude"] * np.exp(1j * out["harmonic_phase"])
    tl = lin.theta_tilde(s)
    tip = out["tip_amplitude"] * np.exp(1j * out["tip_phase"])
    A = lin.amplitude
    return np.array([abs(tip - lin.y_tilde(1.0)) / abs(lin.y_tilde(1.0)),
                     np.max(np.abs(th - tl)) / np.max(np.abs(tl)),
                     abs(out["upsilon_x"] - lin.upsilon_x()) / A**2])


# A = 1e-3 (clamped) / 1e-4 (hinged: its larger rotations make the O(A^2)
# nonlinear correction of Upsilon_x/A^2 ~ 100 A^2, measured)
@pytest.mark.parametrize("mu,gamma,base,A", [
    (0.0, 0.0, "clamped", 1e-3), (0.0, 0.0, "hinged", 1e-4),
    (100.0, 0.0, "clamped", 1e-4), (100.0, 0.0, "hinged", 1e-4),
    (100.0, 1.0, "hinged", 1e-4)])
def test_small_amplitude_matches_linear_theory_at_second_order(mu, gamma, base, A):
    """Errors (tip displacement y(1,t) as a complex amplitude, theta's first
    harmonic as a complex amplitude, Upsilon_x/A^2) fall ~4x per doubling of N.
    Measured at N = 80: mu = 0 clamped 1e-3, 1e-3, 1e-2; mu = 100 hinged
    (gamma = 1) 9e-6, 2e-5, 6e-4."""
    lin = LinearTransverse(SP, mu, gamma, A, base)
    errs = []
    for N in NS:
        res, info = periodic(mu, gamma, base, N, A)
        assert info.converged and res.periodicity < 1e-7 * A
        errs.append(errors(res, lin))
    errs = np.array(errs)
    ups = max(abs(lin.upsilon_x() / A**2), 1.0)
    assert errs[-1, 0] < 5e-3 and errs[-1, 1] < 5e-3 and errs[-1, 2] < 2e-3 * ups, errs
    ratios = errs[:-1] / errs[1:]
    floor = np.array([1e-6, 1e-6, 2e-4 * ups])  # below: round-off / nonlinear floor
    ok = (ratios > 3.0) | (errs[1:] < floor)
    assert np.all(ok[-1]) and np.all((ratios[0] > 2.5) | (errs[1:][0] < floor)), (errs, ratios)


def test_from_rest_mirror_and_methods():
    """Start from rest (clamped): a few periods approach the orbit; A -> -A
    mirrors theta and y; ChainBDF agrees with LSODA, for the hinged base too."""
    p = BundleParameters(mu=30.0, gamma=0.5, Sp=3.0)
    kw = dict(N=24, rtol=1e-9, atol=1e-12, n_frames=9)
    a = simulate(p, TransverseDrive(amplitude=0.1, periods=3), method="LSODA", **kw)
    b = simulate(p, TransverseDrive(amplitude=-0.1, periods=3), method="LSODA", **kw)
    assert np.allclose(a.theta, -b.theta, atol=1e-8)
    assert np.allclose(a.positions[..., 1], -b.positions[..., 1], atol=1e-8)
    assert np.isclose(a.upsilon_x, b.upsilon_x, rtol=1e-6)
    assert np.allclose(a.positions[:, 0, 1], 0.1 * np.sin(a.t), atol=1e-12)
    for base in ("clamped", "hinged"):
        sc = TransverseDrive(amplitude=0.1, periods=1, base=base)
        r1 = simulate(p, sc, method="LSODA", **kw)
        r2 = simulate(p, sc, method="ChainBDF", **kw)
        assert r2.stats.method == "ChainBDF"
        assert np.allclose(r1.theta, r2.theta, atol=1e-6)
        assert np.isclose(r1.upsilon_x, r2.upsilon_x, rtol=1e-4)


def test_transverse_upsilon_uses_the_base_velocity():
    """Upsilon_x comes from the period-averaged fluid force with the base
    velocity in the drag (model.drag_forces); without u_0 the mean force is
    wrong at O(A^2)."""
    res, _ = periodic(0.0, 0.0, "clamped", 40, 1e-3)
    lin = LinearTransverse(SP, 0.0, 0.0, 1e-3, "clamped")
    assert abs(res.upsilon_x / lin.upsilon_x() - 1) < 5e-3
    assert lin.upsilon_x() > 0    # the fluid pushes the bundle towards its base
    m = TransverseDrive(amplitude=1e-3, periods=1).build_model(BundleParameters(Sp=SP), 40)
    from counterbend.nonlinear.simulation import spectral_rates
    t = np.linspace(0, 2 * np.pi, 129)
    y = lin.theta(res.s, t[:, None])     # the linear periodic state
    w = spectral_rates(t, y)
    with_u0 = sum(m.drag_forces(ti, yi, wi)[0].sum(axis=0) for ti, yi, wi in
                  zip(t[:-1], y[:-1], w[:-1])) / 128
    without = sum(D.drag_forces(yi, wi, m.h, m.zeta_perp, m.zeta_par, np.zeros(2))[0].sum(axis=0)
                  for yi, wi in zip(y[:-1], w[:-1])) / 128
    ups = lambda fx: -2 * np.pi * fx / (0.5 * SP**2)
    assert abs(ups(with_u0[0]) / lin.upsilon_x() - 1) < 5e-3
    assert abs(ups(without[0]) / lin.upsilon_x() - 1) > 0.1


@pytest.mark.parametrize("kw,match", [
    (dict(base="free"), r"base must be one of \('clamped', 'hinged'\), got 'free'"),
    (dict(periods=0), r"periods must be in \(0, 10000\]"),
    (dict(start="x"), r"start must be one of"),
    (dict(amplitude=np.inf), r"amplitude must be finite"),
    (dict(start="linear", clamp_angle=0.3), r"start 'linear' needs clamp_angle = 0"),
])
def test_transverse_validation(kw, match):
    with pytest.raises(ValueError, match=match):
        TransverseDrive(**kw)


def test_scene_interface():
    s = TransverseDrive()
    p = BundleParameters(Sp=3.0)
    assert s.kind == "transverse" and s.needs == ("mu", "gamma", "Sp", "drag_ratio")
    assert s.zeta_perp(p) == 81.0 and s.stop_tolerance is None
    assert np.isclose(s.t_span[1], 6 * np.pi)
    m = s.build_model(p, 10)
    assert np.allclose(m.joint_positions(0.5, np.zeros(10))[:, 1], 0.05 * np.sin(0.5))
    with pytest.raises(ValueError, match="need t"):
        m.positions(np.zeros(10))
