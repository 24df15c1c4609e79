"""Fault corpus, round 3 session 4 (issue 24): what a hidden corpus of bad inputs and
faults finds on the newest surfaces (find_limit_cycle's arguments, limit-cycle sweeps,
the motors' ranges and messages) before it finds it.

The default run keeps one case per error class; the neighbours are behind ``slow``.
"""
import io
import time

import numpy as np
import pytest

from counterbend.nonlinear import Beating, BundleParameters, MotorParameters, find_limit_cycle
from counterbend.nonlinear.simulation import InputError
from counterbend.nonlinear import limit_cycle as limit_cycle_module

P = BundleParameters(mu=100.0, gamma=0.5)


# -- find_limit_cycle: bad arguments refused before the model is built (seconds) -------
BAD_CYCLE_ARGS = [
    ("warmup-0", dict(warmup=0, period=0.01), "warmup", r"\[1, 10000\] periods"),
    ("warmup-huge-period", dict(warmup=10, period=1e308), "period", "must be finite"),
    ("warmup-no-period", dict(warmup=3), "period", "give both or neither"),
    ("period-no-warmup", dict(period=0.01), "period", "give both or neither"),
    ("period-nan", dict(warmup=3, period=float("nan")), "period", r"\(0, inf\)"),
    ("period-negative", dict(warmup=3, period=-1.0), "period", r"\(0, inf\)"),
    ("warmup-string", dict(warmup="3", period=0.01), "warmup", "integer"),
    ("warmup-float", dict(warmup=2.5, period=0.01), "warmup", "integer"),
    ("tol-0", dict(tol=0.0), "tol", r"\(0, 1\]"),
    ("maxiter-0", dict(maxiter=0), "maxiter", "maxiter"),
    ("multipliers-99", dict(multipliers=99), "multipliers", r"\[1, 50\]"),
    ("n_frames-2", dict(n_frames=2), "n_frames", r"\[9, 100000\]"),
    ("error_estimate-str", dict(error_estimate="yes"), "error_estimate", "True or False"),
]


@pytest.mark.parametrize("case", BAD_CYCLE_ARGS, ids=[c[0] for c in BAD_CYCLE_ARGS])
def test_find_limit_cycle_refuses_bad_arguments_before_building_anything(monkeypatch, case):
    """warmup=0 with a period ran 2.7 s (the model built, its kernels loaded) before the
    refusal; every argument is now checked before the model is built."""
    _, kwargs, key, match = case

    def no_model(*a, **k):
        raise AssertionError("the model was built before the arguments were checked")
    monkeypatch.setattr(limit_cycle_module, "scene_model", no_model)
    with pytest.raises(InputError, match=match) as exc:
        find_limit_cycle(P, Beating(MotorParameters(1300.0)), N=10, **kwargs)
    assert exc.value.key == key and "\n" not in str(exc.value)


# -- a sweep whose first case takes minutes: its progress line keeps ticking ------------
def test_the_progress_line_ticks_while_the_first_case_runs():
    """A limit-cycle sweep printed its bar once ("0 s elapsed") and then nothing until
    the first case finished, minutes later; the line is now redrawn every tick."""
    from counterbend.nonlinear.sweep.run import SweepProgress
    stream = io.StringIO()
    bar = SweepProgress(10 ** 6, 0, stream=stream, force=True, tick=0.02)
    bar.update(0, 0)
    bar.start()
    t0 = time.monotonic()
    while stream.getvalue().count("\r") < 3 and time.monotonic() - t0 < 30:
        time.sleep(0.01)
    bar.update(0, 0, final=True)
    text = stream.getvalue()
    assert text.count("\r") >= 3 and text.endswith("\n")
    n = text.count("\r")
    time.sleep(0.1)                          # ended: no redraw after the final line
    assert stream.getvalue().count("\r") == n




# -- the motors' friction at rest holds a compliant base's sliding ----------------------
# the motors corpus's scenes (a beating scene, its dimensional form, the motor-driven sperm)
from test_fault_corpus_motors import BEATING, DIMENSIONAL, SPERM  # noqa: E402

FRICTION = [
    # a ZeroDivisionError (exit 3), "the right-hand side is not finite" (exit 3) and
    # "step size less than spacing" after seconds; now one line before anything runs
    ("sliding_time-1e-300", "sliding_time = 1e-3", "sliding_time = 1e-300"),
    ("activity-1e-300", "activity = 1300.0", "activity = 1e-300"),
    ("duty_ratio-1e-300", "duty_ratio = 0.1", "duty_ratio = 1e-300"),
    ("sliding_time-0", "sliding_time = 1e-3", "sliding_time = 0.0"),
    ("swimmer", "sliding_time = 1e-3", "sliding_time = 1e-30"),
    ("dimensional", "", ""),
]


@pytest.mark.parametrize("case", FRICTION, ids=[c[0] for c in FRICTION])
def test_a_basal_sliding_without_friction_is_refused_in_one_line(tmp_path, capsys, case):
    from counterbend.nonlinear.cli import main
    name, old, new = case
    text = BEATING.replace(old, new)
    needles = ["[motors] activity"]
    if name == "dimensional":           # the input the user gave is named
        text = DIMENSIONAL.replace("density = 1e8", "density = 0.0")
        needles = ["[motors.dimensional] density", "gives activity = "]
    if name == "swimmer":                # (SPERM's base is held, gamma = 0: make it compliant)
        text = SPERM.replace(old, new).replace("gamma = 0.0", "gamma = 0.5").replace(
            "N = 8", "N = 12")
    path = tmp_path / "beat.toml"
    path.write_text(text)
    rc = main(["run", str(path), "-o", str(tmp_path / "beat.h5"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    for needle in [str(path), *needles, "friction at rest", ">= max(mu, 1) / 1e+20"]:
        assert needle in err[0], (needle, err[0])
    assert not (tmp_path / "beat.h5").exists()


def test_a_run_whose_automatic_first_step_overflows_starts_from_a_small_step():
    """force_ratio 15, binding_time 40 (in range, the quiescent state stable): the first
    step's explicit probe overflowed the motor rates, the step became 0 and the compiled
    loop divided by it (ZeroDivisionError, exit 3); the run now starts and decays."""
    from counterbend.nonlinear import simulate
    m = MotorParameters(1300.0, force_ratio=15.0, binding_time=40.0)
    res = simulate(P, Beating(m, duration=0.001, perturbation=0.01), N=8, n_frames=3,
                   method="CompiledBDF")
    assert res.status == "complete"
    assert np.max(np.abs(res.theta[-1])) < np.max(np.abs(res.theta[0]))


def test_the_batch_starts_a_run_whose_first_step_overflows_from_a_small_step_too():
    """The same case in simulate_batch's compiled group loop, which starts its runs in
    the loop itself (_ndf._bdf_start): it completes and equals simulate's run."""
    from counterbend.nonlinear import simulate, simulate_batch
    m = MotorParameters(1300.0, force_ratio=15.0, binding_time=40.0)
    scene = Beating(m, duration=0.001, perturbation=0.01)
    one = simulate(P, scene, N=8, n_frames=3, method="CompiledBDF")
    (res,) = simulate_batch(P, [scene], N=8, n_frames=3, method="CompiledBDF")
    assert res.status == "complete"
    assert np.array_equal(res.theta, one.theta)


def test_a_scipy_run_that_steps_into_nan_fails_instead_of_completing():
    """LSODA stepped on through a non-finite state and the run said "complete" with NaN
    frames; any run now either completes with finite frames or fails saying so."""
    from counterbend.nonlinear import simulate
    from counterbend.nonlinear.simulation import SimulationFailed
    m = MotorParameters(1300.0, force_ratio=20.0, binding_time=5.0)
    try:
        res = simulate(P, Beating(m, duration=0.001, perturbation=0.01), N=8, n_frames=3,
                       method="LSODA")
    except SimulationFailed as exc:
        assert "not finite" in str(exc) or "integration failed" in str(exc)
        return
    assert res.status == "complete" and np.isfinite(res.theta).all()




def test_a_wrong_initial_state_is_described_by_its_parts():
    """A beating scene's initial of the wrong size said "state values (angles, head)": it
    has no head; the message lists the parts (angles, basal sliding, motor states)."""
    from counterbend.nonlinear import simulate
    with pytest.raises(InputError, match=r"initial must be 31 finite state values \(10 "
                       r"angles, the basal sliding Delta0/a, 20 Motors states\), got") as exc:
        simulate(P, Beating(MotorParameters(1300.0), duration=0.001), N=10,
                 initial=np.zeros(3))
    assert exc.value.key == "initial"




def test_repair_of_a_file_that_is_no_trajectory_says_one_thing(tmp_path, capsys):
    """It printed "nothing to repair" and then refused the file (exit 2): now only the
    refusal, and the file is not changed."""
    import h5py
    from counterbend.nonlinear.cli import main
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = [1.0]
    before = path.read_bytes()
    assert main(["repair", str(path)]) == 2
    out = capsys.readouterr()
    assert out.out == "" and len(out.err.strip().splitlines()) == 1
    assert "not a counterbend trajectory" in out.err
    assert path.read_bytes() == before




RUN_TABLE = [
    # accepted up front, then every case failed in find_periodic / find_limit_cycle
    ("tol-5", "tol = 5.0", "[run] tol", "(0, 1] rad"),
    ("maxiter-1e5", "maxiter = 100000", "[run] maxiter", "[1, 10000]"),
    ("maxiter-0", "maxiter = 0", "[run] maxiter", "[1, 10000]"),
]


@pytest.mark.parametrize("case", RUN_TABLE, ids=[c[0] for c in RUN_TABLE])
def test_a_sweeps_shooting_options_have_the_solvers_ranges(case):
    from counterbend.nonlinear.sweep.spec import SweepFileError, load_sweep_text
    _, line, where, allowed = case
    text = ('base = "beating"\n[axes]\n"motors.activity" = [1150.0]\n[numerics]\nN = 8\n'
            f'[run]\nroute = "limit_cycle"\n{line}\n')
    with pytest.raises(SweepFileError) as exc:
        load_sweep_text(text, "s.toml")
    msg = str(exc.value)
    assert "\n" not in msg and where in msg and allowed in msg, msg


CORPUS = {
    "test_find_limit_cycle_refuses_bad_arguments_before_building_anything":
        lambda id_, p: "cycle-args",
    "test_a_basal_sliding_without_friction_is_refused_in_one_line": lambda id_, p: "friction",
    "test_a_sweeps_shooting_options_have_the_solvers_ranges": lambda id_, p: "run-table",
}
