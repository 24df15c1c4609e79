"""Driven bundle at small amplitude vs the linear theory; periodic orbits."""
import functools

import numpy as np
import pytest

from counterbend.nonlinear import (Actuation, BundleParameters, find_periodic,
                                   segment_midpoints, simulate)
from counterbend.linear import actuation as linear_actuation

A = 0.01
SP = 4.0
CASES = [(0.0, 0.0), (0.0, 1.0), (100.0, 0.0), (100.0, 1.0)]
NS = (20, 40, 80)



class LinearActuation:
    """counterbend.linear's periodic solution under the names these tests use."""

    def __init__(self, Sp, mu, gamma, amplitude):
        self.sol = linear_actuation(Sp, mu, gamma, amplitude)
        self.theta = self.sol.theta
        self.amplitude = self.sol.amplitude_profile
        self.phase = self.sol.phase
        self.upsilon_x = self.sol.propulsive_force


@functools.lru_cache(maxsize=None)
def periodic(mu, gamma, N, amplitude=A):
    """Periodic state of the nonlinear simulator (shooting, residual 1e-10·A)."""
    p = BundleParameters(mu=mu, gamma=gamma, Sp=SP)
    s = segment_midpoints(N)
    ref = LinearActuation(SP, mu, gamma, amplitude)
    res, info = find_periodic(p, Actuation(amplitude=amplitude, periods=1), N=N,
                              initial=ref.theta(s, 0.0), tol=1e-8 * amplitude,
                              rtol=1e-9, atol=1e-9 * amplitude)
    return res, info


def errors(res, ref, amplitude=A):
    s = res.s
    amp = ref.amplitude(s)
    e_amp = np.max(np.abs(res.harmonic_amplitude - amp)) / np.max(amp)
    e_phase = np.max(np.abs(res.harmonic_phase - ref.phase(s)))
    e_ups = abs(res.upsilon_x / amplitude**2 - ref.upsilon_x() / amplitude**2)
    return np.array([e_amp, e_phase, e_ups])


@pytest.mark.parametrize("mu,gamma", CASES)
def test_small_amplitude_matches_linear_theory_at_second_order(mu, gamma):
    ref = LinearActuation(SP, mu, gamma, A)
    errs = []
    for N in NS:
        res, info = periodic(mu, gamma, N)
        assert info.converged and res.periodicity < 1e-7 * A
        errs.append(errors(res, ref))
    errs = np.array(errs)
    # N = 80 (measured): amplitude error / max amplitude 1.9e-4 .. 2.3e-3 (worst
    # mu = 100, gamma = 1), phase <= 1.5e-3 rad, Upsilon_x/A^2 <= 6e-3 absolute
    ups_scale = max(abs(ref.upsilon_x() / A**2), 0.5)
    assert errs[-1, 0] < 3e-3 and errs[-1, 1] < 2e-3 and errs[-1, 2] < 1e-2 * ups_scale, errs
    # second order: error falls ~4x per doubling of N (N = 20 is pre-asymptotic
    # for mu = 100: the cross-link length 1/sqrt(mu) is two segments)
    ratios = errs[:-1] / errs[1:]
    assert np.all(ratios[0] > 2.5) and np.all(ratios[-1] > 3.4), ratios


def test_periodic_from_rest_and_mirror_in_amplitude():
    """Start from rest: a few beats approach the orbit; A -> -A mirrors theta
    and leaves Upsilon_x unchanged; simulate and find_periodic agree."""
    p = BundleParameters(mu=100.0, gamma=0.0, Sp=SP)
    kw = dict(N=30, rtol=1e-9, atol=1e-12, n_frames=9)
    a = simulate(p, Actuation(amplitude=0.2, periods=4), **kw)
    b = simulate(p, Actuation(amplitude=-0.2, periods=4), **kw)
    assert np.allclose(a.theta, -b.theta, atol=1e-8)
    assert np.isclose(a.upsilon_x, b.upsilon_x, rtol=1e-6)
    assert a.periodicity < 1e-3 * 0.2
    per, info = find_periodic(p, Actuation(amplitude=0.2, periods=1), N=30, tol=1e-10)
    assert info.converged and per.periodicity < 1e-8
    assert np.isclose(per.upsilon_x, a.upsilon_x, rtol=1e-2)
    # fluid force sign convention: Upsilon_x > 0 means the mean x-force on
    # the bundle points to -x
    assert np.sign(per.upsilon_x) == -np.sign(np.mean(per.fluid_force[:-1, 0]))


def test_large_amplitude_propulsion_is_finite_and_ordered():
    """Paper amplitude A = 0.4362 (mu = 0): nonlinear Upsilon_x stays positive
    and close to the linear A^2 scaling (measured 0.1704 vs 0.1716 at N = 30)."""
    p = BundleParameters(mu=0.0, gamma=0.0, Sp=SP)
    res, info = find_periodic(p, Actuation(amplitude=0.4362, periods=1), N=30, tol=1e-7)
    lin = LinearActuation(SP, 0.0, 0.0, 0.4362).upsilon_x()
    assert info.converged and res.periodicity < 1e-6
    assert res.upsilon_x > 0 and abs(res.upsilon_x / lin - 1) < 0.05


def test_start_linear_uses_the_linear_solution():
    p = BundleParameters(mu=100.0, gamma=0.5, Sp=3.0)
    N = 25
    res = simulate(p, Actuation(amplitude=0.02, periods=0.01, start="linear"), N=N, n_frames=2)
    s = segment_midpoints(N)
    assert np.allclose(res.theta[0], linear_actuation(3.0, 100.0, 0.5, 0.02).theta(s, 0.0))
    assert res.upsilon_x is None and res.periodicity is None   # less than one beat


@pytest.mark.parametrize("method", ["BDF", "Radau", "LSODA", "ChainBDF"])
def test_methods_agree(method):
    p = BundleParameters(mu=30.0, gamma=0.5, Sp=3.0)
    kw = dict(N=20, rtol=1e-8, atol=1e-11, n_frames=5)
    ref = simulate(p, Actuation(amplitude=0.3, periods=1), method="LSODA", **kw)
    res = simulate(p, Actuation(amplitude=0.3, periods=1), method=method, **kw)
    assert res.stats.method == method and res.stats.nlu > 0 and res.stats.steps > 10
    assert np.allclose(res.theta, ref.theta, atol=1e-6)
    assert np.isclose(res.upsilon_x, ref.upsilon_x, rtol=1e-4)
    assert np.allclose(res.mean_fluid_force[0],
                       -ref.upsilon_x * (1 - 0.5) * 3.0**2 / (2 * np.pi), rtol=1e-4)


@pytest.mark.parametrize("solver", ["anderson", "newton_krylov"])
def test_find_periodic_solvers_agree(solver):
    p = BundleParameters(mu=100.0, gamma=1.0, Sp=SP)
    res, info = find_periodic(p, Actuation(amplitude=0.1, periods=1), N=20, tol=1e-8,
                              solver=solver)
    ref, _ = find_periodic(p, Actuation(amplitude=0.1, periods=1), N=20, tol=1e-8)
    assert info.converged and info.solver == solver and res.periodicity < 1e-7
    assert np.allclose(res.theta[0], ref.theta[0], atol=1e-6)
    with pytest.raises(ValueError, match="solver must be"):
        find_periodic(p, Actuation(amplitude=0.1, periods=1), N=20, solver="picard")


@pytest.mark.parametrize("solver", ["anderson", "newton_krylov"])
def test_find_periodic_from_a_periodic_start_takes_one_beat_and_does_not_warn(solver):
    """A start already periodic to tol is answered by its first beat. (scipy's first
    convergence test divides its initial inf step by inf there: a RuntimeWarning, and
    a wasted iteration.)"""
    import warnings
    p = BundleParameters(mu=100.0, gamma=1.0, Sp=SP)
    sc = Actuation(amplitude=0.1, periods=1)
    ref, _ = find_periodic(p, sc, N=20, tol=1e-9, solver=solver)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        res, info = find_periodic(p, sc, N=20, tol=1e-6, initial=ref.theta[0], solver=solver)
    assert info.converged and info.map_evaluations == 1
    assert np.array_equal(res.theta[0], ref.theta[0])
    _, cold = find_periodic(p, sc, N=20, tol=1e-8, solver=solver)
    assert cold.map_evaluations >= 2


@pytest.mark.parametrize("exact", [True, False])
def test_chain_bdf_through_solve_ivp(exact):
    """ChainBDF (O(N) Newton solves) agrees with LSODA (dense exact Jacobian)."""
    from scipy.integrate import solve_ivp
    from counterbend.nonlinear.simulation import build_model
    from counterbend.nonlinear.odesolvers import ChainBDF
    p = BundleParameters(mu=100.0, gamma=0.3, Sp=SP)
    scene = Actuation(amplitude=0.4362, periods=1)
    m = build_model(p, scene, 30)
    y0 = scene.initial_state(p, 30)
    kw = dict(rtol=1e-9, atol=1e-11)
    a = solve_ivp(m.rhs, (0, 2 * np.pi), y0, method=ChainBDF, model=m, exact_jacobian=exact, **kw)
    b = solve_ivp(m.rhs, (0, 2 * np.pi), y0, method="LSODA", jac=m.jac, **kw)
    assert a.success and a.nlu > 0
    assert np.allclose(a.y[:, -1], b.y[:, -1], atol=1e-7)
