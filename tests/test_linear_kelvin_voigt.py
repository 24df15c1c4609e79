"""Kelvin–Voigt cross-links, F = mu Delta + xi dDelta/dt: the linear relaxation (PHYSICS.md §11).

Two methods: the exact exponential-mode determinant along the dispersion branch
(``relaxation_rates``) and the independent Chebyshev tau reference of the full system
(``tests/motor_reference.py``, with ``Delta0`` a coordinate).
"""
import json

import numpy as np
import pytest
from scipy.integrate import trapezoid     # np.trapezoid needs numpy >= 2

import motor_reference as ref
from counterbend.linear import relaxation_eigenvalues, relaxation_mode, relaxation_rates
from counterbend.nonlinear.cli import main


# values of counterbend.linear at 6705753, before Kelvin–Voigt links existed
BASE_EIGENVALUES = {(100.0, 0.5): [3.684788460686784, 7.429570889688057, 10.2298002525545],
                    (10000.0, 1.0): [4.180667619533272, 21.320292347100047, 27.97756817698359],
                    (0.3, 0.0): [1.9254949937262023, 4.717407532146094, 7.866692849063766]}
BASE_SHAPE = {(100.0, 0.5): -0.1390222312592621, (10000.0, 1.0): 0.06395087661970855,
              (0.3, 0.0): -0.2878014240535555}


@pytest.mark.parametrize("mu,gamma", sorted(BASE_EIGENVALUES))
def test_no_friction_gives_the_elastic_numbers_bit_for_bit(mu, gamma):
    for kwargs in ({}, {"sliding_friction": 0.0}, {"sliding_friction": 0}):
        assert relaxation_eigenvalues(mu, gamma, 3, **kwargs).tolist() == BASE_EIGENVALUES[mu, gamma]
        assert relaxation_mode(mu, gamma, 2, **kwargs).shape(np.array([0.37]))[0] == BASE_SHAPE[mu, gamma]
    rates = relaxation_rates(mu, gamma, n_modes=3)
    assert np.allclose(-rates, np.array(BASE_EIGENVALUES[mu, gamma]) ** 4, rtol=1e-14, atol=0)


CASES = [(100.0, 0.0, 1.0), (100.0, 0.5, 1.0), (100.0, 1.0, 1.0), (0.0, 0.0, 1.0), (0.0, 0.5, 2.0),
         (1e3, 0.3, 0.1), (1e4, 0.7, 10.0), (10.0, 0.5, 0.01)]


@pytest.mark.parametrize("mu,gamma,xi", CASES)
def test_rates_agree_with_the_independent_tau_reference(mu, gamma, xi):
    exact = relaxation_rates(mu, gamma, sliding_friction=xi, n_modes=6)
    assert np.all(np.diff(exact) < 0) and np.all(exact <= 0)
    other = ref.converged(48, mu, gamma, xi_kv=xi)
    other = np.sort(other[np.abs(other.imag) <= 1e-9 * np.abs(other)].real)[::-1]
    if mu == 0.0 and gamma > 0.0:
        # without any spring uniform sliding is free: a neutral mode (zero to round-off in
        # the reference)
        assert exact[0] == 0.0 and abs(other[0]) < 1e-12
        exact, other = exact[1:], other[1:]
    assert np.allclose(other[:exact.size], exact, rtol=1e-10, atol=0)


@pytest.mark.parametrize("mu,gamma,xi", [(100.0, 0.0, 1.0), (100.0, 0.5, 1.0), (30.0, 1.0, 0.3),
                                          (1e3, 0.3, 0.1), (1e4, 0.7, 10.0)])
def test_modes_are_the_passive_problem_at_mu_eff_gamma_eff(mu, gamma, xi):
    """Each bending mode solves lambda S = -S'''' + mu_eff S'' with the passive conditions at
    mu_eff = mu + xi sigma, and Delta0 = -gamma_eff int S (the basal spring elastic)."""
    for n in (1, 2, 3, 4):
        m = relaxation_mode(mu, gamma, n, sliding_friction=xi)
        if not m.bending:
            continue
        sig, me = m.rate, m.effective_mu
        assert me == pytest.approx(mu + xi * sig, rel=1e-12, abs=1e-12 * mu)
        ge = gamma * me / (gamma * me + (1 - gamma) * mu) if gamma < 1 else 1.0
        assert m.effective_gamma == pytest.approx(ge, rel=1e-12)
        z, o = np.array([0.0]), np.array([1.0])
        d = {k: m.derivative(np.linspace(0, 1, 401), k) for k in range(4)}
        size = {k: np.max(np.abs(v)) for k, v in d.items()}
        a, b = np.sort(np.random.default_rng(n).random((2, 9)), axis=0)
        res = (m.derivative(b, 3) - m.derivative(a, 3) - me * (m.derivative(b, 1) - m.derivative(a, 1))
               + sig * (m.integral(b) - m.integral(a)))
        assert np.max(np.abs(res)) / (size[3] + abs(me) * size[1] + abs(sig) * size[0]) < 1e-9
        assert abs(m.shape(z)[0]) < 1e-14
        assert abs(-m.derivative(z, 3)[0] + me * m.derivative(z, 1)[0]) < 1e-9 * (size[3] + abs(me) * size[1])
        assert abs(m.derivative(o, 1)[0]) < 1e-9 * size[1]
        D0 = m.basal_sliding
        assert abs(-m.derivative(o, 2)[0] + me * (m.shape(o)[0] + D0)) < 1e-9 * (size[2] + abs(me) * size[0])
        # basal spring: ((1 - gamma)/gamma) mu D0 = -int F = -mu_eff (D0 + int S)
        I = m.integral(o)[0]
        assert abs((1 - gamma) * mu * D0 + gamma * me * (D0 + I)) <= 1e-9 * (mu + abs(me)) * (abs(D0) + abs(I))
        assert np.allclose(m.sliding(np.linspace(0, 1, 5)), m.shape(np.linspace(0, 1, 5)) + D0)


def _quad(f, n=4001):
    x = np.linspace(0.0, 1.0, n)
    return trapezoid(f(x), x)


@pytest.mark.parametrize("mu,gamma,xi", [(100.0, 0.0, 1.0), (50.0, 0.6, 2.0), (20.0, 1.0, 0.5)])
def test_rayleigh_quotient_and_orthogonality_in_the_dissipation(mu, gamma, xi):
    """-sigma = (int S'^2 + mu int Delta^2 + kappa Delta0^2) / (int y^2 + xi int Delta^2): real and
    negative rates; modes orthogonal in the dissipation form int y_m y_n + xi int Delta_m Delta_n."""
    kappa = (1 - gamma) * mu / gamma if gamma > 0 else 0.0
    modes = [relaxation_mode(mu, gamma, n, sliding_friction=xi) for n in (1, 2, 3)]
    for m in modes:
        num = _quad(lambda x: m.curvature(x) ** 2) + mu * _quad(lambda x: m.sliding(x) ** 2) \
            + kappa * m.basal_sliding ** 2
        den = _quad(lambda x: m.integral(x) ** 2) + xi * _quad(lambda x: m.sliding(x) ** 2)
        assert -m.rate == pytest.approx(num / den, rel=1e-5)
    for i in range(3):
        for j in range(i):
            mi, mj = modes[i], modes[j]
            cross = _quad(lambda x: mi.integral(x) * mj.integral(x)) + xi * _quad(lambda x: mi.sliding(x) * mj.sliding(x))
            norm = np.sqrt((_quad(lambda x: mi.integral(x) ** 2) + xi * _quad(lambda x: mi.sliding(x) ** 2))
                           * (_quad(lambda x: mj.integral(x) ** 2) + xi * _quad(lambda x: mj.sliding(x) ** 2)))
            assert abs(cross) / norm < 1e-5


def test_uniform_sliding_mode_only_without_basal_spring():
    """gamma = 1: theta = 0, Delta = Delta0 relaxing as mu Delta0 + xi Delta0' = 0 (sigma = -mu/xi),
    a mode of the full system that the bending determinant (the reduction) cannot see."""
    rates = relaxation_rates(100.0, 1.0, sliding_friction=1.0, n_modes=4)
    assert -100.0 in rates.tolist()
    k = rates.tolist().index(-100.0)
    m = relaxation_mode(100.0, 1.0, k + 1, sliding_friction=1.0)
    assert not m.bending and m.rate == -100.0
    assert np.all(m.shape(np.linspace(0, 1, 7)) == 0) and np.all(m.sliding(np.linspace(0, 1, 7)) == 1.0)
    bending = relaxation_rates(100.0, 1.0, sliding_friction=1.0, n_modes=3, bending_only=True)
    assert np.array_equal(bending, np.delete(rates, k)[:3])
    for gamma in (0.0, 0.5, 0.99):
        assert all(relaxation_mode(100.0, gamma, n, sliding_friction=1.0).bending for n in (1, 2, 3))
    # mu = 0 with gamma > 0 has no spring either: uniform sliding is neutral
    assert relaxation_rates(0.0, 0.3, sliding_friction=1.0, n_modes=2)[0] == 0.0


def test_small_friction_tends_to_the_elastic_rates_linearly():
    elastic = relaxation_rates(100.0, 0.5, n_modes=3)
    d1 = relaxation_rates(100.0, 0.5, sliding_friction=1e-6, n_modes=3) / elastic - 1
    d2 = relaxation_rates(100.0, 0.5, sliding_friction=2e-6, n_modes=3) / elastic - 1
    assert np.all(np.abs(d1) < 1e-3) and np.allclose(d2 / d1, 2.0, rtol=1e-4)


def test_modes_crowd_towards_minus_mu_over_xi_but_do_not_accumulate():
    """mu xi >> 1: the modes with 1/xi << q1^2 << mu all have sigma ~ -(mu + q1^2)/xi, within a
    few percent of -mu/xi on both sides; the spectrum stays discrete, ordered by q1."""
    mu, xi = 1e4, 10.0
    rates = relaxation_rates(mu, 0.7, sliding_friction=xi, n_modes=6)
    near = np.abs(rates / (-mu / xi) - 1)
    assert np.all(near[1:] < 0.05) and np.all(np.diff(rates) < 0)
    above = [relaxation_mode(mu, 0.7, n, sliding_friction=xi) for n in (1, 2, 3)]
    assert [m.effective_mu > 0 for m in above] == [r > -mu / xi for r in rates[:3]]
    q1 = [m.wavenumbers[0] for m in above]
    assert np.all(np.diff(q1) > 2.0)          # evenly spread in the oscillatory wavenumber


def test_bad_friction_is_one_line():
    for bad in (-1.0, float("nan"), "x"):
        with pytest.raises(ValueError, match="sliding_friction"):
            relaxation_rates(1.0, 0.0, sliding_friction=bad)
    with pytest.raises(ValueError, match="n_modes"):
        relaxation_rates(1.0, 0.0, sliding_friction=1.0, n_modes=0)


def test_cli_relaxation_with_sliding_friction(capsys):
    assert main(["linear", "relaxation", "--mu", "100", "--gamma", "1", "--sliding-friction", "1", "-n", "3"]) == 0
    out = capsys.readouterr().out
    assert "Kelvin-Voigt" in out and "uniform sliding" in out
    assert main(["linear", "--json", "relaxation", "--mu", "100", "--gamma", "0.5", "--sliding-friction", "1",
                 "-n", "2"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert np.allclose(rep["decay_rates"], -relaxation_rates(100, 0.5, sliding_friction=1.0, n_modes=2), rtol=1e-14)
    assert main(["linear", "relaxation", "--sliding-friction", "-2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sliding_friction" in err
