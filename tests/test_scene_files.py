"""Scene files (TOML) and the `counterbend run` / `counterbend scenes` commands."""
import os
import subprocess
import sys

import numpy as np
import pytest

from counterbend.nonlinear.cli import main
from counterbend.nonlinear.h5md import load
from counterbend.nonlinear.scenefile import SceneFileError, examples, load_scene_file


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = """
[bundle]
mu = 10.0
gamma = 0.5
Sp = 3.0

[scene]
kind = "actuation"
periods = 1.0
amplitude = 0.1

[numerics]
N = 16

[output]
frames = 11
"""


def test_every_shipped_scene_parses():
    ex = examples()
    assert {"actuation", "relaxation"} <= set(ex)
    for name, (desc, text) in ex.items():
        assert desc
        spec = load_scene_file(str(write_tmp(name, text)))
        assert spec.scene.kind in ("actuation", "relaxation", "probe", "transverse", "swimmer",
                                       "beating")


def write_tmp(name, text, _dir=[]):
    import tempfile
    if not _dir:
        _dir.append(tempfile.mkdtemp())
    p = os.path.join(_dir[0], name + ".toml")
    with open(p, "w") as fh:
        fh.write(text)
    return p


def test_parse_values_and_defaults(tmp_path):
    spec = load_scene_file(write(tmp_path, BASE))
    assert spec.params.mu == 10.0 and spec.params.drag_ratio == 0.5
    assert spec.scene.periods == 1.0 and spec.scene.start == "rest"
    assert spec.N == 16 and spec.rtol == 1e-6 and spec.method == "auto"
    assert spec.n_frames == 11 and spec.frame_interval is None
    rel = load_scene_file(write(tmp_path, """
[bundle]
mu = 0.0
gamma = 0.0
[scene]
kind = "relaxation"
initial = { arc = 2.0 }
duration = 0.01
[output]
interval = 0.001
observables = ["energies"]
"""))
    assert rel.scene.initial == ("arc", 2.0) and rel.frame_interval == 0.001
    assert rel.observables == ("energies",)


def test_dimensional_parameters(tmp_path):
    spec = load_scene_file(write(tmp_path, """
[bundle.dimensional]
E = 4.0e-22
a = 1.85e-7
k = 2.0e3
kappa_e = "inf"
zeta_perp = 2.0e-3
zeta_par = 1.0e-3
L = 5.0e-5
omega = 200.0
[scene]
kind = "actuation"
"""))
    assert spec.params.gamma == 0.0 and spec.params.drag_ratio == 0.5
    assert spec.params.mu == pytest.approx(1.85e-7 ** 2 * 5e-5 ** 2 * 2e3 / 4e-22)
    assert spec.params.Sp == pytest.approx(5e-5 * (2e-3 * 200 / 4e-22) ** 0.25)
    assert spec.params.dimensional["E"] == 4.0e-22


@pytest.mark.parametrize("text,fragments", [
    (BASE.replace("periods = 1.0", "period = 1.0"),
     ["[scene] period", "unknown key", "did you mean 'periods'?"]),
    (BASE.replace("mu = 10.0", "muu = 10.0"), ["[bundle] muu", "did you mean 'mu'?"]),
    (BASE.replace("[numerics]", "[numerix]"), ["[file] numerix", "did you mean 'numerics'?"]),
    (BASE.replace("gamma = 0.5\n", ""), ["[bundle] gamma", "missing key"]),
    (BASE.replace('kind = "actuation"', 'kind = "actuaton"'), ["[scene] kind", "did you mean 'actuation'?"]),
    (BASE.replace("[scene]\nkind = \"actuation\"\n", "[scene]\n"), ["[scene] kind", "missing key"]),
    (BASE.replace("periods = 1.0", 'periods = "ten"'), ["[scene] periods", "expected a number", "str"]),
    (BASE.replace("gamma = 0.5", "gamma = 1.5"), ["[bundle] gamma", "must be in [0, 1]", "1.5"]),
    (BASE.replace("periods = 1.0", "periods = -2.0"), ["[scene] periods", "(0, 10000]"]),
    (BASE.replace("N = 16", "N = 1"), ["[numerics] N", "[2, 20000]"]),
    (BASE.replace("N = 16", "N = 16.5"), ["[numerics] N", "integer"]),
    (BASE.replace("frames = 11", "frames = 11\ninterval = 0.1"), ["[output] interval", "not both"]),
    (BASE.replace("N = 16", "N = = 16"), ["not valid TOML"]),
    (BASE + '\n[numerics.x]\n', ["[numerics] x", "unknown key"]),
    (BASE.replace("N = 16", 'N = 16\nmethod = "RK45"'), ["[numerics] method", "'auto'"]),
    (BASE.replace('amplitude = 0.1', 'amplitude = 0.1\nstart = "linar"'), ["[scene] start", "linar"]),
    (BASE.replace("mu = 10.0", "mu = 10.0\nduration = 3"), ["[bundle] duration", "unknown key"]),
])
def test_bad_scene_files_name_file_and_key(tmp_path, text, fragments):
    path = write(tmp_path, text)
    with pytest.raises(SceneFileError) as info:
        load_scene_file(path)
    msg = str(info.value)
    assert msg.startswith(str(path))
    for frag in fragments:
        assert frag in msg, (frag, msg)


def test_keys_a_kind_does_not_use_are_rejected_and_not_required(tmp_path):
    rel = """
[bundle]
mu = 1.0
gamma = 0.0
[scene]
kind = "relaxation"
"""
    assert load_scene_file(write(tmp_path, rel)).scene.kind == "relaxation"   # no Sp needed
    with pytest.raises(SceneFileError, match=r"\[bundle\] Sp: unknown key \(a relaxation scene does not use Sp\)"):
        load_scene_file(write(tmp_path, rel.replace("gamma = 0.0", "gamma = 0.0\nSp = 4.0")))
    with pytest.raises(SceneFileError, match=r"\[scene\] periods: unknown key"):
        load_scene_file(write(tmp_path, rel + "periods = 3\n"))


def test_run_command_writes_trajectory_and_refuses_to_overwrite(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    scene = write(tmp_path, BASE, "act.toml")
    assert main(["run", str(scene), "--quiet"]) == 0
    res = load(tmp_path / "act.h5")
    assert res.status == "complete" and res.t.size == 11 and res.N == 16
    assert res.file_info["scene_file"] == BASE
    assert np.isfinite(res.upsilon_x)
    before = (tmp_path / "act.h5").read_bytes()
    assert main(["run", str(scene)]) == 2
    err = capsys.readouterr().err
    assert "exists; use --force" in err and err.strip().count("\n") == 0
    assert (tmp_path / "act.h5").read_bytes() == before
    assert main(["run", str(scene), "-o", "other.h5", "--quiet"]) == 0
    assert load(tmp_path / "other.h5").t.size == 11


def test_run_bad_scene_exits_2_with_one_line(tmp_path, capsys):
    scene = write(tmp_path, BASE.replace("gamma = 0.5", "gamma = 7"))
    assert main(["run", str(scene)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("counterbend: error:") and "gamma" in err and "\n" not in err
    assert main(["run", str(tmp_path / "missing.toml")]) == 2
    assert "cannot read the scene file" in capsys.readouterr().err


def test_scenes_list_show_copy(tmp_path, capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    assert "actuation" in out and "relaxation" in out
    assert main(["scenes", "actuation"]) == 0
    assert 'kind = "actuation"' in capsys.readouterr().out
    assert main(["scenes", "relaxation", "--copy", str(tmp_path)]) == 0
    copied = tmp_path / "relaxation.toml"
    assert load_scene_file(copied).scene.kind == "relaxation"
    assert main(["scenes", "relaxation", "--copy", str(tmp_path)]) == 2      # not overwritten
    assert main(["scenes", "nope"]) == 2


def test_default_run_is_the_shipped_actuation_scene(tmp_path):
    """The README's main job: `counterbend run` with no scene (a real subprocess)."""
    proc = subprocess.run([sys.executable, "-m", "counterbend.nonlinear.cli", "run"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "Upsilon_x" in proc.stdout and "\r[" not in proc.stderr   # no progress bar off a terminal
    res = load(tmp_path / "actuation.h5")
    assert res.status == "complete" and res.params.mu == 100.0 and res.scene.amplitude == 0.4362
    assert res.upsilon_x < 0           # mu = 100, gamma = 0: counterbend reverses propulsion


@pytest.mark.parametrize("name", ["relaxation", "probe", "transverse"])
def test_shipped_scenes_run(tmp_path, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    assert main(["scenes", name, "--copy", str(tmp_path)]) == 0
    assert main(["run", f"{name}.toml", "--quiet"]) == 0
    res = load(tmp_path / f"{name}.h5")
    assert res.scene.kind == name and res.t.size >= 2
    if name == "probe":
        assert res.status.startswith("stopped: static") and res.scene_output["counterbend"] is True
    else:
        assert res.status == "complete"
    if name == "transverse":
        assert res.periodicity < 1e-6 and np.isfinite(res.upsilon_x)


REL = """
[bundle]
mu = 1.0
gamma = 0.0
[scene]
kind = "relaxation"
duration = 0.01
[numerics]
N = 10
"""


@pytest.mark.parametrize("extra,fragments", [
    ('initial = [0.1, 0.2, 0.3]', ["[scene] initial", "N = 10", "got 3"]),
    ('[output]\nobservables = ["positions", "positions"]', ["[output] observables", "repeated"]),
    ('[output]\ninterval = 1e-320', ["[output] interval", "frames"]),
    ('[output]\nframes = 100000000000', ["[output] frames", "at most"]),
])
def test_more_bad_scene_files(tmp_path, extra, fragments):
    text = REL.replace("duration = 0.01", "duration = 0.01\n" + extra) if extra.startswith("initial") \
        else REL + extra + "\n"
    with pytest.raises(SceneFileError) as info:
        load_scene_file(write(tmp_path, text))
    for frag in fragments:
        assert frag in str(info.value), (frag, str(info.value))


def test_dimensional_error_names_the_right_key(tmp_path):
    text = """
[bundle.dimensional]
E = 1.0
a = 1.0
k = 1.0
kappa_e = -1.0
zeta_perp = 1.0
zeta_par = 0.5
L = 1.0
[scene]
kind = "relaxation"
"""
    with pytest.raises(SceneFileError, match=r"\[bundle.dimensional\] kappa_e: must be in"):
        load_scene_file(write(tmp_path, text))
    spec = load_scene_file(write(tmp_path, text.replace("k = 1.0", "k = 0.0").replace("kappa_e = -1.0", "kappa_e = 0.0")))
    assert spec.params.mu == 0.0 and spec.params.gamma == 0.0
