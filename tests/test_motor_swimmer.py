"""The swimmer driven by dynein motors (swimmer, drive = "motors", issue 21): a free
bundle with a head whose own motors beat it, and it swims."""
import subprocess

import numpy as np
import pytest

from counterbend.linear import hopf
from counterbend.nonlinear import BundleParameters, MotorParameters, Swimmer, simulate
from counterbend.nonlinear.scenefile import example_dir, load_scene_text

ONSET = hopf(100.0, 0.0)
#: the run's unit 1/omega at the held onset frequency: Sp^4 = omega* T
P = BundleParameters(mu=100.0, gamma=0.0, Sp=ONSET.frequency ** 0.25)


def _swim(N=36, periods=16.0, **kw):
    scene = Swimmer(drive="motors", motors=MotorParameters(1.3 * ONSET.activity),
                    start="perturbation", perturbation=0.05, periods=periods, **kw)
    return simulate(P, scene, N=N, n_frames=5)


def test_a_sperm_driven_by_its_motors_swims_head_first_with_a_base_to_tip_wave():
    """Above the onset the perturbation grows into a beat (several whole beats in the last
    half, shape periodic to 1e-3 rad) and the swimmer moves along its heading: head first
    (U > 0) with the wave running base to tip (direction +1), the sign the wave's
    direction gives; its displacement over the analysed beats is far above the noise
    (the integrator's rtol 1e-6 L, and the lateral drift of the symmetric beat)."""
    res = _swim()
    out = res.scene_output
    assert res.status == "complete" and out["beats"] >= 3
    assert out["periodicity"] < 1e-3
    assert out["direction"] == 1 and out["swimming_speed"] > 0
    assert np.sign(out["swimming_speed"]) == out["direction"]
    per_beat = out["displacement"] / out["beats"]
    assert per_beat > 1e-4
    assert abs(out["lateral_speed"]) < 1e-2 * out["swimming_speed"]
    assert res.n_plus.shape == (5, 36) and np.all(np.isfinite(res.motor_power))


def test_a_motor_swimmer_scene_file_runs(tmp_path):
    text = (example_dir() / "motor_sperm.toml").read_text()
    spec = load_scene_text(text, "motor_sperm.toml")
    assert spec.scene.drive == "motors" and spec.scene.motors.activity == 1420.0
    small = text.replace("periods = 20", "periods = 0.5").replace("N = 40", "N = 12")
    path = tmp_path / "ms.toml"
    path.write_text(small.replace("frames = 401", "frames = 3"))
    run = subprocess.run(["counterbend", "run", str(path), "-o", str(tmp_path / "ms.h5")],
                         capture_output=True, text=True)
    # half a beat: the run completes and its file is written, without swimming results
    assert run.returncode == 0 and (tmp_path / "ms.h5").exists(), run.stderr


@pytest.mark.parametrize("kw, field", [
    (dict(drive="motors"), "motors"),
    (dict(drive="motors", motors=MotorParameters(1000.0)), "start"),
    (dict(motors=MotorParameters(1000.0)), "motors"),
    (dict(start="perturbation"), "start"),
    (dict(drive="dynein"), "drive")])
def test_inconsistent_motor_drives_are_refused_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=field) as exc:
        Swimmer(**kw)
    assert "\n" not in str(exc.value)


@pytest.mark.slow     # the motor swimmers' group loop: a compile of its own; the batch runs held bundles by default
def test_the_batch_runs_motor_swimmers_as_simulate_does():
    """The batch records the analysis' sample times once (a dry run): the motor
    swimmer's analysis asks for one set, and gives the very results of simulate."""
    from counterbend.nonlinear import simulate_batch
    scenes = [Swimmer(drive="motors", motors=MotorParameters(f * ONSET.activity),
                      start="perturbation", perturbation=0.05, periods=16) for f in (1.3, 1.5)]
    batch = simulate_batch([P, P], scenes, N=36, n_frames=3)
    for res, scene in zip(batch, scenes):
        one = simulate(P, scene, N=36, n_frames=3)
        assert res.stats.method == one.stats.method == "CompiledBDF"
        np.testing.assert_array_equal(res.theta, one.theta)
        np.testing.assert_array_equal(res.n_plus, one.n_plus)
        assert res.scene_output["beats"] >= 3
        assert res.scene_output["swimming_speed"] == one.scene_output["swimming_speed"]


def test_the_swimmer_spends_the_motor_work_in_the_fluid_the_head_and_the_sliding():
    """The free swimmer's energy balance (gamma = 0.3: the basal sliding a coordinate):
    int P_m dt = int (P_fluid + D_internal) dt + U(t1) - U(t0), P_fluid the bundle's and
    the head's dissipation (frame field fluid_dissipation); Simpson's rule on 2401 frames over 3 periods, at rtol 1e-9:
    within 1e-7 of the motor work (measured 3e-9; the quadrature's h^4 error dominates)."""
    from scipy.integrate import simpson
    p = BundleParameters(mu=100.0, gamma=0.3, Sp=P.Sp)
    scene = Swimmer(drive="motors", motors=MotorParameters(1.3 * ONSET.activity),
                    start="perturbation", perturbation=0.1, periods=3)
    res = simulate(p, scene, N=16, n_frames=2401, rtol=1e-9, atol=1e-11,
                   observables=("sliding", "energies"))
    assert scene.build_model(p, 16).sliding_coordinate
    U = res.energy_bending + res.energy_sliding + res.energy_basal
    work = simpson(res.motor_power, x=res.t)
    spent = simpson(res.internal_dissipation + res.fluid_dissipation, x=res.t)
    assert work > 1.0
    assert abs(work - spent - (U[-1] - U[0])) < 1e-7 * work
