"""Results in physical units, boundary warnings, CLI wording, progress bar, repr, help text."""
import io
import math
import os
import re
import shutil
import sys
import warnings

import h5py
import numpy as np
import pytest

from counterbend.nonlinear import (Actuation, BundleParameters, Probe, ProgressBar, Relaxation,
                                   load, simulate)
from counterbend.nonlinear.cli import build_parser, main
from counterbend.nonlinear.units import (DIMENSIONS, INPUT_DIMENSIONS, UNIT_SYSTEMS, ParameterWarning,
                                         factor, parameter_warnings, propulsive_force_dimensional,
                                         scales, unit_string)

# the shipped sea-urchin scene's inputs (SI)
SU = dict(E=1.0e-21, a=0.2e-6, k=1000.0, kappa_e=0.03, zeta_perp=1.822e-3, zeta_par=1.066e-3,
          L=30.0e-6, omega=219.9)


def _su_in_um_s_pN():
    """The same bundle written in um, s, pN by hand (not through factor())."""
    return dict(E=1.0e-21 * 1e12 * 1e12,        # N m^2 -> pN um^2
                a=0.2, k=1000.0 * 1e12 / 1e12,  # N m^-2 -> pN um^-2 (= 1)
                kappa_e=0.03 * 1e12 / 1e6,       # N m^-1 -> pN um^-1
                zeta_perp=1.822e-3, zeta_par=1.066e-3,   # N s m^-2 = pN s um^-2
                L=30.0, omega=219.9, units="um-s-pN")


# ----------------------------------------------------------------------------- unit algebra
def test_unit_strings_are_h5md_style():
    assert unit_string("length", "SI") == "m" and unit_string("length", "um-s-pN") == "um"
    assert unit_string("force", "um-s-pN") == "pN"
    assert unit_string("energy", "SI") == "J" and unit_string("energy", "um-s-pN") == "pN um"
    assert unit_string("bending_stiffness", "SI") == "N m2"
    assert unit_string("drag", "um-s-pN") == "pN um-2 s"
    assert unit_string("frequency", "SI") == "s-1"
    with pytest.raises(ValueError, match="units must be one of SI, um-s-pN, got 'cgs'"):
        unit_string("length", "cgs")


@pytest.mark.parametrize("q", sorted(DIMENSIONS))
def test_factors_round_trip(q):
    for a in UNIT_SYSTEMS:
        for b in UNIT_SYSTEMS:
            assert factor(q, a, b) * factor(q, b, a) == pytest.approx(1.0, rel=1e-15)
    assert factor(q, "SI", "SI") == 1.0


def test_known_factors():
    assert factor("length", "SI", "um-s-pN") == pytest.approx(1e6)
    assert factor("force", "SI", "um-s-pN") == pytest.approx(1e12)
    assert factor("energy", "SI", "um-s-pN") == pytest.approx(1e18)      # 1 J = 1e18 pN um
    assert factor("bending_stiffness", "SI", "um-s-pN") == pytest.approx(1e24)
    assert factor("crosslink_stiffness", "SI", "um-s-pN") == pytest.approx(1.0)
    assert factor("drag", "SI", "um-s-pN") == pytest.approx(1.0)


def test_groups_by_hand_and_independent_of_the_input_units():
    p = BundleParameters.from_dimensional(**SU)
    # by hand: mu = a^2 L^2 k / E = (0.04e-12)(900e-12)(1000)/1e-21 = 36
    assert p.mu == pytest.approx(36.0, rel=1e-12)
    assert p.gamma == pytest.approx(0.5, rel=1e-12)       # kL = 0.03 = kappa_e
    assert p.Sp == pytest.approx(30e-6 * (1.822e-3 * 219.9 / 1e-21) ** 0.25, rel=1e-12)
    assert p.Sp == pytest.approx(4.2444, abs=1e-4)
    q = BundleParameters.from_dimensional(**_su_in_um_s_pN())
    assert (q.mu, q.gamma, q.drag_ratio) == pytest.approx((p.mu, p.gamma, p.drag_ratio), rel=1e-12)
    assert q.Sp == pytest.approx(p.Sp, rel=1e-12)
    with pytest.raises(ValueError, match="units must be one of"):
        BundleParameters.from_dimensional(**SU, units="furlongs")


def test_scales_by_hand():
    sc = scales(dict(SU, units="SI"), True, "SI")
    assert sc["length"] == 30e-6
    assert sc["time"] == pytest.approx(1 / 219.9)
    assert sc["force"] == pytest.approx(1e-21 / 9e-10)          # E/L^2 = 1.111 pN
    assert sc["energy"] == pytest.approx(1e-21 / 30e-6)          # E/L
    assert sc["sliding"] == 0.2e-6
    um = scales(_su_in_um_s_pN(), True, "um-s-pN")
    assert um["length"] == pytest.approx(30.0)
    assert um["force"] == pytest.approx(1.1111111, rel=1e-6)    # pN
    assert um["energy"] == pytest.approx(33.333333, rel=1e-6)   # pN um
    # relaxation time unit zeta_perp L^4 / E = 1.822e-3 * 8.1e-19 / 1e-21 = 1.47582 s
    rel = scales(SU, False, "SI")
    assert rel["time"] == pytest.approx(1.822e-3 * (30e-6) ** 4 / 1e-21, rel=1e-12)
    assert rel["time"] == pytest.approx(1.47582, rel=1e-5)
    # inputs in um-s-pN, result in SI: the same numbers
    back = scales(_su_in_um_s_pN(), True, "SI")
    for k, v in sc.items():
        assert back[k] == pytest.approx(v, rel=1e-12)
    with pytest.raises(ValueError, match="no dimensional inputs"):
        scales(None, True)


def test_propulsive_force_formula_by_hand():
    # -(zeta_perp - zeta_par) (omega/2pi) sqrt(E/(omega zeta_perp)) Upsilon_x at Upsilon_x = 1
    f = propulsive_force_dimensional(1.0, SU, "SI")
    by_hand = -(0.756e-3) * (219.9 / (2 * math.pi)) * math.sqrt(1e-21 / (219.9 * 1.822e-3))
    assert f == pytest.approx(by_hand, rel=1e-12)
    assert f == pytest.approx(-1.3219e-12, rel=1e-4)
    assert propulsive_force_dimensional(1.0, SU, "um-s-pN") == pytest.approx(f * 1e12, rel=1e-12)


# ----------------------------------------------------------------------------- results
@pytest.fixture(scope="module")
def su_run(tmp_path_factory):
    p = BundleParameters.from_dimensional(**SU)
    out = tmp_path_factory.mktemp("su") / "su.h5"
    res = simulate(p, Actuation(amplitude=0.2, periods=1.2, start="linear"), N=20, rtol=1e-6,
                   n_frames=13, output=out)
    return res, out


def test_to_dimensional_converts_every_field(su_run):
    res, _ = su_run
    d = res.to_dimensional("SI")
    assert d.unit["length"] == "m" and d.unit["time"] == "s" and d.unit["force"] == "N"
    np.testing.assert_allclose(d.t, res.t / 219.9, rtol=1e-14)
    np.testing.assert_allclose(d.positions, res.positions * 30e-6, rtol=1e-14)
    np.testing.assert_allclose(d.sliding, res.sliding * 0.2e-6, rtol=1e-14)
    np.testing.assert_allclose(d.energy_bending, res.energy_bending * (1e-21 / 30e-6), rtol=1e-14)
    np.testing.assert_allclose(d.fluid_force, res.fluid_force * (1e-21 / 9e-10), rtol=1e-14)
    np.testing.assert_allclose(d.theta, res.theta)
    assert d.s_joints[-1] == pytest.approx(30e-6)
    # two independent routes to the mean force: the paper's formula from Upsilon_x, and
    # the period-averaged fluid force times E/L^2
    assert d.propulsive_force == pytest.approx(d.mean_fluid_force[0], rel=1e-9)
    assert d.scene_output["propulsive_force"] == d.propulsive_force
    um = res.to_dimensional("um-s-pN")
    assert um.propulsive_force == pytest.approx(d.propulsive_force * 1e12, rel=1e-12)
    np.testing.assert_allclose(um.positions, d.positions * 1e6, rtol=1e-14)
    assert um.unit["energy"] == "pN um"
    assert um.inputs["E"] == pytest.approx(1e-21 * 1e24)
    assert "DimensionalResult(" in repr(um) and "pN" in repr(um)


def test_to_dimensional_needs_dimensional_inputs():
    res = simulate(BundleParameters(mu=10, gamma=0), Relaxation(duration=0.002), N=8, n_frames=3)
    with pytest.raises(ValueError, match="no dimensional inputs"):
        res.to_dimensional()
    with pytest.raises(ValueError, match="units must be one of"):
        res.to_dimensional("imperial")


def test_loaded_file_converts_the_same_and_has_unit_attributes(su_run):
    res, path = su_run
    back = load(path)
    np.testing.assert_allclose(back.to_dimensional("um-s-pN").positions,
                               res.to_dimensional("um-s-pN").positions, rtol=1e-14)
    with h5py.File(path, "r") as f:            # plain h5py, not the package's reader
        g = f["parameters/physical_units"]
        assert g.attrs["input_units"] == "SI"
        assert g["SI/L"][()] == pytest.approx(30e-6) and g["SI/L"].attrs["unit"] == "m"
        assert g["um-s-pN/L"][()] == pytest.approx(30.0) and g["um-s-pN/L"].attrs["unit"] == "um"
        assert g["um-s-pN/E"].attrs["unit"] == "pN um2"
        assert g["um-s-pN/force_scale"][()] == pytest.approx(1.1111111, rel=1e-6)
        assert g["um-s-pN/force_scale"].attrs["unit"] == "pN"
        assert g["SI/time_scale"][()] == pytest.approx(1 / 219.9)
        assert g["SI/time_scale"].attrs["unit"] == "s"
        for system in UNIT_SYSTEMS:
            for key in INPUT_DIMENSIONS:
                assert key in g[system]


def test_dimensionless_file_has_no_physical_units(tmp_path):
    out = tmp_path / "r.h5"
    simulate(BundleParameters(mu=10, gamma=0), Relaxation(duration=0.002), N=8, n_frames=3, output=out)
    with h5py.File(out, "r") as f:
        assert "physical_units" not in f["parameters"]


def test_to_xarray(su_run):
    xr = pytest.importorskip("xarray")
    res, _ = su_run
    ds = res.to_xarray()
    assert isinstance(ds, xr.Dataset)
    assert ds["theta"].dims == ("t", "s") and ds["positions"].dims == ("t", "joint", "xy")
    assert ds["positions"].attrs["units"] == "L" and ds["t"].attrs["units"] == "1/omega"
    np.testing.assert_allclose(ds["theta"].values, res.theta)
    um = res.to_xarray("um-s-pN")
    assert um["positions"].attrs["units"] == "um" and um["fluid_force"].attrs["units"] == "pN"
    np.testing.assert_allclose(um["t"].values, res.t / 219.9)
    assert um.attrs["propulsive_force_units"] == "pN"
    assert um.attrs["propulsive_force"] == pytest.approx(res.to_dimensional("um-s-pN").propulsive_force)
    assert float(um["s"][-1]) == pytest.approx(30.0 * (1 - 0.5 / 20))


def test_to_xarray_without_xarray_says_how_to_install(su_run, monkeypatch):
    monkeypatch.setitem(sys.modules, "xarray", None)
    with pytest.raises(ImportError, match=r'pip install "counterbend\[xarray\]"'):
        su_run[0].to_xarray()


def test_repr_is_concise(su_run):
    res, _ = su_run
    text = repr(res)
    assert len(text) < 300 and "\n" not in text
    assert text.startswith("SimulationResult(actuation") and "N=20" in text and "13 frames" in text
    assert "upsilon_x=" in text and "dimensional inputs in SI" in text
    big = simulate(BundleParameters(mu=10, gamma=0), Relaxation(duration=0.002), N=200, n_frames=50)
    assert len(repr(big)) < 300


# ----------------------------------------------------------------------------- warnings
def test_boundary_warnings_name_the_input():
    near1 = BundleParameters.from_dimensional(**dict(SU, kappa_e=1e-9))
    msgs = parameter_warnings(near1)
    assert len(msgs) == 1 and "gamma" in msgs[0] and "kappa_e = 1e-09 N m-1" in msgs[0]
    assert "within 0.001 of 1" in msgs[0]
    near0 = BundleParameters.from_dimensional(**dict(SU, kappa_e=1e3))
    assert "within 0.001 of 0" in parameter_warnings(near0)[0]
    assert parameter_warnings(BundleParameters(mu=100, gamma=0.9995))[0].startswith("gamma = 0.9995")
    assert parameter_warnings(BundleParameters(mu=100, gamma=0.0)) == []      # exactly 0: a choice
    assert parameter_warnings(BundleParameters(mu=100, gamma=1.0)) == []
    assert parameter_warnings(BundleParameters(mu=0.0, gamma=0.0)) == []      # Euler-Bernoulli
    assert "below 0.001" in parameter_warnings(BundleParameters(mu=1e-4))[0]
    hi = parameter_warnings(BundleParameters.from_dimensional(**dict(SU, k=1e9)))
    assert any("above 1e+06" in m and "k = 1e+09 N m-2" in m for m in hi)
    sp = parameter_warnings(BundleParameters(mu=10, Sp=30), Actuation(), N=80)
    assert len(sp) == 1 and "Sp = 30" in sp[0] and "N = 80" in sp[0] and "N >= 120" in sp[0]
    assert parameter_warnings(BundleParameters(mu=10, Sp=30), Actuation(), N=120) == []
    assert parameter_warnings(BundleParameters(mu=10, Sp=30), Relaxation(), N=8) == []   # no Sp


def test_simulate_issues_a_parameter_warning():
    with pytest.warns(ParameterWarning, match="gamma = 0.9999"):
        simulate(BundleParameters(mu=10, gamma=0.9999), Relaxation(duration=0.001), N=8, n_frames=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ParameterWarning)
        simulate(BundleParameters(mu=10, gamma=0.5), Relaxation(duration=0.001), N=8, n_frames=2)


# ----------------------------------------------------------------------------- CLI wording
SCENE = """
[bundle]
mu = 100.0
gamma = 0.0
Sp = 4.0
[scene]
kind = "actuation"
amplitude = 0.3
periods = 1.1
start = "linear"
[numerics]
N = 16
[output]
frames = 12
"""


def _run_cli(argv, capsys):
    code = main(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_run_summary_says_nonlinear_and_linear_with_difference(tmp_path, capsys):
    from counterbend.linear import actuation
    scene = tmp_path / "a.toml"
    scene.write_text(SCENE)
    code, out, err = _run_cli(["run", str(scene), "-o", str(tmp_path / "a.h5")], capsys)
    assert code == 0, err
    lines = out.splitlines()
    nl = next(l for l in lines if l.startswith("propulsive force over the last beat"))
    assert "(nonlinear, A = 0.3 rad, N = 16): Upsilon_x = " in nl
    ups = float(nl.rsplit("= ", 1)[1])
    lin = next(l for l in lines if "linear theory, same parameters and amplitude" in l)
    ul = float(re.search(r"Upsilon_x = (\S+);", lin).group(1))
    assert ul == pytest.approx(actuation(4.0, 100.0, 0.0, 0.3).propulsive_force(), rel=1e-5)
    pct = float(re.search(r"= ([+-]\d+\.\d+) %", lin).group(1))
    assert pct == pytest.approx(100 * (ups - ul) / abs(ul), abs=0.01)
    assert any(l.startswith("tip first harmonic of theta") and "N = 16" in l for l in lines)
    assert any("linear theory: A = " in l and "relative difference of A" in l for l in lines)
    assert "bundle: mu = 100, gamma = 0, Sp = 4, drag_ratio = 0.5" in out
    assert "units of 1/omega" in out and "pN" not in out          # no dimensional inputs
    assert "warning" not in err


def test_run_in_physical_units(tmp_path, capsys):
    text = SCENE.replace("[bundle]\nmu = 100.0\ngamma = 0.0\nSp = 4.0\n", "[bundle.dimensional]\n"
                         + "\n".join(f"{k} = {v!r}" for k, v in SU.items()) + "\n")
    scene = tmp_path / "d.toml"
    scene.write_text(text)
    code, out, err = _run_cli(["run", str(scene), "--out", str(tmp_path / "d.h5"),
                               "--units", "um-s-pN"], capsys)
    assert code == 0, err
    assert "units: L = 30 um, time unit 1/omega = 0.004548 s, force unit E/L^2 = 1.111 pN" in out
    assert re.search(r"mean Fx of the fluid on the bundle = \S+ pN \(nonlinear\), \S+ pN \(linear\)", out)
    assert "(from the dimensional inputs, SI)" in out
    # the same scene without --units speaks SI (the inputs' system)
    code, out, err = _run_cli(["run", str(scene), "-o", str(tmp_path / "e.h5")], capsys)
    assert code == 0 and " N (nonlinear)" in out and "L = 3e-05 m" in out


def test_units_on_a_dimensionless_scene_is_one_line_error(tmp_path, capsys):
    scene = tmp_path / "a.toml"
    scene.write_text(SCENE)
    code, out, err = _run_cli(["run", str(scene), "-o", str(tmp_path / "x.h5"), "--units", "SI"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "--units SI needs a scene with [bundle.dimensional]" in err
    assert not (tmp_path / "x.h5").exists()


def test_run_prints_one_warning_line_naming_the_input(tmp_path, capsys):
    text = SCENE.replace("gamma = 0.0", "gamma = 0.9999")
    scene = tmp_path / "w.toml"
    scene.write_text(text)
    code, out, err = _run_cli(["run", str(scene), "-o", str(tmp_path / "w.h5")], capsys)
    assert code == 0
    warn = [l for l in err.splitlines() if "warning:" in l]
    assert warn == ["counterbend: warning: gamma = 0.9999 is within 0.001 of 1"]


def test_linear_command_says_linear_theory_and_amplitude(capsys):
    code, out, _ = _run_cli(["linear", "actuation", "--amplitude", "0.2"], capsys)
    assert code == 0
    assert "Angular actuation (linear theory)" in out
    assert "(linear theory at amplitude A = 0.2 rad" in out


def test_probe_summary(tmp_path, capsys):
    from counterbend.nonlinear.scenefile import examples
    scene = tmp_path / "p.toml"
    scene.write_text(examples()["probe"][1].replace("N = 80", "N = 24"))
    code, out, err = _run_cli(["run", str(scene), "-o", str(tmp_path / "p.h5")], capsys)
    assert code == 0, err
    assert "probe equilibrium (nonlinear, N = 24): F = (0, 50) E/L^2 at s_p = 0.5 L" in out
    assert re.search(r"counterbend: yes; the unloaded part turns back 0\.98\d of the loaded turning", out)


def test_scene_error_names_the_key_once(tmp_path, capsys):
    scene = tmp_path / "bad.toml"
    scene.write_text(SCENE.replace("mu = 100.0", "mu = -1.0"))
    code, _, err = _run_cli(["run", str(scene)], capsys)
    assert code == 2
    assert "[bundle] mu: must be in [0, 1e+11], got -1" in err and "mu: mu must" not in err


# ----------------------------------------------------------------------------- probe scene
@pytest.mark.parametrize("gamma", [0.0, 0.5, 1.0])
def test_shipped_probe_is_visible_and_static_for_every_gamma(gamma):
    from counterbend.nonlinear.scenefile import examples, load_scene_text
    text = examples()["probe"][1]
    assert "try 0.5 or 1.0" in text
    spec = load_scene_text(text.replace("gamma = 0.0 ", f"gamma = {gamma} "), "probe.toml")
    assert spec.params.gamma == gamma
    res = simulate(spec.params, spec.scene, **dict(spec.simulate_kwargs(), N=40))
    out = res.scene_output
    assert res.status.startswith("stopped: static") and out["converged"]
    assert out["t_end"] < 0.5 * spec.scene.duration             # static with margin
    assert out["tip_position"][1] > 0.15                         # a visible deflection
    assert out["counterbend"]


# ----------------------------------------------------------------------------- progress bar
class _Tty(io.StringIO):
    def isatty(self):
        return True


def _redraws(text):
    return [chunk.replace(ProgressBar.CLEAR_EOL, "").rstrip("\n") for chunk in text.split("\r") if chunk]


def _bar_cells(line):
    """Cells of the bar at the start of a redraw (0: no bar)."""
    return line.index("]") - 1 if line.startswith("[") and "]" in line else 0


@pytest.mark.parametrize("columns", [12, 20, 40, 60, 80, 200])
def test_progress_bar_fits_a_narrow_terminal(columns, monkeypatch):
    monkeypatch.setattr(shutil, "get_terminal_size",
                        lambda fallback=(80, 24): os.terminal_size((columns, 24)))
    tty = _Tty()
    bar = ProgressBar(stream=tty, interval=0.0)
    simulate(BundleParameters(mu=10, gamma=0), Relaxation(duration=0.01), N=8, n_frames=3, trackers=[bar])
    text = tty.getvalue()
    assert "\n" not in text[:-1] and text.endswith(ProgressBar.CLEAR_EOL + "\n")
    draws = _redraws(text)
    assert len(draws) >= 2
    for d in draws:
        assert 0 < len(d) <= columns - 1, (columns, d)     # never wraps: \r redraws in place
    assert text.count("\r") == text.count(ProgressBar.CLEAR_EOL)   # each redraw clears the rest
    assert "complete" in draws[-1] and ("100.0 %" in draws[-1] or columns < 20)
    if columns >= 20:                  # a bar of >= 5 cells while the run goes on
        assert all(_bar_cells(d) >= 5 for d in draws[:-1]), draws
    if columns >= 60:                  # ... and in the final line with its status
        assert _bar_cells(draws[-1]) >= 5 and "t = " in draws[-1], draws[-1]
    if columns >= 80:
        assert "remaining" in draws[0] and "wall" in draws[0] and "/" in draws[0]


def test_progress_bar_follows_a_resized_terminal(monkeypatch):
    import types

    widths, asked = [80, 30, 200, 45, 60, 20, 100], []

    def size(fallback=(80, 24)):
        asked.append(widths[len(asked) % len(widths)])
        return os.terminal_size((asked[-1], 24))

    monkeypatch.setattr(shutil, "get_terminal_size", size)
    tty = _Tty()
    bar = ProgressBar(stream=tty, interval=0.0)
    bar.start(types.SimpleNamespace(t_start=0.0, t_span=(0.0, 31.4)))
    for k in range(1, 7):
        bar.progress(5.0 * k, 1.3 * k)
    bar.finish("complete", None)
    draws = _redraws(tty.getvalue())
    assert len(draws) == len(asked) == 7            # the width is asked at every redraw
    for d, cols in zip(draws, asked):
        assert 0 < len(d) <= cols - 1, (cols, d)
        assert _bar_cells(d) >= 5 or cols < 20, (cols, d)


def test_progress_bar_is_off_unless_a_terminal(monkeypatch):
    pipe = io.StringIO()
    monkeypatch.setattr(sys, "stderr", pipe)
    default, to_pipe = ProgressBar(interval=0.0), ProgressBar(stream=io.StringIO(), interval=0.0)
    assert not default.enabled and not to_pipe.enabled
    simulate(BundleParameters(mu=10, gamma=0), Relaxation(duration=0.01), N=8, n_frames=3,
             trackers=[default, to_pipe])
    assert pipe.getvalue() == "" and to_pipe.stream.getvalue() == ""


def test_progress_bar_layouts_shrink_in_order():
    bar = ProgressBar(columns=200)
    bar.t0, bar.t1 = 0.0, 10.0
    wide = bar.render(5.0, 2.0)
    assert wide.startswith("[" + "#" * 14 + " " * 14 + "]") and "remaining 2.0 s" in wide
    # narrower: the label of the remaining time goes first, then the end time, the wall
    # time, the simulated time and the remaining time; the bar keeps >= 5 cells
    markers = [lambda x: "remaining 2.0 s" in x,
               lambda x: "2.0 s left" in x and "/ 10" in x,
               lambda x: "wall 2.0 s" in x and "/" not in x,
               lambda x: "t = 5  2.0 s left" in x and "wall" not in x,
               lambda x: x.endswith("]  50.0 %  2.0 s left"),
               lambda x: x.endswith("]  50.0 %")]
    seen = []
    for columns in range(90, 15, -1):
        line = bar.render(5.0, 2.0, columns=columns)
        assert len(line) <= columns - 1 and _bar_cells(line) >= 5, (columns, line)
        layout = [k for k, is_it in enumerate(markers) if is_it(line)]
        assert len(layout) == 1, line
        if not seen or seen[-1] != layout[0]:
            seen.append(layout[0])
    assert seen == list(range(len(markers)))
    assert bar.render(5.0, 2.0, status="failed: x", columns=20) == " 50.0 %  failed: x"
    assert bar.render(5.0, 2.0, status="failed: something long", columns=20) == "failed: something l"


# ----------------------------------------------------------------------------- help, -o/--out
def test_every_option_has_help():
    import argparse
    missing = []

    def walk(parser, where):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, f"{where} {name}")
            elif not isinstance(action, argparse._HelpAction) and not action.help:
                missing.append(f"{where} {'/'.join(action.option_strings) or action.dest}")

    walk(build_parser(), "counterbend")
    assert missing == []


@pytest.mark.parametrize("argv", [["run", "-o", "x.h5"], ["run", "--out", "x.h5"], ["plot", "f.h5", "-o", "x"],
                                  ["animate", "f.h5", "-o", "x"], ["figures", "-o", "x"],
                                  ["validate", "-o", "x"], ["validate", "--out", "x"]])
def test_one_out_convention(argv):
    args = build_parser().parse_args(argv)
    assert (args.output if argv[0] == "run" else args.out) == argv[-1]


def test_plot_in_physical_units(su_run, tmp_path):
    from counterbend.nonlinear.plotting import plot_trajectory
    res, path = su_run
    paths = plot_trajectory(path, tmp_path, units="um-s-pN")
    cap = (tmp_path / "su_waveform.txt").read_text()
    assert "Axes in um-s-pN units" in cap and "L = 30 µm" in cap
    assert len([p for p in paths if p.suffix == ".png"]) == 3
    plain = simulate(BundleParameters(mu=10, gamma=0), Relaxation(duration=0.002), N=8, n_frames=3)
    with pytest.raises(ValueError, match="needs a run with dimensional inputs"):
        plot_trajectory(plain, tmp_path / "p", units="SI")


def test_waveform_says_when_it_shows_fewer_snapshots(tmp_path):
    from counterbend.nonlinear.plotting import _load, _sheet_waveform

    def plot_trajectory(res, out):          # the waveform sheet only
        out.mkdir(parents=True, exist_ok=True)
        return _sheet_waveform(_load(res), out)
    res = simulate(BundleParameters(mu=10, gamma=0, Sp=1.5), Actuation(amplitude=0.1, periods=12),
                   N=8, n_frames=13)                        # frames 2 pi apart: one per period
    plot_trajectory(res, tmp_path)
    cap = (tmp_path / "trajectory_waveform.txt").read_text()
    assert re.search(r"only \d of 8 snapshots: frames 6\.28 apart, coarser than period/8 = 0\.785", cap)
    res2 = simulate(BundleParameters(mu=10, gamma=0, Sp=1.5), Actuation(amplitude=0.1, periods=1.2),
                    N=8, n_frames=60)
    plot_trajectory(res2, tmp_path / "ok")
    assert "snapshots:" not in (tmp_path / "ok" / "trajectory_waveform.txt").read_text()


def test_one_colour_map_per_quantity():
    import inspect

    from counterbend.nonlinear import plotting
    from counterbend.validation import paper_figures as pf
    assert pf.COLORMAPS["sliding"] == "cividis"
    assert len(set(pf.COLORMAPS.values())) == len(pf.COLORMAPS)
    for mod in (plotting, pf):             # no colour map named outside the table
        src = inspect.getsource(mod)
        assert not re.search(r"colormaps\[\"", src), mod.__name__


@pytest.mark.slow     # a movie and sheets again (~2 s of CPU); plots in physical units by default
def test_animate_and_timeseries_in_physical_units(su_run, tmp_path):
    from counterbend.nonlinear.plotting import animate, plot_trajectory
    res, path = su_run
    target, how = animate(path, tmp_path / "m.gif", max_frames=3, units="SI")
    assert target.exists() and "3 frames" in how
    plot_trajectory(path, tmp_path, units="SI")
    cap = (tmp_path / "su_timeseries.txt").read_text()
    assert "Axes in SI units" in cap and "E/L^2 = 1.111e-12 N" in cap


def test_relaxation_summary_compares_the_late_decay_with_the_linear_rate(tmp_path, capsys):
    from counterbend.linear import relaxation_eigenvalues
    from counterbend.nonlinear.scenefile import examples
    scene = tmp_path / "r.toml"
    scene.write_text(examples()["relaxation"][1].replace("N = 80", "N = 30")
                     .replace("amplitude = 0.8", "amplitude = 0.2"))
    code, out, err = _run_cli(["run", str(scene), "-o", str(tmp_path / "r.h5")], capsys)
    assert code == 0, err
    rate = float(re.search(r"-d ln E/dt / 2 = (\S+) \(units of E/\(zeta_perp L\^4\)\)", out).group(1))
    lam4 = relaxation_eigenvalues(100.0, 0.0, 1)[0] ** 4
    assert rate == pytest.approx(lam4, rel=1e-2)
    assert f"lambda_1^4 = {lam4:.6g}" in out and "(nonlinear, N = 30," in out


def test_scene_file_in_um_s_pN(tmp_path):
    from counterbend.nonlinear.scenefile import SceneFileError, load_scene_text
    body = "\n".join(f"{k} = {v!r}" for k, v in _su_in_um_s_pN().items())
    text = SCENE.replace("[bundle]\nmu = 100.0\ngamma = 0.0\nSp = 4.0\n", "[bundle.dimensional]\n" + body + "\n")
    spec = load_scene_text(text, "um.toml")
    ref = BundleParameters.from_dimensional(**SU)
    assert spec.params.mu == pytest.approx(ref.mu) and spec.params.Sp == pytest.approx(ref.Sp)
    assert spec.params.dimensional["units"] == "um-s-pN"
    sc = scales(spec.params.dimensional, True, "SI")
    assert sc["force"] == pytest.approx(1e-21 / 9e-10, rel=1e-12)     # back to SI by hand
    with pytest.raises(SceneFileError, match=r"\[bundle.dimensional\] units: expected one of 'SI', 'um-s-pN', got 'cgs'"):
        load_scene_text(text.replace('units = \'um-s-pN\'', 'units = "cgs"'), "bad.toml")


def test_restart_with_units_of_a_dimensionless_file_fails_before_running(tmp_path, capsys):
    out = tmp_path / "r.h5"
    simulate(BundleParameters(mu=10, gamma=0), Relaxation(duration=0.002), N=8, n_frames=3, output=out)
    before = out.read_bytes()
    code, _, err = _run_cli(["run", "--restart", str(out), "--units", "SI"], capsys)
    assert code == 2 and "--units SI needs a scene with [bundle.dimensional]" in err
    assert out.read_bytes() == before


def test_shipped_sea_urchin_scene_is_documented_and_reproduces_the_readme(tmp_path, capsys):
    from counterbend.nonlinear.scenefile import examples, load_scene_text
    text = examples()["sea_urchin"][1]
    spec = load_scene_text(text, "sea_urchin.toml")
    p = spec.params
    assert (p.mu, p.gamma) == pytest.approx((36.0, 0.5), rel=1e-9)
    assert p.Sp == pytest.approx(4.2444, abs=1e-4) and p.drag_ratio == pytest.approx(0.5851, abs=1e-4)
    assert parameter_warnings(p, spec.scene, spec.N) == []
    comments = "\n".join(l for l in text.splitlines() if l.startswith("#"))
    for key in ("E ", "a ", "k ", "kappa_e", "zeta_", "L ", "omega"):        # each input has a source
        assert f"#   {key}" in comments, key
    for ref in ("Okuno & Hiramoto (1979)", "Gray & Hancock (1955)", "Coy & Gadelha 2017", "Gray (1955)"):
        assert ref in comments
    path = tmp_path / "sea_urchin.toml"
    path.write_text(text)
    code, out, err = _run_cli(["run", str(path), "-o", str(tmp_path / "su.h5"), "--units", "um-s-pN"], capsys)
    assert code == 0, err
    m = re.search(r"mean Fx of the fluid on the bundle = (\S+) pN \(nonlinear\), (\S+) pN \(linear\)", out)
    assert float(m.group(1)) == pytest.approx(-0.09833, rel=2e-3)     # the README's numbers
    assert float(m.group(2)) == pytest.approx(-0.1001, rel=2e-3)
    assert "units: L = 30 um, time unit 1/omega = 0.004548 s" in out
