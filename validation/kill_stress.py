"""Kill running simulations at random moments and check what every reader makes of the file.

    python validation/kill_stress.py [--kills 20] [--N 200] [--block-size 64] [--beats 400] [--xml-interval 0.25] [--dir /tmp/kill_stress] [--write [FILE]]

Each round starts `simulate(Actuation, N=..., output=FILE)` in a subprocess, waits until
the file holds its first frames, sends SIGKILL after a random delay (uniform over
`--window` seconds) and then reads the file, before any repair, with

* plain h5py (`h5py.File(path, "r")`, no SWMR): what every HDF5 program does;
* `h5dump` (HDF5 1.10 from Debian's hdf5-tools, if installed): the whole file;
* counterbend's reader (`load`): the status must say the run was interrupted, with its
  frames finite;

and the XDMF sidecar (what ParaView reads) as a reader of the `.xdmf` description does:
every dataset it names opened with plain h5py in the heavy-data file it names, with the
shape it states.  A file refused by a plain reader is then given to `counterbend repair`
and read again.  The summary line counts the files plain readers opened as they were
left; the target is >= 95 % of kills.
"""
import argparse
import glob
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np

from counterbend.validation._record import add_write_option, write_results

# argv: output [N [block_size [beats [xml_interval]]]] (the tests run it as it is: N = 30,
# blocks of 8, 40 beats; they shorten it by replacing "periods=40" and "n_frames=4001")
RUN = """
import sys
import counterbend.nonlinear.xdmf as xdmf
from counterbend.nonlinear import Actuation, BundleParameters, simulate
N, block, beats = (int(a) for a in (sys.argv[2:] + ["30", "8", "40"][len(sys.argv) - 2:])[:3])
if len(sys.argv) > 5:                  # the XDMF sidecar's parts come this often
    xdmf.XML_INTERVAL = float(sys.argv[5])
simulate(BundleParameters(mu=100.0, gamma=0.0, Sp=4.0),
         Actuation(periods=40 if beats == 40 else beats), N=N,
         n_frames=4001 if beats == 40 else 100 * beats + 1, output=sys.argv[1], block_size=block)
"""


def frames_in(path):
    """Complete frames: the shared time axis, written last in every append (the values may
    already hold the frames of an append that is still going on)."""
    import h5py
    try:
        with h5py.File(path, "r", swmr=True) as f:
            return f["observables/theta/time"].shape[0]
    except (OSError, KeyError):
        return 0


def plain_h5py(path):
    """None if plain h5py opens the file and reads its time axis, else the reason."""
    import h5py
    try:
        with h5py.File(path, "r") as f:
            for name in ("observables/theta/time", "frames"):
                if name in f:
                    f[name][()] if name.endswith("time") else len(f[name])
        return None
    except Exception as exc:                       # noqa: BLE001 (any refusal counts)
        return f"{type(exc).__name__}: {str(exc)[:90]}"


def sidecar(xdmf):
    """None if every dataset the XDMF description names opens (plain h5py, the heavy-data
    file it names, the shape it states), else the reason."""
    import xml.etree.ElementTree as ET

    import h5py
    try:
        items = ET.parse(xdmf).getroot().iter("DataItem")
        files = {}
        try:
            for item in items:
                name, dataset = item.text.strip().split(":", 1)
                if name not in files:
                    files[name] = h5py.File(os.path.join(os.path.dirname(xdmf), name), "r")
                shape = tuple(int(d) for d in item.get("Dimensions").split())
                if files[name][dataset].shape != shape:
                    return f"{name}:{dataset} has shape {files[name][dataset].shape}, not {shape}"
        finally:
            for fh in files.values():
                fh.close()
        return None
    except Exception as exc:                       # noqa: BLE001 (any refusal counts)
        return f"{type(exc).__name__}: {str(exc)[:90]}"


def h5dump(path):
    """None if h5dump reads the whole file, else its first error line ('' if no h5dump)."""
    if shutil.which("h5dump") is None:
        return ""
    p = subprocess.run(["h5dump", path], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                       text=True, timeout=120)
    if p.returncode == 0:
        return None
    return (p.stderr.strip().splitlines() or [f"exit {p.returncode}"])[0][:90]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--N", type=int, default=200)
    ap.add_argument("--block-size", type=int, default=64)
    ap.add_argument("--beats", type=int, default=400,
                    help="beats simulated (100 frames each): long enough to outlive --window")
    ap.add_argument("--window", type=float, default=3.0,
                    help="the kill comes uniformly within this many seconds after the first frames")
    ap.add_argument("--xml-interval", type=float, default=0.25,
                    help="seconds between the XDMF sidecar's parts (runs: 10 s), so that kills "
                         "land in its writes as often as in the trajectory's")
    ap.add_argument("--dir", default="/tmp/kill_stress")
    add_write_option(ap, "kill_stress")
    args = ap.parse_args(argv)
    from counterbend.nonlinear import load, repair
    os.makedirs(args.dir, exist_ok=True)
    rng = np.random.default_rng(0)
    have_dump = shutil.which("h5dump") is not None
    plain_ok = dump_ok = both_ok = ours_ok = sidecar_ok = repaired_ok = 0
    t_start = time.perf_counter()
    for i in range(args.kills):
        path = os.path.join(args.dir, f"k{i}.h5")
        xdmf = path[:-3] + ".xdmf"
        for f in [path, xdmf, path + ".lock", *glob.glob(glob.escape(xdmf) + "*")]:
            if os.path.exists(f):
                os.remove(f)
        proc = subprocess.Popen([sys.executable, "-c", RUN, path, str(args.N),
                                 str(args.block_size), str(args.beats), str(args.xml_interval)])
        while frames_in(path) < 1:
            if proc.poll() is not None:
                raise SystemExit(f"the run ended (exit {proc.returncode}) before its first frames")
            time.sleep(0.01)
        time.sleep(rng.uniform(0, args.window))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        if proc.returncode != -signal.SIGKILL:
            raise SystemExit(f"kill {i}: the run ended (exit {proc.returncode}) before the kill; "
                             "give more --beats")
        p_err, d_err = plain_h5py(path), h5dump(path)
        s_err = sidecar(xdmf)
        plain_ok += p_err is None
        dump_ok += d_err is None
        both_ok += p_err is None and (d_err is None or not have_dump)
        sidecar_ok += s_err is None
        try:
            r = load(path)
            good = (r.status.startswith("failed: interrupted") and r.t.size >= 1
                    and bool(np.all(np.isfinite(r.theta))))
        except Exception as exc:                   # noqa: BLE001
            good, r = False, None
            print(f"kill {i}: load() failed: {exc}")
        ours_ok += good
        note = ""
        if p_err is not None or (have_dump and d_err is not None):
            repair(path)
            after = plain_h5py(path), h5dump(path)
            fixed = after[0] is None and (after[1] is None or not have_dump)
            repaired_ok += fixed
            note = (f"; refused ({p_err or d_err}); after counterbend repair: "
                    + ("read" if fixed else f"still refused ({after})"))
        frames = r.t.size if r is not None else "?"
        print(f"kill {i}: {frames} frames, status {r.status if r else '?'!r}; plain h5py "
              f"{'ok' if p_err is None else 'REFUSED'}, h5dump "
              f"{'ok' if d_err is None else ('n/a' if d_err == '' else 'REFUSED')}, sidecar "
              f"{'ok' if s_err is None else f'REFUSED ({s_err})'}{note}", flush=True)
    n = args.kills
    print(f"N = {args.N}, block size {args.block_size}, {n} kills in "
          f"{time.perf_counter() - t_start:.0f} s: plain h5py opened {plain_ok}/{n}, h5dump "
          + (f"{dump_ok}/{n}" if have_dump else "not installed")
          + f", both {both_ok}/{n} ({100 * both_ok / n:.0f} %); counterbend load() {ours_ok}/{n}; "
          f"XDMF sidecar (every dataset its .xdmf names) {sidecar_ok}/{n}; the refused ones after counterbend "
          f"repair: {repaired_ok}/{n - both_ok}")
    if args.write:
        write_results(
            args.write, "Trajectory files killed at random moments", script=__file__, argv=argv,
            data=dict(kills=n, N=args.N, block_size=args.block_size, plain_h5py=plain_ok,
                      h5dump=dump_ok if have_dump else None, both=both_ok, load=ours_ok,
                      sidecar=sidecar_ok, repaired=repaired_ok),
            settings=(f"An actuation run at N = {args.N} appending blocks of {args.block_size} "
                      f"frames is sent SIGKILL after a random delay (uniform over "
                      f"{args.window:g} s, seed 0; the XDMF sidecar gets a new part every "
                      f"{args.xml_interval:g} s instead of 10 s, so kills land in its writes); "
                      "the file is then read, before any repair, "
                      "by plain h5py, by h5dump (HDF5 1.10) and by counterbend's load(); the "
                      "XDMF sidecar (what ParaView reads) by opening every dataset its "
                      "description names with plain h5py; a refused file is "
                      "given to `counterbend repair` and read again."),
            body=("| kills | plain h5py | h5dump | both | load() | XDMF sidecar | refused, then read after repair |\n"
                  "|---|---|---|---|---|---|---|\n"
                  f"| {n} | {plain_ok} | {dump_ok if have_dump else 'n/a'} | {both_ok} | {ours_ok} | "
                  f"{sidecar_ok} | {repaired_ok} of {n - both_ok} |"))
    return 0 if (both_ok >= 0.95 * n and sidecar_ok >= 0.95 * n and ours_ok == n
                 and repaired_ok == n - both_ok) else 1


if __name__ == "__main__":
    sys.exit(main())
