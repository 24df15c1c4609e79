"""The batch API (nonlinear/batch.py): many problems per call, equal to one at a time."""
import math
import warnings

import numpy as np
import pytest

from counterbend.nonlinear import (Actuation, BatchResult, BundleParameters, Probe, Relaxation,
                                   find_periodic, find_periodic_batch, simulate, simulate_batch)
from counterbend.nonlinear import _executors, _grouploop, _lockstep, batch
from counterbend.nonlinear.simulation import InputError

pytestmark = pytest.mark.filterwarnings("ignore::counterbend.nonlinear.units.ParameterWarning")

BUNDLES = [BundleParameters(mu=mu, gamma=g, Sp=sp) for mu, g, sp in
           [(0.0, 0.0, 3.0), (100.0, 0.5, 4.0), (30.0, 1.0, 6.0), (500.0, 0.2, 2.5)]]
DRIVE = Actuation(amplitude=0.3, periods=1.25, start="linear")


def _same(a, b, tol=1e-12):
    assert a.status == b.status
    assert a.stats.steps == b.stats.steps and a.stats.nfev == b.stats.nfev
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=tol)
    for name in ("upsilon_x", "periodicity"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None)
        if x is not None:
            assert abs(x - y) <= tol * max(1.0, abs(y))
    if b.harmonic_amplitude is not None:
        np.testing.assert_allclose(a.harmonic_amplitude, b.harmonic_amplitude, atol=tol)
        np.testing.assert_allclose(a.harmonic_phase, b.harmonic_phase, atol=tol)


def _by_N(out):
    """{N: problems} of the compiled groups (each group one N and one adapter: a program
    of the package's assembly, one per set of term classes and features)."""
    by = {}
    for key, idx in out.groups:
        if key[0] != "one at a time":
            assert key[0].startswith("bundle") and all(out[i].N == key[1] for i in idx)
            by.setdefault(key[1], []).extend(idx)
    return {n: sorted(v) for n, v in by.items()}


def test_simulate_batch_equals_simulate_one_at_a_time():
    out = simulate_batch(BUNDLES, DRIVE, N=16, n_frames=9)
    assert isinstance(out, BatchResult) and len(out) == len(BUNDLES)
    assert out.failed == [] and _by_N(out) == {16: [0, 1, 2, 3]}
    for p, r in zip(BUNDLES, out):
        one = simulate(p, DRIVE, N=16, n_frames=9)        # the same defaults
        _same(r, one)
        assert r.frames.keys() == one.frames.keys() and r.stats.method == one.stats.method
        for k in one.frames:
            np.testing.assert_allclose(r.frames[k], one.frames[k], rtol=0, atol=1e-12)
        assert r.upsilon_x is not None and math.isfinite(r.upsilon_x)
    ups = out.values("upsilon_x")
    assert ups.shape == (4,) and np.all(np.isfinite(ups))
    np.testing.assert_array_equal(out.values("tip_amplitude"),
                                  [r.harmonic_amplitude[-1] for r in out])


def test_observables_and_initial_as_simulate():
    rel = Relaxation(initial=("arc", 1.0), duration=0.02)
    y0 = np.linspace(0.0, 0.4, 12)
    out = simulate_batch(BUNDLES[1], [rel, rel], N=12, n_frames=5,
                         observables=("positions", "energies"), initial=[None, y0])
    for r, ini in zip(out, (None, y0)):
        one = simulate(BUNDLES[1], rel, N=12, n_frames=5, method="CompiledBDF",
                       observables=("positions", "energies"), initial=ini)
        _same(r, one)
        np.testing.assert_allclose(r.positions, one.positions, atol=1e-12)
        np.testing.assert_allclose(r.energy_bending, one.energy_bending, atol=1e-12)
        assert r.fluid_force is None
    np.testing.assert_array_equal(out[1].theta[0], y0)


def test_mixed_structures_are_grouped():
    rel = Relaxation(initial=("mode", 1, 0.2), duration=0.01)
    probe = Probe(force=(0.0, 0.5), position=0.7, duration=2.0)
    scenes = [DRIVE, rel, DRIVE, probe, rel]
    out = simulate_batch(BUNDLES + [BUNDLES[0]], scenes, N=[12, 12, 16, 12, 16], n_frames=3)
    # the probe (a point load: one more term in p) is a group of its own: its static stop
    # is checked by the compiled loop, with simulate's steps
    assert _by_N(out) == {12: [0, 1, 3], 16: [2, 4]}
    assert not [v for k, v in out.groups if k[0] == "one at a time"]
    for i, (p, sc, n) in enumerate(zip(BUNDLES + [BUNDLES[0]], scenes, [12, 12, 16, 12, 16])):
        _same(out[i], simulate(p, sc, N=n, n_frames=3, method="CompiledBDF", observables=()))
    assert out[3].scene_output["converged"]
    assert out[3].status.startswith("stopped: static")


@pytest.mark.slow     # the swimmers' group loop: a compile of its own; the batch runs held bundles by default
def test_free_swimmers_run_in_the_compiled_groups_too():
    """The free base is a base condition of the one assembly: swimmers (with and without
    a head) are integrated by the same compiled group loop, equal to one at a time."""
    from counterbend.nonlinear import Swimmer
    swims = [Swimmer(periods=0.05, head_radius=0.0), Swimmer(periods=0.05, head_radius=0.1)]
    p = BundleParameters(mu=10.0, Sp=4.0)
    out = simulate_batch(p, swims + [DRIVE], N=12, n_frames=3)
    assert out.failed == []
    assert not [k for k, _ in out.groups if k[0] == "one at a time"]
    for i, swim in enumerate(swims):
        assert out[i].stats.method == "CompiledBDF"
        one = simulate(p, swim, N=12, n_frames=3, observables=())
        _same(out[i], one)
        assert out[i].scene_output.keys() == one.scene_output.keys()


def test_a_failing_member_is_reported_and_the_others_complete():
    long = Actuation(amplitude=0.3, periods=4.0, start="linear")
    out = simulate_batch(BUNDLES[1], [DRIVE, long, DRIVE], N=12, n_frames=5, max_steps=250)
    assert out.failed == [1]
    assert out[1].status.startswith("failed: CompiledBDF integration failed: took more "
                                    "than 250 steps")
    assert out[1].upsilon_x is None and 0 < len(out[1].t) < 5      # the frames so far
    for i in (0, 2):
        assert out[i].status == "complete" and math.isfinite(out[i].upsilon_x)
    assert np.isnan(out.values("upsilon_x")[1])


def test_find_periodic_batch_equals_find_periodic(monkeypatch):
    monkeypatch.setattr(batch, "MAX_LOCKSTEP", 3)      # lock-step parts of 3 and 1
    out = find_periodic_batch(BUNDLES, DRIVE, N=12, n_frames=9, tol=1e-7)
    assert out.failed == [] and len(out.info) == 4
    for p, r, info in zip(BUNDLES, out, out.info):
        one, ione = find_periodic(p, DRIVE, N=12, n_frames=9, tol=1e-7, method="CompiledBDF")
        assert info.map_evaluations == ione.map_evaluations
        assert info.converged == ione.converged is True
        np.testing.assert_allclose(one.theta, r.theta, atol=1e-12, rtol=0)
        assert abs(info.residual - ione.residual) < 1e-12
        _same(r, one)


def test_find_periodic_batch_from_rest_with_newton_krylov_and_unconverged():
    rest = Actuation(amplitude=0.2, start="rest")
    out = find_periodic_batch(BUNDLES[:2], rest, N=10, n_frames=3, solver="newton_krylov",
                              tol=1e-6)
    for p, r, info in zip(BUNDLES[:2], out, out.info):
        one, ione = find_periodic(p, rest, N=10, n_frames=3, solver="newton_krylov", tol=1e-6,
                                  method="CompiledBDF")
        assert info.map_evaluations == ione.map_evaluations
        np.testing.assert_allclose(one.theta, r.theta, atol=1e-12, rtol=0)
    few = find_periodic_batch(BUNDLES[:2], rest, N=10, n_frames=3, maxiter=1, tol=1e-12)
    assert [i.converged for i in few.info] == [False, False]
    assert few.failed == []                     # not converged is not failed (as find_periodic)


def test_find_periodic_batch_failing_member(monkeypatch):
    real = batch.shoot

    def flaky(beat, x0, *args):
        if x0[0] == 0.25:                        # start="rest": x0 = the amplitude
            beat(x0)
            raise RuntimeError("CompiledBDF integration failed: injected")
        return real(beat, x0, *args)

    monkeypatch.setattr(batch, "shoot", flaky)
    scenes = [Actuation(amplitude=a, start="rest") for a in (0.2, 0.25, 0.3)]
    out = find_periodic_batch(BUNDLES[1], scenes, N=10, n_frames=3, warmup=0)
    assert out.failed == [1] and "injected" in out[1].status and out.info[1] is None
    for i in (0, 2):
        one, _ = find_periodic(BUNDLES[1], scenes[i], N=10, n_frames=3, warmup=0,
                               method="CompiledBDF")
        np.testing.assert_allclose(out[i].theta, one.theta, atol=1e-12, rtol=0)


def test_integrate_batch_equals_the_single_compiled_call(monkeypatch):
    models = [DRIVE.build_model(p, 14) for p in BUNDLES]
    y0s = [DRIVE.initial_state(p, 14) for p in BUNDLES]
    te = np.linspace(0.0, 2.0, 7)
    out = batch.integrate_batch(models, y0s, [(0.0, 2.0)] * 4, [te] * 4)
    for m, y0, r in zip(models, y0s, out):
        one = _executors.integrate(m, (0.0, 2.0), y0, t_eval=te)
        assert r["success"] and r["steps"] == one["steps"]
        np.testing.assert_array_equal(r["y"], one["y"])
    from counterbend.nonlinear.model import BundleModel
    lam = BundleModel(14, 1.0, 0.0, 1.0, 0.5, lambda t: 0.1)     # no compiled form
    with pytest.raises(ValueError, match="models\\[0\\]: the base angle function declares"):
        batch.integrate_batch([lam], y0s[:1], [(0.0, 1.0)])


@pytest.mark.parametrize("call, kwargs, key, text", [
    (simulate_batch, dict(bundles=[BUNDLES[0], "mu=1"], scenes=DRIVE), "params",
     "problem 1: params must be a BundleParameters"),
    (simulate_batch, dict(bundles=[BUNDLES[0], BundleParameters(mu=1.0)], scenes=DRIVE),
     "Sp", "problem 1: Sp (sperm number) is required"),
    (simulate_batch, dict(bundles=BUNDLES, scenes=[DRIVE] * 3), "bundles",
     "same length"),
    (simulate_batch, dict(bundles=BUNDLES, scenes=DRIVE, N=[12, 12, 1, 12]), "N",
     "problem 2: N must be an integer in [2, "),
    (simulate_batch, dict(bundles=BUNDLES, scenes=DRIVE, rtol=2.0), "rtol",
     "problem 0: rtol must be in"),
    (simulate_batch, dict(bundles=[], scenes=DRIVE), "bundles", "the batch is empty"),
    (simulate_batch, dict(bundles=BUNDLES[0], scenes=DRIVE, N=12,
                          initial=[np.zeros(5)]), "initial", "problem 0: initial must be 12"),
    (simulate_batch, dict(bundles=BUNDLES[0], scenes=DRIVE, observables=("bogus",)),
     None, "observables must be a subset"),
    (simulate_batch, dict(bundles=BUNDLES[0], scenes=DRIVE, max_steps=0), "max_steps",
     "max_steps must be an integer in [1, 1e+12]"),
    (find_periodic_batch, dict(bundles=BUNDLES[0], scenes=[DRIVE, Relaxation()]), "scenes",
     "problem 1: find_periodic needs a periodically driven scene"),
    (find_periodic_batch, dict(bundles=BUNDLES[0], scenes=DRIVE, tol=0.0), "tol",
     "tol must be in (0, 1]"),
    (find_periodic_batch, dict(bundles=BUNDLES, scenes=DRIVE, tol=[1e-7]), "tol",
     "tol must be one value or one per problem (4), got 1"),
    (simulate_batch, dict(bundles=BUNDLES[0], scenes=DRIVE, N="40"), "N",
     "N must be one integer or a sequence of them"),
    (find_periodic_batch, dict(bundles=BUNDLES[0], scenes=DRIVE, solver="x"), "solver",
     "solver must be 'anderson' or 'newton_krylov'"),
    (simulate_batch, dict(bundles=BUNDLES[0], scenes="actuation"), "scenes",
     "scenes must be one Scene or a sequence"),
])
def test_bad_input_is_rejected_with_one_line_naming_the_field(call, kwargs, key, text):
    with pytest.raises(ValueError) as err:
        call(**kwargs)
    msg = str(err.value)
    assert text in msg and "\n" not in msg
    if key is not None:
        assert isinstance(err.value, InputError) and err.value.key == key


def test_parameter_warnings_point_at_the_caller():
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        simulate_batch(BundleParameters(mu=100.0, gamma=0.5, Sp=8.0), DRIVE, N=12, n_frames=2)
    assert got and all(w.filename == __file__ for w in got)


# ---------------------------------------------------------------------------
# the sweep runs cases of one structure as batches (nonlinear/sweep/run.py)
# ---------------------------------------------------------------------------
SWEEP = """
base = "actuation"
[axes]
"bundle.mu" = [0.0, 100.0]
"scene.amplitude" = [0.05, 0.2, 0.4]
[bundle]
Sp = 4.0
gamma = 0.5
[numerics]
N = 10
rtol = 1e-8
atol = 1e-10
method = "CompiledBDF"
[record]
observables = ["upsilon_x", "tip_amplitude", "tip_phase", "periodicity", "converged",
               "map_evaluations", "steps", "nfev", "wall_s"]
"""

FAILING = """
base = "actuation"
[[zip]]
name = "case"
"scene.periods" = [0.5, 1.5, 2.0]     # half a beat has no last-beat values: fails
[numerics]
N = 8
method = "CompiledBDF"
[run]
route = "simulate"
[record]
observables = ["upsilon_x", "tip_angle", "steps"]
"""


def _sweep_numbers(path):
    from counterbend.nonlinear.sweep import read_results
    res = read_results(path)
    return (np.asarray(res.status).ravel().tolist(),
            {k: v for k, v in res.variables.items() if k != "wall_s"})


@pytest.mark.parametrize("text, units", [pytest.param(SWEEP, [3, 3], marks=pytest.mark.slow),
                                         (FAILING, [2, 1])])
def test_sweep_batches_give_the_numbers_of_cases_run_alone(tmp_path, text, units):
    from counterbend.nonlinear.cli import main
    from counterbend.nonlinear.sweep import load_sweep_text
    from counterbend.nonlinear.sweep.run import batch_units
    path = tmp_path / "s.toml"
    path.write_text(text)
    spec = load_sweep_text(text, str(path))
    got = batch_units([spec.payload(i) for i in range(spec.n_cases)], 16, workers=1)
    assert [len(u) for u in got] == units
    alone, batched = str(tmp_path / "alone.nc"), str(tmp_path / "batched.nc")
    assert main(["sweep", str(path), "-o", alone, "--workers", "1", "--quiet",
                 "--batch-size", "1"]) == 0
    assert main(["sweep", str(path), "-o", batched, "--workers", "1", "--quiet"]) == 0
    st_a, num_a = _sweep_numbers(alone)
    st_b, num_b = _sweep_numbers(batched)
    assert st_a == st_b
    assert num_a.keys() == num_b.keys()
    for k in num_a:
        np.testing.assert_array_equal(num_a[k], num_b[k], err_msg=k)    # bit for bit
    if text is FAILING:
        assert st_b[0].startswith("failed: RuntimeError: less than one beat")
        assert st_b[1:] == ["complete", "complete"]
    else:
        assert st_b == ["complete"] * 6
        # a batch's wall time is shared by its cases: the batches did run
        from counterbend.nonlinear.sweep import read_results
        wall = np.ravel(read_results(batched).variables["wall_s"])
        assert wall[0] == wall[1] == wall[2] and wall[3] == wall[4] == wall[5] > 0


def test_sweep_batch_size_must_be_positive(tmp_path, capsys):
    from counterbend.nonlinear.cli import main
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    assert main(["sweep", str(path), "-o", str(tmp_path / "x.nc"), "--batch-size", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--batch-size must be an integer >= 1, got 0" in err[0]


def test_graded_grid_as_simulate():
    p = BundleParameters(mu=1000.0, gamma=0.5, Sp=4.0)
    out = simulate_batch([p, p], DRIVE, N=16, n_frames=5, grid="graded", grading=3.0)
    one = simulate(p, DRIVE, N=16, n_frames=5, method="CompiledBDF", observables=(),
                   grid="graded", grading=3.0)
    assert one.segment_lengths is not None
    for r in out:
        _same(r, one)
        np.testing.assert_array_equal(r.segment_lengths, one.segment_lengths)
    per = find_periodic_batch(p, DRIVE, N=16, n_frames=5, grid="graded", grading=3.0)
    ref, _ = find_periodic(p, DRIVE, N=16, n_frames=5, method="CompiledBDF", grid="graded",
                           grading=3.0)
    _same(per[0], ref)
    with pytest.raises(InputError) as err:
        simulate_batch(p, DRIVE, N=16, grid="fine")
    assert err.value.key == "grid" and "problem 0: grid must be" in str(err.value)


def test_lockstep_rounds_and_interrupt():
    """Every round evaluates all waiting problems at once; an interrupt in the main
    thread ends every shooting thread and propagates."""
    import threading
    rounds = []

    def evaluate(reqs):
        rounds.append(sorted(reqs))
        if len(rounds) == 3:
            raise KeyboardInterrupt
        return {i: x + 1.0 for i, x in reqs.items()}

    def task(n):
        def run(beat):
            x = np.zeros(2)
            for _ in range(n):
                x = beat(x)
            return x
        return run

    before = threading.active_count()
    ok = _lockstep.Lockstep(lambda reqs: {i: x + 1.0 for i, x in reqs.items()})
    out = ok.run({0: task(1), 1: task(3), 2: task(2)})
    assert [out[i][0] for i in range(3)] == [1.0, 3.0, 2.0]
    with pytest.raises(KeyboardInterrupt):
        _lockstep.Lockstep(evaluate).run({0: task(5), 1: task(5)})
    assert rounds == [[0, 1], [0, 1], [0, 1]]
    assert threading.active_count() == before


def test_a_large_group_is_integrated_in_slices(monkeypatch):
    monkeypatch.setattr(_grouploop, "_EVAL_FLOATS", 1)    # one problem per compiled call
    calls = []
    real = _grouploop._run_stack
    monkeypatch.setattr(_grouploop, "_run_stack", lambda stack, *a: (calls.append(len(stack)),
                                                                      real(stack, *a)))
    out = simulate_batch(BUNDLES[1:], DRIVE, N=12, n_frames=3)
    assert calls == [1, 1, 1]
    for p, r in zip(BUNDLES[1:], out):
        _same(r, simulate(p, DRIVE, N=12, n_frames=3, method="CompiledBDF", observables=()))


def test_batchable():
    p = BUNDLES[1]
    assert batch.batchable(p, DRIVE, 12, "CompiledBDF")
    assert not batch.batchable(p, DRIVE, 12, "ChainBDF")
    assert batch.batchable(p, Probe(), 12, "CompiledBDF")    # its stop rule runs compiled
    model = DRIVE.build_model(p, 12)
    assert batch.batchable(p, DRIVE, 12, "auto") == (batch._resolved("auto", model)
                                                     == "CompiledBDF")
