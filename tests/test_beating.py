"""The beating scene (nonlinear/scenes/beating.py, issue 21): a held bundle driven by its
own dynein motors, started from the quiescent state with a seeded perturbation or from
the linear critical mode; its scene file ([motors] table), trajectory file and fields."""
import re
import subprocess

import numpy as np
import pytest

from counterbend.linear import hopf
from counterbend.nonlinear import (Beating, BundleParameters, MotorParameters, load,
                                   simulate)
from counterbend.nonlinear.scenefile import SceneFileError, example_dir, load_scene_text

P = BundleParameters(mu=100.0, gamma=0.5)
ONSET = hopf(100.0, 0.5)


def test_below_the_onset_the_perturbation_decays_above_it_beats_in_the_linear_direction():
    """At 0.8 mu_a* the tip amplitude decays; at 1.22 mu_a* the perturbation grows into a
    beat travelling as the critical mode does (tip to base here), at a frequency within
    15 % of omega* (the beat's nonlinear shift at 1.22 mu_a*, N = 12: there it is already
    modulated, quasi-periodic; a limit cycle up to about 1.15 mu_a*)."""
    below = simulate(P, Beating(MotorParameters(0.8 * ONSET.activity), duration=0.01,
                                perturbation=1e-2), N=12, n_frames=3)
    assert below.status == "complete" and below.scene_output["growth_rate"] < 0.0
    above = simulate(P, Beating(MotorParameters(1.22 * ONSET.activity), duration=0.03,
                                perturbation=1e-2), N=12, n_frames=3)
    out = above.scene_output
    assert out["tip_amplitude"] > 0.03           # grown from 1e-2 to a beat of ~0.1 rad
    assert out["direction"] == ONSET.direction == -1
    assert abs(out["beat_frequency"] / ONSET.frequency - 1.0) < 0.15
    assert out["linear_activity"] == pytest.approx(ONSET.activity, rel=1e-12)


def test_the_critical_mode_start_is_the_linear_mode_and_the_motors_quiescent_fractions():
    """start = "critical_mode": theta = Re(A theta~(s)) with max |theta| = perturbation,
    n+- = n0 +- Re(A dn~)/2; start = "perturbation": theta smooth and seeded, n+- = n0."""
    s = (np.arange(20) + 0.5) / 20
    m = MotorParameters(ONSET.activity)
    scene = Beating(m, start="critical_mode", perturbation=1e-3)
    y = scene.initial_state(P, 20)
    theta = np.real(ONSET.mode(s))
    a = 1e-3 / np.max(np.abs(ONSET.mode(s)))
    np.testing.assert_allclose(y[:20], a * theta, rtol=1e-12, atol=1e-18)
    dn = np.real(a * ONSET.mode.motor_tilde(s))
    np.testing.assert_allclose(y[-40:-20] - y[-20:], dn, rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(y[-40:-20] + y[-20:], 2 * m.quiescent_fraction, rtol=1e-12)
    a, b = (Beating(m, seed=k).initial_state(P, 20) for k in (0, 1))
    assert np.max(np.abs(a[:20])) <= 1e-3 and not np.allclose(a[:20], b[:20])
    np.testing.assert_array_equal(a[-40:], m.quiescent_fraction)


def test_a_beating_scene_file_runs_and_its_file_restores_the_scene(tmp_path):
    """The shipped beating.toml parses ([motors] table into MotorParameters);
    `counterbend run` writes a trajectory whose n+- h5dump reads and load() restores."""
    spec = load_scene_text((example_dir() / "beating.toml").read_text(), "beating.toml")
    assert spec.scene.kind == "beating" and spec.scene.motors.activity == 1170.0
    text = (example_dir() / "beating.toml").read_text().replace("duration = 0.05",
                                                               "duration = 0.002")
    text = text.replace("N = 40", "N = 8").replace("frames = 501", "frames = 5")
    path = tmp_path / "beat.toml"
    path.write_text(text)
    out = tmp_path / "beat.h5"
    run = subprocess.run(["counterbend", "run", str(path), "-o", str(out)],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "linear Hopf onset" in run.stdout
    res = load(out)
    assert res.scene == spec.scene.__class__(**{**spec.scene.__dict__, "duration": 0.002})
    assert res.n_plus.shape == (5, 8)
    dump = subprocess.run(["h5dump", "-d", "/observables/n_plus/value", "-m", "%.17g",
                           str(out)], capture_output=True, text=True)
    assert dump.returncode == 0, dump.stderr
    body = re.sub(r"\(\s*\d+(\s*,\s*\d+)*\s*\):", " ", dump.stdout.split("DATA {")[1].split("}")[0])
    assert np.array_equal([float(x) for x in body.replace(",", " ").split()],
                          res.n_plus.ravel())
    # ParaView's description: n+ - n- as cell data beside theta and the sliding (meshio)
    meshio = pytest.importorskip("meshio")
    with meshio.xdmf.TimeSeriesReader(str(tmp_path / "beat.xdmf")) as reader:
        reader.read_points_cells()
        _, _, cells = reader.read_data(4)
    assert set(cells) == {"theta", "sliding", "n_difference"}
    np.testing.assert_array_equal(np.ravel(cells["n_difference"][0]), res.n_difference[4])


@pytest.mark.parametrize("table, key, value", [
    ("motors", "duty_ratio", "1.0"), ("motors", "activty", "1.0"),
    ("scene", "start", '"quiet"')])
def test_bad_beating_scene_files_name_the_field(table, key, value):
    text = (example_dir() / "beating.toml").read_text()
    lines = text.splitlines()
    at = lines.index(f"[{table}]")
    lines.insert(at + 1, f"{key} = {value}")
    lines = [ln for i, ln in enumerate(lines) if i == at + 1 or not ln.startswith(key + " ")]
    with pytest.raises(SceneFileError, match=rf"\[{table}\] {key}") as exc:
        load_scene_text("\n".join(lines), "b.toml")
    assert "\n" not in str(exc.value)


@pytest.mark.slow     # the motors' group loop: a compile of its own; the batch runs held bundles by default
def test_the_batch_runs_beating_scenes_in_one_compiled_group_as_simulate_does():
    """simulate_batch covers the beating scene (issue 22): its cases in one compiled
    group, each the very run simulate makes (frames, the motors' fields, the beat)."""
    from counterbend.nonlinear import simulate_batch
    scenes = [Beating(MotorParameters(a), duration=0.004, perturbation=1e-2)
              for a in (900.0, 1300.0)]
    batch = simulate_batch([P, P], scenes, N=10, n_frames=5)
    assert [members for _, members in batch.groups] == [[0, 1]]
    for res, scene in zip(batch, scenes):
        one = simulate(P, scene, N=10, n_frames=5)
        assert res.stats.method == one.stats.method == "CompiledBDF"
        np.testing.assert_array_equal(res.theta, one.theta)
        np.testing.assert_array_equal(res.motor_power, one.motor_power)
        assert res.scene_output["tip_amplitude"] == one.scene_output["tip_amplitude"]


def test_motors_without_friction_on_a_compliant_base_are_refused_naming_the_field():
    with pytest.raises(ValueError, match="motors.activity") as exc:
        simulate(P, Beating(MotorParameters(0.0), duration=1e-3), N=8)
    assert "\n" not in str(exc.value)


def test_motor_work_is_fluid_plus_internal_dissipation_plus_the_elastic_energy_gained():
    """Energy balance over a window of a growing beat (physics.md): int P_m dt = int (P_fluid
    + D_internal) dt + U(t1) - U(t0), P_m = mu_a int (n+ - n-) dDelta/dt ds the motors'
    power input (frame field motor_power), D the cross-links' and motors' friction
    (internal_dissipation), P_fluid the fluid's (fluid_dissipation, the model's), U
    the elastic energies. Simpson's rule on 801 frames (~8 per 1e-4 T, quadrature error
    ~1e-10); at rtol 1e-9 the balance closes to 1e-7 of the motor work (measured 4e-9;
    1e-6 at rtol 1e-6: the integrator's tolerance sets it)."""
    from scipy.integrate import simpson
    scene = Beating(MotorParameters(1300.0), duration=0.004, perturbation=0.05)
    res = simulate(P, scene, N=10, n_frames=801, rtol=1e-9, atol=1e-11,
                   observables=("sliding", "energies"))
    model = scene.build_model(P, 10)
    j = 400                                    # the fluid's field: the model's dissipation
    y = scene.state_from_frame(res, j)
    assert res.fluid_dissipation[j] == pytest.approx(model.power(res.t[j], y,
                                                                 model.rhs(res.t[j], y)),
                                                     rel=1e-12)
    U = res.energy_bending + res.energy_sliding + res.energy_basal
    work = simpson(res.motor_power, x=res.t)
    spent = simpson(res.internal_dissipation + res.fluid_dissipation, x=res.t)
    assert work > 1.0 and U[-1] - U[0] > 0.01 * work       # the beat grows: work is stored
    assert abs(work - spent - (U[-1] - U[0])) < 1e-7 * work


def test_the_beating_pictures_show_theta_sliding_and_the_motors_and_animate(tmp_path):
    """counterbend plot of a beating run: the kymograph sheet draws theta, the curvature,
    the sliding (the scene's own) and n+ - n- (the motors' declared kymograph); the
    time-series sheet the motor power and internal dissipation; animate writes a movie."""
    from counterbend.nonlinear.plotting import animate, plot_trajectory
    res = simulate(P, Beating(MotorParameters(1300.0), duration=0.003, perturbation=0.05),
                   N=8, n_frames=21)
    paths = plot_trajectory(res, tmp_path)
    kymo = (tmp_path / "trajectory_kymographs.txt").read_text()
    assert "(c) sliding" in kymo and "(d) n_difference" in kymo
    series = (tmp_path / "trajectory_timeseries.txt").read_text()
    assert "motor_power" in series and "internal_dissipation" in series
    assert all(p.exists() for p in paths)
    np.testing.assert_array_equal(res.n_difference, res.n_plus - res.n_minus)
    movie, _ = animate(res, tmp_path / "beat.gif", max_frames=5)
    assert movie.exists() and movie.stat().st_size > 0


def test_from_the_critical_mode_the_scene_brackets_the_linear_onset():
    """Started on the linear critical mode (amplitude 1e-3), the beat decays at 0.98 mu_a*
    and grows at 1.02 mu_a*, at the linear growth rates (about -/+60 per T, within 15 %),
    travelling tip to base as the mode does; its frequency moves through omega* with the
    activity, the two runs' mean within 0.3 % of omega* (N = 16: measured 0.02 %)."""
    runs = {f: simulate(P, Beating(MotorParameters(f * ONSET.activity), duration=0.02,
                                   start="critical_mode", perturbation=1e-3),
                        N=16, n_frames=3, rtol=1e-8, atol=1e-12).scene_output
            for f in (0.98, 1.02)}
    assert -70.0 < runs[0.98]["growth_rate"] < -50.0 and 50.0 < runs[1.02]["growth_rate"] < 75.0
    assert runs[0.98]["direction"] == runs[1.02]["direction"] == ONSET.direction
    w = [runs[f]["beat_frequency"] / ONSET.frequency for f in (0.98, 1.02)]
    assert w[1] < 1.0 < w[0] and abs(0.5 * (w[0] + w[1]) - 1.0) < 3e-3


def test_without_a_basal_spring_the_uniform_sliding_beat_is_measured_on_the_sliding():
    """gamma = 1: the first onset is the uniform sliding mode (hopf: bending False), theta
    stays at round-off; the beat is measured on the basal sliding, with no direction."""
    onset = hopf(100.0, 1.0)
    assert not onset.bending
    out = simulate(BundleParameters(mu=100.0, gamma=1.0),
                   Beating(MotorParameters(1.05 * onset.activity), duration=0.01,
                           start="critical_mode"), N=8, n_frames=3).scene_output
    assert out["tip_amplitude"] < 1e-12 and out["basal_sliding_amplitude"] > 1e-3
    assert out["direction"] == 0 and out["growth_rate"] > 0
    assert abs(out["beat_frequency"] / onset.frequency - 1.0) < 0.05
