"""Relaxation eigen-solutions, relaxation time, landscape, CLI, and the Chebyshev cross-check."""
import json

import numpy as np
import pytest
from scipy.integrate import trapezoid     # np.trapezoid needs numpy >= 2

import chebyshev_reference as cheb
from counterbend.linear import (actuation, extremum_sign_map, force_extrema, force_zeros,
                                propulsive_force, relaxation_eigenvalues, relaxation_mode,
                                relaxation_time)
from counterbend.nonlinear.cli import main

CANTILEVER = [1.8751040687119611, 4.6940911329741745, 7.8547574382376126, 10.995540734875467]


def test_euler_bernoulli_cantilever_eigenvalues():
    assert np.allclose(relaxation_eigenvalues(0.0, 0.0, 4), CANTILEVER, rtol=1e-13, atol=0)
    # gamma is irrelevant without cross-links
    assert np.allclose(relaxation_eigenvalues(0.0, 1.0, 2), CANTILEVER[:2], rtol=1e-13)


@pytest.mark.parametrize("mu,gamma", [(0.5, 0.0), (100, 0), (100, 1), (1e4, 0.5), (1e6, 0), (1e8, 1)])
def test_modes_satisfy_ode_and_boundary_conditions(mu, gamma):
    for n in (1, 2, 3):
        m = relaxation_mode(mu, gamma, n)
        lam4 = m.decay_rate
        grid = np.linspace(0, 1, 801)
        size = {k: np.max(np.abs(m.derivative(grid, k))) for k in range(4)}
        a, b = np.sort(np.random.default_rng(n).random((2, 15)), axis=0)
        # integrated ODE: D3(b) - D3(a) = mu (D1(b) - D1(a)) + lambda^4 int_a^b S
        res = (m.derivative(b, 3) - m.derivative(a, 3) - mu * (m.derivative(b, 1) - m.derivative(a, 1))
               - lam4 * (m.integral(b) - m.integral(a)))
        assert np.max(np.abs(res)) / (size[3] + mu * size[1] + lam4 * size[0]) < 1e-8
        z, o = np.array([0.0]), np.array([1.0])
        assert abs(m.shape(z)[0]) < 1e-14                                          # clamped
        assert abs(-m.derivative(z, 3)[0] + mu * m.derivative(z, 1)[0]) / (size[3] + mu * size[1]) < 1e-8
        assert abs(m.derivative(o, 1)[0]) / size[1] < 1e-8                         # no torque
        F1 = mu * (m.shape(o)[0] - gamma * m.integral(o)[0])
        assert abs(-m.derivative(o, 2)[0] + F1) / (size[2] + mu * size[0]) < 1e-8  # no force
        assert np.max(np.abs(m.shape(grid))) == pytest.approx(1.0, rel=1e-3)
        assert m.shape(o)[0] > 0
    # the drag acts on the displacement y = int S: modes are orthogonal in int y_m y_n ds
    x = np.linspace(0, 1, 20001)
    y1, y2 = relaxation_mode(mu, gamma, 1).integral(x), relaxation_mode(mu, gamma, 2).integral(x)
    if mu <= 1e4:
        cos = trapezoid(y1 * y2, x) / np.sqrt(trapezoid(y1 * y1, x) * trapezoid(y2 * y2, x))
        assert abs(cos) < 1e-7


def test_sliding_of_mode_includes_basal_part():
    m = relaxation_mode(100.0, 0.4, 1)
    s = np.linspace(0, 1, 5)
    assert np.allclose(m.sliding(s), m.shape(s) - 0.4 * m.integral(np.array([1.0]))[0])
    assert relaxation_mode(100.0, 0.0, 1).sliding(np.array([0.0]))[0] == 0.0


def test_eigenvalues_increase_with_sliding_resistance():
    lam = [relaxation_eigenvalues(mu, 0.3, 1)[0] for mu in (0, 1, 10, 100, 1000)]
    assert all(b > a for a, b in zip(lam, lam[1:]))


@pytest.mark.parametrize("gamma,limit", [(0.0, 2.0), (0.5, 2.0), (1.0, 3.0)])
def test_relaxation_time_exponent_limits(gamma, limit):
    L = np.array([1e-3, 1.0, 10.0, 1e3, 1e4])
    tau, zeta = relaxation_time(L, 1.0, gamma)
    assert zeta[0] == pytest.approx(4.0, abs=1e-3)             # short: Euler–Bernoulli L^4
    assert abs(zeta[-1] - limit) < abs(zeta[-2] - limit) + 1e-12
    assert zeta[-1] == pytest.approx(limit, abs=0.02 if gamma == 0.5 else 2e-3)
    assert tau[2] == pytest.approx((10.0 / relaxation_eigenvalues(100.0, gamma, 1)[0]) ** 4, rel=1e-12)


def test_relaxation_time_exponent_matches_finite_difference():
    L = np.array([3.0, 3.0 * 1.001])
    tau, zeta = relaxation_time(L, 10.0, 0.7)
    fd = np.log(tau[1] / tau[0]) / np.log(1.001)
    assert zeta[0] == pytest.approx(fd, abs=2e-3)


@pytest.mark.parametrize("bad,fragment", [
    (dict(mu=-1.0, gamma=0.0), "mu"), (dict(mu=1.0, gamma=2.0), "gamma"),
    (dict(mu=float("nan"), gamma=0.0), "NaN"), (dict(mu=1.0, gamma=0.0, n=0), "n (number of modes)"),
    (dict(mu=1.0, gamma=0.0, n=1.5), "integer"),
])
def test_relaxation_bad_input(bad, fragment):
    with pytest.raises(ValueError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        relaxation_eigenvalues(**bad)


# -- independent method: Chebyshev integral-formulation reference ------------------
@pytest.mark.parametrize("Sp,mu,gamma", [(4.0, 100.0, 0.0), (4.0, 100.0, 1.0), (2.0, 1e3, 0.5), (10.0, 0.0, 0.0),
                                         (0.7, 30.0, 0.2)])
def test_actuation_agrees_with_chebyshev(Sp, mu, gamma):
    A = 0.4362
    assert propulsive_force(Sp, mu, gamma, A) == pytest.approx(cheb.upsilon_x(Sp, mu, gamma, A), rel=1e-10)
    s = np.linspace(0, 1, 13)
    sol = actuation(Sp, mu, gamma, A)
    assert np.allclose(sol.theta_tilde(s), cheb.theta_tilde(Sp, mu, gamma, A, s), rtol=1e-10, atol=1e-12)
    assert np.allclose(sol.y_tilde(s), cheb.y_tilde(Sp, mu, gamma, A, s), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("mu,gamma", [(0.0, 0.0), (100.0, 0.0), (100.0, 1.0), (1e3, 0.5)])
def test_eigenvalues_agree_with_chebyshev(mu, gamma):
    assert np.allclose(relaxation_eigenvalues(mu, gamma, 3), cheb.relaxation_eigenvalues(mu, gamma, 3),
                       rtol=1e-11, atol=0)


# -- force landscape -------------------------------------------------------------
def test_force_extrema_are_stationary_points():
    for mu, gamma in [(0.0, 0.0), (100.0, 0.0), (100.0, 1.0)]:
        ext = force_extrema(mu, gamma)
        assert ext, "at least one extremum in (0, 5]"
        for e in ext:
            h = 1e-4 * e.Sp
            up, um = propulsive_force(e.Sp + h, mu, gamma), propulsive_force(e.Sp - h, mu, gamma)
            if e.kind == "max":
                assert e.upsilon_x >= max(up, um)
            else:
                assert e.upsilon_x <= min(up, um)
            assert 0 < e.Sp <= 5
    kinds = [e.kind for e in force_extrema(0.0, 0.0)]
    assert kinds[0] == "max"


def test_force_zeros():
    assert force_zeros(0.0, 0.0) == []                 # Euler–Bernoulli never reverses
    zeros = force_zeros(100.0, 0.0)
    assert len(zeros) >= 1
    for z in zeros:
        assert abs(propulsive_force(z, 100.0, 0.0, 1.0)) < 1e-10
        assert 0 < z <= 20


def test_sign_map_and_separatrix():
    m = extremum_sign_map(np.array([0.0, 50.0, 100.0]), np.linspace(0, 1, 6))
    assert m.value.shape == (6, 3)
    assert np.all(m.value[:, 0] > 0)                  # mu = 0 always forward
    assert m.value[0, 2] < 0 and m.value[-1, 2] > 0   # mu = 100: reversed at gamma 0, forward at 1
    assert m.separatrix_mu.size >= 1
    for mu_s, g_s in zip(m.separatrix_mu, m.separatrix_gamma):
        single = extremum_sign_map([mu_s], [max(g_s - 0.01, 0), min(g_s + 0.01, 1)], refine=False)
        assert single.value[0, 0] < 0 and not single.value[1, 0] < 0


# -- CLI --------------------------------------------------------------------------
def test_cli_summary_and_json(capsys):
    assert main(["linear", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["force"]["parameters"]["mu"] == 100.0
    assert data["relaxation"]["eigenvalues"][0] == pytest.approx(relaxation_eigenvalues(100, 0, 1)[0])
    assert main(["linear", "force", "--mu", "0", "--Sp", "1,2", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["upsilon_x"][1] == pytest.approx(propulsive_force(2.0, 0.0, 0.0))
    assert main(["linear", "relaxation", "--mu", "0"]) == 0
    assert "1.875104069" in capsys.readouterr().out
    assert main(["linear", "actuation", "--points", "3"]) == 0
    assert "Upsilon_x" in capsys.readouterr().out


def test_cli_bad_input_is_one_line(capsys):
    assert main(["linear", "actuation", "--gamma", "1.5"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "gamma (basal compliance) must be in [0, 1]" in err
