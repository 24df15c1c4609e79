"""The linear actuation solution: ODE, boundary conditions, limits, independent references."""
import numpy as np
import pytest

import mp_reference as mpref
from counterbend.linear import PAPER_AMPLITUDE, actuation, propulsive_force
from counterbend.linear import _quadrature

RNG = np.random.default_rng(20171)
CASES = [(Sp, mu, g) for Sp in (0.01, 0.7, 4.0, 30.0, 100.0)
         for mu in (0.0, 1.0, 100.0, 1e4, 1e6) for g in (0.0, 0.37, 1.0)]


def _scale(*terms):
    return sum(np.abs(t) for t in terms) + 1e-300


@pytest.mark.parametrize("Sp,mu,gamma", CASES)
def test_solution_satisfies_ode_and_all_boundary_conditions(Sp, mu, gamma):
    A = 0.3
    sol = actuation(Sp, mu, gamma, A)
    q = 1j * Sp ** 4
    grid = np.linspace(0, 1, 401)
    size = {k: np.max(np.abs(sol.derivative(grid, k))) + 1e-300 for k in range(4)}
    size_y = np.max(np.abs(sol.y_tilde(grid)))
    # ODE in integrated form between random points a < b:
    # D3(b) - D3(a) = mu (D1(b) - D1(a)) + q int_a^b theta,  Dk = k-th derivative
    a, b = np.sort(RNG.random((2, 20)), axis=0)
    d3 = sol.derivative(b, 3) - sol.derivative(a, 3)
    d1 = mu * (sol.derivative(b, 1) - sol.derivative(a, 1))
    integ = q * (sol.y_tilde(b) - sol.y_tilde(a))
    assert np.max(np.abs(d3 - d1 - integ)) / (size[3] + mu * size[1] + abs(q) * size_y) < 1e-8
    zero, one = np.array([0.0]), np.array([1.0])
    # base angle, pinned base, torque-free tip, force-free tip (non-local)
    assert abs(sol.theta_tilde(zero)[0] - A) < 1e-14
    base = -sol.derivative(zero, 3)[0] + mu * sol.derivative(zero, 1)[0]
    assert abs(base) / (size[3] + mu * size[1]) < 1e-8
    assert abs(sol.derivative(one, 1)[0]) / size[1] < 1e-8
    I = sol.y_tilde(one)[0] - A                       # int_0^1 (theta - theta(0))
    F1 = mu * ((sol.theta_tilde(one)[0] - A) - gamma * I)
    tip_force = -sol.derivative(one, 2)[0] + F1
    force_scale = size[2] + mu * np.max(np.abs(sol.theta_tilde(grid) - A))
    assert abs(tip_force) / force_scale < 1e-8


def test_euler_bernoulli_low_sp_law():
    # exact leading order (7 pi / 360) A^2 Sp^6 at mu = 0, corrections O(Sp^4)
    for Sp in (1e-3, 1e-2, 0.05):
        A = PAPER_AMPLITUDE
        law = 7 * np.pi / 360 * A ** 2 * Sp ** 6
        assert propulsive_force(Sp, 0.0, 0.0, A) == pytest.approx(law, rel=4 * Sp ** 4 + 1e-12)


@pytest.mark.parametrize("mu,gamma", [(0, 0), (10, 0.5), (100, 0), (100, 1), (1e3, 0.2)])
def test_high_sp_limit(mu, gamma):
    limit = np.pi * (1 - 1 / np.sqrt(2))
    errs = [abs(propulsive_force(Sp, mu, gamma, 1.0) / limit - 1) for Sp in (60.0, 120.0, 400.0, 1000.0)]
    assert errs[-1] < 2e-3
    assert all(later <= earlier + 1e-9 for earlier, later in zip(errs, errs[1:]))


def test_sign_convention_and_scaling():
    sp = np.linspace(0.2, 20, 60)
    u = propulsive_force(sp, 0.0, 0.0, 1.0)
    assert np.all(u > 0), "mu = 0 pushes the bundle towards its base at every Sp"
    assert propulsive_force(4.0, 100.0, 0.0, 1.0) < 0, "strong counterbend reverses propulsion"
    assert propulsive_force(3.0, 10.0, 0.3, 0.2) == pytest.approx(
        propulsive_force(3.0, 10.0, 0.3, 1.0) * 0.04, rel=1e-13)


def test_broadcasting_shapes():
    out = propulsive_force(np.array([1.0, 2.0, 4.0]), np.array([[0.0], [100.0]]), 0.5)
    assert out.shape == (2, 3)
    assert out[1, 2] == pytest.approx(propulsive_force(4.0, 100.0, 0.5), rel=1e-14)
    assert isinstance(propulsive_force(4.0, 100.0, 0.5), float)


def test_against_high_precision_reference():
    """130-digit mpmath closed form with plain exponentials (tests/mp_reference.py)."""
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(25):
        Sp = 10 ** rng.uniform(-3, 2)
        mu = 0.0 if rng.random() < 0.2 else 10 ** rng.uniform(-2, 4)
        g = rng.choice([0.0, 1.0, rng.random()])
        ref = mpref.upsilon_x(Sp, mu, g, dps=130)
        worst = max(worst, abs(propulsive_force(Sp, mu, g, 1.0) / ref - 1))
    assert worst < 1e-10


@pytest.mark.parametrize("Sp,mu,gamma", [(1.356, 2.911e6, 1.0), (0.9, 6.75e6, 0.5)])
def test_against_high_precision_reference_thin_boundary_layer(Sp, mu, gamma):
    ref = mpref.upsilon_x(Sp, mu, gamma, dps=int(np.sqrt(mu) / 2.3) + 60)
    assert propulsive_force(Sp, mu, gamma, 1.0) == pytest.approx(ref, rel=1e-10)


def test_theta_tilde_against_high_precision_reference():
    sol = actuation(4.0, 100.0, 0.3, 1.0)
    for s in (0.0, 0.013, 0.5, 0.97, 1.0):
        assert sol.theta_tilde(np.array([s]))[0] == pytest.approx(
            mpref.theta_tilde(4.0, 100.0, 0.3, 1.0, s), rel=1e-11, abs=1e-12)


@pytest.mark.parametrize("Sp,mu,gamma", [(4, 100, 0), (0.5, 1e8, 1.0), (100, 1e8, 0.5), (30, 1e4, 0)])
def test_closed_form_matches_direct_quadrature(Sp, mu, gamma):
    """-pi Sp^2 int Re(-i y~ conj theta~) by graded Gauss quadrature of the solution."""
    sol = actuation(Sp, mu, gamma, 1.0)
    width = 1 / abs(np.sqrt(0.5 * (mu + np.sqrt(mu * mu + 4j * Sp ** 4))))
    x, w = _quadrature.graded_rule(width)
    direct = -np.pi * Sp ** 2 * np.sum(w * np.real(-1j * sol.y_tilde(x) * np.conj(sol.theta_tilde(x))))
    assert propulsive_force(Sp, mu, gamma, 1.0) == pytest.approx(direct, rel=1e-9)


def test_no_overflow_at_extremes():
    for Sp in (1e-3, 100.0):
        for mu in (0.0, 1e8):
            for g in (0.0, 1.0):
                sol = actuation(Sp, mu, g)
                s = np.linspace(0, 1, 501)
                vals = [sol.theta_tilde(s), sol.y_tilde(s), sol.sliding_tilde(s), sol.phase(s)]
                assert all(np.all(np.isfinite(v)) for v in vals)
                assert np.isfinite(propulsive_force(Sp, mu, g))


def test_phase_amplitude_and_wave_speed_are_consistent():
    sol = actuation(4.0, 100.0, 0.0)
    s = np.linspace(0, 1, 4001)
    th = sol.theta_tilde(s)
    assert np.allclose(sol.amplitude_profile(s) * np.exp(1j * sol.phase(s)), th, atol=1e-13)
    ph = sol.phase(s)
    assert ph[0] == 0.0
    assert np.max(np.abs(np.diff(ph))) < 0.05, "phase is unwrapped (continuous)"
    grad = np.gradient(ph, s)
    assert np.allclose(sol.phase_gradient(s)[5:-5], grad[5:-5], atol=1e-4)
    # counter-waves: for mu = 100, gamma = 0 the phase velocity changes sign along s
    assert np.any(sol.wave_speed(s[1:-1]) < 0) and np.any(sol.wave_speed(s[1:-1]) > 0)
    # theta(s, t) = A(s) cos(t - Phi(s))
    t = np.array([[0.3], [2.0]])
    assert np.allclose(sol.theta(s, t), sol.amplitude_profile(s) * np.cos(t - sol.phase(s)), atol=1e-13)


def test_sliding_includes_basal_part():
    g = 0.6
    sol = actuation(3.0, 50.0, g)
    s = np.linspace(0, 1, 7)
    I = sol.y_tilde(np.array([1.0]))[0] - sol.amplitude
    assert np.allclose(sol.sliding_tilde(s), sol.theta_tilde(s) - sol.amplitude - g * I, atol=1e-14)
    assert sol.basal_sliding_tilde() == pytest.approx(-g * I, rel=1e-13)
    assert sol.sliding(np.array([0.0]), np.array([0.0]))[0] == pytest.approx(
        np.real(sol.basal_sliding_tilde()), abs=1e-14)


@pytest.mark.parametrize("kwargs,fragment", [
    (dict(Sp=0.0, mu=1, gamma=0), "Sp (sperm number) must be in (0, 100000]"),
    (dict(Sp=-1.0, mu=1, gamma=0), "Sp"),
    (dict(Sp=1.0, mu=-1, gamma=0), "mu (sliding resistance) must be in [0, 1e\\+20]"),
    (dict(Sp=1.0, mu=1, gamma=1.5), "gamma (basal compliance) must be in [0, 1]"),
    (dict(Sp=1.0, mu=1, gamma=-0.1), "gamma"),
    (dict(Sp=float("nan"), mu=1, gamma=0), "Sp (sperm number) must be finite and in (0, 100000], got NaN"),
    (dict(Sp=1.0, mu=float("nan"), gamma=0), "mu (sliding resistance) must be finite and in [0, 1e\\+20], got NaN"),
    (dict(Sp=1.0, mu=float("inf"), gamma=0), "must be finite"),
])
def test_bad_input_names_the_argument(kwargs, fragment):
    with pytest.raises(ValueError, match=fragment.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[").replace("]", r"\]")):
        propulsive_force(**kwargs)
    with pytest.raises(ValueError):
        actuation(**kwargs)


def test_arclength_outside_bundle_rejected():
    with pytest.raises(ValueError, match="s \\(arclength"):
        actuation(4, 100, 0).theta_tilde(np.array([1.5]))


def test_wave_speed_is_infinite_at_the_torque_free_tip():
    sol = actuation(4.0, 100.0, 0.0)
    v = sol.wave_speed(np.array([0.5, 1.0]))
    assert np.isfinite(v[0]) and np.isinf(v[1])


@pytest.mark.parametrize("amplitude", [1e101, -1e300, float("inf"), float("nan")])
def test_amplitude_beyond_a_float_square_is_refused(amplitude):
    """Upsilon_x ~ A^2: beyond |A| = 1e100 it would overflow to inf without a word."""
    with pytest.raises(ValueError, match=r"amplitude \(base angle, rad\) must be .*1e\+100\]"):
        propulsive_force(4.0, 100.0, 0.0, amplitude)
    with pytest.raises(ValueError, match="amplitude"):
        actuation(4.0, 100.0, 0.0, amplitude)
    assert np.isfinite(propulsive_force(4.0, 100.0, 0.0, 1e100))
