"""Our own corpus of bad inputs, generated: every key of every scene kind with a wrong
type, NaN, inf or an out-of-range value, plus broken files (garbage, empty, binary, a
directory, unknown tables and keys). Each must give ONE line naming the key (the loader:
a ValueError; the CLI: exit 2, one line on stderr, no traceback). The same ranges hold
in the Python API (simulate, the scene classes, BundleParameters).
"""
import json
import math
import os
import random
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

from counterbend.nonlinear import (Actuation, BundleParameters, Probe, Relaxation,
                                   Swimmer, TransverseDrive, simulate)
from counterbend.nonlinear.cli import main
from counterbend.nonlinear.scenefile import load_scene_file, load_scene_text
from counterbend.nonlinear.simulation import N_MAX


# ---------------------------------------------------------------------------
# a tiny TOML writer (tomllib only reads)
# ---------------------------------------------------------------------------
def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def toml_text(doc):
    lines = []
    for table, body in doc.items():
        lines.append(f"[{table}]")
        lines += [f"{k} = {toml_value(v)}" for k, v in body.items()]
    return "\n".join(lines) + "\n"


# one small valid scene per kind (every optional key given, so every key gets mutated)
VALID = {
    "actuation": {
        "bundle": {"mu": 100.0, "gamma": 0.0, "Sp": 4.0, "drag_ratio": 0.5},
        "scene": {"kind": "actuation", "amplitude": 0.1, "periods": 0.05, "start": "rest"},
    },
    "relaxation": {
        "bundle": {"mu": 100.0, "gamma": 0.5, "drag_ratio": 0.5},
        "scene": {"kind": "relaxation", "initial": {"arc": 1.0}, "duration": 0.001,
                  "clamp_angle": 0.0},
    },
    "probe": {
        "bundle": {"mu": 100.0, "gamma": 0.0, "drag_ratio": 0.5},
        "scene": {"kind": "probe", "force": [0.0, 1.0], "position": 0.5, "clamp_angle": 0.0,
                  "duration": 0.01, "tolerance": 1e-6, "polish": True},
    },
    "transverse": {
        "bundle": {"mu": 100.0, "gamma": 0.0, "Sp": 4.0, "drag_ratio": 0.5},
        "scene": {"kind": "transverse", "amplitude": 0.05, "base": "clamped", "periods": 0.05,
                  "start": "rest", "clamp_angle": 0.0},
    },
    "swimmer": {
        "bundle": {"mu": 100.0, "gamma": 0.0, "Sp": 4.0, "drag_ratio": 0.5},
        "scene": {"kind": "swimmer", "amplitude": 10.0, "wavenumber": 6.0, "periods": 0.05,
                  "head_radius": 0.1, "head_aspect": 2.0, "viscosity": 0.5, "start": "rest",
                  "active_moment": 1.0},
    },
    "beating": {
        "bundle": {"mu": 100.0, "gamma": 0.5, "drag_ratio": 0.5},
        "motors": {"activity": 1300.0, "duty_ratio": 0.1, "force_ratio": 2.0,
                   "binding_time": 1e-3, "sliding_time": 1e-3},
        "scene": {"kind": "beating", "duration": 0.001, "perturbation": 0.01, "seed": 0,
                  "start": "perturbation", "window": 0.5},
    },
}
COMMON = {"numerics": {"N": 8, "rtol": 1e-6, "atol": 1e-8, "method": "auto", "grid": "graded",
                       "grading": 4.0},
          "output": {"frames": 3, "observables": ["positions", "sliding"]}}

WRONG_TYPES = ["text", True, [1.0, 2.0], {"a": 1.0}]
NONFINITE = [math.nan, math.inf, -math.inf]
HUGE = 10 ** 40                              # TOML reads it; beyond 64 bits and float-safe ints
NUMBER_BAD = WRONG_TYPES + NONFINITE + [HUGE, -HUGE, 1e308]

# out-of-range values per (table, key); every number key also gets NUMBER_BAD
OUT_OF_RANGE = {
    ("bundle", "mu"): [-1.0, 1e30],
    ("bundle", "gamma"): [-0.1, 1.5],
    ("bundle", "Sp"): [0.0, -1.0, 1e30, 1e-9],          # 1e-9: (N/Sp)^4 beyond 1/eps
    ("bundle", "drag_ratio"): [0.0, -1.0, 11.0],
    ("numerics", "N"): [1, 0, -5, 10 ** 9, 2.5, N_MAX + 1],
    ("numerics", "rtol"): [0.0, -1.0, 2.0, 1e-20],
    ("numerics", "atol"): [0.0, -1.0, 1.0],
    ("numerics", "grading"): [0.0, 0.5, -1.0, 101.0, 1e30],
    ("output", "frames"): [1, 0, -3, 10 ** 12, 2.5],
    ("actuation", "amplitude"): [4.0, -100.0, 1e30],
    ("actuation", "periods"): [0.0, -1.0, 1e5, 1e300],
    ("transverse", "amplitude"): [5.0, -1e9],
    ("transverse", "periods"): [0.0, -1.0, 1e5],
    ("transverse", "clamp_angle"): [100.0, -1e9],
    ("relaxation", "duration"): [0.0, -1.0, 1e5],
    ("relaxation", "clamp_angle"): [100.0],
    ("probe", "position"): [0.0, -0.5, 1.5],
    ("probe", "clamp_angle"): [1e9],
    ("probe", "duration"): [0.0, 1e5],
    ("probe", "tolerance"): [0.0, 1.0, 2.0, 1e-20],
    ("swimmer", "amplitude"): [1e6, -1e9],
    ("swimmer", "wavenumber"): [1e3, -200.0],
    ("swimmer", "periods"): [0.0, -1.0, 1e5],
    ("swimmer", "head_radius"): [-0.1, 11.0, 1e9, 1e-5, 1e-200],
    ("swimmer", "head_aspect"): [0.5, 0.0, -2.0, 101.0],
    ("swimmer", "viscosity"): [0.0, -0.5, 11.0],
    ("swimmer", "active_moment"): [1e6, -1e9],
    ("beating", "duration"): [0.0, -1.0, 1e5],
    ("beating", "perturbation"): [0.0, -0.1, 2.0],
    ("beating", "seed"): [-1, 2.5],
    ("beating", "window"): [0.0, -0.5, 1.5],
    ("motors", "activity"): [-1.0],
    ("motors", "duty_ratio"): [0.0, 1.0, -0.5],
    ("motors", "force_ratio"): [-1.0, 101.0, 800.0],
    ("motors", "binding_time"): [0.0, -1e-3, 1e7],
    ("motors", "sliding_time"): [-1e-3, 1e7],
}
STRING_BAD = {
    ("numerics", "method"): ["RK45", "", 3, True, ["auto"]],
    ("numerics", "grid"): ["chebyshev", "", "Graded", 3, True, ["auto"], "uniform"],
    ("actuation", "start"): ["periodic", "", 1.0, ["rest"]],
    ("transverse", "start"): ["x", 2],
    ("transverse", "base"): ["free", "", 3, False, {"b": 1}],
    ("swimmer", "start"): ["periodic", "", 1.0, ["rest"]],
    ("beating", "start"): ["rest", "", 1.0, ["perturbation"]],
    ("output", "file"): ["", "   ", 5, True, ["a.h5"], {"f": 1}],
}
ARRAY_BAD = {
    ("output", "observables"): ["positions", 3, ["bogus"], ["positions", "positions"],
                                [1.0], [["positions"]], {"a": 1}],
    ("probe", "force"): [[1.0], [1.0, 2.0, 3.0], [math.nan, 1.0], [0.0, math.inf],
                         [1e30, 0.0], "up", 1.0, True, [True, 1.0], ["a", "b"], {"x": 1}],
    ("relaxation", "initial"): [{"mode": 0, "amplitude": 0.1}, {"mode": 1000, "amplitude": 0.1},
                                {"mode": 1.5, "amplitude": 0.1}, {"mode": 1, "amplitude": 1e9},
                                {"mode": 1, "amplitude": math.nan}, {"mode": "one", "amplitude": 1.0},
                                {"mode": 1}, {"arc": 1e9}, {"arc": math.nan}, {"arc": math.inf},
                                {"arc": "x"}, {"spiral": 1.0}, {}, [0.1, 0.2], [math.nan] * 8,
                                [100.0] * 8, ["a"] * 8, "arc", 5.0, True],
    ("probe", "polish"): [1, 0.0, "yes", [True], {"p": True}],
}


def _doc(kind):
    d = json.loads(json.dumps(VALID[kind]))
    d.update(json.loads(json.dumps(COMMON)))
    return d


def _cases():
    """(id, kind, table, key, value): every key of every kind x bad values."""
    out = []
    for kind in VALID:
        d = _doc(kind)
        for table in ("bundle", "scene", "numerics", "output", "motors"):
            for key, good in d.get(table, {}).items():
                if key == "kind":
                    continue
                k2 = kind if table == "scene" else table
                if (k2, key) in STRING_BAD:
                    values = STRING_BAD[(k2, key)]
                elif (k2, key) in ARRAY_BAD:
                    values = ARRAY_BAD[(k2, key)]
                elif isinstance(good, bool):
                    values = ARRAY_BAD.get((k2, key), [1, "yes"])
                else:
                    values = NUMBER_BAD + OUT_OF_RANGE.get((k2, key), [])
                for i, v in enumerate(values):
                    out.append((f"{kind}-{table}.{key}-{i}", kind, table, key, v))
        # keys a scene does not know, and "interval" (not in the valid docs: frames is)
        out.append((f"{kind}-interval-both", kind, "output", "interval", 0.01))
    for kind in VALID:
        # (an interval longer than the run is fine: frames at its start and end)
        for i, v in enumerate([v for v in NUMBER_BAD if v != 1e308] + [0.0, -1.0, 1e-12]):
            out.append((f"{kind}-output.interval-{i}", kind, "output", "interval!", v))
    return out


CASES = _cases()


def _mutated(kind, table, key, value):
    d = _doc(kind)
    if key == "interval!":                   # interval instead of frames
        del d["output"]["frames"]
        key = "interval"
    d[table][key] = value
    return d


def _assert_one_line_naming(msg, path, where):
    assert "\n" not in msg, msg
    assert msg.startswith(str(path)), msg
    assert where in msg, (where, msg)
    assert "Traceback" not in msg


def test_the_valid_corpus_bases_load_and_the_corpus_is_broad(tmp_path):
    for kind in VALID:
        spec = load_scene_text(toml_text(_doc(kind)), "ok.toml")
        assert spec.scene.kind == kind
    assert len(CASES) > 300


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_every_key_of_every_scene_kind_rejects_bad_values(case):
    _, kind, table, key, value = case
    text = toml_text(_mutated(kind, table, key, value))
    with pytest.raises(ValueError) as info:
        load_scene_text(text, "bad.toml")
    _assert_one_line_naming(str(info.value), "bad.toml", f"[{table}] {key.rstrip('!')}")


# ---------------------------------------------------------------------------
# broken files
# ---------------------------------------------------------------------------
GOOD = toml_text(_doc("actuation"))
FILE_CASES = {
    "garbage-toml": ("[[[\n", "not valid TOML"),
    "half-assignment": ("a = \n", "not valid TOML"),
    "bare-word": ("kind = actuation\n", "not valid TOML"),
    "duplicate-table": (GOOD + "[scene]\nkind = \"probe\"\n", "not valid TOML"),
    "empty": ("", "[scene] kind"),
    "comments-only": ("# nothing\n", "[scene] kind"),
    "unknown-table": (GOOD + "[solver]\nx = 1\n", "[file] solver"),
    "top-level-key": ("mu = 1\n" + GOOD, "[file] mu"),
    "scene-not-table": ("scene = 5\n", "[scene]"),
    "bundle-not-table": ("bundle = \"x\"\n[scene]\nkind = \"relaxation\"\n", "[bundle]"),
    "kind-unknown": (GOOD.replace('"actuation"', '"spiral"'), "[scene] kind"),
    "kind-number": (GOOD.replace('kind = "actuation"', "kind = 5"), "[scene] kind"),
    "kind-missing": (GOOD.replace('kind = "actuation"\n', ""), "[scene] kind"),
    "unknown-scene-key": (GOOD.replace("[scene]\n", "[scene]\nperiod = 1.0\n"), "[scene] period"),
    "unknown-numerics-key": (GOOD.replace("[numerics]\n", "[numerics]\ndt = 0.1\n"),
                             "[numerics] dt"),
    "unknown-output-key": (GOOD.replace("[output]\n", "[output]\nformat = \"vtk\"\n"),
                           "[output] format"),
    "mu-missing": (GOOD.replace("mu = 100.0\n", ""), "[bundle] mu"),
    "Sp-missing": (GOOD.replace("Sp = 4.0\n", ""), "[bundle] Sp"),
    "Sp-in-relaxation": (toml_text(_doc("relaxation")).replace("[bundle]\n", "[bundle]\nSp = 4.0\n"),
                         "[bundle] Sp"),
    "bundle-missing": ("[scene]\nkind = \"actuation\"\n", "[bundle] mu"),
    "dimensional-and-groups": (GOOD.replace("[scene]", "[bundle.dimensional]\nE = 1.0\n[scene]"),
                               "[bundle]"),
    "dimensional-nan": ("[bundle.dimensional]\nE = nan\na = 1.0\nk = 1.0\nkappa_e = 1.0\n"
                        "zeta_perp = 1.0\nzeta_par = 0.5\nL = 1.0\n[scene]\nkind = \"relaxation\"\n",
                        "[bundle.dimensional] E"),
    "dimensional-negative": ("[bundle.dimensional]\nE = -1.0\na = 1.0\nk = 1.0\nkappa_e = 1.0\n"
                             "zeta_perp = 1.0\nzeta_par = 0.5\nL = 1.0\n[scene]\nkind = \"relaxation\"\n",
                             "[bundle.dimensional] E"),
    "dimensional-omega-in-relaxation": (
        "[bundle.dimensional]\nE = 1.0\na = 1.0\nk = 1.0\nkappa_e = 1.0\nzeta_perp = 1.0\n"
        "zeta_par = 0.5\nL = 1.0\nomega = 3.0\n[scene]\nkind = \"relaxation\"\n",
        "[bundle.dimensional] omega"),
    "dimensional-missing-key": ("[bundle.dimensional]\nE = 1.0\n[scene]\nkind = \"relaxation\"\n",
                                "[bundle.dimensional] a"),
    "dimensional-string": ("[bundle.dimensional]\nE = \"one\"\na = 1.0\nk = 1.0\nkappa_e = 1.0\n"
                           "zeta_perp = 1.0\nzeta_par = 0.5\nL = 1.0\n[scene]\nkind = \"relaxation\"\n",
                           "[bundle.dimensional] E"),
    "frames-and-interval": (GOOD.replace("frames = 3", "frames = 3\ninterval = 0.01"),
                            "[output] interval"),
    "initial-wrong-length": (toml_text(_doc("relaxation")).replace("initial = {arc = 1.0}",
                                                                   "initial = [0.1, 0.2, 0.3]"),
                             "[scene] initial"),
    "linear-start-with-clamp": (toml_text(_doc("transverse")).replace(
        'start = "rest"\nclamp_angle = 0.0', 'start = "linear"\nclamp_angle = 0.3'), "[scene]"),
    "Sp-too-large-for-N": (GOOD.replace("Sp = 4.0", "Sp = 50.0"), "[bundle] Sp"),
    "dense-method-large-N": (GOOD.replace("N = 8", "N = 5000").replace('"auto"', '"Radau"'),
                             "[numerics] N"),
    "too-many-frame-values": (GOOD.replace("frames = 3", "frames = 9000000"), "[output] frames"),
}


@pytest.mark.parametrize("name", sorted(FILE_CASES))
def test_broken_scene_files_give_one_line_naming_the_key(tmp_path, name):
    text, where = FILE_CASES[name]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        load_scene_file(path)
    _assert_one_line_naming(str(info.value), path, where)


def _binary_files(tmp_path):
    rng = random.Random(9)
    files = {"random-bytes": bytes(rng.randrange(256) for _ in range(2048)),
             "nul-bytes": b"\0" * 100,
             "hdf5-signature": b"\x89HDF\r\n\x1a\n" + bytes(200),
             "png": b"\x89PNG\r\n\x1a\n" + bytes(rng.randrange(256) for _ in range(100)),
             "utf16": GOOD.encode("utf-16"),
             "latin1-garbage": "[scene]\nkind = \"act\xe9\"\n".encode("latin-1")}
    out = {}
    for name, data in files.items():
        p = tmp_path / f"{name}.toml"
        p.write_bytes(data)
        out[name] = p
    return out


def test_binary_garbage_directories_and_missing_files(tmp_path):
    paths = list(_binary_files(tmp_path).values())
    d = tmp_path / "adir.toml"
    d.mkdir()
    paths += [d, tmp_path / "missing.toml"]
    for p in paths:
        with pytest.raises(ValueError) as info:
            load_scene_file(p)
        _assert_one_line_naming(str(info.value), p, str(p))


def test_output_file_equal_to_the_scene_file_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "s.toml"
    path.write_text(GOOD.replace("[output]\n", "[output]\nfile = \"s.toml\"\n"))
    with pytest.raises(ValueError) as info:
        load_scene_file(path)
    _assert_one_line_naming(str(info.value), path, "[output] file")
    assert path.read_text().startswith("[bundle]")


# ---------------------------------------------------------------------------
# the same corpus (a sample) through the CLI: exit 2, one line, no traceback
# ---------------------------------------------------------------------------
CLI_SAMPLE = CASES[::12]


@pytest.mark.parametrize("case", CLI_SAMPLE, ids=[c[0] for c in CLI_SAMPLE])
def test_cli_run_exits_2_with_one_line(tmp_path, capsys, case):
    _, kind, table, key, value = case
    path = tmp_path / "bad.toml"
    path.write_text(toml_text(_mutated(kind, table, key, value)))
    rc = main(["run", str(path), "-o", str(tmp_path / "out.h5"), "--quiet"])
    cap = capsys.readouterr()
    assert rc == 2
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in cap.err, cap.err
    assert f"[{table}] {key.rstrip('!')}" in lines[0]
    assert not (tmp_path / "out.h5").exists()


@pytest.mark.parametrize("name", ["garbage-toml", "empty", "Sp-missing", "kind-unknown",
                                  "too-many-frame-values", "dense-method-large-N"])
def test_cli_run_broken_files(tmp_path, capsys, name):
    text, where = FILE_CASES[name]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    rc = main(["run", str(path), "-o", str(tmp_path / "out.h5"), "--quiet"])
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and where in lines[0], cap.err


@pytest.mark.parametrize("what", ["directory", "random-bytes", "nan"])
def test_cli_subprocess_bad_inputs(tmp_path, what):
    """The real interpreter: a directory, binary garbage and NaN, each exit 2, one line."""
    if what == "directory":
        p = tmp_path / "adir.toml"
        p.mkdir()
        where = str(p)
    elif what == "random-bytes":
        p = _binary_files(tmp_path)["random-bytes"]
        where = str(p)
    else:
        p = tmp_path / "nan.toml"
        p.write_text(toml_text(_mutated("actuation", "bundle", "mu", math.nan)))
        where = "[bundle] mu"
    proc = subprocess.run([sys.executable, "-m", "counterbend.nonlinear.cli", "run", str(p),
                           "-o", str(tmp_path / "o.h5"), "--quiet"],
                          capture_output=True, text=True, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and where in lines[0] and "Traceback" not in proc.stderr


# ---------------------------------------------------------------------------
# the Python API: the same ranges
# ---------------------------------------------------------------------------
P = BundleParameters(mu=100.0, gamma=0.0, Sp=4.0)
API_CASES = [
    (lambda: simulate(P, Actuation(periods=0.05), N=8, rtol=2.0), "rtol"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8, rtol=0.0), "rtol"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8, rtol=math.nan), "rtol"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8, rtol="1e-6"), "rtol"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8, atol=0.0), "atol"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8, atol=math.inf), "atol"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8, method="RK45"), "method"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8, method=None), "method"),
    (lambda: simulate(P, Actuation(periods=0.05), N=10 ** 7), "N"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8.5), "N"),
    (lambda: simulate(P, Actuation(periods=0.05), N=math.nan), "N"),
    (lambda: simulate(P, Actuation(periods=0.05), N="80"), "N"),
    (lambda: simulate(P, Actuation(periods=0.05), N=True), "N"),
    (lambda: simulate(P, Actuation(periods=0.05), N=3000, method="BDF"), "N"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8, n_frames=10 ** 8), "n_frames"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8, n_frames=math.inf), "n_frames"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8, frame_interval=-1.0), "frame_interval"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8, frame_interval=1e-12), "frame_interval"),
    (lambda: simulate(BundleParameters(mu=100, gamma=0), Actuation(periods=0.05), N=8), "Sp"),
    (lambda: simulate(BundleParameters(mu=100, gamma=0), TransverseDrive(periods=0.05), N=8), "Sp"),
    (lambda: simulate(BundleParameters(mu=1, Sp=1e3), Actuation(periods=0.05), N=8), "Sp"),
    (lambda: simulate(BundleParameters(mu=1, Sp=1e-6), Actuation(periods=0.05), N=80), "Sp"),
    (lambda: BundleParameters(mu=1e30), "mu"),
    (lambda: BundleParameters(mu=10 ** 400), "mu"),
    (lambda: Actuation(periods=10 ** 400), "periods"),
    (lambda: Relaxation(initial=("mode", 10 ** 400, 0.1)), "initial"),
    (lambda: simulate(P, Actuation(periods=0.05), N=10 ** 400), "N"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8, n_frames=10 ** 400), "n_frames"),
    (lambda: simulate(P, Actuation(periods=0.05), N=8, rtol=10 ** 400), "rtol"),
    (lambda: BundleParameters(Sp=-1.0), "Sp"),
    (lambda: BundleParameters(Sp=math.inf), "Sp"),
    (lambda: BundleParameters(gamma="x"), "gamma"),
    (lambda: Actuation(amplitude=10.0), "amplitude"),
    (lambda: Actuation(periods=1e6), "periods"),
    (lambda: Actuation(start=["rest"]), "start"),
    (lambda: Actuation(start=np.array(["rest", "linear"])), "start"),
    (lambda: Relaxation(duration=1e9), "duration"),
    (lambda: Relaxation(initial=("mode", "one", 0.1)), "initial"),
    (lambda: Relaxation(initial=("mode", 1, 1e9)), "initial"),
    (lambda: Relaxation(initial=("arc", 1e9)), "initial"),
    (lambda: Relaxation(initial={"arc": 1.0}), "initial"),
    (lambda: Relaxation(clamp_angle=1e3), "clamp_angle"),
    (lambda: Probe(force=(1e30, 0.0)), "force"),
    (lambda: Probe(force="up"), "force"),
    (lambda: Probe(force=np.zeros((2, 2))), "force"),
    (lambda: Probe(tolerance=0.0), "tolerance"),
    (lambda: Probe(polish="yes"), "polish"),
    (lambda: TransverseDrive(amplitude=1e3), "amplitude"),
    (lambda: TransverseDrive(base=["hinged"]), "base"),
    (lambda: TransverseDrive(clamp_angle=math.nan), "clamp_angle"),
    (lambda: Swimmer(amplitude=math.nan), "amplitude"),
    (lambda: Swimmer(amplitude=1e9), "amplitude"),
    (lambda: Swimmer(wavenumber=math.inf), "wavenumber"),
    (lambda: Swimmer(head_radius=-1.0), "head_radius"),
    (lambda: Swimmer(head_radius="big"), "head_radius"),
    (lambda: Swimmer(head_aspect=0.9), "head_aspect"),
    (lambda: Swimmer(viscosity=0.0), "viscosity"),
    (lambda: Swimmer(periods=0.0), "periods"),
    (lambda: Swimmer(start="free"), "start"),
    (lambda: Swimmer(active_moment=math.nan, start="rest"), "active_moment"),
    (lambda: Swimmer(active_moment=1.0), "start"),
    (lambda: simulate(P, Swimmer(periods=0.05, wavenumber=60.0), N=40), "N"),
]


@pytest.mark.parametrize("make,name", API_CASES, ids=[f"{i}-{c[1]}" for i, c in
                                                      enumerate(API_CASES)])
def test_api_rejects_bad_inputs_naming_the_argument(make, name):
    with pytest.raises(ValueError) as info:
        make()
    msg = str(info.value)
    assert "\n" not in msg and msg.split()[0] == name, msg


def test_sp_is_required_by_driven_scenes_only():
    p = BundleParameters(mu=100, gamma=0)
    with pytest.raises(ValueError, match=r"Sp \(sperm number\) is required by an actuation scene"):
        simulate(p, Actuation(periods=0.05), N=8)
    res = simulate(p, Relaxation(duration=1e-3), N=8, n_frames=2)   # no Sp needed
    assert res.status == "complete"
    assert p == BundleParameters(mu=100, gamma=0) and hash(p) == hash(BundleParameters(mu=100))
    assert not p.has_Sp and BundleParameters(Sp=4.0).has_Sp


def test_rtol_2_is_refused_and_the_largest_rtol_runs():
    with pytest.raises(ValueError, match=r"rtol must be in \[1e-13, 0.1\], got 2"):
        simulate(P, Actuation(periods=0.05), N=8, rtol=2)
    assert simulate(P, Actuation(periods=0.05), N=8, rtol=0.1, n_frames=2).status == "complete"


def test_n_max_sets_up_and_steps_in_o_n_memory():
    """At N_MAX the default path (ChainBDF) builds the model, the solver and takes steps
    without any N x N array: N_MAX^2 doubles would be 3.2 GB, the peak stays below 60 MB."""
    from counterbend.nonlinear.solvers import StiffIntegrator
    scene = Relaxation(initial=("arc", 1.0), duration=1e-3)
    p = BundleParameters(mu=100.0, gamma=0.5)
    model = scene.build_model(p, N_MAX)       # compile the kernels outside the trace
    model.rhs(0.0, scene.initial_state(p, N_MAX))
    tracemalloc.start()
    model = scene.build_model(p, N_MAX)
    solver = StiffIntegrator().make_solver(model, 0.0, scene.initial_state(p, N_MAX), 1e-3)
    for _ in range(3):
        solver.step()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert solver.status in ("running", "finished")
    assert peak < 60e6, peak


@pytest.mark.parametrize("kw,name", [
    (dict(tol=0.0), "tol"), (dict(tol="1e-7"), "tol"), (dict(maxiter=0), "maxiter"),
    (dict(maxiter=2.5), "maxiter"), (dict(warmup=-1), "warmup"), (dict(solver="newton"), "solver"),
    (dict(rtol=1.0), "rtol"), (dict(N=1), "N"),
])
def test_find_periodic_rejects_bad_inputs(kw, name):
    from counterbend.nonlinear import find_periodic
    with pytest.raises(ValueError) as info:
        find_periodic(P, Actuation(periods=1.0), **{"N": 8, **kw})
    assert info.value.args[0].split()[0] == name


@pytest.mark.parametrize("kw,name", [(dict(max_steps=0), "max_steps"),
                                     (dict(max_steps="many"), "max_steps"),
                                     (dict(block_size=0), "block_size"),
                                     (dict(observables="positions"), "observables"),
                                     (dict(observables=5), "observables"),
                                     (dict(t_start="0"), "t_start"),
                                     (dict(t_start=math.nan), "t_start"),
                                     (dict(t_start=1e9), "t_start"),
                                     (dict(initial="flat"), "initial"),
                                     (dict(initial=[0.0] * 7), "initial"),
                                     (dict(initial=[math.nan] * 8), "initial")])
def test_simulate_rejects_bad_run_options(kw, name):
    with pytest.raises(ValueError) as info:
        simulate(P, Actuation(periods=0.05), N=8, **kw)
    assert str(info.value).split()[0] == name


# ---------------------------------------------------------------------------
# the default run keeps one case per error class (tests/conftest.py); the rest is `slow`
# ---------------------------------------------------------------------------
def _value_class(value):
    """What check a bad value trips: its type, its finiteness, or its range."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return "type"
    if isinstance(value, float) and not math.isfinite(value):
        return "nonfinite"
    return "range"


def _field_class(case):
    _, kind, table, key, value = case
    return (kind if table == "scene" else table, key, _value_class(value))


CORPUS = {
    # a field's check x the kind of bad value (shared tables checked once, not per kind)
    "test_every_key_of_every_scene_kind_rejects_bad_values":
        lambda id_, params: _field_class(params["case"]),
    # the command line's path for each table
    "test_cli_run_exits_2_with_one_line": lambda id_, params: params["case"][2],
    # a fresh interpreter once (the in-process cases cover the kinds of bad file)
    "test_cli_subprocess_bad_inputs": lambda id_, params: "subprocess",
}
