"""Round-3 fault corpus (issue 24): outputs that are inputs, inputs that are not UTF-8,
signals while a command starts, sweeps that expand large, fits of data that do not move,
files read while they are written or after their writer died, a swimmer with no drive,
and the trajectory writer's kill safety.

Each family has its cases in a table; the default run keeps one case per error class
(``CORPUS``, tests/conftest.py) and the ``slow`` step runs them all.  Every user error is
ONE line (exit 2, no traceback) naming the file; no input is ever changed.
"""
import math
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
import warnings

import h5py
import numpy as np
import pytest

from counterbend.nonlinear import Actuation, BundleParameters, Swimmer, simulate
from counterbend.nonlinear.cli import main
from counterbend.nonlinear.h5md import load

SCENE = ('[bundle]\nmu = 100.0\ngamma = 0.0\nSp = 4.0\n[scene]\nkind = "actuation"\n'
         'periods = 1\n[numerics]\nN = 12\n[output]\nframes = 11\n')
LONG_SCENE = SCENE.replace("periods = 1", "periods = 400").replace("frames = 11", "frames = 40001")
SWEEP = 'base = "actuation"\n[numerics]\nN = 8\n[scene]\nperiods = 1\n[axes]\n"bundle.mu" = [0.0, 10.0]\n'
CLI = [sys.executable, "-m", "counterbend.nonlinear.cli"]


def _cli(*args, timeout=120, cwd=None):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


def _one_line(err, *needles):
    lines = [x for x in err.strip().splitlines() if not x.startswith("counterbend: warning")]
    assert len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert str(n) in lines[0], (n, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def w(tmp_path_factory):
    """A folder with a scene, a sweep over a base scene file, fit data and a trajectory."""
    d = tmp_path_factory.mktemp("r3")
    (d / "scene.toml").write_text(SCENE)
    (d / "base.toml").write_text(SCENE)
    (d / "sw.toml").write_text(SWEEP.replace('base = "actuation"', 'base = "base.toml"'))
    s = np.linspace(0, 1, 9)
    (d / "probe.csv").write_text("s,theta\n" + "".join(f"{x},{0.1 * x * (2 - x)}\n" for x in s))
    assert main(["run", str(d / "scene.toml"), "-o", str(d / "traj.h5"), "--quiet"]) == 0
    return d


# ---------------------------------------------------------------------------
# 1. no command writes a file it reads (userfiles.check_outputs): paths, links, sidecars
# ---------------------------------------------------------------------------
def _link(kind, target, name):
    """``name`` made the same file as ``target``: "same" (the path itself), "dot" (another
    spelling of it), "symlink" or "hardlink"; returns the path to give as the output."""
    target = os.fspath(target)
    if kind == "same":
        return target
    if kind == "dot":
        return os.path.join(os.path.dirname(target), ".", "..", os.path.basename(
            os.path.dirname(target)), os.path.basename(target))
    path = os.path.join(os.path.dirname(target), name)
    if os.path.lexists(path):
        os.remove(path)
    (os.symlink if kind == "symlink" else os.link)(target, path)
    return path


# (id, argv with {out} for the output, the input it must not overwrite, text in the line)
OUTPUT_IS_INPUT = [
    ("sweep-o-sweep-file", ["sweep", "{w}/sw.toml", "-o", "{out}"], "sw.toml", "the sweep file"),
    ("sweep-o-sweep-file-force", ["sweep", "{w}/sw.toml", "-o", "{out}", "--force"], "sw.toml",
     "the sweep file"),
    ("sweep-o-base-scene", ["sweep", "{w}/sw.toml", "-o", "{out}", "--force"], "base.toml",
     "its base scene"),
    ("sweep-o-base-scene-resume", ["sweep", "{w}/sw.toml", "-o", "{out}", "--resume"], "base.toml",
     "its base scene"),
    ("run-o-scene", ["run", "{w}/scene.toml", "-o", "{out}", "--force"], "scene.toml",
     "the scene file"),
    ("fit-json-data", ["fit", "probe", "{w}/probe.csv", "--force", "0,1", "--position", "0.5",
                       "--json", "{out}", "--force-overwrite"], "probe.csv", "the data file"),
]
LINKS = ["same", "dot", "symlink", "hardlink"]


@pytest.mark.parametrize("link", LINKS)
@pytest.mark.parametrize("case", OUTPUT_IS_INPUT, ids=[c[0] for c in OUTPUT_IS_INPUT])
def test_an_output_that_is_an_input_is_refused(w, capsys, case, link):
    name, argv, victim, needle = case
    before = (w / victim).read_bytes()
    out = _link(link, w / victim, f"alias-{name}-{link}")
    rc = main([a.replace("{w}", str(w)).replace("{out}", out) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2, err
    _one_line(err, needle, "choose another output")
    assert (w / victim).read_bytes() == before


# sidecars: a file the command writes beside its output is the input (a link to it)
SIDECARS = [
    ("run-xdmf-sidecar-is-scene", "run"),
    ("export-xdmf-heavy-is-trajectory", "export-xdmf"),
    ("export-vtk-pvd-is-trajectory", "export-vtk"),
    ("repair-sidecar-is-trajectory", "repair"),
    ("restart-sidecar-is-trajectory", "restart"),
    ("animate-gif-is-trajectory", "animate"),
]


@pytest.mark.parametrize("name, command", SIDECARS, ids=[c[0] for c in SIDECARS])
def test_a_sidecar_that_is_an_input_is_refused(w, tmp_path, capsys, name, command):
    traj = tmp_path / "t.h5"
    traj.write_bytes((w / "traj.h5").read_bytes())
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE)
    if command == "run":                 # s.h5's sidecar s.xdmf is the scene file
        victim = scene
        os.symlink(scene, tmp_path / "out.xdmf")
        argv = ["run", str(scene), "-o", str(tmp_path / "out.h5")]
    elif command == "export-vtk":
        victim = traj
        (tmp_path / "vtk").mkdir()
        os.link(traj, tmp_path / "vtk" / "t.pvd")
        argv = ["export", str(traj), "--vtk", "-o", str(tmp_path / "vtk")]
    elif command == "animate":
        victim = traj
        os.symlink(traj, tmp_path / "movie.gif")
        argv = ["animate", str(traj), "-o", str(tmp_path / "movie.gif")]
    else:
        victim = traj
        os.symlink(traj, tmp_path / "t.xdmf.h5")
        argv = {"export-xdmf": ["export", str(traj), "--xdmf"],
                "repair": ["repair", str(traj)],
                "restart": ["run", "--restart", str(traj)]}[command]
    before = victim.read_bytes()
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    _one_line(err, "which it reads")
    assert victim.read_bytes() == before


def test_same_file_and_check_outputs(tmp_path):
    from counterbend.nonlinear.userfiles import OutputIsInput, check_outputs, same_file
    a = tmp_path / "a.txt"
    a.write_text("x")
    os.link(a, tmp_path / "b.txt")
    os.symlink(a, tmp_path / "c.txt")
    os.symlink(tmp_path / "nowhere", tmp_path / "dangling.txt")
    assert same_file(a, tmp_path / "b.txt") and same_file(a, tmp_path / "c.txt")
    assert same_file(tmp_path / "sub" / ".." / "a.txt", a)
    assert not same_file(a, tmp_path / "new.txt")
    assert same_file(tmp_path / "dangling.txt", tmp_path / "nowhere")   # writes go there
    check_outputs([tmp_path / "new.txt", None, ""], {a: "the input"}, "cmd")
    with pytest.raises(OutputIsInput, match=r"^cmd: output .*c\.txt is the input \(.*a\.txt\)"):
        check_outputs([tmp_path / "c.txt"], {a: "the input"}, "cmd")


# ---------------------------------------------------------------------------
# 2. inputs that are not UTF-8: one line naming the file and the byte offset
# ---------------------------------------------------------------------------
LATIN1 = "# café, Ångström\n".encode("latin-1")
NOT_UTF8 = [
    ("scene-comment", "run", "scene.toml", LATIN1 + SCENE.encode(), "scene file", 5),
    ("scene-value", "run", "scene.toml",
     SCENE.replace('kind = "actuation"', 'kind = "actuation"\n# \xe9').encode("latin-1"),
     "scene file", None),
    ("scene-utf16", "run", "scene.toml", SCENE.encode("utf-16"), "scene file", 0),
    ("scene-cp1252-quote", "run", "scene.toml", b"# \x93quoted\x94\n" + SCENE.encode(),
     "scene file", 2),
    ("sweep-file", "sweep", "sw.toml", LATIN1 + SWEEP.encode(), "sweep file", 5),
    ("sweep-base-scene", "sweep-base", "base.toml", LATIN1 + SCENE.encode(), "base scene", 5),
    ("fit-probe-csv", "fit", "probe.csv", b"s,theta\n0,0\n# \xe9\n0.5,0.1\n1,0.2\n", "data file",
     14),
    ("fit-csv-header", "fit", "probe.csv", b"s,th\xe9ta\n0,0\n", "data file", 4),
]


@pytest.mark.parametrize("case", NOT_UTF8, ids=[c[0] for c in NOT_UTF8])
def test_a_file_that_is_not_utf8_is_one_line_naming_the_byte(tmp_path, capsys, case):
    name, command, filename, raw, what, offset = case
    path = tmp_path / filename
    path.write_bytes(raw)
    if command == "run":
        argv = ["run", str(path), "-o", str(tmp_path / "o.h5")]
    elif command == "sweep":
        argv = ["sweep", str(path), "-o", str(tmp_path / "o.nc")]
    elif command == "sweep-base":
        (tmp_path / "sw.toml").write_text(SWEEP.replace('"actuation"', '"base.toml"'))
        argv = ["sweep", str(tmp_path / "sw.toml"), "-o", str(tmp_path / "o.nc")]
    else:
        argv = ["fit", "probe", str(path), "--force", "0,1", "--position", "0.5"]
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    line = _one_line(err, str(path), f"the {what} is not UTF-8", "offset")
    if offset is not None:
        assert f"at offset {offset} " in line, line
    assert path.read_bytes() == raw
    assert not any(p.suffix in (".h5", ".nc") for p in tmp_path.iterdir())


def test_a_utf8_scene_with_accents_still_runs(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text("# café, Ångström, µ\n" + SCENE, encoding="utf-8")
    assert main(["run", str(path), "-o", str(tmp_path / "o.h5"), "--quiet"]) == 0


# ---------------------------------------------------------------------------
# 3. signals while a command starts: exit 130 / 143 in one line, files resumable
# ---------------------------------------------------------------------------
# "ready" once the interpreter has started: a SIGINT before console_main installs its
# handler (Python's own start-up, not counterbend's) is ignored, not a KeyboardInterrupt
READY = textwrap.dedent("""
    import signal, sys
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from counterbend.nonlinear.cli import console_main
    print("ready", file=sys.stderr, flush=True)
    sys.exit(console_main())
""")


def _start(argv, cwd):
    """The command as `counterbend` runs it, with the terminal's default SIGINT (a process
    started from a script may inherit SIGINT ignored); returns once its entry point runs."""
    proc = subprocess.Popen([sys.executable, "-c", READY, *map(str, argv)], cwd=cwd,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert proc.stderr.readline().strip() == "ready"
    return proc


# (id, command, signal, when: seconds after the entry point, or an event)
# (the first sweep case, SIGTERM while its workers start, is the one that gave a traceback)
STARTUP_SIGNALS = [(f"{cmd}-{sig.name}-{when}", cmd, sig, when)
                   for cmd in ("sweep", "fit", "export", "run")
                   for sig in (signal.SIGTERM, signal.SIGINT)
                   for when in (("workers", "results", 0.0, 0.3, 1.0) if cmd == "sweep" else
                                (0.0, 0.3, 1.0))]


def _pids_of_workers(parent):
    out = subprocess.run(["pgrep", "-f", "counterbend.nonlinear.sweep.worker"],
                         capture_output=True, text=True).stdout.split()
    return [int(p) for p in out]


@pytest.mark.parametrize("case", STARTUP_SIGNALS, ids=[c[0] for c in STARTUP_SIGNALS])
def test_a_signal_while_a_command_starts_ends_it_cleanly(w, tmp_path, case):
    name, cmd, sig, when = case
    out = tmp_path / "r.nc"
    argv = {"sweep": ["sweep", w / "sw.toml", "-o", out, "--workers", "2", "--batch-size", "1"],
            "fit": ["fit", "probe", w / "probe.csv", "--force", "0,1", "--position", "0.5",
                    "--json", tmp_path / "f.json"],
            "export": ["export", w / "traj.h5", "--vtk", "-o", tmp_path / "vtk"],
            "run": ["run", w / "scene.toml", "-o", tmp_path / "r.h5", "--quiet"]}[cmd]
    proc = _start(argv, tmp_path)
    before = set(_pids_of_workers(proc.pid)) if when == "workers" else set()
    deadline = time.monotonic() + 120
    if when == "results":
        while not out.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
    elif when == "workers":                 # a worker process exists: it is starting
        while (proc.poll() is None and time.monotonic() < deadline
               and not set(_pids_of_workers(proc.pid)) - before):
            time.sleep(0.01)
    else:
        time.sleep(when)
    if proc.poll() is None:
        proc.send_signal(sig)
    err = proc.communicate(timeout=120)[1]
    if proc.returncode == 0:                # finished before the signal came: nothing to see
        return
    expected = {signal.SIGINT: 130, signal.SIGTERM: 143}[sig]
    code = 128 - proc.returncode if proc.returncode < 0 else proc.returncode
    assert code == expected, (proc.returncode, err)
    assert "Traceback" not in err and "Error" not in err, err
    assert len([x for x in err.strip().splitlines() if not x.startswith("sweep of")]) <= 1, err
    if cmd == "sweep" and out.exists():     # a valid results file, and no lock left
        from counterbend.nonlinear.sweep.store import read_results
        assert set(read_results(out).status.ravel()) <= {"complete", ""}
        assert not (tmp_path / "r.nc.lock").exists()
    if cmd == "sweep" and out.exists():
        # resumable: --resume completes it
        p = _cli("sweep", w / "sw.toml", "-o", out, "--resume", "--quiet", "--workers", "1")
        assert p.returncode == 0, p.stderr
        from counterbend.nonlinear.sweep.store import read_results
        assert set(read_results(out).status.ravel()) == {"complete"}
        assert not (tmp_path / "r.nc.lock").exists()


def test_case_runner_kill_is_safe_from_two_threads():
    """A stopping sweep and the thread waiting for a starting worker both kill it (the
    'NoneType' object has no attribute 'stdin' of a Ctrl-C while workers started)."""
    import threading

    from counterbend.nonlinear.sweep.worker import CaseRunner
    runner = CaseRunner()
    runner.proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                                   stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                   start_new_session=True)
    errors = []

    def kill():
        try:
            runner.kill()
        except Exception as exc:             # noqa: BLE001
            errors.append(exc)
    threads = [threading.Thread(target=kill) for _ in range(4)]
    for t in threads:
        t.start()
    runner.close()
    for t in threads:
        t.join()
    assert errors == [] and runner.proc is None
    CaseRunner.close_all(kill=True)         # a stopped sweep: no new worker is started
    assert runner.run({"index": 0}, 5)[0].startswith("failed: worker process was stopped")
    CaseRunner.accept()


# ---------------------------------------------------------------------------
# 4. sweeps that expand large start at once (a line within seconds) or are refused
# ---------------------------------------------------------------------------
LARGE = [
    ("lin-1e6", '"bundle.mu" = { lin = [0, 100, 1000000] }\n', None),
    ("log-1e6", '"bundle.mu" = { log = [1, 100, 1000000] }\n', None),
    ("N-lin-rounded", '"numerics.N" = { lin = [8, 64, 1000000] }\n', "repeated value"),
    ("product-1e6", '"bundle.mu" = { lin = [0, 100, 1000] }\n'
                    '"bundle.gamma" = { lin = [0, 1, 1000] }\n', None),
    ("product-over-cap", '"bundle.mu" = { lin = [0, 100, 5000] }\n'
                         '"bundle.gamma" = { lin = [0, 1, 5000] }\n', "25000000 cases"),
    ("axis-over-cap", '"bundle.mu" = { lin = [0, 100, 20000000] }\n', "20000000"),
    ("geom-form", '"bundle.mu" = { geom = [1, 100, 1000000] }\n', "geom"),
    ("list-1e5", '"bundle.mu" = [' + ", ".join(str(float(i)) for i in range(100000)) + "]\n",
     None),
    ("zip-1e6", None, None),
    ("sample-1e6", None, None),
    ("bad-values-in-the-upper-half", '"bundle.mu" = { lin = [0, 1e30, 1000000] }\n',
     "[bundle] mu: must be in"),
]


@pytest.mark.slow                           # in the default run: the two tests below
@pytest.mark.parametrize("name, axes, refusal", LARGE, ids=[c[0] for c in LARGE])
def test_a_large_sweep_starts_at_once_or_is_refused_naming_its_size(tmp_path, name, axes,
                                                                    refusal):
    text = 'base = "actuation"\n[numerics]\nN = 8\n'
    if name == "zip-1e6":
        text += ('[[zip]]\n"bundle.mu" = { lin = [0, 100, 1000000] }\n'
                 '"bundle.gamma" = { lin = [0, 1, 1000000] }\n')
    elif name == "sample-1e6":
        text += '[sample]\nn = 1000000\nseed = 1\n"bundle.mu" = [0, 100]\n'
    else:
        text += "[axes]\n" + axes
    path = tmp_path / "big.toml"
    path.write_text(text)
    out = tmp_path / "big.nc"
    t0 = time.monotonic()
    proc = subprocess.Popen(CLI + ["sweep", str(path), "-o", str(out), "--workers", "1"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    first = proc.stderr.readline()
    took = time.monotonic() - t0
    if refusal is not None:
        err = first + proc.communicate(timeout=120)[1]
        assert proc.returncode == 2, err
        _one_line(err, refusal)
        assert not out.exists()
        return
    # the start-up (imports, reading and checking the file) is seconds however large the
    # sweep (it was minutes: every value and case parsed, every payload made, first)
    assert first.startswith("sweep of actuation") and took < 60, (took, first)
    while not out.exists() and proc.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.05)
    assert out.exists(), "no results file"
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 143, err
    assert "--resume completes it" in err


def test_the_up_front_checks_of_a_large_sweep_are_bounded():
    """A million values: a bounded number of them (and of the cases) are parsed before
    anything runs, spread evenly with both ends; each case is checked again when it runs."""
    from counterbend.nonlinear.scenefile import parse_scene
    from counterbend.nonlinear.sweep import spec as sweep_spec
    calls = []

    def counting(data, reader, text=""):
        calls.append(1)
        return parse_scene(data, reader, text)
    text = 'base = "actuation"\n[numerics]\nN = 8\n[axes]\n"bundle.mu" = { lin = [0, 100, 1000000] }\n'
    orig = sweep_spec.parse_scene
    sweep_spec.parse_scene = counting
    try:
        t0 = time.process_time()
        spec = sweep_spec.load_sweep_text(text, "big.toml")
        cpu = time.process_time() - t0
    finally:
        sweep_spec.parse_scene = orig
    assert spec.n_cases == 10 ** 6
    assert len(calls) <= 1 + sweep_spec.CHECK_VALUES + sweep_spec.CHECK_CASES, len(calls)
    assert cpu < 30, cpu                      # was minutes
    # the last value is checked: the one bad value, at the very end, is refused up front
    last = sweep_spec.load_sweep_text(text, "big.toml").factors[0].values["bundle.mu"]
    top = 1e11 * (1 + 1e-7)                  # mu <= 1e11: only the last value is above
    with pytest.raises(ValueError, match=r"\[axes\] bundle.mu = 100000010000\.0: .*mu"):
        sweep_spec.load_sweep_text(text.replace("100, 1000000", f"{top!r}, 1000000"), "big.toml")
    assert last[-1] == 100.0


def test_a_sweep_of_a_million_cases_writes_its_results_file_at_once(tmp_path):
    """In-process, with a backend that runs nothing: the results file of a million missing
    cases is there within seconds (no payload made, no batch formed, no 180 MB of NaN
    written before the first case; it was minutes), and it resumes."""
    from counterbend.nonlinear.sweep import load_sweep_text
    from counterbend.nonlinear.sweep.run import run_sweep
    from counterbend.nonlinear.sweep.store import read_results

    class Nothing:
        name, workers = "no backend", 1

        def __init__(self):
            self.units = []

        def map(self, units, timeout):
            self.units = [u for _, u in zip(range(3), units)]    # lazily made: take three
            return iter(())

    text = 'base = "actuation"\n[numerics]\nN = 8\n[axes]\n"bundle.mu" = { lin = [0, 100, 1000000] }\n'
    spec = load_sweep_text(text, str(tmp_path / "big.toml"))
    out = tmp_path / "big.nc"
    backend = Nothing()
    t0 = time.process_time()
    store = run_sweep(spec, out, backend=backend)
    cpu = time.process_time() - t0
    assert cpu < 30, cpu
    assert [u[0]["index"] for u in backend.units] == [0, 1, 2] or len(backend.units[0]) > 1
    assert store.counts() == (0, 0, 10 ** 6)
    assert os.path.getsize(out) < 50e6
    res = read_results(out)
    assert res.status.shape == (10 ** 6,) and res.attrs["cases_missing"] == 10 ** 6


# ---------------------------------------------------------------------------
# 5. fits of data that carry nothing to fit: one line, no ZeroDivisionError
# ---------------------------------------------------------------------------
def _frames(value, times):
    s = np.linspace(0, 1, 11)
    return "t,s,theta\n" + "".join(f"{t},{x},{value}\n" for t in times for x in s)


CONSTANT = [
    ("relaxation-zero", "relaxation", _frames(0.0, np.linspace(0, 1, 6)), []),
    ("relaxation-tilted", "relaxation", _frames(0.3, np.linspace(0, 1, 6)), []),
    ("relaxation-two-times", "relaxation", _frames(0.0, [0.0, 1.0]), []),
    ("beat-zero", "beat", _frames(0.0, np.arange(20) / 20), ["--frequency", "1"]),
    ("relaxation-laplace", "relaxation", _frames(0.0, np.linspace(0, 1, 6)),
     ["--method", "laplace"]),
]


@pytest.mark.parametrize("name, kind, text, extra", CONSTANT, ids=[c[0] for c in CONSTANT])
def test_a_fit_of_data_that_do_not_move_is_one_line(tmp_path, capsys, name, kind, text, extra):
    path = tmp_path / "d.csv"
    path.write_text(text)
    rc = main(["fit", kind, str(path), *extra])
    err = capsys.readouterr().err
    assert rc == 2, err
    _one_line(err, "d.csv", "neither bends nor moves")


def test_an_exact_fit_has_no_noise_to_set_intervals_by():
    """Data the model reproduces exactly (RSS 0) through the API: a ValueError saying so,
    not a ZeroDivisionError."""
    from counterbend.nonlinear.fitting.estimator import Stage
    from counterbend.nonlinear.fitting.profile import prof_s2
    st = Stage("linear", 0, np.zeros(3), np.zeros((3, 3)), 0.0, 20, 1, "", 0.0)
    with pytest.raises(ValueError, match="reproduces the data exactly"):
        prof_s2(st)


# ---------------------------------------------------------------------------
# 6. a file read while it is written, or after its writer died: the true state
# ---------------------------------------------------------------------------
def _wait_frames(path, n, proc, timeout=120):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        try:
            with h5py.File(path, "r", swmr=True) as f:
                if f["observables/theta/time"].shape[0] >= n:
                    return
        except (OSError, KeyError):
            pass
        time.sleep(0.02)
    raise AssertionError("no frames")


def test_a_file_read_while_its_run_goes_on_says_so(tmp_path):
    """In-process: a run held after its first block (a tracker waits) is read from
    another thread: `running: being written by process <us>`, nothing about a kill."""
    import threading

    from counterbend.nonlinear.observers import Tracker
    go, held = threading.Event(), threading.Event()

    class Hold(Tracker):
        def frames(self, block):
            held.set()
            go.wait(60)
    path = tmp_path / "held.h5"
    th = threading.Thread(target=simulate, args=(BundleParameters(mu=100, gamma=0, Sp=4),
                                                 Actuation(periods=1)),
                          kwargs=dict(N=16, n_frames=9, output=path, block_size=4,
                                      trackers=[Hold()]))
    th.start()
    try:
        assert held.wait(60)
        time.sleep(0.2)
        with warnings.catch_warnings(record=True) as got:
            warnings.simplefilter("always")
            res = load(path)
        assert res.status == f"running: being written by process {os.getpid()}"
        assert res.file_info["writer_pid"] == os.getpid() and not res.file_info["killed_writer"]
        assert not [g for g in got if "killed" in str(g.message)]
    finally:
        go.set()
        th.join(60)
    assert load(path).status == "complete"


@pytest.mark.slow
def test_a_live_file_reads_as_being_written_by_its_process(tmp_path):
    scene = tmp_path / "long.toml"
    scene.write_text(LONG_SCENE.replace("N = 12", "N = 100").replace("40001", "8001")
                     .replace("periods = 400", "periods = 4000"))
    out = tmp_path / "live.h5"
    proc = subprocess.Popen(CLI + ["run", str(scene), "-o", str(out), "--quiet"],
                            stderr=subprocess.PIPE, text=True)
    try:
        _wait_frames(out, 1, proc)
        with warnings.catch_warnings(record=True) as got:
            warnings.simplefilter("always")
            res = load(out)
        assert res.status == f"running: being written by process {proc.pid}"
        assert [str(g.message) for g in got if "being written" in str(g.message)], got
        assert not any("killed" in str(g.message) for g in got)
        p = _cli("export", out, "--vtk", "-o", tmp_path / "vtk")
        assert p.returncode == 0, p.stderr
        assert f"being written by process {proc.pid}" in p.stderr and "killed" not in p.stderr
        p = _cli("repair", out)
        assert p.returncode == 2 and f"process {proc.pid}" in p.stderr
    finally:
        proc.kill()
        proc.wait()
    res = load(out)
    assert res.status.startswith("failed: interrupted") and res.t.size >= 1


@pytest.mark.parametrize("gap", [0.0, 0.01, 0.2])
def test_a_double_ctrl_c_leaves_no_running_status(tmp_path, gap):
    """The second Ctrl-C ends the process at once; the status attribute plain HDF5 readers
    see says the run was interrupted, never `running`."""
    scene = tmp_path / "long.toml"
    scene.write_text(LONG_SCENE.replace("N = 12", "N = 200"))
    out = tmp_path / "c.h5"
    proc = _start(["run", scene, "-o", out, "--quiet"], tmp_path)
    _wait_frames(out, 1, proc)
    proc.send_signal(signal.SIGINT)
    time.sleep(gap)
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, err
    _one_line(err, "interrupted")
    from counterbend.nonlinear._hdf5 import status_flags
    if status_flags(out):                     # the second press hit inside a write
        assert main(["repair", str(out)]) == 0
    with h5py.File(out, "r") as f:
        assert str(f["counterbend"].attrs["status"]).startswith("failed: interrupted")
    assert load(out).status.startswith("failed: interrupted")


# Ctrl-C pressed twice while the writer makes (or, on a restart, reopens) its file: the
# two signals are sent from inside the writer's start, where a real press may land
EARLY_CTRL_C = textwrap.dedent("""
    import os, signal, sys
    from counterbend.nonlinear import h5md
    from counterbend.nonlinear.cli import console_main
    layout = h5md.H5MDWriter._layout
    def pressed_twice(self, f):
        layout(self, f)
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)
    h5md.H5MDWriter._layout = pressed_twice
    sys.exit(console_main())
""")


@pytest.mark.parametrize("how", ["restart", "new"])
def test_a_double_ctrl_c_while_the_file_is_made_leaves_no_running_status(tmp_path, how):
    out = tmp_path / "e.h5"
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE)
    if how == "restart":
        assert main(["run", str(scene), "-o", str(out), "--quiet"]) == 0
        with h5py.File(out, "r+") as f:
            f["counterbend"].attrs["status"] = "failed: interrupted"
        argv = ["run", "--restart", str(out), "--quiet"]
    else:
        argv = ["run", str(scene), "-o", str(out), "--quiet"]
    p = subprocess.run([sys.executable, "-c", EARLY_CTRL_C, *argv], capture_output=True,
                       text=True, timeout=120, cwd=tmp_path)
    assert p.returncode == 130, p.stderr
    _one_line(p.stderr, "interrupted")
    from counterbend.nonlinear._hdf5 import status_flags
    assert status_flags(out) == 0                  # plain readers open it as it is
    with h5py.File(out, "r") as f:
        assert str(f["counterbend"].attrs["status"]).startswith("failed: interrupted")
    assert not os.path.exists(str(out) + ".part") and not os.path.exists(str(out) + ".lock")
    assert load(out).status.startswith("failed: interrupted")


def test_a_file_marked_running_with_no_lock_reads_as_interrupted(tmp_path):
    """A writer that ended without finishing the file and without its lock file (a status
    write that failed, an os._exit): `running` is not true any more."""
    path = tmp_path / "r.h5"
    simulate(BundleParameters(mu=100, gamma=0, Sp=4), Actuation(periods=1), N=12, n_frames=9,
             output=path)
    with h5py.File(path, "r+") as f:
        f["counterbend"].attrs["status"] = "running"
    assert not os.path.exists(str(path) + ".lock")
    assert load(path).status.startswith("failed: interrupted")


# ---------------------------------------------------------------------------
# 7. a swimmer with no drive: efficiency undefined, said so, no numpy warning
# ---------------------------------------------------------------------------
def test_a_swimmer_with_zero_drive_stores_nan_efficiency_saying_why(tmp_path):
    from counterbend.linear import swimming
    path = tmp_path / "s0.h5"
    with warnings.catch_warnings():
        warnings.simplefilter("error")        # numpy's "invalid value ..." would raise
        # ChainBDF: the undriven swimmer is a program of its own (no active term), whose
        # compiled loop the default run need not build for a check of the results
        res = simulate(BundleParameters(mu=100, gamma=0, Sp=4), Swimmer(amplitude=0.0, periods=1),
                       N=24, n_frames=9, output=path, method="ChainBDF")
        assert math.isnan(swimming(Sp=4.0, mu=100.0, gamma=0.0, amplitude=0.0,
                                   wavenumber=6.0).efficiency)
    assert math.isnan(res.scene_output["efficiency"])
    with h5py.File(path, "r") as f:
        for k in ("efficiency", "linear_efficiency"):
            assert np.isnan(f[f"counterbend/results/{k}"][()])
            assert "zero drive" in str(f[f"counterbend/results/{k}"].attrs["undefined"])
        assert "undefined" not in f["counterbend/results/swimming_speed"].attrs
    p = _cli("linear", "swimmer", "--amplitude", "0")
    assert p.returncode == 0 and "warning" not in p.stderr.lower(), p.stderr


# ---------------------------------------------------------------------------
# 8. the trajectory writer: the file is open only to store bytes compressed beforehand
# ---------------------------------------------------------------------------
def test_appends_compress_before_opening_and_come_at_most_once_per_interval(tmp_path,
                                                                            monkeypatch):
    from counterbend.nonlinear import _hdf5, h5md
    events = []
    real_open, real_compress = h5md.open_swmr_writer, h5md.compress_chunk

    class Watched:
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self.f.__enter__()

        def __exit__(self, *exc):
            events.append("close")
            return self.f.__exit__(*exc)

        def __getattr__(self, name):
            return getattr(self.f, name)

        def __getitem__(self, key):
            return self.f[key]

        def __contains__(self, key):
            return key in self.f

    def opening(path):
        events.append("open")
        return Watched(real_open(path))

    def compressing(*a):
        events.append("compress")
        return real_compress(*a)
    monkeypatch.setattr(h5md, "open_swmr_writer", opening)
    monkeypatch.setattr(h5md, "compress_chunk", compressing)
    path = tmp_path / "a.h5"
    t0 = time.monotonic()
    ref = simulate(BundleParameters(mu=100, gamma=0, Sp=4), Actuation(periods=2), N=16,
                   n_frames=301, output=path, block_size=5)
    wall = time.monotonic() - t0
    inside = False
    for e in events:                         # nothing is compressed while the file is open
        inside = {"open": True, "close": False}.get(e, inside)
        assert not (inside and e == "compress"), events
    appends = events.count("open")
    assert 1 <= appends <= 2 + wall / h5md.APPEND_INTERVAL, (appends, wall)
    assert _hdf5.status_flags(path) == 0
    back = load(path)
    assert np.array_equal(back.theta, ref.theta) and np.array_equal(back.positions, ref.positions)


@pytest.mark.parametrize("block", [1, 5, 64, 100])
def test_direct_chunks_read_back_by_other_readers(tmp_path, monkeypatch, block):
    """Chunks built by compress_chunk (partial chunks rebuilt whole by the next append) are
    what HDF5's own filters would store: h5py, PyTables (its own HDF5) and h5dump read
    the frames the run returned, also across a restart."""
    from counterbend.nonlinear import h5md
    from counterbend.nonlinear.restarting import restart
    monkeypatch.setattr(h5md, "APPEND_INTERVAL", 0.0)      # one append per block
    path = tmp_path / "d.h5"
    ref = simulate(BundleParameters(mu=100, gamma=0, Sp=4), Actuation(periods=1), N=12,
                   n_frames=151, output=path, block_size=block,
                   observables=("positions", "sliding", "energies", "fluid"))
    with h5py.File(path, "r") as f:
        theta = f["observables/theta/value"]
        assert theta.chunks[0] == h5md.CHUNK_FRAMES and theta.compression == "gzip"
        assert np.array_equal(theta[()], ref.theta)
        assert np.array_equal(f["observables/sliding/value"][()], ref.sliding)
    tables = pytest.importorskip("tables")
    with tables.open_file(str(path)) as f:
        assert np.array_equal(f.get_node("/particles/bundle/position/value")[:], ref.positions)
    import shutil
    if shutil.which("h5dump"):
        p = subprocess.run(["h5dump", "-d", "/observables/theta/value", "-m", "%.17g", str(path)],
                           capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
        body = re.sub(r"\(\s*\d+(\s*,\s*\d+)*\s*\):", " ", p.stdout.split("DATA {")[1].split("}")[0])
        nums = [float(x) for x in body.replace(",", " ").split()]
        assert np.array_equal(np.asarray(nums), ref.theta.ravel())
    # a restart from a frame inside a chunk: the partial chunk is rebuilt from the file
    with h5py.File(path, "r+") as f:
        f["counterbend"].attrs["status"] = "failed: interrupted"
        g = f["particles/bundle/position"]
        for name in ("time", "step"):
            g[name].resize((77,))
    restart(path)
    back = load(path)
    assert back.status == "complete" and back.t.size == 151
    assert np.allclose(back.theta, ref.theta, atol=1e-6)
    assert np.array_equal(back.theta[:70], ref.theta[:70])


# ---------------------------------------------------------------------------
# 9. the library range pyproject allows (numpy >= 1.24): no dependence on memory layout
# ---------------------------------------------------------------------------
def test_the_period_mean_force_does_not_depend_on_the_rates_memory_layout(monkeypatch):
    """numpy < 2 returns the spectral rates Fortran-ordered.  The analysis handed M - 1 of
    the M rates to a kernel that reads M rows: with numpy 2's C-ordered rates the extra
    row was the right one by accident, with numpy 1.26 a contiguous copy was made and the
    row read past its end (Upsilon_x -0.49, -0.52 or -18818 instead of -0.5331 from one
    run to the next).  Found running the suite under numba 0.59.1 / numpy 1.26.4."""
    from counterbend.nonlinear import analysis
    P = BundleParameters(mu=100, gamma=0, Sp=4)
    ref = simulate(P, Actuation(periods=2, start="rest"), N=16, n_frames=3).upsilon_x
    real = analysis.spectral_rates
    monkeypatch.setattr(analysis, "spectral_rates", lambda t, y: np.asfortranarray(real(t, y)))
    for _ in range(3):
        got = simulate(P, Actuation(periods=2, start="rest"), N=16, n_frames=3).upsilon_x
        assert got == pytest.approx(ref, rel=1e-12, abs=0)


# ---------------------------------------------------------------------------
# one case per error class in the default run (tests/conftest.py)
# ---------------------------------------------------------------------------
CORPUS = {
    # each command once, and each kind of link once
    "test_an_output_that_is_an_input_is_refused":
        lambda id_, p: [("case", p["case"][0].split("-")[0]), ("link", p["link"])],
    "test_a_sidecar_that_is_an_input_is_refused": lambda id_, p: "sidecar",
    "test_a_file_that_is_not_utf8_is_one_line_naming_the_byte":
        lambda id_, p: p["case"][1],
    # each command once, each signal once, each start-up moment of the sweep once
    "test_a_signal_while_a_command_starts_ends_it_cleanly": lambda id_, p: p["case"][1],
    "test_a_fit_of_data_that_do_not_move_is_one_line": lambda id_, p: "constant",
    "test_a_double_ctrl_c_leaves_no_running_status": lambda id_, p: "double",
    "test_a_double_ctrl_c_while_the_file_is_made_leaves_no_running_status":
        lambda id_, p: "early",
    "test_direct_chunks_read_back_by_other_readers": lambda id_, p: "direct",
}


def test_ctrl_c_inside_the_trajectory_writer_import_ends_in_one_line():
    """A SIGINT can land while counterbend.nonlinear.h5md is still being imported: the
    module is in sys.modules without its functions yet (seen on a loaded CI machine as an
    AttributeError traceback and exit 1). The interrupt still ends with 130 and one line."""
    code = ("import sys, types\n"
            "from counterbend.nonlinear.cli import _exit_interrupted\n"
            "sys.modules['counterbend.nonlinear.h5md'] = types.ModuleType('counterbend.nonlinear.h5md')\n"
            "_exit_interrupted(2, None)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 130, p.stderr
    assert p.stderr.strip() == "counterbend: interrupted", p.stderr


def test_ctrl_c_after_the_command_finished_leaves_its_exit_status():
    """A second Ctrl-C that lands after the command returned (during the interpreter's
    shutdown, seen in the slow step as a death by SIGINT, exit -2, instead of 130) is
    ignored: the command's own status stands."""
    code = ("import os, signal, sys\n"
            "from counterbend.nonlinear.cli import console_main\n"
            "sys.argv = ['counterbend', 'scenes']\n"
            "status = console_main()\n"
            "os.kill(os.getpid(), signal.SIGINT)\n"
            "sys.stderr.write('alive\\n')\n"
            "sys.exit(status)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stderr.strip().endswith("alive"), (p.returncode, p.stderr)
