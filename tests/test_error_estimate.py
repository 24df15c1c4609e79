"""error_estimate=True: Richardson error bars (counterbend.nonlinear.errorbars), checked
against converged references of the simulator itself and the linear theory; the model of
the estimate on synthetic sequences; files, scene files, the CLI, bad input.

The full 12-case validation is validation/error_estimate.py (README: "Error bars")."""
import math

import h5py
import numpy as np
import pytest

from counterbend.linear import probe_shape, relaxation_eigenvalues
from counterbend.nonlinear import (Actuation, BundleParameters, Probe, Relaxation,
                                   TransverseDrive, find_periodic, load, restart, simulate)
from counterbend.nonlinear.cli import main
from counterbend.nonlinear.errorbars import ErrorEstimate, extrapolate
from counterbend.nonlinear.observers import Tracker
from counterbend.nonlinear.simulation import InputError, SimulationFailed
from counterbend.nonlinear.stops import RunStatus, SignalStop, Stop
from counterbend.validation.continuum_reference import converged as continuum_converged
from counterbend.validation.continuum_reference import periodic_actuation as continuum_periodic
from counterbend.validation import error_estimate as script
from counterbend.validation.error_estimate import compare, linear_reference, reference

PAPER = BundleParameters(mu=100, gamma=0, Sp=4)
pytestmark = pytest.mark.filterwarnings("ignore::counterbend.nonlinear.units.ParameterWarning")


def test_validation_script_runs_and_checks(capsys):
    """validation/error_estimate.py itself (reduced: the paper's case, base N = 24,
    reference up to N = 96): exit 0, the table printed (its continuum table: below)."""
    assert script.main(["--cases", "paper", "--N", "24", "--ref-N", "96"]) == 0
    out = capsys.readouterr().out
    assert "| 4 | 100 | 0 | upsilon_x |" in out and "FAILED" not in out


# -- the error model on sequences with a known limit -------------------------------------
def _seq(f, Ns=(20, 40, 80)):
    return list(Ns), [f(1.0 / n) for n in Ns]


def test_second_order_sequence_is_extrapolated_and_its_error_bounded():
    Ns, q = _seq(lambda h: 1.0 + 3.0 * h ** 2 + 40.0 * h ** 4)
    e = extrapolate(Ns, q)
    assert e.regime == "asymptotic" and abs(e.order - 2.0) < 0.05
    true = abs(e.value - 1.0)
    assert true < abs(q[-1] - 1.0) / 100          # the h^2 term is gone
    assert true <= e.error <= 3.0 * true          # h^4 remainder: about 15/7 too large
    # an h^3 remainder is what the estimate assumes: then it is about exact
    Ns, q = _seq(lambda h: 1.0 + 3.0 * h ** 2 + 5.0 * h ** 3)
    e = extrapolate(Ns, q)
    assert e.regime == "asymptotic"
    assert abs(e.value - 1.0) <= 1.5 * e.error


def test_first_order_is_flagged_and_the_error_covers_the_finest_level():
    Ns, q = _seq(lambda h: 2.0 + 0.5 * h)
    e = extrapolate(Ns, q)
    assert e.regime.startswith("pre-asymptotic (observed order 1.00")
    assert e.error >= abs(q[-1] - 2.0) and e.error >= abs(e.value - 2.0)


def test_oscillating_and_two_level_and_time_dominated_sequences():
    e = extrapolate([20, 40, 80], [1.0 + 1e-3, 1.0 - 2.5e-4, 1.0 + 6e-5])
    assert e.regime.startswith("not monotone") and math.isnan(e.order)
    assert e.error >= abs(e.value - 1.0)
    e = extrapolate([40, 80], [1.0 + 4e-4, 1.0 + 1e-4])
    assert e.regime == "two levels: order not checked" and e.error == pytest.approx(1e-4)
    assert e.value == pytest.approx(1.0)
    # a change between the levels no larger than the tolerances' effect: no order claimed
    e = extrapolate([20, 40, 80], [1.0 + 4e-7, 1.0 + 1e-7, 1.0 + 3e-7], time_delta=1e-7)
    assert e.regime.startswith("time-integration error dominates")
    assert e.error >= 2e-7 and e.time_error > 0
    e = extrapolate([20, 40, 80], [1.0, 1.0 + 2e-16, 1.0])      # an exact discretisation
    assert e.regime.startswith("converged") and 1e-14 < e.error < 1e-12
    e = extrapolate([20, 40, 80], [1.0, 1.0 + 1e-5, 1.0], rough="a test")
    assert e.regime == "not smooth in N (a test)" and e.error >= 1e-5
    e = extrapolate([20, 40, 80], [1.0, math.nan, 1.0])
    assert math.isnan(e.error)
    e = extrapolate([20, 40, 80], [1.0, 1.0, 1.0], time_delta=math.nan)
    assert math.isnan(e.error)                    # the tighter run failed: unknown
    with pytest.raises(ValueError, match="ascending"):
        extrapolate([80, 40, 20], [1.0, 1.0, 1.0])


# -- against converged references ---------------------------------------------------------
def test_periodic_actuation_estimate_against_the_converged_sequence_and_the_continuum():
    """Paper's case at base N = 40 (levels 10, 20, 40) against the simulator's own
    Richardson sequence at N = 80, 160, 320 and against the independent continuum
    reference (space-time spectral collocation of the nonlinear model)."""
    ref = reference(4.0, 100.0, 0.0, N=320)
    cont = continuum_converged(4.0, 100.0, 0.0, 0.4362, M=(20, 24), K=(24, 28))
    for name, (value, change) in cont.items():
        assert change < 1e-8, (name, change)
    rows = compare(4.0, 100.0, 0.0, ref, N=40, continuum=cont)
    for r in rows:
        assert r["regime"] == "asymptotic", r
        # the simulator's limit is the continuum model's
        assert r["reference_vs_continuum"] < 1e-6, r
        assert r["true_error"] <= 3.0 * r["estimate"], r
        assert r["continuum_error"] <= 3.0 * r["estimate"], r
        assert r["true_error"] < r["raw_error"] / 10, r      # extrapolation pays
        assert r["estimate"] < 5.0 * r["true_error"] + 1e-9, r   # and is not vacuous
    ups = next(r for r in rows if r["name"] == "upsilon_x")
    assert ups["relative_error"] < 1e-3
    assert "| 4 | 100 | 0 | upsilon_x | -0.508696269" in script._continuum_table(rows)


def test_continuum_reference_reduces_to_the_linear_theory():
    """The independent reference itself: at A = 1e-4 its Upsilon_x / A^2 and tip harmonic
    are the exact linear solution's (the O(A^2) correction is ~2e-9 relative)."""
    A = 1e-4
    for Sp, mu, gamma in ((4.0, 100.0, 0.0), (2.0, 100.0, 1.0), (8.0, 0.0, 0.0)):
        # from a straight bundle, not from the linear solution (Newton has to find it)
        sol = continuum_periodic(Sp, mu, gamma, A, M=28, K=12, initial=np.zeros((12, 28)))
        assert sol.iterations >= 1
        lin = linear_reference(Sp, mu, gamma, A)
        amp, phase = sol.tip_harmonic
        assert sol.upsilon_x == pytest.approx(lin["upsilon_x"][0], rel=1e-7)
        assert amp == pytest.approx(lin["tip_amplitude"][0], rel=1e-8)
        assert (phase - lin["tip_phase"][0] + np.pi) % (2 * np.pi) - np.pi \
            == pytest.approx(0.0, abs=1e-8)


def test_small_amplitude_estimate_against_the_linear_theory():
    """Independent reference: the exact continuum linear solution at A = 1e-3 (the
    nonlinear correction ~ 0.2 A^2 relative is far below the errors compared)."""
    A = 1e-3
    rows = compare(2.0, 100.0, 1.0, linear_reference(2.0, 100.0, 1.0, A), N=40, amplitude=A,
                   rtol=1e-10, atol=1e-15, tol=1e-12)
    for r in rows:
        assert r["regime"] == "asymptotic", r
        assert r["true_error"] <= 3.0 * r["estimate"], r
        assert r["true_error"] < r["raw_error"] / 10, r


def test_simulate_route_leaves_the_run_at_N_unchanged_and_adds_error_bars():
    scene = Actuation(amplitude=0.4362, periods=1, start="linear")
    plain = simulate(PAPER, scene, N=40, method="CompiledBDF", n_frames=5)
    res = simulate(PAPER, scene, N=40, method="CompiledBDF", n_frames=5, error_estimate=True)
    assert plain.estimated_error is None and plain.error_estimate is None
    assert "tip_amplitude" not in plain.scene_output           # default outputs unchanged
    est = res.error_estimate
    assert est.levels == (10, 20, 40) and est.tight_N == 10 and est.tight_rtol == 1e-7
    assert set(res.estimated_error) == {"upsilon_x", "tip_amplitude", "tip_phase"}
    # the run at N itself is the default one; the attributes carry the extrapolation
    np.testing.assert_array_equal(res.theta, plain.theta)
    assert est.estimates["upsilon_x"].values[-1] == plain.upsilon_x
    assert res.upsilon_x == res.scene_output["upsilon_x"] == est.estimates["upsilon_x"].value
    assert res.upsilon_x != plain.upsilon_x
    assert res.scene_output["tip_amplitude"] == est.estimates["tip_amplitude"].value
    # the same beat at N = 160 and 320 extrapolated is within the error bar
    fine = [simulate(PAPER, scene, N=n, method="CompiledBDF", n_frames=2).upsilon_x
            for n in (160, 320)]
    converged = fine[1] + (fine[1] - fine[0]) / 3
    assert abs(res.upsilon_x - converged) <= 3 * res.estimated_error["upsilon_x"]
    assert "+-" in repr(res)


def test_find_periodic_with_a_given_initial_state_estimates_from_each_levels_own():
    x0 = find_periodic(PAPER, Actuation(start="linear", periods=1), N=24,
                       method="CompiledBDF")[0].theta[0]
    res, info = find_periodic(PAPER, Actuation(start="linear", periods=1), N=24,
                              method="CompiledBDF", initial=x0, error_estimate=True)
    assert info.error_estimate is res.error_estimate and info.converged
    assert res.error_estimate.levels == (12, 24)          # N/4 = 6 is below 8: two levels
    assert res.error_estimate.status.startswith("upsilon_x: two levels")


def test_transverse_drive_coarse_grid_is_flagged_and_covered():
    """Transverse drive at N = 32 (8, 16, 32): the cross-link boundary layers are not
    resolved at 8; the regime says so and the error bars cover the N = 256 estimate."""
    p = BundleParameters(mu=100, gamma=0.5, Sp=4)
    sc = TransverseDrive(amplitude=0.2, periods=1, start="linear")
    res = simulate(p, sc, N=32, n_frames=2, observables=(), error_estimate=True)
    ref = simulate(p, sc, N=256, n_frames=2, observables=(), rtol=1e-8, atol=1e-10,
                   error_estimate=True)
    assert set(res.estimated_error) == {"upsilon_x", "tip_amplitude", "tip_phase"}
    assert res.error_estimate.estimates["upsilon_x"].regime.startswith("pre-asymptotic")
    for name, e in res.error_estimate.estimates.items():
        r = ref.error_estimate.estimates[name]
        assert r.error < e.error / 10, (name, r)
        assert abs(e.value - r.value) <= e.error, (name, e, r)


def test_graded_grid_levels_are_the_same_map_coarsened():
    """mu = 1000: the auto grid is graded; the coarse levels use the same grading (the
    map does not depend on N), so the order is 2 from N = 16 on; the uniform grid's
    unresolved boundary layers are flagged instead."""
    p = BundleParameters(mu=1000, gamma=0, Sp=4)
    sc = Actuation(periods=1, start="linear")
    kw = dict(n_frames=2, method="CompiledBDF", rtol=1e-8, atol=1e-10, error_estimate=True)
    graded = simulate(p, sc, N=64, **kw)
    ref = simulate(p, sc, N=256, **kw)
    uniform = simulate(p, sc, N=64, grid="uniform", **kw)
    assert graded.segment_lengths is not None and uniform.segment_lengths is None
    assert graded.error_estimate.status == "asymptotic"
    assert uniform.error_estimate.estimates["upsilon_x"].regime.startswith("pre-asymptotic")
    for res in (graded, uniform):
        for name, e in res.error_estimate.estimates.items():
            r = ref.error_estimate.estimates[name]
            assert abs(e.value - r.value) <= 3 * e.error, (name, e, r)
    assert graded.estimated_error["upsilon_x"] < uniform.estimated_error["upsilon_x"] / 100


@pytest.mark.parametrize("mu, gamma, N", [(0.0, 0.0, 32), (100.0, 0.5, 64), (1000.0, 1.0, 64)])
def test_small_amplitude_decay_rate_against_the_linear_eigenvalue(mu, gamma, N):
    """Independent reference for relaxation rates: a linear mode of amplitude 1e-3 decays
    at lambda_1^4 of the linear theory (mu = 1000: on the graded default grid)."""
    lam4 = float(relaxation_eigenvalues(mu, gamma, 1)[0]) ** 4
    res = simulate(BundleParameters(mu=mu, gamma=gamma),
                   Relaxation(initial=("mode", 1, 1e-3), duration=0.05), N=N, n_frames=41,
                   method="CompiledBDF", rtol=1e-9, atol=1e-14, observables=(),
                   error_estimate=True)
    e = res.error_estimate.estimates["decay_rate"]
    assert e.regime == "asymptotic"
    assert abs(e.value - lam4) <= 3 * e.error
    assert abs(e.value - lam4) < abs(e.values[-1] - lam4) / 20


def test_relaxation_decay_rate_and_tip_angle():
    scene = Relaxation(initial=("mode", 1, 0.8), duration=0.02)
    p = BundleParameters(mu=100, gamma=0.5)
    ref = simulate(p, scene, N=256, n_frames=21, method="CompiledBDF", rtol=1e-9, atol=1e-11,
                   observables=("energies",), error_estimate=True)
    res = simulate(p, scene, N=64, n_frames=21, method="CompiledBDF", observables=(),
                   error_estimate=True)
    assert set(res.estimated_error) == {"decay_rate", "tip_angle"}
    for name in ("decay_rate", "tip_angle"):
        e = res.error_estimate.estimates[name]
        assert e.regime == "asymptotic", e
        true = abs(e.value - ref.scene_output[name])
        assert true <= 3 * e.error and true < abs(e.values[-1] - ref.scene_output[name]) / 5
    assert ref.estimated_error["decay_rate"] < res.estimated_error["decay_rate"]
    # at N = 32 (8, 16, 32) the cross-link boundary layer 1/sqrt(mu) is not resolved yet:
    # said so, and the error bar covers the whole last change
    coarse = simulate(p, scene, N=32, n_frames=21, method="CompiledBDF", observables=(),
                      error_estimate=True)
    e = coarse.error_estimate.estimates["decay_rate"]
    assert e.regime.startswith("pre-asymptotic (observed order 1.6")
    assert "decay_rate: pre-asymptotic" in coarse.error_estimate.status
    assert abs(e.value - ref.scene_output["decay_rate"]) <= e.error
    assert e.error >= abs(e.values[-1] - e.values[-2])


def test_probe_tip_angle_and_counterbend_ratio():
    scene = Probe(force=(0.0, 20.0), position=0.6, duration=2.0)
    params = BundleParameters(mu=100, gamma=0.5)
    res = simulate(params, scene, N=32, n_frames=2, observables=(), error_estimate=True)
    ref = simulate(params, scene, N=128, n_frames=2, observables=(), error_estimate=True)
    for name in ("tip_angle", "counterbend_ratio"):
        e = res.error_estimate.estimates[name]
        assert abs(e.value - ref.scene_output[name]) <= 3 * e.error, (name, e)
        # s_p = 0.6 falls inside a segment at N = 8, 16, 32: its place there jumps with N
        assert e.regime.startswith("not smooth in N (the load point s_p = 0.6 lies inside")
    assert res.scene_output["tip_angle"] != res.scene_output["equilibrium_theta"][-1]


@pytest.mark.parametrize("mu, gamma, sp, N", [(100.0, 0.5, 0.5, 32), (30.0, 1.0, 1.0, 32),
                                              (100.0, 0.5, 0.3, 40), (100.0, 0.5, 0.3, 64)])
def test_probe_tip_angle_against_the_linear_static_solution(mu, gamma, sp, N):
    """Independent reference: a small force (F = 1e-3, tip angle ~1e-5..1e-4) and the
    linear static solution (counterbend.linear.probe_shape); with the load on a joint at
    every level the order is 2 and the error bar tight, with the load inside a segment
    (s_p = 0.3, N = 64) it says so and stays conservative (measured: an order-2 error
    bar there underestimated 3.5x at N = 128)."""
    lin = float(probe_shape(mu, gamma, sp, 1e-3)(1.0))
    res = simulate(BundleParameters(mu=mu, gamma=gamma),
                   Probe(force=(0.0, 1e-3), position=sp, duration=2.0, tolerance=1e-9), N=N,
                   n_frames=2, observables=(), error_estimate=True)
    e = res.error_estimate.estimates["tip_angle"]
    on_joints = all(abs(sp * n - round(sp * n)) < 1e-9 for n in res.error_estimate.levels)
    assert abs(e.value - lin) <= 3 * e.error
    if on_joints:
        assert e.regime == "asymptotic"
        assert abs(e.value - lin) > e.error / 10           # and not vacuous
    else:
        assert e.regime.startswith("not smooth in N")


# -- files, restart --------------------------------------------------------------------
def test_trajectory_file_carries_values_and_errors(tmp_path):
    path = tmp_path / "run.h5"
    res = simulate(PAPER, Actuation(periods=1, start="linear"), N=32, method="CompiledBDF",
                   n_frames=3, output=str(path), error_estimate=True)
    with h5py.File(path, "r") as f:                       # a reader other than load()
        r = f["counterbend/results"]
        assert r["upsilon_x"][()] == res.upsilon_x
        assert r["upsilon_x"].attrs["estimated_error"] == res.estimated_error["upsilon_x"]
        assert r["tip_phase"].attrs["estimated_error"] == res.estimated_error["tip_phase"]
        g = f["counterbend/error_estimate"]
        assert list(g.attrs["levels"]) == [8, 16, 32]
        assert g.attrs["status"] == res.error_estimate.status      # (8: pre-asymptotic)
        assert bool(f["parameters"].attrs["error_estimate"])
    back = load(path)
    assert back.upsilon_x == res.upsilon_x and back.estimated_error == res.estimated_error
    assert isinstance(back.error_estimate, ErrorEstimate)
    assert back.error_estimate.estimates == res.error_estimate.estimates
    plain = tmp_path / "plain.h5"
    simulate(PAPER, Actuation(periods=1), N=16, n_frames=2, output=str(plain))
    with h5py.File(plain, "r") as f:                      # the default file is as before
        assert "error_estimate" not in f["counterbend"] and "error_estimate" not in f["parameters"].attrs
        assert not f["counterbend/results/upsilon_x"].attrs.keys()
    assert load(plain).estimated_error is None


class _FailAfter(Tracker):
    def __init__(self, steps):
        self.steps = steps

    def check(self, step):
        return Stop(RunStatus.FAILED, "test stop") if step.count >= self.steps else None


def test_a_failed_run_restarts_with_its_error_estimate(tmp_path):
    path = tmp_path / "r.h5"
    with pytest.raises(SimulationFailed):
        simulate(PAPER, Actuation(periods=2, start="linear"), N=32, n_frames=9,
                 output=str(path), error_estimate=True, trackers=[_FailAfter(40)])
    assert load(path).status == "failed: test stop" and load(path).estimated_error is None
    res = restart(path)
    assert res.error_estimate is not None and res.error_estimate.levels == (8, 16, 32)
    back = load(path)
    assert back.status == "complete" and back.estimated_error == res.estimated_error


def test_a_failing_coarse_level_gives_nan_errors_not_a_failed_run(monkeypatch):
    import counterbend.nonlinear.batch as batch
    original = batch._finish

    def failing(sim, observables, method=batch.METHOD):    # the batch's N = 8 run fails
        if sim.N == 8:
            return batch._failed(sim, "failed: CompiledBDF integration failed: test")
        return original(sim, observables, method)

    monkeypatch.setattr(batch, "_finish", failing)
    res = simulate(PAPER, Actuation(periods=1, start="linear"), N=32, n_frames=2,
                   error_estimate=True)
    assert res.status == "complete"
    assert res.error_estimate.status == "failed: N = 8: CompiledBDF integration failed: test"
    assert set(res.estimated_error) == {"upsilon_x", "tip_amplitude", "tip_phase"}
    assert all(math.isnan(v) for v in res.estimated_error.values())
    assert res.upsilon_x == res.error_estimate.estimates["upsilon_x"].values[-1]


class _TermDuringCoarse(SignalStop):
    """SIGTERM as it would arrive once the run at N is done, while its coarse levels run
    (the batch looks at the request before each compiled call)."""

    def check(self, step):
        if not step.running:
            self.requested = True
        return super().check(step) if step.running else None


def test_sigterm_during_a_coarse_level_ends_the_run_and_marks_the_file(tmp_path):
    path = tmp_path / "t.h5"
    with pytest.raises(SimulationFailed, match="terminated"):
        simulate(PAPER, Actuation(periods=1, start="linear"), N=32, n_frames=3,
                 output=str(path), error_estimate=True, trackers=[_TermDuringCoarse()])
    back = load(path)
    assert back.status == "failed: terminated (SIGTERM)" and back.t.size == 3
    assert restart(path).error_estimate is not None          # and it can be continued


# -- scene files, CLI, bad input ----------------------------------------------------------
SCENE = """[bundle]
mu = 100.0
gamma = 0.0
Sp = 4.0
[scene]
kind = "actuation"
periods = 1
start = "linear"
[numerics]
N = {N}
method = "CompiledBDF"
{extra}
[output]
frames = 3
"""


def test_cli_flag_and_scene_key_print_the_error_bars(tmp_path, capsys):
    sc = tmp_path / "a.toml"
    sc.write_text(SCENE.format(N=32, extra=""))
    assert main(["run", str(sc), "-o", str(tmp_path / "a.h5"), "--error-estimate"]) == 0
    out = capsys.readouterr().out
    assert "Richardson-extrapolated from N = 8, 16, 32): Upsilon_x = " in out
    assert "error bars (Richardson extrapolation in N from N = 8, 16, 32" in out
    assert "tip first harmonic of theta at s = 1 " in out
    assert load(tmp_path / "a.h5").estimated_error is not None
    sc.write_text(SCENE.format(N=32, extra="error_estimate = true"))
    assert main(["run", str(sc), "-o", str(tmp_path / "b.h5")]) == 0
    out = capsys.readouterr().out
    assert "  upsilon_x = " in out and "+-" in out
    sc.write_text(SCENE.format(N=32, extra=""))
    assert main(["run", str(sc), "-o", str(tmp_path / "c.h5")]) == 0
    assert "error bars" not in capsys.readouterr().out


@pytest.mark.parametrize("extra, N, flag, message", [
    ("error_estimate = 1", 32, [], "[numerics] error_estimate: expected true or false, got 1"),
    ('error_estimate = "yes"', 32, [], "[numerics] error_estimate: expected true or false"),
    ("error_estimate = true", 12, [], "[numerics] error_estimate: needs N/2 >= 8 segments"),
    ("", 12, ["--error-estimate"], "error_estimate needs N/2 >= 8 segments"),
])
def test_cli_bad_error_estimate_is_one_line_exit_2(tmp_path, capsys, extra, N, flag, message):
    sc = tmp_path / "bad.toml"
    sc.write_text(SCENE.format(N=N, extra=extra))
    assert main(["run", str(sc), "-o", str(tmp_path / "x.h5"), *flag]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "x.h5").exists()


def test_cli_restart_takes_no_error_estimate_flag(tmp_path, capsys):
    assert main(["run", "--restart", str(tmp_path / "x.h5"), "--error-estimate"]) == 2
    assert "--restart FILE takes no scene file, no -o and no --error-estimate" in capsys.readouterr().err


def test_api_bad_error_estimate_inputs():
    sc = Actuation(periods=1)
    with pytest.raises(InputError, match="error_estimate must be True or False, got 'yes'"):
        simulate(PAPER, sc, N=32, error_estimate="yes")
    with pytest.raises(InputError, match="needs N/2 >= 8 segments valid for this scene"):
        simulate(PAPER, sc, N=15, error_estimate=True)
    with pytest.raises(InputError, match="an initial array of N angles fixes N"):
        simulate(PAPER, sc, N=32, initial=np.zeros(32), error_estimate=True)
    with pytest.raises(InputError, match="t_start must stay the scene's"):
        simulate(PAPER, sc, N=32, t_start=1.0, error_estimate=True)
    with pytest.raises(InputError, match="an array of N angles fixes N"):
        simulate(BundleParameters(mu=1, gamma=0), Relaxation(initial=np.zeros(32)), N=32,
                 error_estimate=True)
    with pytest.raises(InputError, match="error_estimate must be True or False"):
        find_periodic(PAPER, sc, N=32, error_estimate=1)
    with pytest.raises(InputError, match="Sp"):        # the run's own check comes first
        simulate(BundleParameters(mu=1, gamma=0), sc, N=32, error_estimate=True)
    # Sp = 16 at N = 64: N/4 = 16 still valid; Sp = 20 drops it (Sp/N <= 1), N/2 stays
    res = simulate(BundleParameters(mu=0, gamma=0, Sp=20), Actuation(periods=0.5), N=64,
                   n_frames=2, method="CompiledBDF", error_estimate=True)
    assert res.error_estimate.levels == (32, 64)


def test_a_scene_subclass_is_extrapolated_as_its_base_and_an_unknown_scene_refused():
    from dataclasses import dataclass

    from counterbend.nonlinear.scenes import Scene

    @dataclass(frozen=True)
    class LongRelaxation(Relaxation):      # registered under its own kind
        kind = "long_relaxation_test"

    res = simulate(BundleParameters(mu=10, gamma=0), LongRelaxation(duration=0.02), N=32,
                   n_frames=11, method="CompiledBDF", error_estimate=True)
    assert set(res.estimated_error) == {"decay_rate", "tip_angle"}

    class Bare(Scene):                     # no kind: not registered
        pass

    with pytest.raises(InputError, match="not of a Bare scene"):
        simulate(BundleParameters(mu=10, gamma=0), Bare(), N=32, error_estimate=True)


# -- the coarse levels as one batch: the numbers of the old loop of single runs ----------
def _same_estimate(a, b):
    da, db = a.as_dict(), b.as_dict()
    da.pop("wall_s"), db.pop("wall_s")
    assert da.keys() == db.keys() and da["observables"].keys() == db["observables"].keys()
    for k in ("levels", "tight_N", "tight_rtol", "status"):
        assert da[k] == db[k], k
    for name, ea in da["observables"].items():
        eb = db["observables"][name]
        for k in ("value", "error", "order", "time_error", "values"):
            np.testing.assert_array_equal(ea[k], eb[k], err_msg=f"{name} {k}")
        assert ea["regime"] == eb["regime"]


@pytest.mark.parametrize("scene, N", [
    (Actuation(amplitude=0.4362, periods=1, start="linear"), 32),
    (Relaxation(initial=("mode", 1, 0.3), duration=0.05), 32),
    (Probe(force=(0.0, 2.0), position=0.5), 32),                   # a stop rule: one at a time
    (TransverseDrive(amplitude=0.05, periods=1), 32),
])
def test_simulate_coarse_levels_in_one_batch_are_the_loops_numbers(scene, N):
    from counterbend.nonlinear.errorbars import apply_estimate
    from counterbend.validation.bench_error_estimate import loop_simulate_companions
    p = BundleParameters(mu=100.0, gamma=0.5, Sp=4.0)
    res = simulate(p, scene, N=N, n_frames=5, error_estimate=True)
    plain = simulate(p, scene, N=N, n_frames=5)
    ref = apply_estimate(plain, **loop_simulate_companions(p, scene, [N // 4, N // 2], 1e-6,
                                                           1e-8, n_frames=5))
    _same_estimate(res.error_estimate, ref)
    assert res.error_estimate.status == ref.status


def test_find_periodic_coarse_levels_in_one_batch_are_the_loops_numbers():
    from counterbend.nonlinear.errorbars import apply_estimate
    from counterbend.validation.bench_error_estimate import loop_periodic_companions
    scene = Actuation(amplitude=0.4362, start="linear")
    res, info = find_periodic(PAPER, scene, N=40, error_estimate=True)
    plain, _ = find_periodic(PAPER, scene, N=40)
    kw, converged = loop_periodic_companions(PAPER, scene, [10, 20], 1e-9, 1e-11, 1e-7, 0)
    _same_estimate(info.error_estimate, apply_estimate(plain, **kw))
    assert info.error_estimate is res.error_estimate
    assert info.converged == converged


def test_the_driver_alone_refuses_error_estimate():
    """counterbend.nonlinear.simulation runs one level; the error bars are the face's."""
    from counterbend.nonlinear import Numerics, Recording, Shooting, Start, simulation
    num = Numerics(N=32, rtol=1e-6, atol=1e-8, error_estimate=True)
    with pytest.raises(InputError, match="counterbend.nonlinear.simulate"):
        simulation.run_scene(PAPER, Actuation(periods=1), num, Recording(), Start())
    with pytest.raises(InputError, match="counterbend.nonlinear.find_periodic"):
        simulation.run_periodic(PAPER, Actuation(), num, Recording(), Start(), Shooting())


@pytest.mark.slow     # the swimmers' group loop: a compile of its own; error bars run on held scenes by default
def test_swimmer_estimate_against_its_converged_sequence():
    """The free swimmer (second order in N too): base N = 32 (levels 8, 16, 32) against
    its own Richardson sequence N = 64, 128, 256 (validation/error_estimate.py --swimmer
    is the larger version); the coarse levels run on whichever integrator covers it."""
    ref = script.swimmer_reference(100.0, 1.0, N=256)
    rows = script.swimmer_compare(100.0, 1.0, ref, N=32)
    assert {r["name"] for r in rows} == {"swimming_speed", "efficiency", "rotation_rate",
                                         "power"}
    for r in rows:
        assert r["ratio"] <= 3.0, r
        if r["name"] != "rotation_rate":            # ~0 by symmetry: time error only
            assert r["regime"] == "asymptotic", r
            assert r["true_error"] < r["raw_error"] / 10, r
    res = simulate(BundleParameters(mu=100.0, gamma=1.0, Sp=4.0), script.swimmer_scene(), N=32,
                   n_frames=2, error_estimate=True)
    assert res.scene_output["swimming_speed"] == res.error_estimate.estimates[
        "swimming_speed"].value
    assert set(res.estimated_error) >= {"swimming_speed", "efficiency", "power"}


def test_batches_with_error_bars_are_the_single_runs_with_error_bars():
    from counterbend.nonlinear import find_periodic_batch, simulate_batch
    bundles = [BundleParameters(mu=mu, gamma=0.5, Sp=4.0) for mu in (0.0, 100.0)]
    scene = Actuation(amplitude=0.3, periods=1, start="linear")
    out = simulate_batch(bundles, scene, N=[32, 40], n_frames=3, observables=(),
                         error_estimate=True)
    for b, n, res in zip(bundles, (32, 40), out):
        one = simulate(b, scene, N=n, n_frames=3, observables=(), error_estimate=True)
        _same_estimate(res.error_estimate, one.error_estimate)
        assert res.upsilon_x == one.upsilon_x
    per = find_periodic_batch(bundles, scene, N=32, error_estimate=True)
    for b, res, inf in zip(bundles, per, per.info):
        one, info = find_periodic(b, scene, N=32, error_estimate=True)
        _same_estimate(inf.error_estimate, info.error_estimate)
        assert res.upsilon_x == one.upsilon_x and inf.converged == info.converged


def test_batch_error_estimate_and_stops_inputs():
    from counterbend.nonlinear import find_periodic_batch, simulate_batch
    scene = Actuation(amplitude=0.3, periods=1, start="linear")
    with pytest.raises(InputError, match="error_estimate must be True or False"):
        simulate_batch(PAPER, scene, N=32, error_estimate="yes")
    with pytest.raises(InputError, match="problem 1: error_estimate needs N/2 >= 8"):
        simulate_batch(PAPER, scene, N=[32, 12], error_estimate=True)
    with pytest.raises(InputError, match="trackers must be SignalStop"):
        simulate_batch(PAPER, scene, N=32, trackers=[object()])
    # a requested stop: the problems not integrated yet fail with its reason
    stop = SignalStop()
    stop.requested = True
    out = simulate_batch(PAPER, scene, N=[16, 24], trackers=[stop])
    assert out.status == ["failed: terminated (SIGTERM)"] * 2
    with pytest.warns(DeprecationWarning, match=r"stops=\.\.\.\) is deprecated; use trackers="):
        old = simulate_batch(PAPER, scene, N=[16, 24], stops=[stop])
    assert old.status == out.status
    per = find_periodic_batch(PAPER, scene, N=[16, 24], trackers=[stop])
    assert per.status == ["failed: terminated (SIGTERM)"] * 2


@pytest.mark.slow     # the swimmers' group loop: a compile of its own; error bars run on held scenes by default
def test_cli_swimmer_with_error_bars_prints_and_stores_them(tmp_path, capsys):
    """The swimmer was refused before; now its last-beat scalars come with error bars
    on the command line and in the file (read back by load)."""
    sc = tmp_path / "swim.toml"
    sc.write_text('[bundle]\nmu = 100.0\ngamma = 0.0\nSp = 4.0\n[scene]\nkind = "swimmer"\n'
                  'periods = 1\n[numerics]\nN = 32\nerror_estimate = true\n')
    path = tmp_path / "swim.h5"
    assert main(["run", str(sc), "-o", str(path), "--quiet"]) == 0
    back = load(path)
    assert set(back.estimated_error) == {"swimming_speed", "efficiency", "rotation_rate",
                                         "power"}
    assert back.scene_output["swimming_speed"] == back.error_estimate.estimates[
        "swimming_speed"].value
    assert main(["run", str(sc), "-o", str(tmp_path / "b.h5")]) == 0
    out = capsys.readouterr().out
    assert "  swimming_speed = " in out and "+-" in out
