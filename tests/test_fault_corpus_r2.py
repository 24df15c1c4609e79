"""Round-2 fault corpus: what round 2 added (swimmer files, sweeps, fits, the linear
swimmer, the batch API, exports of a swimmer) fed garbage, NaN, out-of-range values,
wrong types, truncated and foreign files, and process faults (SIGKILL, SIGTERM, full
disk, a read-only directory, two writers on one file).

Every user error must give ONE line naming the field (CLI: exit 2, no traceback; API: a
ValueError), no earlier output destroyed, no hang.  The slow process-fault sweep is
``python validation/fault_stress.py``; this file keeps a smoke test of it.
"""
import math
import os
import shutil
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from counterbend import linear as L
from counterbend.nonlinear import (Actuation, BundleParameters, Relaxation, Swimmer,
                                   find_periodic, find_periodic_batch, simulate, simulate_batch)
from counterbend.nonlinear.cli import main
from counterbend.nonlinear.fitting import fit_beat, fit_probe, fit_relaxation, shape_data
from counterbend.nonlinear.h5md import load
from counterbend.validation.fault_stress import SWIMMER

SWIM_TOML = SWIMMER.format(periods=0.3, frames=11)       # N = 24, from rest
SWEEP = 'base = "actuation"\n[numerics]\nN = 8\n[scene]\nperiods = 1\n'
VICTIM_TEXT = '[bundle]\nmu = 1.0\n# a file that must survive every case\n'


def _cli(*args, timeout=120, **kw):
    return subprocess.run([sys.executable, "-m", "counterbend.nonlinear.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, **kw)


@pytest.fixture(scope="module")
def w(tmp_path_factory):
    """A directory with one small swimmer trajectory, fit data and broken files."""
    d = tmp_path_factory.mktemp("r2")
    (d / "swim.toml").write_text(SWIM_TOML)
    assert main(["run", str(d / "swim.toml"), "-o", str(d / "swim.h5"), "--quiet"]) == 0
    data = (d / "swim.h5").read_bytes()
    (d / "swim_half.h5").write_bytes(data[: len(data) // 2])
    (d / "swim_head.h5").write_bytes(data[:600])
    (d / "garbage.h5").write_bytes(np.random.default_rng(3).bytes(3000))
    (d / "empty.h5").write_bytes(b"")
    with h5py.File(d / "foreign.h5", "w") as f:
        f["x"] = np.arange(3.0)
    with h5py.File(d / "h5md_like.h5", "w") as f:
        f.create_group("particles/bundle")
        f.create_group("observables")
    (d / "adir").mkdir()
    s = np.linspace(0, 1, 9)
    (d / "probe.csv").write_text("s,theta\n" + "".join(f"{x},{0.1 * x * (2 - x)}\n" for x in s))
    t = np.arange(8) / 8.0
    (d / "beat.csv").write_text("t,s,theta\n" + "".join(
        f"{ti},{x},{0.3 * math.cos(2 * math.pi * ti - x)}\n" for ti in t for x in s))
    (d / "relax.csv").write_text("t,s,theta\n" + "".join(
        f"{ti},{x},{x * math.exp(-ti)}\n" for ti in (0, 0.1, 0.2, 0.4) for x in s))
    (d / "sw_ok.toml").write_text(SWEEP + '[axes]\n"bundle.mu" = [0.0, 10.0]\n')
    return d


# ---------------------------------------------------------------------------
# the CLI corpus: (id, argv with {w} and {victim}, exit status, text in the one line)
# ---------------------------------------------------------------------------
BAD_TRAJ = ["swim_half.h5", "swim_head.h5", "garbage.h5", "empty.h5", "foreign.h5",
            "h5md_like.h5", "swim.xdmf.h5", "adir", "nope.h5"]
CLI = []
for _b in BAD_TRAJ:
    CLI += [(f"restart-{_b}", ["run", "--restart", "{w}/" + _b], 2, _b),
            (f"export-vtk-{_b}", ["export", "{w}/" + _b, "--vtk", "-o", "{w}/vtkout"], 2, _b),
            (f"export-xdmf-{_b}", ["export", "{w}/" + _b, "--xdmf", "-o", "{w}/xdout"], 2, _b),
            (f"plot-{_b}", ["plot", "{w}/" + _b, "-o", "{w}/pl"], 2, _b),
            (f"animate-{_b}", ["animate", "{w}/" + _b, "-o", "{w}/m.gif"], 2, _b),
            (f"repair-{_b}", ["repair", "{w}/" + _b], 2, _b),
            (f"sweep-plot-{_b}", ["sweep", "--plot", "{w}/" + _b, "-o", "{w}/spl"], 2, _b)]
CLI += [
    # exports and pictures of a swimmer file, and where they write
    ("export-nothing", ["export", "{w}/swim.h5"], 2, "--vtk and/or --xdmf"),
    ("export-vtk-o-file", ["export", "{w}/swim.h5", "--vtk", "-o", "{victim}"], 2, "not a directory"),
    ("export-xdmf-o-file", ["export", "{w}/swim.h5", "--xdmf", "-o", "{victim}"], 2, "not a directory"),
    ("export-o-empty", ["export", "{w}/swim.h5", "--vtk", "-o", ""], 2, "empty"),
    ("plot-o-file", ["plot", "{w}/swim.h5", "-o", "{victim}"], 2, "not a directory"),
    ("plot-units-nodim", ["plot", "{w}/swim.h5", "--units", "SI", "-o", "{w}/pu"], 2, "units"),
    ("figures-o-file", ["figures", "--only", "fig4", "-o", "{victim}"], 2, "not a directory"),
    ("validate-o-file", ["validate", "--quick", "-o", "{victim}"], 2, "not a directory"),
    ("animate-fps-0", ["animate", "{w}/swim.h5", "--fps", "0", "-o", "{w}/m.gif"], 2, "fps"),
    ("animate-fps-nan", ["animate", "{w}/swim.h5", "--fps", "nan", "-o", "{w}/m.gif"], 2, "fps"),
    ("animate-scale-neg", ["animate", "{w}/swim.h5", "--scale", "-1", "-o", "{w}/m.gif"], 2, "scale"),
    ("animate-max-frames-0", ["animate", "{w}/swim.h5", "--max-frames", "0", "-o", "{w}/m.gif"], 2,
     "max"),
    ("animate-ext", ["animate", "{w}/swim.h5", "-o", "{w}/m.txt"], 2, "m.txt"),
    # run: options, outputs, scene files that are not scene files
    ("run-grid-bogus", ["run", "{w}/swim.toml", "--grid", "bogus", "-o", "{w}/g.h5"], 2, "grid"),
    ("run-grading-nan", ["run", "{w}/swim.toml", "--grid", "graded", "--grading", "nan", "-o",
                         "{w}/g.h5"], 2, "grading"),
    ("run-grading-text", ["run", "{w}/swim.toml", "--grading", "x"], 2, "--grading"),
    ("run-grading-101", ["run", "{w}/swim.toml", "--grid", "graded", "--grading", "101", "-o",
                         "{w}/g.h5"], 2, "[1, 100]"),
    ("run-grading-uniform", ["run", "{w}/swim.toml", "--grid", "uniform", "--grading", "5", "-o",
                             "{w}/g.h5"], 2, "grid"),
    ("run-units-nodim", ["run", "{w}/swim.toml", "--units", "SI", "-o", "{w}/u.h5"], 2, "units"),
    ("run-o-dir", ["run", "{w}/swim.toml", "-o", "{w}/adir"], 2, "directory"),
    ("run-o-empty", ["run", "{w}/swim.toml", "-o", ""], 2, "empty"),
    ("run-o-existing", ["run", "{w}/swim.toml", "-o", "{victim}"], 2, "exists"),
    ("run-scene-is-h5", ["run", "{w}/swim.h5"], 2, "swim.h5"),
    ("run-scene-is-csv", ["run", "{w}/probe.csv"], 2, "probe.csv"),
    ("run-restart-and-scene", ["run", "{w}/swim.toml", "--restart", "{w}/swim.h5"], 2, "--restart"),
    ("run-restart-and-grid", ["run", "--restart", "{w}/swim.h5", "--grid", "uniform"], 2, None),
    ("scenes-unknown", ["scenes", "swimer"], 2, "swimmer"),
    ("scenes-copy-existing", ["scenes", "swimmer", "--copy", "{victim}"], 2, "exists"),
    ("scenes-copy-no-name", ["scenes", "--copy", "{w}/x.toml"], 2, "--copy"),
    ("figures-only-bogus", ["figures", "--only", "fig9", "-o", "{w}/fig"], 2, "fig9"),
    # the linear theory's command
    ("linear-Sp-text", ["linear", "actuation", "--Sp", "x"], 2, "--Sp"),
    ("linear-Sp-nan", ["linear", "actuation", "--Sp", "nan"], 2, "Sp"),
    ("linear-Sp-huge", ["linear", "actuation", "--Sp", "1e9"], 2, "Sp"),
    ("linear-mu-huge", ["linear", "actuation", "--mu", "1e300"], 2, "mu"),
    ("linear-points-huge", ["linear", "actuation", "--points", "100000000"], 2, "--points"),
    ("linear-points-1", ["linear", "swimmer", "--points", "1"], 2, "--points"),
    ("linear-force-count-huge", ["linear", "force", "--Sp", "1:10:100000000"], 2, "--Sp"),
    ("linear-force-count-0", ["linear", "force", "--Sp", "1:10:0"], 2, "--Sp"),
    ("linear-force-inf", ["linear", "force", "--Sp", "1:inf:3"], 2, "--Sp"),
    ("linear-force-empty", ["linear", "force", "--Sp", ""], 2, "--Sp"),
    ("linear-modes-huge", ["linear", "relaxation", "-n", "100000"], 2, "-n"),
    ("linear-L-neg", ["linear", "relaxation", "--L", "-1"], 2, "L"),
    ("linear-swim-aspect", ["linear", "swimmer", "--head-aspect", "0.5"], 2, "head_aspect"),
    ("linear-swim-aspect-huge", ["linear", "swimmer", "--head-aspect", "1e12"], 2, "head_aspect"),
    ("linear-swim-radius-nan", ["linear", "swimmer", "--head-radius", "nan"], 2, "head_radius"),
    ("linear-swim-k-huge", ["linear", "swimmer", "--wavenumber", "1e9"], 2, "wavenumber"),
    ("linear-swim-viscosity", ["linear", "swimmer", "--viscosity", "0"], 2, "viscosity"),
    ("linear-swim-amplitude", ["linear", "swimmer", "--amplitude", "inf"], 2, "amplitude"),
    ("linear-unknown", ["linear", "bogus"], 2, "bogus"),
    ("unknown-option", ["run", "--bogus"], 2, "--bogus"),
]
# fits: data files (name, kind, text) and options
_FIT_BASE = {"probe": ["--force", "0,2", "--position", "0.5"], "beat": ["--frequency", "1"],
             "relaxation": []}
FIT_DATA = [
    ("nan", "probe", "s,theta\n0,0\n0.25,0.1\n0.5,nan\n0.75,0.2\n1,0.3\n", "finite"),
    ("s-nan", "probe", "s,theta\n0,0\n0.25,0.1\nnan,0.1\n0.75,0.2\n1,0.3\n", "s"),
    ("s-repeated", "probe", "s,theta\n0,0\n0.25,0.1\n0.25,0.1\n0.75,0.2\n1,0.3\n", "s must increase"),
    ("two-points", "probe", "s,theta\n0,0\n1,0.1\n", "too few points"),
    ("several-times", "probe", "t,s,theta\n" + "".join(
        f"{t},{s},0\n" for t in (0, 1) for s in (0, 0.3, 0.6, 1)), "one static shape"),
    ("empty", "probe", "", "empty"),
    ("header-only", "probe", "s,theta\n", "no data rows"),
    ("tabs", "probe", "s\ttheta\n0\t0\n0.5\t0.1\n1\t0.2\n", "line 2"),
    ("semicolons", "probe", "s;theta\n0;0\n0.5;0.1\n1;0.2\n", "line 2"),
    ("angle-huge", "probe", "s,theta\n0,0\n0.25,0.1\n0.5,1e300\n0.75,0.2\n1,0.3\n", "theta must be in"),
    ("angle-1e9", "probe", "s,theta\n0,0\n0.25,0.1\n0.5,1e9\n0.75,0.2\n1,0.3\n", "theta must be in"),
    ("xy-nan", "probe", "x,y\n0,0\n0.25,0\nnan,0\n0.75,0\n1,0\n", "finite"),
    ("xy-coincident", "probe", "x,y\n0,0\n0,0\n0,0\n0,0\n0,0\n", None),
    ("beat-one-frame", "beat", "t,s,theta\n" + "".join(f"0,{s},0.1\n" for s in (0, .3, .6, 1)),
     "single time"),
    ("beat-unsorted", "beat", "t,s,theta\n" + "".join(
        f"{t},{s},0.1\n" for t in (0.5, 0, 1) for s in (0, .3, .6, 1)), "must not decrease"),
    ("beat-t-nan", "beat", "t,s,theta\n" + "".join(
        f"{t},{s},0.1\n" for t in (0, "nan", 1) for s in (0, .3, .6, 1)), "finite"),
    ("beat-short", "beat", "t,s,theta\n" + "".join(
        f"{t},{s},0.1\n" for t in (0, 0.1, 0.2) for s in (0, .3, .6, 1)), "times"),
    ("relax-one-frame", "relaxation", "t,s,theta\n" + "".join(f"0,{s},0.1\n" for s in (0, .3, .6, 1)),
     "single time"),
    ("relax-angle-huge", "relaxation", "t,s,theta\n" + "".join(
        f"{t},{s},{1e9 if (t, s) == (1, .6) else 0.1}\n" for t in (0, 1) for s in (0, .3, .6, 1)),
     "theta must be in"),
]
for _name, _kind, _text, _needle in FIT_DATA:
    CLI.append((f"fit-{_kind}-{_name}", ["fit", _kind, "{w}/" + f"fit_{_name}.csv",
                                         *_FIT_BASE[_kind], "--model", "linear", "--N", "8",
                                         "--N-max", "16", "--quiet"], 2, _needle))
for _kind, _file in (("probe", "swim.h5"), ("beat", "swim_half.h5"), ("relaxation", "garbage.h5"),
                     ("probe", "adir"), ("beat", "nope.csv")):
    CLI.append((f"fit-{_kind}-{_file}", ["fit", _kind, "{w}/" + _file, *_FIT_BASE[_kind], "--quiet"],
                2, _file))
_PB = ["fit", "probe", "{w}/probe.csv", "--model", "linear", "--N", "8", "--N-max", "16", "--quiet"]
_PB2 = _PB + ["--force", "0,2", "--position", "0.5"]
CLI += [
    ("fit-force-nan", _PB + ["--force", "nan,0", "--position", "0.5"], 2, "--force"),
    ("fit-force-one", _PB + ["--force", "1", "--position", "0.5"], 2, "--force"),
    ("fit-force-text", _PB + ["--force", "a,b", "--position", "0.5"], 2, "--force"),
    ("fit-force-missing", _PB + ["--position", "0.5"], 2, "--force"),
    ("fit-position-nan", _PB + ["--force", "0,2", "--position", "nan"], 2, "position"),
    ("fit-position-0", _PB + ["--force", "0,2", "--position", "0"], 2, "position"),
    ("fit-known-nan", _PB2 + ["--known", "mu=nan"], 2, "mu"),
    ("fit-known-neg", _PB2 + ["--known", "mu=-1"], 2, "mu"),
    ("fit-known-text", _PB2 + ["--known", "mu=x"], 2, "mu"),
    ("fit-known-twice", _PB2 + ["--known", "mu=1", "--known", "mu=2"], 2, "twice"),
    ("fit-known-empty-name", _PB2 + ["--known", "=1"], 2, "NAME=VALUE"),
    ("fit-known-foreign", _PB2 + ["--known", "time_scale=1"], 2, "time_scale"),
    ("fit-drag-nan", _PB2 + ["--drag-ratio", "nan"], 2, "drag_ratio"),
    ("fit-drag-inf", _PB2 + ["--drag-ratio", "inf"], 2, "drag_ratio"),
    ("fit-N-0", _PB2 + ["--N", "0"], 2, "N"),
    ("fit-N-huge", _PB2 + ["--N", "100000000", "--N-max", "200000000"], 2, "N"),
    ("fit-N-max-huge", _PB2 + ["--N-max", "100000000"], 2, "N_max"),
    ("fit-length-0", _PB2 + ["--length", "0"], 2, "length"),
    ("fit-length-nan", _PB2 + ["--length", "nan"], 2, "length"),
    ("fit-mcmc-steps-0", _PB2 + ["--method", "mcmc", "--mcmc-steps", "0"], 2, "steps"),
    ("fit-method-bogus", _PB2 + ["--method", "bogus"], 2, "--method"),
    ("fit-model-bogus", _PB2 + ["--model", "bogus"], 2, "--model"),
    ("fit-json-existing", _PB2 + ["--json", "{victim}"], 2, "--force-overwrite"),
    ("fit-json-is-data", _PB2 + ["--json", "{w}/probe.csv", "--force-overwrite"], 2, "data file"),
    ("fit-json-dir", _PB2 + ["--json", "{w}/adir"], 2, "directory"),
    ("fit-json-empty", _PB2 + ["--json", ""], 2, "empty"),
    ("fit-plot-empty", _PB2 + ["--plot", ""], 2, "empty"),
    ("fit-plot-file", _PB2 + ["--plot", "{victim}"], 2, "not a directory"),
    ("fit-beat-frequency-nan", ["fit", "beat", "{w}/beat.csv", "--frequency", "nan", "--quiet"], 2,
     "frequency"),
    ("fit-beat-frequency-0", ["fit", "beat", "{w}/beat.csv", "--frequency", "0", "--quiet"], 2,
     "frequency"),
    ("fit-beat-frequency-aliased", ["fit", "beat", "{w}/beat.csv", "--frequency", "1e300", "--model",
                                    "linear", "--quiet"], 2, "Nyquist"),
    ("fit-beat-known-Sp-0", ["fit", "beat", "{w}/beat.csv", "--frequency", "1", "--known", "Sp=0",
                             "--quiet"], 2, "Sp"),
    ("fit-relax-known-time-scale", ["fit", "relaxation", "{w}/relax.csv", "--known", "time_scale=-1",
                                    "--quiet"], 2, "time_scale"),
    ("synth-noise-nan", ["fit", "synthesize", "probe", "-o", "{w}/syn.csv", "--noise", "nan"], 2,
     "--noise"),
    ("synth-points-1", ["fit", "synthesize", "probe", "-o", "{w}/syn.csv", "--points", "1"], 2,
     "--points"),
    ("synth-existing", ["fit", "synthesize", "probe", "-o", "{victim}"], 2, "exists"),
    ("synth-mu-neg", ["fit", "synthesize", "probe", "-o", "{w}/syn.csv", "--N", "8", "--mu", "-1"], 2,
     "mu"),
]
# sweeps: (name, body appended to SWEEP, text in the line)
SWEEP_BAD = [
    ("lin-count-huge", '[axes]\n"bundle.mu" = { lin = [0, 100, 100000000] }\n', "<= 10000000"),
    ("cases-huge", '[axes]\n"bundle.mu" = { lin = [0, 100, 5000] }\n"bundle.gamma" = '
                   '{ lin = [0, 1, 5000] }\n', "at most"),
    ("lin-nan", '[axes]\n"bundle.mu" = { lin = [nan, 100, 3] }\n', "finite"),
    ("log-inf", '[axes]\n"bundle.Sp" = { log = [1, inf, 3] }\n', "finite"),
    ("lin-count-text", '[axes]\n"bundle.mu" = { lin = [0, 1, "3"] }\n', "integer"),
    ("lin-count-bool", '[axes]\n"bundle.mu" = { lin = [0, 1, true] }\n', "lin[2]"),
    ("lin-and-log", '[axes]\n"bundle.mu" = { lin = [0, 1, 3], log = [1, 2, 3] }\n', "bundle.mu"),
    ("lin-repeated", '[axes]\n"bundle.mu" = { lin = [1, 1, 3] }\n', "repeated"),
    ("N-float", '[axes]\n"numerics.N" = [8.5, 16]\n', "numerics.N"),
    ("N-huge", '[axes]\n"numerics.N" = [100000000]\n', "N"),
    ("method-bogus", '[axes]\n"numerics.method" = ["auto", "RK45"]\n', "RK45"),
    ("rtol-bad", '[axes]\n"numerics.rtol" = [1e-6, 2.0]\n', "rtol"),
    ("grid-bad", '[axes]\n"numerics.grid" = ["uniform", "cheb"]\n', "grid"),
    ("grading-nan", '[axes]\n"numerics.grading" = [nan]\n', "grading"),
    ("axis-lists", '[axes]\n"bundle.mu" = [[1.0], [2.0]]\n', "bundle.mu"),
    ("axis-huge", '[axes]\n"bundle.mu" = [1e300]\n', "mu"),
    ("axis-kind", '[axes]\n"scene.kind" = ["actuation", "probe"]\n', "kind"),
    ("zip-empty", '[[zip]]\n"bundle.mu" = []\n"bundle.gamma" = []\n', "empty"),
    ("zip-name-empty", '[[zip]]\nname = ""\n"bundle.gamma" = [0.0, 1.0]\n"scene.amplitude" = '
                       '[0.1, 0.2]\n', "name"),
    ("zip-name-slash", '[[zip]]\nname = "a/b"\n"bundle.gamma" = [0.0, 1.0]\n"scene.amplitude" = '
                       '[0.1, 0.2]\n', "name"),
    ("zip-name-number", '[[zip]]\nname = 5\n"bundle.gamma" = [0.0, 1.0]\n"scene.amplitude" = '
                        '[0.1, 0.2]\n', "name"),
    ("zip-repeated-row", '[[zip]]\n"bundle.gamma" = [0.0, 0.0]\n"scene.amplitude" = [0.1, 0.1]\n',
     "repeated row"),
    ("zip-name-clash", '[[zip]]\nname = "mu"\n"bundle.gamma" = [0.0, 1.0]\n"scene.amplitude" = '
                       '[0.1, 0.2]\n[axes]\n"bundle.mu" = [1.0]\n', "mu"),
    ("sample-n-0", '[sample]\nn = 0\nseed = 1\n"bundle.Sp" = [1, 16]\n', "[sample] n"),
    ("sample-n-huge", '[sample]\nn = 1000000000000\nseed = 1\n"bundle.Sp" = [1, 16]\n', "[sample] n"),
    ("sample-n-nan", '[sample]\nn = nan\nseed = 1\n"bundle.Sp" = [1, 16]\n', "[sample] n"),
    ("sample-seed-text", '[sample]\nn = 3\nseed = "x"\n"bundle.Sp" = [1, 16]\n', "seed"),
    ("sample-method", '[sample]\nmethod = "sobol"\nn = 3\nseed = 1\n"bundle.Sp" = [1, 16]\n', "sobol"),
    ("sample-range-inf", '[sample]\nn = 3\nseed = 1\n"bundle.Sp" = [1, inf]\n', "finite"),
    ("sample-range-out", '[sample]\nn = 3\nseed = 1\n"bundle.gamma" = [0.5, 2.0]\n', "gamma"),
    ("record-empty", '[record]\nobservables = []\n', "observables"),
    ("run-memory-nan", '[run]\nmemory = nan\n', "memory"),
    ("run-timeout-inf", '[run]\ntimeout = inf\n', "timeout"),
    ("run-tol-0", '[run]\ntol = 0\n', "tol"),
    ("run-maxiter-float", '[run]\nmaxiter = 2.5\n', "maxiter"),
    ("bundle-mu-neg", '[bundle]\nmu = -1\n', "mu"),
    ("error-estimate", '[axes]\n"bundle.mu" = [0.0, 1.0]\n[output]\nframes = 3\n', "output"),
]
for _name, _body, _needle in SWEEP_BAD:
    CLI.append((f"sweep-{_name}", ["sweep", "{w}/" + f"sw_{_name}.toml", "-o", "{w}/" + f"{_name}.nc",
                                   "--quiet", "--workers", "1"], 2, _needle))
CLI += [
    ("sweep-empty-file", ["sweep", "{w}/sw_empty.toml", "-o", "{w}/e.nc", "--quiet"], 2, "base"),
    ("sweep-binary", ["sweep", "{w}/garbage.h5", "-o", "{w}/b.nc", "--quiet"], 2, "garbage.h5"),
    ("sweep-missing", ["sweep", "{w}/nope.toml", "-o", "{w}/b.nc", "--quiet"], 2, "nope.toml"),
    ("sweep-dir", ["sweep", "{w}/adir", "-o", "{w}/b.nc", "--quiet"], 2, "adir"),
    ("sweep-base-missing", ["sweep", "{w}/sw_base_missing.toml", "-o", "{w}/b.nc", "--quiet"], 2,
     "nosuch"),
    ("sweep-base-h5", ["sweep", "{w}/sw_base_h5.toml", "-o", "{w}/b.nc", "--quiet"], 2, "base"),
    ("sweep-base-self", ["sweep", "{w}/sw_base_self.toml", "-o", "{w}/b.nc", "--quiet"], 2, "base"),
    ("sweep-swimmer-periodic", ["sweep", "{w}/sw_swim_periodic.toml", "-o", "{w}/b.nc", "--quiet"],
     2, "periodic"),
    ("sweep-swimmer-head", ["sweep", "{w}/sw_swim_head.toml", "-o", "{w}/b.nc", "--quiet"], 2,
     "head_radius"),
    ("sweep-swimmer-k-for-N", ["sweep", "{w}/sw_swim_k.toml", "-o", "{w}/b.nc", "--quiet"], 2, "N"),
    ("sweep-o-is-sweep-file", ["sweep", "{w}/sw_ok.toml", "-o", "{w}/sw_ok.toml", "--quiet"], 2,
     "is the sweep file"),
    ("sweep-o-existing", ["sweep", "{w}/sw_ok.toml", "-o", "{victim}", "--quiet"], 2, "exists"),
    ("sweep-o-trajectory-resume", ["sweep", "{w}/sw_ok.toml", "-o", "{w}/swim.h5", "--resume",
                                   "--quiet"], 2, "swim.h5"),
    ("sweep-o-dir", ["sweep", "{w}/sw_ok.toml", "-o", "{w}/adir", "--quiet"], 2, "adir"),
    ("sweep-o-missing-dir", ["sweep", "{w}/sw_ok.toml", "-o", "{w}/no/such/x.nc", "--quiet"], 2,
     "does not exist"),
    ("sweep-o-empty", ["sweep", "{w}/sw_ok.toml", "-o", "", "--quiet"], 2, "empty"),
    ("sweep-write-interval-nan", ["sweep", "{w}/sw_ok.toml", "-o", "{w}/wi.nc", "--quiet",
                                  "--write-interval", "nan"], 2, "--write-interval"),
    ("sweep-batch-size-text", ["sweep", "{w}/sw_ok.toml", "--batch-size", "x"], 2, "--batch-size"),
    ("sweep-plot-o-file", ["sweep", "--plot", "{w}/swim.h5", "-o", "{victim}"], 2, "not a directory"),
    ("sweep-plot-toml", ["sweep", "--plot", "{w}/sw_ok.toml"], 2, "sw_ok.toml"),
]
SWEEP_FILES = {
    "sw_empty.toml": "",
    "sw_base_missing.toml": 'base = "nosuch.toml"\n',
    "sw_base_h5.toml": 'base = "swim.h5"\n',
    "sw_base_self.toml": 'base = "sw_base_self.toml"\n[axes]\n"bundle.mu" = [1.0]\n',
    "sw_swim_periodic.toml": 'base = "swimmer"\n[run]\nroute = "periodic"\n',
    "sw_swim_head.toml": 'base = "swimmer"\n[axes]\n"scene.head_radius" = [0.1, -1.0]\n',
    "sw_swim_k.toml": 'base = "swimmer"\n[numerics]\nN = 8\n[axes]\n"scene.wavenumber" = [6.0, 60.0]\n',
}


def _fill(arg, w, victim):
    return arg.replace("{w}", str(w)).replace("{victim}", str(victim))


@pytest.fixture
def victim(w):
    path = w / "victim.toml"
    path.write_text(VICTIM_TEXT)
    yield path
    assert path.read_text() == VICTIM_TEXT, "an earlier output was overwritten"


@pytest.mark.parametrize("case", CLI, ids=[c[0] for c in CLI])
def test_cli_corpus_one_line_exit_2(w, victim, capsys, case):
    name, argv, code, needle = case
    for n, _kind, text, _ in FIT_DATA:
        p = w / f"fit_{n}.csv"
        if not p.exists():
            p.write_text(text)
    for n, body, _ in SWEEP_BAD:
        (w / f"sw_{n}.toml").write_text(SWEEP + body)
    for n, text in SWEEP_FILES.items():
        (w / n).write_text(text)
    before = sorted(os.listdir(w))
    t0 = time.monotonic()
    try:
        rc = main([_fill(a, w, victim) for a in argv])
    except SystemExit as exc:          # argparse
        rc = exc.code
    err = capsys.readouterr().err
    lines = [x for x in err.strip().splitlines() if not x.startswith("counterbend: warning")]
    assert rc == code, (rc, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "error" in lines[0], lines
    if needle is not None:
        assert needle in lines[0], lines[0]
    assert time.monotonic() - t0 < 30, "a bad input must be refused at once"
    made = set(os.listdir(w)) - set(before)
    assert not {m for m in made if m.endswith((".nc", ".h5", ".json"))}, made


def test_the_corpus_is_broad():
    assert len(CLI) > 200 and len(API) > 400


# ---------------------------------------------------------------------------
# the Python API: (id, call, name the message starts with / contains)
# ---------------------------------------------------------------------------
P = BundleParameters(mu=100.0, gamma=0.0, Sp=4.0)
S = Swimmer(periods=0.05, amplitude=10.0, start="rest")
A = Actuation(periods=0.05)
_s = np.linspace(0, 1, 9)
_PROBE = shape_data(_s, 0.1 * _s)
_BEAT = shape_data(np.tile(_s, 8), np.tile(0.1 * _s, 8), t=np.repeat(np.arange(8) / 8.0, 9))
BAD_VALUES = {"nan": math.nan, "inf": math.inf, "neg": -1.0, "text": "1", "bool": True,
              "list": [1.0], "bigint": 10 ** 400, "complex": 1j}
API = []
for _k, _v in BAD_VALUES.items():
    for _f in ("head_radius", "head_aspect", "viscosity", "periods"):
        API.append((f"Swimmer.{_f}={_k}", lambda f=_f, v=_v: Swimmer(**{f: v}), _f))
    for _f in ("amplitude", "wavenumber", "active_moment"):
        if _k != "neg":
            kw = {_f: _v, "start": "rest"}
            API.append((f"Swimmer.{_f}={_k}", lambda kw=kw: Swimmer(**kw), _f))
    API.append((f"Swimmer.start={_k}", lambda v=_v: Swimmer(start=v), "start"))
    for _f in ("mu", "gamma", "drag_ratio"):
        API.append((f"BundleParameters.{_f}={_k}", lambda f=_f, v=_v: BundleParameters(**{f: v}), _f))
    for _a in ("N", "rtol", "atol", "n_frames", "max_steps", "frame_interval"):
        API.append((f"simulate.swimmer.{_a}={_k}",
                    lambda a=_a, v=_v: simulate(P, S, **{"N": 16, a: v}), _a))
    if _k != "bool":
        API.append((f"simulate.swimmer.error_estimate={_k}",
                    lambda v=_v: simulate(P, S, N=16, error_estimate=v), "error_estimate"))
    API.append((f"simulate.swimmer.grading={_k}",
                lambda v=_v: simulate(P, S, N=16, grid="graded", grading=v), "grading"))
    API.append((f"simulate.swimmer.method={_k}", lambda v=_v: simulate(P, S, N=16, method=v),
                "method"))
    API.append((f"simulate.swimmer.output={_k}", lambda v=_v: simulate(P, S, N=16, output=v),
                "output")) if _k != "text" else None
    API.append((f"simulate.swimmer.initial={_k}", lambda v=_v: simulate(P, S, N=16, initial=v),
                "initial"))
    for _a in ("N", "rtol", "tol", "maxiter", "warmup"):
        if not (_a == "warmup" and _k == "neg" and False):
            API.append((f"find_periodic.{_a}={_k}",
                        lambda a=_a, v=_v: find_periodic(P, Actuation(), **{"N": 8, a: v}), _a))
    for _a in ("N", "rtol", "n_frames", "max_steps"):
        API.append((f"simulate_batch.{_a}={_k}",
                    lambda a=_a, v=_v: simulate_batch([P, P], A, **{"N": 8, a: v}), _a))
    for _a in ("N", "tol", "maxiter"):
        API.append((f"find_periodic_batch.{_a}={_k}",
                    lambda a=_a, v=_v: find_periodic_batch([P, P], Actuation(), **{"N": 8, a: v}),
                    _a))
    for _f in ("Sp", "mu", "gamma", "amplitude", "wavenumber", "head_radius", "head_aspect",
               "viscosity", "drag_ratio"):
        if _k == "neg" and _f in ("amplitude", "wavenumber"):
            continue
        kw = dict(Sp=4.0, mu=100.0, gamma=0.0, amplitude=1.0, wavenumber=6.0)
        kw[_f] = _v
        API.append((f"linear.swimming.{_f}={_k}", lambda kw=kw: L.swimming(**kw), _f))
    for _f in ("Sp", "mu", "gamma", "amplitude"):
        if _k == "neg" and _f == "amplitude":
            continue
        kw = dict(Sp=4.0, mu=100.0, gamma=0.0, amplitude=0.4)
        kw[_f] = _v
        API.append((f"linear.actuation.{_f}={_k}", lambda kw=kw: L.actuation(**kw), _f))
    API.append((f"linear.head_drag.aspect={_k}", lambda v=_v: L.head_drag_coefficients(0.1, v),
                "head_aspect"))
    if _k not in ("list",):
        API.append((f"linear.relaxation_eigenvalues.n={_k}",
                    lambda v=_v: L.relaxation_eigenvalues(100, 0, n=v), "n"))
    for _a in ("drag_ratio", "N", "N_max", "length"):
        API.append((f"fit_probe.{_a}={_k}", lambda a=_a, v=_v: fit_probe(
            _PROBE, (0, 1), 0.5, model="linear", **{a: v}), _a))
    API.append((f"fit_probe.position={_k}", lambda v=_v: fit_probe(_PROBE, (0, 1), v, model="linear"),
                "position"))
    API.append((f"fit_probe.known={_k}", lambda v=_v: fit_probe(
        _PROBE, (0, 1), 0.5, model="linear", known={"mu": v}), "mu"))
    API.append((f"fit_beat.frequency={_k}", lambda v=_v: fit_beat(_BEAT, v, model="linear"),
                "frequency"))
    API.append((f"fit_relaxation.N={_k}", lambda v=_v: fit_relaxation(
        "/nonexistent.csv", N=v), "N"))
API += [
    ("Swimmer.head_radius-tiny", lambda: Swimmer(head_radius=1e-5), "head_radius"),
    ("Swimmer.head_radius-huge", lambda: Swimmer(head_radius=11.0), "head_radius"),
    ("Swimmer.wavenumber-huge", lambda: Swimmer(wavenumber=1e3), "wavenumber"),
    ("Swimmer.moment-linear-start", lambda: Swimmer(active_moment=1.0), "start"),
    ("simulate.swimmer-N-for-k", lambda: simulate(P, Swimmer(wavenumber=60.0), N=16), "N"),
    ("simulate.swimmer-n-frames-None", lambda: simulate(P, S, N=16, n_frames=None), "n_frames"),
    ("simulate.swimmer-initial-short", lambda: simulate(P, S, N=16, initial=np.zeros(5)), "initial"),
    ("simulate.swimmer-initial-nan", lambda: simulate(P, S, N=16, initial=np.full(19, np.nan)),
     "initial"),
    ("simulate.scene-text", lambda: simulate(P, "swimmer", N=16), "scene"),
    ("simulate.params-dict", lambda: simulate({"mu": 1}, S, N=16), "params"),
    ("simulate.output-dir", lambda: simulate(P, S, N=16, output=os.getcwd()), None),
    ("find_periodic.swimmer", lambda: find_periodic(P, S, N=16), None),
    ("find_periodic.warmup-huge", lambda: find_periodic(P, Actuation(), N=8, warmup=10 ** 9),
     "warmup"),
    ("find_periodic.maxiter-huge", lambda: find_periodic(P, Actuation(), N=8, maxiter=10 ** 9),
     "maxiter"),
    ("find_periodic_batch.warmup-huge", lambda: find_periodic_batch([P], Actuation(), N=8,
                                                                    warmup=10 ** 9), "warmup"),
    ("find_periodic_batch.empty", lambda: find_periodic_batch([], Actuation(), N=8), "empty"),
    ("find_periodic_batch.swimmer", lambda: find_periodic_batch([P], S, N=16), None),
    ("simulate_batch.empty-scenes", lambda: simulate_batch([P], [], N=8), "scenes"),
    ("simulate_batch.None", lambda: simulate_batch(None, A, N=8), "params"),
    ("simulate_batch.texts", lambda: simulate_batch(["P"], A, N=8), "params"),
    ("simulate_batch.N-list-short", lambda: simulate_batch([P, P], A, N=[8]), "N"),
    ("simulate_batch.n-frames-None", lambda: simulate_batch([P], A, N=8, n_frames=None), "n_frames"),
    ("linear.swimming.head-radius-huge", lambda: L.swimming(4, 100, 0, 1.0, 6.0, head_radius=1e300),
     "head_radius"),
    ("linear.swimming.amplitude-huge", lambda: L.swimming(4, 100, 0, 1e300, 6.0), "amplitude"),
    ("linear.propulsive_force.text", lambda: L.propulsive_force("4", 100, 0), "Sp"),
    ("linear.propulsive_force.nan", lambda: L.propulsive_force(math.nan, 100, 0), "Sp"),
    ("linear.propulsive_force.Sp-huge", lambda: L.propulsive_force(1e8, 100, 0), "Sp"),
    ("linear.relaxation_time.neg", lambda: L.relaxation_time(np.array([-1.0]), 100, 0), "L"),
    ("linear.extremum_sign_map.nan", lambda: L.extremum_sign_map(np.array([math.nan]),
                                                                 np.array([0.5])), "mu"),
    ("shape_data.mismatch", lambda: shape_data(_s, _s[:5]), None),
    ("shape_data.texts", lambda: shape_data(["a"] * 9, _s), None),
    ("shape_data.empty", lambda: shape_data([], []), None),
    ("fit_probe.data-int", lambda: fit_probe(5, (0, 1), 0.5), "data"),
    ("fit_probe.known-foreign", lambda: fit_probe(_PROBE, (0, 1), 0.5, model="linear",
                                                  known={"beta": 1.0}), "beta"),
    ("fit_probe.known-list", lambda: fit_probe(_PROBE, (0, 1), 0.5, model="linear",
                                               known=[("mu", 1.0)]), "known"),
    ("fit_probe.method", lambda: fit_probe(_PROBE, (0, 1), 0.5, model="linear", method="bayes"),
     "method"),
    ("fit_probe.model", lambda: fit_probe(_PROBE, (0, 1), 0.5, model="quadratic"), "model"),
    ("fit_beat.aliased", lambda: fit_beat(_BEAT, 1e300, model="linear"), "Nyquist"),
]


@pytest.mark.parametrize("make,needle", [(c[1], c[2]) for c in API], ids=[c[0] for c in API])
def test_api_corpus_one_line_value_error(make, needle):
    t0 = time.monotonic()
    with pytest.raises(ValueError) as info:
        make()
    msg = str(info.value)
    assert "\n" not in msg and len(msg) < 600, msg
    if needle is not None:
        assert needle in msg, msg
    assert time.monotonic() - t0 < 20


# ---------------------------------------------------------------------------
# process and file faults on round-2 outputs
# ---------------------------------------------------------------------------
@pytest.mark.slow     # a second writer: test_second_writer_is_refused_... is the default run's case
def test_two_sweeps_on_one_results_file_second_refused(w, tmp_path):
    """Two writers of one results file: the second (even with --force) exits 2 in one
    line naming the file and the process; the first, stopped by Ctrl-C once the second
    was refused (it has cases enough to outlive the second's start), leaves a valid,
    resumable file."""
    import signal
    sweep = tmp_path / "s.toml"
    sweep.write_text(SWEEP + '[axes]\n"bundle.mu" = { lin = [0, 100, 400] }\n')
    out = tmp_path / "r.nc"
    first = subprocess.Popen([sys.executable, "-m", "counterbend.nonlinear.cli", "sweep", str(sweep),
                              "-o", str(out), "--workers", "1", "--quiet"],
                             stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(1200):                  # its lock, and its first write, are there
            if os.path.exists(str(out) + ".lock") and os.path.exists(out):
                break
            time.sleep(0.05)
        second = _cli("sweep", sweep, "-o", out, "--workers", "1", "--quiet", "--force")
        lines = second.stderr.strip().splitlines()
        assert second.returncode == 2 and len(lines) == 1, second.stderr
        assert "being written by another counterbend run" in lines[0] and str(out) in lines[0]
    finally:
        first.send_signal(signal.SIGINT)
        assert first.wait(timeout=300) == 130, first.stderr.read()
    from counterbend.nonlinear.sweep.store import read_results
    status = set(read_results(out).status.ravel())
    assert status <= {"complete", ""} and not os.path.exists(str(out) + ".lock")
    assert "--resume completes it" in first.stderr.read()


def test_fit_json_is_never_clobbered_and_force_overwrite_replaces(w, tmp_path, capsys):
    data = w / "probe.csv"
    out = tmp_path / "fit.json"
    args = ["fit", "probe", str(data), "--force", "0,2", "--position", "0.5", "--model", "linear",
            "--N", "8", "--N-max", "16", "--quiet", "--json", str(out)]
    assert main(args) == 0
    first = out.read_text()
    assert main(args) == 2 and "--force-overwrite" in capsys.readouterr().err
    assert out.read_text() == first
    assert main(args + ["--force-overwrite"]) == 0
    assert '"experiment": "probe"' in out.read_text()
    assert data.read_text().startswith("s,theta")


def _ro_dir(tmp_path):
    """A read-only directory (a read-only tmpfs: root ignores file modes)."""
    if os.geteuid() != 0:
        d = tmp_path / "ro"
        d.mkdir()
        d.chmod(0o555)
        return d, lambda: d.chmod(0o755)
    if shutil.which("mount") is None:
        pytest.skip("no mount")
    d = tmp_path / "ro"
    d.mkdir()
    p = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(d)],
                       capture_output=True, text=True)
    if p.returncode != 0:
        pytest.skip(f"cannot mount a read-only tmpfs: {p.stderr.strip()}")
    return d, lambda: subprocess.run(["umount", "-l", str(d)])


def test_outputs_into_a_read_only_directory_fail_in_one_line(w, tmp_path, capsys):
    ro, cleanup = _ro_dir(tmp_path)
    try:
        cases = [
            ("run", ["run", w / "swim.toml", "-o", ro / "x.h5", "--quiet"], (2, 3)),
            ("export", ["export", w / "swim.h5", "--vtk", "-o", ro / "v"], (2, 3)),
            ("export-xdmf", ["export", w / "swim.h5", "--xdmf", "-o", ro], (2, 3)),
            ("sweep", ["sweep", w / "sw_ok.toml", "-o", ro / "r.nc", "--quiet", "--workers", "1"],
             (2, 3)),
            ("fit-json", ["fit", "probe", w / "probe.csv", "--force", "0,2", "--position", "0.5",
                          "--model", "linear", "--N", "8", "--N-max", "16", "--quiet", "--json",
                          ro / "f.json"], (2, 3)),
            ("synthesize", ["fit", "synthesize", "probe", "-o", ro / "d.csv", "--N", "8"], (2, 3)),
            ("scenes-copy", ["scenes", "swimmer", "--copy", ro], (2, 3)),
        ]
        for name, argv, codes in cases:
            code = main([str(a) for a in argv])
            err = capsys.readouterr().err
            lines = err.strip().splitlines()
            assert code in codes, (name, code, err)
            assert len(lines) == 1 and "Traceback" not in err, (name, err)
            assert "Read-only file system" in lines[0] or "read-only" in lines[0].lower() \
                or "Permission denied" in lines[0], (name, lines)
        assert os.listdir(ro) == []
    finally:
        cleanup()


def test_sigterm_ends_commands_other_than_run(w):
    """Only `run` and `sweep` turn SIGTERM into a clean stop (after the current step or case); every other
    command ends at once (a slow linear table used to ignore SIGTERM)."""
    p = subprocess.Popen([sys.executable, "-m", "counterbend.nonlinear.cli", "linear",
                          "relaxation", "-n", "100"], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE)
    time.sleep(2.0)            # past its imports, inside the table (and either way: ended)
    p.send_signal(signal.SIGTERM)
    try:
        code = p.wait(timeout=20)
    except subprocess.TimeoutExpired:
        p.kill()
        pytest.fail("SIGTERM was ignored")
    assert code in (-signal.SIGTERM, 143, 0)


@pytest.mark.slow        # its faults have tests of their own in the default run
def test_fault_stress_smoke(tmp_path):
    """The process-fault sweep (validation/fault_stress.py): one SIGKILL of a swimmer run
    and one of a sweep (the full sweep adds SIGINT, export while writing, full disk)."""
    from counterbend.validation import fault_stress
    report = fault_stress.run(tmp_path, rounds=1, quick=True,
                              only=("swimmer SIGKILL", "sweep SIGKILL"))
    assert report["failures"] == [], report["failures"]
    assert report["cases"] == 2


# ---------------------------------------------------------------------------
# the default run keeps one case per error class (tests/conftest.py); the rest is `slow`
# ---------------------------------------------------------------------------
_BAD_VALUE_CLASS = {"nan": "nonfinite", "inf": "nonfinite", "neg": "range", "bigint": "range",
                    "text": "type", "bool": "type", "list": "type", "complex": "type"}


def _api_class(id_, params):
    """An argument's check x the kind of bad value (nonfinite, out of range, wrong type)."""
    field, _, value = id_.partition("=")
    return (field, _BAD_VALUE_CLASS.get(value, value))


def _cli_class(id_, params):
    """Each command on the bad trajectory files: every command once and every kind of bad
    file once; every other case is its own class."""
    for bad in BAD_TRAJ:
        if id_.endswith("-" + bad):
            return [("command", id_[:-len(bad) - 1]), ("file", bad)]
    return id_


CORPUS = {"test_api_corpus_one_line_value_error": _api_class,
          "test_cli_corpus_one_line_exit_2": _cli_class}
