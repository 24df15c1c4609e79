"""find_limit_cycle (nonlinear/limit_cycle.py, issue 21): an autonomous bundle's cycle with
the period unknown, its Floquet multipliers and stability flag; classify_hopf (the
amplitude law near onset) on synthetic branches and on the simulator."""
import functools
import math

import numpy as np
import pytest

from counterbend.linear import hopf
from counterbend.nonlinear import (Actuation, BundleParameters, Relaxation,
                                   find_limit_cycle)
from counterbend.nonlinear.limit_cycle import _stability, tip_harmonic
from counterbend.nonlinear.scenes.beating import travelling_index, wave_direction
from counterbend.nonlinear.simulation import InputError
from counterbend.nonlinear.terms import MotorParameters, Motors

MU, GAMMA = 100.0, 0.5
P = BundleParameters(mu=MU, gamma=GAMMA)


@functools.lru_cache(maxsize=None)
def onset_here():
    return hopf(MU, GAMMA)


def motor_scene(ratio, periods=40.0, amplitude=0.05):
    """A held bundle with motors at ratio x the onset, from a small first mode."""
    onset = onset_here()
    return onset, Relaxation(initial=("mode", 1, amplitude),
                             duration=periods * 2 * math.pi / onset.frequency).using(
        Motors, motors=MotorParameters(ratio * onset.activity))


@pytest.fixture(scope="module")
def cycle():
    onset, scene = motor_scene(1.1)
    return onset, find_limit_cycle(P, scene, N=20)


def test_the_cycle_is_periodic_and_its_trivial_multiplier_is_one(cycle):
    """The returned cycle closes to its residual; the multiplier along the flow is 1
    within the multipliers' stated error, which is small; the wave runs as the linear
    critical mode's."""
    onset, c = cycle
    assert c.converged and c.residual <= 1e-7
    np.testing.assert_allclose(c.states[-1], c.states[0], rtol=0, atol=c.residual * 1.01)
    assert c.t[-1] == c.period and c.frequency == pytest.approx(2 * math.pi / c.period)
    assert abs(c.trivial_multiplier - 1.0) <= np.min(c.multiplier_errors) + 1e-12
    assert np.max(c.multiplier_errors) < 1e-3
    assert c.direction == onset.direction
    assert c.stability == ("stable" if np.all(np.abs(c.multipliers) + c.multiplier_errors < 1)
                           else "unstable" if np.any(np.abs(c.multipliers)
                                                     - c.multiplier_errors > 1)
                           else "undetermined")
    # the amplitude is the tip angle's first harmonic: the cycle's own Fourier coefficient
    h = tip_harmonic(c.t[:-1], c.theta[:-1, -1:], c.period)
    assert c.amplitude == pytest.approx(abs(h[0]), rel=1e-12)
    assert 0 < c.amplitude <= c.tip_range * (1 + 1e-9) + 1e-3


def test_the_cycle_does_not_depend_on_the_transient(cycle):
    """A longer transient lands on another phase of the same cycle: the same period and
    amplitude to the Newton tolerance."""
    _, c = cycle
    _, scene = motor_scene(1.1, periods=55.0, amplitude=0.02)
    d = find_limit_cycle(P, scene, N=20)
    assert d.period == pytest.approx(c.period, rel=1e-6)
    assert d.amplitude == pytest.approx(c.amplitude, rel=1e-5)


def test_below_onset_no_cycle_is_claimed():
    """At 0.97 mu_a* the oscillation decays: whatever Newton does, the result is not a
    converged cycle and its stability is undetermined (or the search refuses)."""
    _, scene = motor_scene(0.97, periods=30.0)
    try:
        c = find_limit_cycle(P, scene, N=10, maxiter=4)
    except InputError as exc:
        assert "\n" not in str(exc)
        return
    assert not c.converged and c.stability == "undetermined"


def test_the_stability_flag_is_undetermined_within_the_error():
    m = np.array([0.999 + 0j, 0.5])
    assert _stability(m, np.array([1e-4, 1e-4]), True, True) == "stable"
    assert _stability(m, np.array([2e-3, 1e-4]), True, True) == "undetermined"
    assert _stability(np.array([1.01 + 0j]), np.array([1e-3]), True, True) == "unstable"
    assert _stability(m, np.array([1e-4, 1e-4]), False, True) == "undetermined"
    assert _stability(m, np.array([1e-4, 1e-4]), True, False) == "undetermined"


def test_wave_direction_reads_the_phase_along_the_bundle():
    s = np.linspace(0.05, 0.95, 10)
    assert wave_direction(np.exp(-1j * 3 * s)) == 1        # cos(wt - 3s): base to tip
    assert wave_direction(np.exp(1j * 3 * s)) == -1
    assert wave_direction(np.ones(10, complex)) == 0       # a standing wave


def test_the_travelling_index_tells_a_travelling_from_a_standing_wave():
    s = np.linspace(0.0, 1.0, 40)
    for k in (3.0, -8.0):                                   # pure travelling waves
        hat = 0.2 * np.exp(-1j * k * s)
        assert travelling_index(hat) == pytest.approx(1.0, abs=1e-12)
        assert wave_direction(hat) == (1 if k > 0 else -1)
    standing = np.sin(np.pi * s) * np.exp(0.3j)             # one phase along s
    assert travelling_index(standing) < 1e-12
    # counter-propagating halves (a phase falling then rising): nearly cancelling
    phase = np.where(s < 0.5, -2.5 * s, -1.25 + 2.0 * (s - 0.5))
    assert travelling_index(np.exp(1j * phase)) < 0.2
    assert travelling_index(np.zeros(10, complex)) == 0.0


@pytest.mark.parametrize("kwargs, field", [
    (dict(multipliers=0), "multipliers"), (dict(tol=0.0), "tol"),
    (dict(period=1e-3), "period"), (dict(n_frames=3), "n_frames"),
    (dict(maxiter=0), "maxiter"), (dict(error_estimate="yes"), "error_estimate")])
def test_bad_input_is_refused_in_one_line_naming_the_field(kwargs, field):
    _, scene = motor_scene(1.1)
    with pytest.raises(InputError) as exc:
        find_limit_cycle(P, scene, N=10, **kwargs)
    assert exc.value.key == field and "\n" not in str(exc.value)


def test_a_driven_scene_is_refused():
    with pytest.raises(InputError, match="find_periodic") as exc:
        find_limit_cycle(BundleParameters(mu=100, gamma=0, Sp=4), Actuation(amplitude=0.1),
                         N=10)
    assert exc.value.key == "scene"


# -- classify_hopf --------------------------------------------------------------------

from counterbend.nonlinear.sweep.bifurcation import classify_hopf  # noqa: E402


def test_classify_hopf_on_synthetic_branches():
    """A^2 = 3 eps above onset (with noise): supercritical; a cycle below onset, an
    amplitude that jumps to a finite value at onset, or a branch whose A^2 falls:
    subcritical; too few points: undetermined."""
    rng = np.random.default_rng(1)
    onset = 1000.0
    eps = np.linspace(-0.05, 0.08, 14)
    A = np.sqrt(np.clip(3.0 * eps, 0, None)) * (1 + 1e-3 * rng.standard_normal(eps.size))
    sup = classify_hopf(onset * (1 + eps), A, onset)
    assert sup.kind == "supercritical" and sup.slope == pytest.approx(3.0, rel=0.02)
    assert abs(sup.fitted_onset - onset) < 0.01 * onset
    jump = np.where(eps > 0, np.sqrt(0.3 + 3.0 * eps), 0.0)
    assert classify_hopf(onset * (1 + eps), jump, onset).kind == "subcritical"
    hyst = A.copy()
    hyst[eps < 0] = 0.5                              # still beating below onset
    assert classify_hopf(onset * (1 + eps), hyst, onset).kind == "subcritical"
    back = np.where(eps > 0, np.sqrt(np.clip(0.5 - 3.0 * eps, 0, None)), np.nan)
    assert classify_hopf(onset * (1 + eps), back, onset).kind == "subcritical"
    assert classify_hopf(onset * (1 + eps[:8]), A[:8], onset).kind == "undetermined"
    with pytest.raises(ValueError, match="same length"):
        classify_hopf([1.0, 2.0], [1.0], onset)


def test_classify_hopf_on_the_simulator():
    """The simulator's cycles just above onset (N = 10, the discrete onset bracketed by
    the linear one within the discretisation error) follow A^2 ~ eps: the classification
    is decided (not undetermined) and agrees with the cycles' stability (a supercritical
    Hopf's small cycles are stable, a subcritical one's unstable)."""
    onset = hopf(MU, GAMMA)
    ratios = np.array([1.03, 1.05, 1.07, 1.09])
    cycles = []
    for r in ratios:
        _, scene = motor_scene(r, periods=40.0)
        cycles.append(find_limit_cycle(P, scene, N=10))
    assert all(c.converged for c in cycles)
    amps = np.array([c.amplitude for c in cycles])
    # the discrete onset at N = 10 is ~2 % off the continuum's: that is the tolerance
    kind = classify_hopf(ratios * onset.activity, amps, onset.activity,
                         onset_tolerance=0.03).kind
    assert kind in ("supercritical", "subcritical")
    stable = {c.stability for c in cycles}
    assert stable == ({"stable"} if kind == "supercritical" else {"unstable"})


def test_a_sweep_over_motors_activity_on_the_limit_cycle_route():
    """"motors.activity" is an axis of the beating scene; the limit_cycle route records
    find_limit_cycle's values; the route is refused for a driven scene in one line."""
    from counterbend.nonlinear.sweep.observables import run_case
    from counterbend.nonlinear.sweep.spec import SweepFileError, load_sweep_text
    spec = load_sweep_text('base = "beating"\n[axes]\n"motors.activity" = [1150.0]\n'
                           '[numerics]\nN = 10\n[scene]\nduration = 0.06\nperturbation = 0.05\n'
                           '[run]\nroute = "limit_cycle"\n', "s.toml")
    out = run_case(spec.payload(0))
    assert out["converged"] == 1.0 and out["amplitude"] > 0 and out["direction"] == -1
    assert out["frequency"] == pytest.approx(2 * math.pi / out["period"])
    with pytest.raises(SweepFileError, match="route") as exc:
        load_sweep_text('base = "actuation"\n[axes]\n"bundle.mu" = [1.0]\n'
                        '[run]\nroute = "limit_cycle"\n', "s.toml")
    assert "\n" not in str(exc.value)


def test_a_sweep_case_below_the_onset_is_no_cycle_not_a_failure():
    """Below the onset the transient decays: find_limit_cycle refuses with NoCycleError
    (an InputError, one line), and the sweep records amplitude 0, not converged, as a
    complete case (a bifurcation diagram's quiescent branch)."""
    from counterbend.nonlinear import NoCycleError
    from counterbend.nonlinear.sweep.observables import run_case
    from counterbend.nonlinear.sweep.spec import load_sweep_text
    spec = load_sweep_text('base = "beating"\n[axes]\n"motors.activity" = [800.0]\n'
                           '[numerics]\nN = 10\n[scene]\nduration = 0.06\nperturbation = 0.05\n'
                           '[run]\nroute = "limit_cycle"\n', "s.toml")
    out = run_case(spec.payload(0))
    assert out["amplitude"] == 0.0 and out["converged"] == 0.0
    assert math.isnan(out["period"]) and math.isnan(out["stable"])
    assert issubclass(NoCycleError, InputError)


@pytest.mark.slow
def test_the_cycle_converges_at_second_order_in_N():
    """Period and amplitude of the 1.1 mu_a* cycle at N = 20, 40, 80: the differences
    shrink fourfold (observed order in [1.7, 2.5]), the bundle's h^2 discretisation."""
    _, scene = motor_scene(1.1)
    cs = [find_limit_cycle(P, scene, N=n) for n in (20, 40, 80)]
    assert all(c.converged for c in cs)
    for q in ([c.period for c in cs], [c.amplitude for c in cs]):
        p = math.log2(abs(q[0] - q[1]) / abs(q[1] - q[2]))
        assert 1.7 <= p <= 2.5, p


def test_error_estimate_extrapolates_three_levels():
    """error_estimate=True: period and amplitude extrapolated from N/4, N/2, N (N = 32),
    the finest level's own value last, each with a positive finite error."""
    _, scene = motor_scene(1.1)
    c = find_limit_cycle(P, scene, N=32, error_estimate=True)
    for name in ("period", "frequency", "amplitude"):
        e = c.estimates[name]
        assert len(e.values) == 3 and e.values[-1] == getattr(c, name)
        assert 0 < e.error < math.inf and e.regime
    assert find_limit_cycle(P, scene, N=10).estimates is None


@pytest.mark.slow
def test_error_estimate_brackets_a_finer_cycle():
    """The extrapolated period and amplitude at N = 32 lie within their error of the cycle
    at N = 128 (itself 16x closer to the continuum)."""
    _, scene = motor_scene(1.1)
    c = find_limit_cycle(P, scene, N=32, error_estimate=True)
    fine = find_limit_cycle(P, scene, N=128)
    for name in ("period", "amplitude"):
        e = c.estimates[name]
        assert abs(getattr(fine, name) - e.value) <= e.error


def test_a_swimmer_is_refused():
    from counterbend.nonlinear import Swimmer
    sw = Swimmer(drive="motors", motors=MotorParameters(1500.0), start="perturbation")
    with pytest.raises(InputError, match="held") as exc:
        find_limit_cycle(BundleParameters(mu=100, gamma=0, Sp=8.3), sw, N=10)
    assert exc.value.key == "scene" and "\n" not in str(exc.value)


def test_the_limit_cycle_route_refuses_trajectories():
    from counterbend.nonlinear.sweep.spec import SweepFileError, load_sweep_text
    with pytest.raises(SweepFileError, match="trajectories"):
        load_sweep_text('base = "beating"\n[axes]\n"motors.activity" = [1150.0]\n'
                        '[record]\ntrajectories = true\n[run]\nroute = "limit_cycle"\n',
                        "s.toml")
