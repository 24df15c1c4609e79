"""Relaxation: decay rates vs linear theory, energy decay, symmetries."""
import numpy as np
import pytest

from counterbend.nonlinear import BundleParameters, Relaxation, simulate
from counterbend.nonlinear.model import BundleModel
from counterbend.linear import relaxation_eigenvalues, relaxation_mode

LAMBDA1_CANTILEVER = 1.8751040687


def linear_lambda(mu, gamma, n=3):
    return np.asarray(relaxation_eigenvalues(mu, gamma, n=n), dtype=float)


def decay_rate(res, t_min):
    """Log-fit slope of sqrt(elastic energy) (rate of theta) for t >= t_min."""
    sel = res.t >= t_min
    return -np.polyfit(res.t[sel], np.log(np.sqrt(res.energy[sel])), 1)[0]


@pytest.mark.parametrize("mu,gamma", [(0.0, 0.0), (100.0, 0.0), (100.0, 1.0)])
def test_small_amplitude_relaxation_decays_at_linear_rate(mu, gamma):
    lam = linear_lambda(mu, gamma, 1)[0]
    if mu == 0.0:
        assert np.isclose(lam, LAMBDA1_CANTILEVER, rtol=1e-9)
    rate = lam**4
    shape = relaxation_mode(mu, gamma, 1).shape
    N = 60
    scene = Relaxation(initial=lambda s: 1e-3 * shape(s), duration=3.0 / rate)
    res = simulate(BundleParameters(mu=mu, gamma=gamma), scene, N=N, rtol=1e-9, atol=1e-14,
                   n_frames=61)
    measured = decay_rate(res, 0.5 / rate)
    # discretisation error is O(h^2): measured -1.6e-4 (mu = 0), -4.8e-4
    # (mu = 100, gamma = 0), -4.2e-3 (mu = 100, gamma = 1) at N = 60
    assert abs(measured / rate - 1) < 6e-3, (measured, rate)
    # tip angle decays at the same rate
    tip = np.abs(res.theta[:, -1])
    sel = res.t >= 0.5 / rate
    assert np.isclose(-np.polyfit(res.t[sel], np.log(tip[sel]), 1)[0], rate, rtol=6e-3)


@pytest.mark.parametrize("mu,gamma", [(0.0, 0.0), (100.0, 0.0), (100.0, 1.0), (30.0, 0.5)])
def test_linearised_rates_converge_at_second_order(mu, gamma):
    """Eigenvalues of the exact Jacobian at rest are -lambda_n^4 + O(h^2)."""
    lam = linear_lambda(mu, gamma, 2)
    errs = []
    for N in (20, 40, 80):
        m = BundleModel(N, mu, gamma, 1.0, 0.5, lambda t: 0.0)
        ev = np.sort(-np.linalg.eigvals(m.jac(0.0, np.zeros(N))).real)[:2]
        errs.append(np.abs(ev / lam**4 - 1))
    errs = np.array(errs)
    assert np.all(errs[-1] < 3e-3)
    ratios = errs[:-1] / errs[1:]
    assert np.all(ratios > 3.5) and np.all(ratios < 4.6), ratios


@pytest.mark.parametrize("method,N", [("LSODA", 40), ("ChainBDF", 40), ("auto", 200)])
def test_energy_never_increases_large_amplitude(method, N):
    p = BundleParameters(mu=100.0, gamma=0.0)
    res = simulate(p, Relaxation(initial=("arc", 3.0), duration=0.02), N=N, rtol=1e-9,
                   atol=1e-12, n_frames=201, method=method)
    E = res.energy
    assert E[-1] < 1e-3 * E[0]
    assert np.all(np.diff(E) <= 1e-10 * E[0])
    # the large-amplitude motion is genuinely nonlinear: the tip travels in x
    assert np.ptp(res.positions[:, -1, 0]) > 0.05


def test_mirror_symmetry():
    p = BundleParameters(mu=50.0, gamma=0.5)
    kw = dict(N=24, rtol=1e-10, atol=1e-12, n_frames=11)
    a = simulate(p, Relaxation(initial=("arc", 2.5), duration=0.05), **kw)
    b = simulate(p, Relaxation(initial=("arc", -2.5), duration=0.05), **kw)
    assert np.allclose(a.theta, -b.theta, atol=1e-8)
    assert np.allclose(a.positions[..., 0], b.positions[..., 0], atol=1e-8)
    assert np.allclose(a.positions[..., 1], -b.positions[..., 1], atol=1e-8)
    assert np.allclose(a.sliding, -b.sliding, atol=1e-8)
    assert np.allclose(a.energy, b.energy, rtol=1e-7)
    scale = np.abs(a.fluid_force).max()
    assert np.allclose(a.fluid_force[:, 0], b.fluid_force[:, 0], atol=1e-6 * scale)
    assert np.allclose(a.fluid_force[:, 1], -b.fluid_force[:, 1], atol=1e-6 * scale)


def test_rotation_of_the_clamp():
    p = BundleParameters(mu=50.0, gamma=0.5)
    kw = dict(N=24, rtol=1e-10, atol=1e-12, n_frames=11)
    alpha = 0.7
    a = simulate(p, Relaxation(initial=("arc", 2.5), duration=0.05), **kw)
    b = simulate(p, Relaxation(initial=("arc", 2.5), duration=0.05, clamp_angle=alpha), **kw)
    assert np.allclose(b.theta, a.theta + alpha, atol=1e-8)
    c, s = np.cos(alpha), np.sin(alpha)
    rot = np.array([[c, -s], [s, c]])
    assert np.allclose(b.positions, a.positions @ rot.T, atol=1e-8)
    scale = np.abs(a.fluid_force).max()
    assert np.allclose(b.fluid_force, a.fluid_force @ rot.T, atol=1e-6 * scale)
    assert np.allclose(b.fluid_torque, a.fluid_torque, atol=1e-6 * np.abs(a.fluid_torque).max())
    assert np.allclose(b.energy, a.energy, rtol=1e-7)


def test_mode_initial_shape_and_energy_outputs():
    p = BundleParameters(mu=100.0, gamma=0.0)
    res = simulate(p, Relaxation(initial=("mode", 1, 0.01), duration=1e-3), N=50, n_frames=3)
    th0 = res.theta[0]
    assert 0.0095 < np.max(np.abs(th0)) <= 0.01 + 1e-12
    assert res.theta.shape == (3, 50) and res.positions.shape == (3, 51, 2)
    assert np.allclose(res.positions[:, 0], 0.0)
    assert res.energy_basal.shape == (3,) and np.all(res.energy_basal == 0.0)  # gamma = 0
    assert res.upsilon_x is None and res.harmonic_amplitude is None
    assert res.stats.nfev > 0 and res.stats.steps > 0


def test_decay_rate_is_not_measured_once_the_shape_is_integrator_noise():
    """A relaxation run far past its decay (energy at the solver's absolute-tolerance noise in
    the second half) reports no rate rather than the slope of the noise; a resolved one is
    unchanged (the shipped scene's 310.001 against lambda_1^4 = 310.13)."""
    from counterbend.nonlinear.report import decay_rate, summary_lines
    p = BundleParameters(mu=100, gamma=0)
    long = simulate(p, Relaxation(initial=("mode", 1, 0.8), duration=20.0), N=40, rtol=1e-7,
                    atol=1e-8, n_frames=101, observables=("energies",))
    assert long.energy[-1] < 1e-20 * long.energy[0]
    assert decay_rate(long.t, long.energy) is None
    text = "\n".join(summary_lines(long, "x.h5"))
    assert "late decay rate of the shape: not measured" in text and "relative difference" not in text
    t = np.linspace(0, 1, 101)
    clean = np.exp(-2 * 7.0 * t)
    assert decay_rate(t, clean) == pytest.approx(7.0, rel=1e-12)
    floor = np.where(t < 0.3, clean, 1e-14 * np.abs(np.sin(50 * t)) + 1e-30)   # noise from t = 0.3
    assert decay_rate(t, floor) is None
