"""Trajectory files and results are what an earlier revision wrote: byte for byte in every
dataset, path, attribute, dtype, chunking and filter (``h5dump -p``), and the results'
arrays exactly.

    python validation/file_identity.py --base 6705753          # exit status 1 on a difference

The base revision is exported (``git archive``) to a temporary folder; the same cases (every
scene, a subset of observables in another order, dimensional inputs, an error estimate, a
failed run restarted) are written once by it and once by the working tree, and compared:
``h5dump -p`` of every file, with what changes from run to run masked (the clock:
started/ended/restarted, wall times, the writer's version, and the file offsets of
contiguous datasets, which follow how many appends the 5 s flush timer made), and every
per-frame array, scene output and summary line of the results, loaded back from the files
too.  Needs h5dump (Debian: hdf5-tools).
"""
from __future__ import annotations

import argparse
import os
import pathlib
import pickle
import re
import shutil
import subprocess
import sys
import tempfile
import warnings

import numpy as np

HERE = pathlib.Path(__file__).resolve()
ROOT = HERE.parents[1]
#: the per-frame arrays compared (those of every scene; absent ones are None on both sides)
FRAME_ARRAYS = ("t", "theta", "positions", "sliding", "basal_sliding", "energy_bending",
                "energy_sliding", "energy_basal", "energy_load", "fluid_force", "fluid_torque",
                "head_position", "head_orientation", "net_force", "net_torque")
_MASKS = [(re.compile(r'"20\d\d-[0-9-]+T[0-9:+]+"'), '"<time>"'),
          (re.compile(r"OFFSET \d+"), "OFFSET <offset>"),
          (re.compile(r'"wall_s": [0-9.eE+-]+'), '"wall_s": <wall>')]


def write_cases(out):
    """Every case into ``out`` (trajectory files and ``results.pkl``), with the installed
    counterbend (whichever PYTHONPATH gives)."""
    from counterbend.nonlinear import (Actuation, BundleParameters, Probe, Relaxation, Swimmer,
                                       TransverseDrive, load, simulate)
    from counterbend.nonlinear.report import summary_lines
    from counterbend.nonlinear.restarting import restart
    from counterbend.nonlinear.simulation import SimulationFailed
    warnings.simplefilter("ignore")
    os.makedirs(out, exist_ok=True)
    p = BundleParameters(mu=30.0, gamma=0.4, Sp=3.0)
    pd = BundleParameters.from_dimensional(E=4e-22, a=1.85e-7, k=100.0, kappa_e=5e-3,
                                           zeta_perp=3e-3, zeta_par=1.5e-3, L=5e-5, omega=2.0)
    cases = {
        "actuation": (p, Actuation(periods=1.2), dict(N=12, n_frames=9)),
        "dimensional": (pd, Actuation(periods=1.0), dict(N=14, n_frames=7)),
        "relaxation_subset": (p, Relaxation(duration=0.02),
                              dict(N=10, n_frames=6, observables=("fluid", "positions"))),
        "probe": (p, Probe(force=(0.5, 1.0)), dict(N=10, n_frames=5)),
        "transverse": (p, TransverseDrive(base="hinged", periods=1.0), dict(N=12, n_frames=8)),
        "swimmer": (p, Swimmer(periods=1.0, amplitude=50.0), dict(N=16, n_frames=9)),
        "swimmer_bare": (p, Swimmer(periods=0.3, amplitude=50.0, start="rest"),
                         dict(N=16, n_frames=5, observables=())),
        "relaxation_estimate": (p, Relaxation(initial=("mode", 1, 0.3), duration=0.05),
                                dict(N=16, n_frames=21, error_estimate=True)),
    }
    dump = {}
    for name, (params, scene, kw) in cases.items():
        path = os.path.join(out, name + ".h5")
        res = simulate(params, scene, output=path, **kw)
        for r, tag in ((res, "run"), (load(path), "file")):
            d = {k: getattr(r, k, None) for k in FRAME_ARRAYS}
            d["scene_output"] = r.scene_output
            d["summary"] = [line for line in summary_lines(r, name)
                            if not line.startswith(("solver ", "error bars "))]
            dump[f"{name}/{tag}"] = d
    path = os.path.join(out, "restarted.h5")
    try:
        simulate(p, Actuation(periods=1.5), N=12, n_frames=11, output=path, max_steps=40)
    except SimulationFailed:
        pass
    restart(path)
    back = load(path)
    dump["restarted/file"] = {k: getattr(back, k, None) for k in FRAME_ARRAYS}
    with open(os.path.join(out, "results.pkl"), "wb") as fh:
        pickle.dump(dump, fh)


def h5dump_text(folder):
    """``h5dump -p`` of every .h5 file in ``folder`` (sorted), masked (module docstring)."""
    out = []
    for f in sorted(pathlib.Path(folder).glob("*.h5")):
        text = subprocess.run(["h5dump", "-p", f.name], cwd=folder, capture_output=True,
                              text=True, check=True).stdout
        lines = text.splitlines()
        for i, line in enumerate(lines):
            for pattern, repl in _MASKS:
                line = pattern.sub(repl, line)
            lines[i] = line
        # the value of attributes that change from run to run: wall_s, the writer's version
        for i, line in enumerate(lines):
            if re.search(r'ATTRIBUTE "(wall_s|version)"', line):
                for j in range(i + 1, min(i + 6, len(lines))):
                    if "(0):" in lines[j]:
                        lines[j] = re.sub(r"\(0\): .*", "(0): <masked>", lines[j])
                        break
        out.append(f"=== {f.name}")
        out += lines
    return out


def _same(a, b):
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(
            a, b, equal_nan=a.dtype.kind == "f")
    return a == b or (a != a and b != b)


def compare(base, keep=None):
    """Write the cases with ``base`` and with this tree; returns the differences (lines)."""
    if shutil.which("h5dump") is None:
        raise SystemExit("h5dump not found (Debian: apt-get install hdf5-tools)")
    tmp = pathlib.Path(keep or tempfile.mkdtemp(prefix="file_identity_"))
    old_src = tmp / "src"
    if not (old_src / "counterbend").exists():
        old_src.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--prefix=counterbend/", base],
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(old_src)], input=archive, check=True)
    for tag, pythonpath in (("base", str(old_src)), ("tree", "")):
        shutil.rmtree(tmp / tag, ignore_errors=True)       # a kept folder: write afresh
        env = dict(os.environ, PYTHONPATH=pythonpath)
        subprocess.run([sys.executable, str(HERE), "--write", str(tmp / tag)], env=env,
                       cwd=tmp, check=True)
    diffs = []
    a, b = h5dump_text(tmp / "base"), h5dump_text(tmp / "tree")
    if a != b:
        import difflib
        diffs += list(difflib.unified_diff(a, b, "base", "tree", lineterm="", n=1))
    ra = pickle.loads((tmp / "base" / "results.pkl").read_bytes())
    rb = pickle.loads((tmp / "tree" / "results.pkl").read_bytes())
    for key in sorted(set(ra) | set(rb)):
        for field in sorted(set(ra.get(key, {})) | set(rb.get(key, {}))):
            if not _same(ra.get(key, {}).get(field), rb.get(key, {}).get(field)):
                diffs.append(f"result {key}: {field} differs")
    files = len(list((tmp / "tree").glob("*.h5")))
    print(f"{files} trajectory files, {len(a)} lines of h5dump -p and {len(ra)} results "
          f"compared in {tmp}")
    return diffs


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default="6705753", help="the revision to compare with")
    ap.add_argument("--keep", help="folder for the files (kept; default: a temporary one)")
    ap.add_argument("--write", help=argparse.SUPPRESS)      # internal: write the cases here
    args = ap.parse_args(argv)
    if args.write:
        write_cases(args.write)
        return 0
    diffs = compare(args.base, args.keep)
    if diffs:
        print("\n".join(diffs[:200]))
        print(f"DIFFERENT from {args.base}: {len(diffs)} lines")
        return 1
    print(f"identical to {args.base}: files (h5dump -p, masked) and results")
    return 0


if __name__ == "__main__":
    sys.exit(main())
