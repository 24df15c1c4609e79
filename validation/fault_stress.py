"""Process faults on round-2 outputs: the free swimmer's trajectory and sweep results.

    python validation/fault_stress.py [--rounds 5] [--dir /tmp/fault_stress] [--quick] [--write [FILE]]

Each round, at a random moment:
  * SIGKILL a running swimmer (`counterbend run swimmer.toml`): the file must be read by
    `load()`, by `h5dump` (an independent HDF5 reader; after `counterbend repair` where
    the kill hit inside an append) and completed by `counterbend run --restart`;
  * SIGINT the same (Ctrl-C): exit 130 with one line, the file marked and restartable;
  * SIGKILL a running sweep: the results file must be read by `h5dump` and by
    `read_results`, and `--resume` must complete every case;
  * export (VTK) a swimmer trajectory while it is being written: one line (exit 0 or 2),
    and the run still completes a valid file;
  * full disk (root only: a 400 kB tmpfs): the swimmer run stops with exit 3 and one line,
    every earlier frame readable, and `--restart` completes it once there is room;
  * Ctrl-C twice (the second at once): exit 130, and the status attribute plain h5py reads
    is not `running`;
  * SIGINT or SIGTERM while a sweep starts (imports, its first write, workers starting):
    exit 130 or 143 in one line, never a traceback, and `--resume` completes the file.

Prints one line per case and returns the count of failures (0: all passed).
"""
import argparse
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np

from counterbend.validation._record import add_write_option, write_results

__all__ = ["main", "run"]

SWIMMER = """[bundle]
mu = 100.0
gamma = 0.0
Sp = 4.0
[scene]
kind = "swimmer"
amplitude = 10.0
wavenumber = 6.283185307179586
periods = {periods}
head_radius = 0.1
head_aspect = 2.0
start = "rest"
[numerics]
N = 24
[output]
frames = {frames}
"""
SWEEP = """base = "actuation"
[numerics]
N = 8
[scene]
periods = 1
[axes]
"bundle.mu" = {{ lin = [0, 100, {n}] }}
"""


def _cli(*args):
    return [sys.executable, "-m", "counterbend.nonlinear.cli", *map(str, args)]


def _h5dump_ok(path):
    """True if h5dump (HDF5's own tool, not h5py) reads the whole file; None without it."""
    if shutil.which("h5dump") is None:
        return None
    p = subprocess.run(["h5dump", "-H", str(path)], capture_output=True, text=True, timeout=60)
    return p.returncode == 0


def _frames(path):
    import h5py
    try:
        with h5py.File(path, "r", swmr=True) as f:
            return f["observables/theta/value"].shape[0]
    except (OSError, KeyError):
        return 0


def _wait(pred, timeout=120.0):
    t0 = time.monotonic()
    while not pred():
        if time.monotonic() - t0 > timeout:
            return False
        time.sleep(0.02)
    return True


def _one_line(stderr):
    lines = [x for x in stderr.strip().splitlines() if not x.startswith("counterbend: warning")]
    return len(lines) == 1 and "Traceback" not in stderr


def _check_trajectory(path, failures, name):
    """load() reads it; after repair h5dump reads it; --restart completes it."""
    from counterbend.nonlinear import load, repair
    try:
        r = load(path)
    except Exception as exc:                       # noqa: BLE001 - a report, not a crash
        failures.append(f"{name}: load() failed: {exc}")
        return
    if r.t.size and not np.all(np.isfinite(r.theta)):
        failures.append(f"{name}: non-finite angles in the kept frames")
    repair(path)
    if _h5dump_ok(path) is False:
        failures.append(f"{name}: h5dump cannot read the file after repair")
    if r.status == "complete":                     # the run ended before the signal
        return
    p = subprocess.run(_cli("run", "--restart", path, "--quiet"), capture_output=True, text=True,
                       timeout=600)
    if p.returncode != 0:
        failures.append(f"{name}: --restart exit {p.returncode}: {p.stderr.strip()[-300:]}")
        return
    whole = load(path)
    if whole.status != "complete" or not np.all(np.diff(whole.t) > 0):
        failures.append(f"{name}: after --restart status {whole.status!r}")
    if _h5dump_ok(path) is False:
        failures.append(f"{name}: h5dump cannot read the restarted file")


def _swimmer_signal(d, i, sig, rng, failures, quick):
    name = f"swimmer {signal.Signals(sig).name} {i}"
    scene = d / f"swim{i}.toml"
    scene.write_text(SWIMMER.format(periods=3 if quick else 10, frames=4001))
    out = d / f"swim_{signal.Signals(sig).name}{i}.h5"
    proc = subprocess.Popen(_cli("run", scene, "-o", out, "--quiet"), stderr=subprocess.PIPE,
                            text=True)
    if not _wait(lambda: _frames(out) > 0 or proc.poll() is not None):
        proc.kill()
        failures.append(f"{name}: no frame within the time limit")
        return
    time.sleep(rng.uniform(0, 0.3))
    proc.send_signal(sig)
    try:
        code = proc.wait(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        failures.append(f"{name}: did not end after the signal")
        return
    err = proc.stderr.read()
    if sig == signal.SIGINT and code not in (0, 130):
        failures.append(f"{name}: exit {code} (want 130): {err.strip()[-200:]}")
    if sig == signal.SIGINT and code == 130 and not _one_line(err):
        failures.append(f"{name}: not one line: {err!r}")
    _check_trajectory(out, failures, name)


def _sweep_kill(d, i, rng, failures, quick):
    from counterbend.nonlinear.sweep.store import read_results
    name = f"sweep SIGKILL {i}"
    n = 6 if quick else 24
    sweep = d / f"sweep{i}.toml"
    sweep.write_text(SWEEP.format(n=n))
    out = d / f"sweep{i}.nc"
    proc = subprocess.Popen(_cli("sweep", sweep, "-o", out, "--workers", "1", "--quiet",
                                 "--write-interval", "0", "--batch-size", "1"),
                            stderr=subprocess.PIPE, text=True, start_new_session=True)

    def some_done():
        try:
            return (read_results(out).status == "complete").any()
        except Exception:                          # noqa: BLE001 - not written yet
            return proc.poll() is not None
    _wait(some_done)
    time.sleep(rng.uniform(0, 0.5))
    os.killpg(proc.pid, signal.SIGKILL)            # the sweep and its workers
    proc.wait()
    try:
        before = read_results(out)
    except Exception as exc:                       # noqa: BLE001
        failures.append(f"{name}: results unreadable after SIGKILL: {exc}")
        return
    if _h5dump_ok(out) is False:
        failures.append(f"{name}: h5dump cannot read the results")
    p = subprocess.run(_cli("sweep", sweep, "-o", out, "--workers", "1", "--quiet", "--resume"),
                       capture_output=True, text=True, timeout=600)
    after = read_results(out)
    if p.returncode != 0 or list(after.status.ravel()) != ["complete"] * n:
        failures.append(f"{name}: --resume exit {p.returncode}, status {list(after.status.ravel())}")
    kept = before.status == "complete"
    for k in after.observables:
        a, b = np.asarray(after.variables[k]), np.asarray(before.variables[k])
        if k not in ("wall_s",) and a.dtype.kind == "f" and not np.array_equal(a[kept], b[kept],
                                                                               equal_nan=True):
            failures.append(f"{name}: {k} of cases finished before the kill changed on resume")


def _export_while_writing(d, i, failures, quick):
    name = f"export while writing {i}"
    scene = d / f"swimx{i}.toml"
    scene.write_text(SWIMMER.format(periods=0.4 if quick else 1.0, frames=401))
    out = d / f"swimx{i}.h5"
    proc = subprocess.Popen(_cli("run", scene, "-o", out, "--quiet"), stderr=subprocess.PIPE,
                            text=True)
    _wait(lambda: _frames(out) > 0 or proc.poll() is not None)
    p = subprocess.run(_cli("export", out, "--vtk", "-o", d / f"vtk{i}"), capture_output=True,
                       text=True, timeout=120)
    if p.returncode not in (0, 2) or (p.returncode and not _one_line(p.stderr)):
        failures.append(f"{name}: export exit {p.returncode}: {p.stderr.strip()[-300:]}")
    if "killed" in p.stderr:                       # it was being written, not killed
        failures.append(f"{name}: a live file said to be killed: {p.stderr.strip()[-300:]}")
    if proc.wait(timeout=600) != 0:
        failures.append(f"{name}: the run failed: {proc.stderr.read().strip()[-300:]}")
    from counterbend.nonlinear import load
    if load(out).status != "complete" or _h5dump_ok(out) is False:
        failures.append(f"{name}: the run's file is not complete and readable")


def _full_disk(d, i, failures, quick):
    name = f"full disk {i}"
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return "skipped (needs root for a small tmpfs)"
    mnt = d / f"small{i}"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=400k", "tmpfs", str(mnt)]).returncode:
        return "skipped (cannot mount a tmpfs)"
    try:
        scene = d / f"swimd{i}.toml"
        scene.write_text(SWIMMER.format(periods=1.0 if quick else 3.0, frames=4001))
        out = mnt / "swim.h5"
        p = subprocess.run(_cli("run", scene, "-o", out, "--quiet"), capture_output=True,
                           text=True, timeout=600)
        if p.returncode != 3 or not _one_line(p.stderr) or "No space left" not in p.stderr:
            failures.append(f"{name}: exit {p.returncode}: {p.stderr.strip()[-300:]}")
        from counterbend.nonlinear import load
        r = load(out)
        if not r.status.startswith("failed") or not np.all(np.isfinite(r.theta)):
            failures.append(f"{name}: status {r.status!r}")
        subprocess.run(["mount", "-o", "remount,size=64m", str(mnt)], check=True)
        _check_trajectory(out, failures, name)
    finally:
        subprocess.run(["umount", "-l", str(mnt)])
    return None


def _double_ctrl_c(d, i, rng, failures, quick):
    import h5py
    name = f"swimmer double Ctrl-C {i}"
    scene = d / f"swim2c{i}.toml"
    scene.write_text(SWIMMER.format(periods=3 if quick else 10, frames=4001))
    out = d / f"swim2c{i}.h5"
    proc = subprocess.Popen(_cli("run", scene, "-o", out, "--quiet"), stderr=subprocess.PIPE,
                            text=True, preexec_fn=_default_sigint)
    if not _wait(lambda: _frames(out) > 0 or proc.poll() is not None):
        proc.kill()
        failures.append(f"{name}: no frame within the time limit")
        return
    time.sleep(rng.uniform(0, 0.3))
    proc.send_signal(signal.SIGINT)
    time.sleep(rng.uniform(0, 0.05))
    proc.send_signal(signal.SIGINT)
    code = proc.wait(timeout=120)
    err = proc.stderr.read()
    if code not in (0, 130) or (code == 130 and not _one_line(err)):
        failures.append(f"{name}: exit {code}: {err.strip()[-200:]}")
    from counterbend.nonlinear import repair
    repair(out)
    with h5py.File(out, "r") as f:
        status = str(f["counterbend"].attrs["status"])
    if status == "running":
        failures.append(f"{name}: the status attribute still says running")


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)   # as a terminal's, even from a script


def _sweep_startup_signal(d, i, rng, failures, quick):
    from counterbend.nonlinear.sweep.store import read_results
    sig = (signal.SIGINT, signal.SIGTERM)[i % 2]
    name = f"sweep {signal.Signals(sig).name} at start-up {i}"
    sweep = d / f"sweeps{i}.toml"
    sweep.write_text(SWEEP.format(n=4))
    out = d / f"sweeps{i}.nc"
    proc = subprocess.Popen(_cli("sweep", sweep, "-o", out, "--workers", "2", "--batch-size", "1"),
                            stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)
    time.sleep(rng.uniform(0.3, 3.0))
    proc.send_signal(sig)
    code = proc.wait(timeout=120)
    err = proc.stderr.read()
    lines = [x for x in err.strip().splitlines() if not x.startswith("sweep of")]
    if code != 0 and (code != {signal.SIGINT: 130, signal.SIGTERM: 143}[sig]
                      or len(lines) > 1 or "Traceback" in err):
        failures.append(f"{name}: exit {code}: {err.strip()[-300:]}")
    if os.path.exists(out):
        p = subprocess.run(_cli("sweep", sweep, "-o", out, "--workers", "1", "--quiet",
                                "--resume"), capture_output=True, text=True, timeout=600)
        if p.returncode != 0 or set(read_results(out).status.ravel()) != {"complete"}:
            failures.append(f"{name}: --resume exit {p.returncode}: {p.stderr.strip()[-200:]}")


def run(directory, rounds=3, quick=False, seed=0, say=lambda msg: None, only=None):
    """Run every fault (or those named in ``only``) ``rounds`` times in ``directory``;
    returns a report dict."""
    from pathlib import Path
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    failures, cases, notes = [], 0, []
    for i in range(rounds):
        for label, fn in (("swimmer SIGKILL", lambda: _swimmer_signal(d, i, signal.SIGKILL, rng,
                                                                        failures, quick)),
                          ("swimmer SIGINT", lambda: _swimmer_signal(d, i, signal.SIGINT, rng,
                                                                       failures, quick)),
                          ("sweep SIGKILL", lambda: _sweep_kill(d, i, rng, failures, quick)),
                          ("export while writing", lambda: _export_while_writing(d, i, failures,
                                                                                 quick)),
                          ("full disk", lambda: _full_disk(d, i, failures, quick)),
                          ("swimmer double Ctrl-C", lambda: _double_ctrl_c(d, i, rng, failures,
                                                                           quick)),
                          ("sweep signal at start-up",
                           lambda: _sweep_startup_signal(d, i, rng, failures, quick))):
            if only is not None and label not in only:
                continue
            n_before = len(failures)
            note = fn()
            cases += 1
            ok = len(failures) == n_before
            say(f"{label} {i}: {'ok' if ok else 'FAILED: ' + '; '.join(failures[n_before:])}"
                + (f" ({note})" if note else ""))
            if note:
                notes.append(f"{label}: {note}")
    return {"cases": cases, "failures": failures, "notes": notes}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--dir", default="/tmp/fault_stress")
    ap.add_argument("--quick", action="store_true", help="shorter runs and sweeps")
    add_write_option(ap, "fault_stress")
    args = ap.parse_args(argv)
    shutil.rmtree(args.dir, ignore_errors=True)
    lines = []

    def say(msg):
        print(msg)
        lines.append(msg)

    rep = run(args.dir, args.rounds, args.quick, say=say)
    print(f"{rep['cases']} fault cases, {len(rep['failures'])} failed")
    if args.write:
        write_results(args.write, "Process faults on trajectories and sweeps", script=__file__,
                      argv=argv, data=rep,
                      settings=f"{args.rounds} round(s){', --quick' if args.quick else ''}: SIGKILL and "
                               "SIGINT of a running swimmer, SIGKILL of a running sweep, a VTK "
                               "export while a file is written, a full disk (root only).",
                      body="\n".join(f"- {x}" for x in lines)
                           + f"\n\n{rep['cases']} fault cases, {len(rep['failures'])} failed.")
    return 1 if rep["failures"] else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
