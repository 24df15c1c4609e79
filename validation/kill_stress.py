"""Kill running simulations at random moments and check every file is still readable.

    python validation/kill_stress.py [--kills 15] [--dir /tmp/kill_stress] [--write [FILE]]

Each round starts `simulate(..., output=FILE, block_size=8)` in a subprocess, waits until
the file holds frames, sends SIGKILL after a random delay (0-0.3 s) and reads the file
back with counterbend.nonlinear.load, then with plain h5py (after `counterbend repair`
where the kill hit inside an append).
"""
import argparse
import os
import signal
import subprocess
import sys
import time

import numpy as np

from counterbend.validation._record import add_write_option, write_results

RUN = """
import sys
from counterbend.nonlinear import Actuation, BundleParameters, simulate
simulate(BundleParameters(mu=100.0, gamma=0.0, Sp=4.0), Actuation(periods=40), N=30,
         n_frames=4001, output=sys.argv[1], block_size=8)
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--kills", type=int, default=15)
    ap.add_argument("--dir", default="/tmp/kill_stress")
    add_write_option(ap, "kill_stress")
    args = ap.parse_args(argv)
    import h5py

    from counterbend.nonlinear import load, repair
    os.makedirs(args.dir, exist_ok=True)
    rng = np.random.default_rng(0)
    ok = repaired = 0
    for i in range(args.kills):
        path = os.path.join(args.dir, f"k{i}.h5")
        for f in (path, path[:-3] + ".xdmf", path[:-3] + ".xdmf.h5"):
            if os.path.exists(f):
                os.remove(f)
        proc = subprocess.Popen([sys.executable, "-c", RUN, path])
        while frames_in(path) < 8:
            time.sleep(0.01)
        time.sleep(rng.uniform(0, 0.3))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        try:
            r = load(path)
            good = (r.status.startswith("failed: interrupted") and r.t.size >= 8
                    and bool(np.all(np.isfinite(r.theta))))
            if repair(path):              # the kill hit inside an append
                repaired += 1
            with h5py.File(path, "r") as f:   # plain HDF5 readers open it now
                good &= f["observables/theta/value"].shape[0] >= r.t.size
            print(f"kill {i}: status {r.status}, {r.t.size} frames, "
                  + ("readable" if good else "readable, but not as a killed run with >= 8 frames"))
        except Exception as exc:
            good = False
            print(f"kill {i}: NOT READABLE: {exc}")
        ok += good
    print(f"readable after SIGKILL: {ok} / {args.kills} ({repaired} needed counterbend repair)")
    if args.write:
        write_results(args.write, "Trajectory files killed at random moments", script=__file__,
                      argv=argv, data=dict(kills=args.kills, readable=ok, repaired=repaired),
                      settings="A run appending every 8 frames is sent SIGKILL after a random "
                               "delay (0-0.3 s, seed 0); the file is then read by load() and, "
                               "after `counterbend repair` where the kill hit inside an append, "
                               "by plain h5py.",
                      body="| kills | files read by load() and h5py | needed `counterbend repair` |\n"
                           f"|---|---|---|\n| {args.kills} | {ok} | {repaired} |")
    return 0 if ok == args.kills else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
