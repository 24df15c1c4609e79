"""Viscoelastic (Kelvin-Voigt) cross-links, F = mu Delta^ + xi dDelta^/dt (physics.md,
round 3; nonlinear/terms/sliding.py): the internal-dissipation seam of the assembly.

Held to references written apart from the package: a dense (theta, Delta0) formulation
of the friction's equations of motion (below), the Chebyshev tau pencil of the continuum
(tests/kelvin_voigt_reference.py) and counterbend.linear.relaxation_rates(...,
sliding_friction=); the compiled and the interpreted executor run the same assembly.
"""
import numpy as np
import pytest

from counterbend.nonlinear.model import BundleModel
from counterbend.nonlinear.scenes.base import ConstantBase, CosineBase
from counterbend.nonlinear.terms import BaseState, Bending
from dense_reference import resistance
from kelvin_voigt_reference import kelvin_voigt_rates


def dense_gradient(t, y, mu, gamma, amplitude):
    """grad U over q = (theta, Delta0): the bending energy plus (mu/2) sum h_i Delta_i^2 +
    mu (1 - gamma)/(2 gamma) Delta0^2, Delta_i = Delta0 + theta_i - theta_b, theta_b =
    A cos t."""
    n = y.size - 1
    h = np.full(n, 1.0 / n)
    theta, d0 = y[:n], y[n]
    tb = amplitude * np.cos(t)
    delta = d0 + theta - tb
    g = np.zeros(n + 1)
    g[:n] = Bending(n).gradient(theta, BaseState(t, tb, np.zeros(2), np.zeros(2)))
    g[:n] += mu * h * delta
    g[n] = mu * np.sum(h * delta) + mu * (1.0 - gamma) / gamma * d0
    return g


def dense_resistance(theta, xi, zeta_perp, zeta_par):
    """R(theta) + xi P^T diag(h) P over (theta, Delta0), P q' = dDelta_i/dt (rows (e_i, 1))."""
    n = theta.size
    h = np.full(n, 1.0 / n)
    P = np.hstack([np.eye(n), np.ones((n, 1))])
    R = np.zeros((n + 1, n + 1))
    R[:n, :n] = resistance(theta, zeta_perp, zeta_par)
    return R + xi * P.T @ (h[:, None] * P), P.T @ h


def dense_kelvin_voigt_rhs(t, y, mu, gamma, xi, zeta_perp, zeta_par, amplitude):
    """y' = (theta', Delta0') of the bundle with Kelvin-Voigt cross-links, base pinned and
    theta_b = A cos t, dense: (R(theta) + xi P^T diag(h) P) q' = -grad U + xi P^T h
    theta_b' (the dissipation (xi/2) sum h_i (dDelta_i/dt)^2)."""
    R, ph = dense_resistance(y[:-1], xi, zeta_perp, zeta_par)
    tb_rate = -amplitude * np.sin(t)
    return np.linalg.solve(R, -dense_gradient(t, y, mu, gamma, amplitude) + xi * ph * tb_rate)


def test_rates_and_jacobian_match_the_dense_equations_of_motion():
    """A driven base (theta_b' enters the friction), a large state: the assembly's rates
    equal the dense formulation's, its exact Jacobian the rates' finite differences."""
    n, mu, gamma, xi = 12, 30.0, 0.4, 0.2
    model = BundleModel(n, mu, gamma, 1.0, 0.5, CosineBase(0.3), sliding_friction=xi)
    assert model.sliding_coordinate and model.state_size == n + 1
    y = np.random.default_rng(3).uniform(-0.6, 0.6, n + 1)
    t = 0.7
    ref = dense_kelvin_voigt_rhs(t, y, mu, gamma, xi, 1.0, 0.5, 0.3)
    np.testing.assert_allclose(model.rhs(t, y), ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())
    jfd = np.empty((n + 1, n + 1))
    for j in range(n + 1):
        e = np.zeros(n + 1)
        e[j] = 1e-6
        jfd[:, j] = (model.rhs(t, y + e) - model.rhs(t, y - e)) / 2e-6
    np.testing.assert_allclose(model.jac(t, y), jfd, atol=1e-6 * np.abs(jfd).max())


def test_the_modified_newton_operator_inverts_the_dense_one():
    """(I - c J)^{-1} with J = -R_xi^{-1} H over (theta, Delta0), R_xi the resistance with
    the friction, H the energy's Hessian (dense, by differences of the gradient)."""
    n, mu, gamma, xi, c = 10, 50.0, 0.6, 0.5, 0.03
    model = BundleModel(n, mu, gamma, 1.0, 0.5, ConstantBase(0.0), sliding_friction=xi)
    y = np.random.default_rng(5).uniform(-0.4, 0.4, n + 1)
    R, _ = dense_resistance(y[:n], xi, 1.0, 0.5)
    H = np.empty((n + 1, n + 1))
    for j in range(n + 1):
        e = np.zeros(n + 1)
        e[j] = 1e-6
        H[:, j] = (dense_gradient(0.0, y + e, mu, gamma, 0.0)
                   - dense_gradient(0.0, y - e, mu, gamma, 0.0)) / 2e-6
    b = np.random.default_rng(6).standard_normal(n + 1)
    want = np.linalg.solve(np.eye(n + 1) + c * np.linalg.solve(R, H), b)
    np.testing.assert_allclose(model.newton_operator(0.0, y, c).solve(b), want, rtol=1e-6,
                               atol=1e-6 * np.abs(want).max())


@pytest.mark.parametrize("mu, gamma, xi", [(100.0, 0.5, 0.05), (1000.0, 0.7, 1.0),
                                           (100.0, 0.0, 0.05), (100.0, 1.0, 0.05)])
def test_small_amplitude_relaxation_converges_to_the_linear_theory(mu, gamma, xi):
    """The simulator's slowest decay rates (its Jacobian at rest) converge at second order
    in N to counterbend.linear.relaxation_rates(..., sliding_friction=xi), which agrees
    with the Chebyshev pencil of the continuum (also near the accumulation at mu/xi)."""
    from counterbend.linear import relaxation_rates
    lin = -np.asarray(relaxation_rates(mu, gamma, sliding_friction=xi, n_modes=3))
    cheb, _ = kelvin_voigt_rates(mu, gamma, xi, 3)
    np.testing.assert_allclose(lin, cheb, rtol=1e-7)
    errors = []
    for n in (20, 40):
        model = BundleModel(n, mu, gamma, 1.0, 0.5, ConstantBase(0.0), sliding_friction=xi)
        y = model.complete_state(np.zeros(n))
        sim = np.sort(-np.linalg.eigvals(model.jac(0.0, y)).real)[:3]
        errors.append(np.abs(sim / lin - 1.0).max())
    assert errors[1] < 1e-2
    assert 3.5 < errors[0] / errors[1] < 4.5, errors       # second order in N


def test_compiled_and_interpreted_executors_run_the_same_friction():
    """A driven relaxation-size run with friction: CompiledBDF (the compiled assembly)
    and ChainBDF (the same assembly interpreted) take the same steps."""
    from counterbend.nonlinear import Actuation, BundleParameters, simulate
    P = BundleParameters(mu=50.0, gamma=0.5, Sp=4.0, sliding_friction=0.3)
    runs = {m: simulate(P, Actuation(periods=0.3), N=16, method=m, n_frames=4)
            for m in ("CompiledBDF", "ChainBDF")}
    a, b = runs["CompiledBDF"], runs["ChainBDF"]
    assert a.status == b.status == "complete"
    assert a.stats.nfev == b.stats.nfev
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-12)


def test_zero_friction_is_the_elastic_bundle():
    """xi = 0 packs no coordinate and gives the elastic model's rates bit for bit."""
    n = 9
    y = np.random.default_rng(1).uniform(-0.5, 0.5, n)
    a = BundleModel(n, 20.0, 0.3, 1.0, 0.5, CosineBase(0.2))
    b = BundleModel(n, 20.0, 0.3, 1.0, 0.5, CosineBase(0.2), sliding_friction=0.0)
    assert not b.sliding_coordinate
    assert np.array_equal(a.rhs(0.4, y), b.rhs(0.4, y))


RELAX_XI = """[bundle]
mu = 40.0
gamma = 0.5
sliding_friction = 0.2

[scene]
kind = "relaxation"
duration = 0.01

[numerics]
N = 12

[output]
frames = 3
observables = ["sliding"]
"""


def test_a_scene_file_sets_the_friction_and_the_trajectory_file_keeps_it(tmp_path,
                                                                         monkeypatch):
    """[bundle] sliding_friction reaches the model; the run's file stores it (an elastic
    run's file has no such attribute) and is read back to the same parameters, and a
    restart from its last frame takes the basal sliding coordinate from the frames."""
    import h5py
    from counterbend.nonlinear.cli import main
    from counterbend.nonlinear.h5md import load
    from counterbend.nonlinear.scenefile import SceneFileError, load_scene_text
    spec = load_scene_text(RELAX_XI, "kv.toml")
    assert spec.params.sliding_friction == 0.2
    monkeypatch.chdir(tmp_path)
    (tmp_path / "kv.toml").write_text(RELAX_XI)
    assert main(["run", "kv.toml", "--quiet"]) == 0
    res = load(tmp_path / "kv.h5")
    assert res.status == "complete" and res.params == spec.params
    with h5py.File(tmp_path / "kv.h5", "r") as f:
        assert f["parameters"].attrs["sliding_friction"] == 0.2
    y = res.scene.state_from_frame(res, -1)
    assert y.size == 13 and y[-1] == pytest.approx(float(res.basal_sliding[-1]))
    with pytest.raises(SceneFileError, match=r"\[bundle\] sliding_friction.*\[0, 10000\]"):
        load_scene_text(RELAX_XI.replace("0.2", "-1.0"), "kv.toml")


def test_a_base_angle_the_friction_cannot_carry_is_refused_in_one_line():
    """The hinged base (theta_b slaved by a torque balance with no drag) cannot take the
    friction of the basal sliding rate: refused, naming the field."""
    from counterbend.nonlinear.model import BundleModel
    with pytest.raises(ValueError, match="sliding friction needs a base angle") as exc:
        BundleModel(8, 10.0, 0.5, 1.0, 0.5, ConstantBase(0.0), hinged=True,
                    sliding_friction=0.1)
    assert "\n" not in str(exc.value)


@pytest.mark.slow     # free base x friction: a program of its own; each runs by default
def test_a_free_swimmer_with_friction_borders_the_head_and_the_basal_sliding():
    """The free head's phidot and u_0 and the basal sliding's rate bordered together: the
    exact Jacobian equals the rates' differences and the exact Newton operator inverts
    I - c J; compiled and interpreted take the same steps."""
    from counterbend.nonlinear import BundleParameters, simulate
    from counterbend.nonlinear.scenes.base import scene_initial_state, scene_model
    from counterbend.nonlinear.scenes.swimmer import Swimmer
    P = BundleParameters(mu=50.0, gamma=0.5, Sp=4.0, sliding_friction=0.3)
    scene = Swimmer(periods=0.2)
    model = scene_model(scene, P, 16)
    y = scene_initial_state(scene, P, 16)
    assert model.sliding_coordinate and y.size == model.state_size == 16 + 3 + 1
    y = y + 1e-2 * np.random.default_rng(0).standard_normal(y.size)
    jfd = np.empty((y.size, y.size))
    for j in range(y.size):
        e = np.zeros(y.size)
        e[j] = 1e-6
        jfd[:, j] = (model.rhs(0.3, y + e) - model.rhs(0.3, y - e)) / 2e-6
    J = model.jac(0.3, y)
    np.testing.assert_allclose(J, jfd, atol=1e-7 * np.abs(jfd).max())
    b = np.random.default_rng(1).standard_normal(y.size)
    np.testing.assert_allclose(model.newton_operator(0.3, y, 1e-2, exact=True).solve(b),
                               np.linalg.solve(np.eye(y.size) - 1e-2 * J, b), atol=1e-10)
    a, c = (simulate(P, scene, N=16, method=m, n_frames=3) for m in ("CompiledBDF", "ChainBDF"))
    assert a.status == c.status == "complete" and a.stats.nfev == c.stats.nfev
    np.testing.assert_allclose(a.theta, c.theta, rtol=0, atol=1e-12)
