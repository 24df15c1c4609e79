"""Fault corpus of the dynein-motor surfaces (issues 21, 24): the ``[motors]`` table of the
beating scene and the motor-driven swimmer, ``MotorParameters`` (and ``from_dimensional``),
``classify_hopf`` on degenerate branches.

Each family has its cases in a table; the default run keeps one case per error class
(``CORPUS``, tests/conftest.py) and the ``slow`` step runs them all.  Every user error is
ONE line (exit 2, no traceback) naming the file and the field; no input is ever changed and
no output file is made.
"""
import math
import re

import numpy as np
import pytest

from counterbend.nonlinear import BundleParameters, MotorParameters, Swimmer
from counterbend.nonlinear.cli import main
from counterbend.nonlinear.sweep.bifurcation import classify_hopf

BEATING = """[bundle]
mu = 100.0
gamma = 0.5
[motors]
activity = 1300.0
duty_ratio = 0.1
force_ratio = 2.0
binding_time = 1e-3
sliding_time = 1e-3
[scene]
kind = "beating"
duration = 0.001
perturbation = 0.01
seed = 0
start = "perturbation"
[numerics]
N = 8
[output]
frames = 3
"""
DIMENSIONAL = """[bundle.dimensional]
E = 4e-22
a = 2e-7
k = 1e3
kappa_e = 1e-4
zeta_perp = 3e-3
zeta_par = 1.5e-3
L = 5e-5
[motors.dimensional]
density = 1e8
stall_force = 1e-12
detachment_force = 5e-13
speed = 5e-6
binding_rate = 10.0
unbinding_rate = 90.0
[scene]
kind = "beating"
duration = 0.001
[numerics]
N = 8
"""
SPERM = BEATING.replace("gamma = 0.5", "gamma = 0.0\nSp = 8.32").replace(
    'kind = "beating"\nduration = 0.001\n', 'kind = "swimmer"\ndrive = "motors"\nperiods = 0.1\n')
MOTOR_TABLE = re.compile(r"\[motors\]\n(?:[a-z_]+ = .*\n)+")


def _set(text, key, value):
    return re.sub(rf"^{key} = .*$", f"{key} = {value}", text, count=1, flags=re.M)


# (id, error class, scene text, what the one line names)
BAD_SCENES = [
    (f"{key}-{kind}", kind, _set(BEATING, key, value), [f"[motors] {key}", *needles])
    for key in ("activity", "duty_ratio", "force_ratio", "binding_time", "sliding_time")
    for kind, value, needles in (("nan", "nan", ["finite"]), ("inf", "inf", ["finite"]),
                                 ("negative", "-1.0", ["must be in"]),
                                 ("huge", "1e300", ["must be in"]),
                                 ("string", '"abc"', ["expected a number"]))
] + [
    # the motor rate (eta + (1 - eta) e^f*)/tau the solvers resolve (and the linear onset
    # needs): before, 1e6 ran the whole beat and failed in its analysis (exit 3), 1e-300
    # ended in a ZeroDivisionError, force_ratio = 20 in "step size less than spacing" and
    # force_ratio = 100 was a "complete" run of one frame at t = 0 (exit 0)
    ("binding_time-slow", "motor-rate", _set(BEATING, "binding_time", "1e6"),
     ["[motors] binding_time", "motor rate", "[0.05, 1e+08]"]),
    ("binding_time-fast", "motor-rate", _set(BEATING, "binding_time", "1e-300"),
     ["[motors] binding_time", "motor rate"]),
    ("force_ratio-20", "motor-rate", _set(BEATING, "force_ratio", "20.0"),
     ["[motors] binding_time", "must be in [4.36649, 1e+06]"]),
    ("force_ratio-100", "motor-rate-force", _set(BEATING, "force_ratio", "100.0"),
     ["[motors] force_ratio", "at most 32.34"]),
    ("force_ratio-over", "range", _set(BEATING, "force_ratio", "800.0"),
     ["[motors] force_ratio", "[0, 100]"]),
    ("friction", "friction", _set(BEATING, "sliding_time", "100.0"),
     ["[motors] activity", "at most 10000"]),
    ("missing-table", "missing", MOTOR_TABLE.sub("", BEATING),
     ["[motors]", "missing table"]),
    ("missing-activity", "missing", BEATING.replace("activity = 1300.0\n", ""),
     ["[motors] activity", "missing key"]),
    ("extra-key", "unknown", BEATING.replace("[motors]\n", "[motors]\nbogus = 1\n"),
     ["[motors] bogus", "unknown key", "allowed: activity"]),
    ("not-a-table", "not-table", "motors = 3\n" + MOTOR_TABLE.sub("", BEATING),
     ["[motors]", "expected a table"]),
    ("actuation-with-motors", "no-table",
     '[bundle]\nmu = 100.0\nSp = 4.0\n[motors]\nactivity = 1000.0\n[scene]\nkind = "actuation"\n',
     ["[motors]", "the actuation scene takes no [motors] table", "beating, swimmer"]),
    # the motor-driven swimmer's Sp: the fix named an N beyond N_MAX (a 100-digit
    # number) or "N <= 0"
    ("swimmer-Sp-huge", "sp", SPERM.replace("Sp = 8.32", "Sp = 1e100"),
     ["[bundle] Sp: Sp = 1e+100", "Sp must be at most 20000"]),
    ("swimmer-Sp-tiny", "sp", SPERM.replace("Sp = 8.32", "Sp = 1e-30"),
     ["[bundle] Sp: Sp = 1e-30", "Sp must be at least 0.0002"]),
    ("swimmer-no-motors", "missing", MOTOR_TABLE.sub("", SPERM),
     ["drive 'motors' needs the motors"]),
    ("start", "scene-key", _set(BEATING, "start", '"bogus"'),
     ["[scene] start", "perturbation", "critical_mode"]),
    ("perturbation", "scene-key", _set(BEATING, "perturbation", "nan"),
     ["[scene] perturbation"]),
    ("seed", "scene-key", _set(BEATING, "seed", "-1"), ["[scene] seed", "[0, 2^63)"]),
    # [motors.dimensional]: the input the user gave is named, not the derived group
    ("dimensional-density", "dimensional", _set(DIMENSIONAL, "density", "1e300"),
     ["[motors.dimensional] density", "activity", "[0, 1e+11]"]),
    ("dimensional-detachment", "dimensional",
     _set(DIMENSIONAL, "detachment_force", "1e-320"),
     ["[motors.dimensional] detachment_force", "force_ratio"]),
    ("dimensional-unbinding", "dimensional", _set(DIMENSIONAL, "unbinding_rate", "1e300"),
     ["[motors.dimensional] unbinding_rate", "binding_time", "motor rate"]),
    ("dimensional-zero", "dimensional-key", _set(DIMENSIONAL, "binding_rate", "0.0"),
     ["[motors.dimensional] binding_rate", "(0, inf)"]),
    ("dimensional-both", "both", DIMENSIONAL.replace("[motors.dimensional]",
                                                     "[motors]\nactivity = 1.0\n[motors.dimensional]"),
     ["[motors] activity", "not both"]),
    ("dimensional-no-bundle", "no-bundle",
     "[bundle]\nmu = 100.0\ngamma = 0.5\n" + DIMENSIONAL[DIMENSIONAL.index("[motors.dimensional]"):],
     ["[motors.dimensional]", "[bundle.dimensional]"]),
]


@pytest.mark.parametrize("case", BAD_SCENES, ids=[c[0] for c in BAD_SCENES])
def test_a_bad_motors_table_is_one_line_naming_the_field(tmp_path, capsys, case):
    name, kind, text, needles = case
    path = tmp_path / "beat.toml"
    path.write_text(text)
    rc = main(["run", str(path), "-o", str(tmp_path / "beat.h5"), "--quiet"])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    for needle in [str(path), *needles]:
        assert needle in lines[0], (needle, lines[0])
    assert path.read_text() == text
    assert not (tmp_path / "beat.h5").exists()


def test_the_motor_rate_bound_is_the_linear_theorys():
    """MotorParameters refuses what counterbend.linear.hopf refuses (the motor rate), so a
    beating run never fails in its closing analysis; the message names the field that can
    bring the rate into range."""
    with pytest.raises(ValueError, match=r"^binding_time .*motor rate"):
        MotorParameters(1300.0, binding_time=1e6)
    with pytest.raises(ValueError, match=r"^force_ratio .*at most 32.34"):
        MotorParameters(1300.0, force_ratio=50.0)
    assert MotorParameters(1300.0, force_ratio=20.0, binding_time=10.0).force_ratio == 20.0


def test_from_dimensional_names_the_input_behind_a_group_out_of_range():
    bundle = BundleParameters.from_dimensional(E=4e-22, a=2e-7, k=1e3, kappa_e=1e-4,
                                               zeta_perp=3e-3, zeta_par=1.5e-3, L=5e-5)
    good = dict(density=1e8, stall_force=1e-12, detachment_force=5e-13, speed=5e-6,
                binding_rate=10.0, unbinding_rate=90.0)
    for key, value, group in (("detachment_force", 1e-320, "force_ratio"),
                              ("speed", 1e-320, "sliding_time"),
                              ("density", 1e300, "activity"),
                              ("binding_rate", 1e308, "duty_ratio")):
        with pytest.raises(ValueError, match=rf"^{key} gives {group} = "):
            MotorParameters.from_dimensional(**{**good, key: value}, bundle=bundle)


def test_a_swimmer_at_a_huge_sperm_number_refuses_its_motors_in_one_line():
    """Sp^4 overflowed (OverflowError) converting the motors' times to 1/omega."""
    swimmer = Swimmer(drive="motors", motors=MotorParameters(1420.0), start="perturbation")
    with pytest.raises(ValueError, match="time unit 1/omega"):
        swimmer.motors_in_run_units(BundleParameters(mu=100.0, gamma=0.0, Sp=1e100))
    # in the run's unit the times are only rescaled: the rate bound holds in T
    run = swimmer.motors_in_run_units(BundleParameters(mu=100.0, gamma=0.0, Sp=40.0))
    assert run.binding_time == pytest.approx(1e-3 * 40.0 ** 4, rel=1e-15)


def test_classify_hopf_on_degenerate_branches():
    """Constant amplitudes, one repeated activity, bad options: undetermined or a one-line
    ValueError naming the option (before: "supercritical ... within 2.2e+13 %", a
    LinAlgError, "subcritical: the branch bends back" for a flat branch, TypeError)."""
    onset = 1000.0
    a = onset * (1 + np.linspace(0.01, 0.08, 8))
    flat = classify_hopf(a, np.full(a.size, 1e-3), onset)
    assert flat.kind == "undetermined" and "does not change" in flat.reason
    same = classify_hopf(np.full(5, 1050.0), np.linspace(0.1, 0.2, 5), onset)
    assert same.kind == "undetermined" and "5 cycles at 1 activity" in same.reason
    noisy = classify_hopf(a, np.sqrt(0.01 + 1e-3 * np.random.default_rng(0).random(a.size)),
                          onset)
    assert noisy.kind != "supercritical"
    back = classify_hopf(a, np.sqrt(0.5 - 3.0 * (a / onset - 1)), onset)
    assert back.kind == "subcritical" and "bends back" in back.reason
    for kw, name in ((dict(window="x"), "window"), (dict(threshold=None), "threshold"),
                     (dict(onset_tolerance=math.nan), "onset_tolerance")):
        with pytest.raises(ValueError, match=rf"^{name} must be a finite number > 0"):
            classify_hopf(a, np.ones(a.size), onset, **kw)
    for bad in (10 ** 400, True, -1.0):
        with pytest.raises(ValueError, match=r"^onset must be a finite number > 0"):
            classify_hopf(a, np.ones(a.size), bad)
    with pytest.raises(ValueError, match=r"^activities must be a 1-D array"):
        classify_hopf(np.ones((2, 2)), np.ones((2, 2)), onset)


# ---------------------------------------------------------------------------
# one case per error class in the default run (tests/conftest.py)
# ---------------------------------------------------------------------------
CORPUS = {
    "test_a_bad_motors_table_is_one_line_naming_the_field": lambda id_, p: p["case"][1],
}


# -- files of a run with motors --------------------------------------------------------
def _beating_run(path, **kw):
    from counterbend.nonlinear import Beating, simulate
    return simulate(BundleParameters(mu=100.0, gamma=0.5),
                    Beating(MotorParameters(1300.0), duration=0.004, perturbation=0.05),
                    N=8, n_frames=21, output=path, rtol=1e-8, atol=1e-11, **kw)


@pytest.fixture(scope="module")
def beat(tmp_path_factory):
    path = tmp_path_factory.mktemp("beat") / "full.h5"
    return path, _beating_run(path)


def test_a_failed_beating_run_keeps_its_frames_and_restarts_with_its_motor_states(
        tmp_path, beat, capsys):
    """The compiled loop's frames taken before a failing call were dropped (a run that
    stalled at t = 0.0022 kept only its frame at t = 0); the restart continues from the
    last kept frame's n+- (not the quiescent n0) and matches the uninterrupted run."""
    from counterbend.nonlinear.h5md import load
    from counterbend.nonlinear.simulation import SimulationFailed
    _, full = beat
    cut = tmp_path / "cut.h5"
    with pytest.raises(SimulationFailed, match="steps"):
        _beating_run(cut, max_steps=360)         # about half of the run's steps
    kept = load(cut)
    n = kept.t.size
    assert kept.status.startswith("failed") and 3 <= n < full.t.size
    np.testing.assert_array_equal(kept.n_plus, full.n_plus[:n])
    # the precondition of the check below: the motors are far from rest at the cut
    assert np.max(np.abs(kept.n_plus[-1] - full.n_plus[0])) > 1e-3
    assert main(["run", "--restart", str(cut), "--quiet"]) == 0, capsys.readouterr().err
    res = load(cut)
    assert res.status == "complete" and res.t.size == full.t.size
    np.testing.assert_array_equal(res.n_plus[:n], full.n_plus[:n])
    for name in ("theta", "n_plus", "n_minus"):
        np.testing.assert_allclose(getattr(res, name), getattr(full, name), rtol=0, atol=1e-6)


def test_the_vtk_export_of_a_beating_run_carries_the_motor_fields(tmp_path, beat):
    """VTK cell data had theta and sliding only; read back by the vtk wheel."""
    vtk = pytest.importorskip("vtk")
    from vtk.util.numpy_support import vtk_to_numpy
    path, full = beat
    assert main(["export", str(path), "--vtk", "-o", str(tmp_path / "v")]) == 0
    reader = vtk.vtkXMLPolyDataReader()
    reader.SetFileName(str(tmp_path / "v" / f"{path.stem}_000020.vtp"))
    reader.Update()
    cells = reader.GetOutput().GetCellData()
    for name in ("theta", "n_plus", "n_minus", "n_difference"):
        np.testing.assert_array_equal(vtk_to_numpy(cells.GetArray(name)),
                                      getattr(full, name)[20])


def test_a_beat_too_short_to_measure_says_so_beside_its_nan_frequency(tmp_path, beat, capsys):
    """Fewer than two periods in the window: the summary printed "frequency omega = nan /T
    ... direction +0"; now it says they were not measured, and the file says why."""
    import h5py
    path, full = beat
    assert math.isnan(full.scene_output["beat_frequency"])      # 0.002 T < 2 periods
    with h5py.File(path, "r") as f:
        assert "two whole periods" in f["counterbend/results/beat_frequency"].attrs["undefined"]
    scene = tmp_path / "short.toml"
    scene.write_text(BEATING)
    assert main(["run", str(scene), "-o", str(tmp_path / "short.h5")]) == 0
    out = capsys.readouterr().out
    assert "frequency and direction not measured" in out and "nan" not in out, out


def test_a_run_whose_compiled_loop_cannot_start_fails_instead_of_completing(tmp_path):
    """A loop that refused to start (a non-finite first derivative) ended in "complete",
    exit 0, with one frame at t = 0.  The groups are forced past MotorParameters' checks
    (f* = 700: e^{f*} / tau overflows the rates) to build such a model."""
    from counterbend.nonlinear import Beating, simulate
    from counterbend.nonlinear.simulation import SimulationFailed
    motors = MotorParameters(1300.0)
    object.__setattr__(motors, "force_ratio", 700.0)
    out = tmp_path / "x.h5"
    with pytest.raises(SimulationFailed, match="not finite"):
        # (gamma = 0: with a compliant base a friction at rest of e^-700 is refused first)
        simulate(BundleParameters(mu=100.0, gamma=0.0), Beating(motors, duration=0.001), N=8,
                 n_frames=5, output=out, method="CompiledBDF")
    import h5py
    with h5py.File(out, "r") as f:           # (load rebuilds the scene: it refuses f* = 700)
        assert f["counterbend"].attrs["status"].startswith("failed: CompiledBDF integration")
