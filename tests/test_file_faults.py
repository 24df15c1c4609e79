"""Faults around trajectory files: concurrent writers, full disk, truncated, foreign and
damaged files, SIGKILL inside an append or before the first frame.

Every failure must be one line on stderr naming the file, exit status 2 (bad input) or
3 (I/O), within seconds; what was written before a fault stays readable.
"""
import os
import shutil
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest

from counterbend.nonlinear import Actuation, BundleParameters, Relaxation, simulate
from counterbend.nonlinear.cli import main
from counterbend.nonlinear.h5md import load

CLI = [sys.executable, "-m", "counterbend.nonlinear.cli"]
LONG_SCENE = ('[bundle]\nmu = 100.0\ngamma = 0.0\nSp = 4.0\n[scene]\nkind = "actuation"\n'
              'periods = 400\n[numerics]\nN = 30\n[output]\nframes = 4001\n')
OTHER_SCENE = ('[bundle]\nmu = 10.0\ngamma = 1.0\nSp = 2.0\n[scene]\nkind = "actuation"\n'
               'periods = 1\n[numerics]\nN = 12\n[output]\nframes = 11\n')


def _cli(*args, timeout=120, cwd=None):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


def _one_line(p, *needles):
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert "Traceback" not in p.stderr
    for n in needles:
        assert str(n) in lines[0], lines[0]
    return lines[0]


def _frames(path):
    try:
        with h5py.File(path, "r", swmr=True) as f:
            return f["observables/theta/time"].shape[0]
    except (OSError, KeyError):
        return 0


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("faults") / "small.h5"
    simulate(BundleParameters(mu=100, gamma=0, Sp=4), Actuation(periods=1), N=16, n_frames=40,
             output=path, rtol=1e-5)
    return path


# -- one writer per file --------------------------------------------------------------
def test_second_writer_is_refused_and_the_lock_dies_with_its_process(tmp_path, capsys):
    """A run in another process holds the file; the second writer (this process: the
    lock is the other process's) is refused in one line, with or without --force."""
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(LONG_SCENE.replace("periods = 400", "periods = 9000"))   # outlives the test
    b.write_text(OTHER_SCENE)
    out = tmp_path / "same.h5"
    proc = subprocess.Popen(CLI + ["run", str(a), "-o", str(out), "--quiet"],
                            stderr=subprocess.PIPE, text=True)

    def second(*args):
        code = main([str(x) for x in args])
        return code, capsys.readouterr().err
    try:
        deadline = time.time() + 120
        while _frames(out) < 8:
            assert proc.poll() is None and time.time() < deadline
            time.sleep(0.02)
        for extra in ([], ["--force"]):
            code, err = second("run", b, "-o", out, "--quiet", *extra)
            assert code == 2
            lines = err.strip().splitlines()
            assert len(lines) == 1 and str(out) in lines[0] and "Traceback" not in err, err
        code, err = second("run", b, "-o", out, "--quiet", "--force")
        assert "being written by another counterbend run" in err
        assert f"process {proc.pid}" in err
        code, err = second("run", "--restart", out, "--quiet")
        assert code == 2 and "being written" in err
        assert proc.poll() is None                       # the first run goes on undisturbed
    finally:
        proc.kill()
        proc.wait()
    # killed: its lock is gone, and the file reads as interrupted, not as running
    assert load(out).status.startswith("failed: interrupted")
    code, err = second("run", b, "-o", out, "--quiet", "--force")
    assert code == 0, err
    res = load(out)
    assert res.status == "complete" and res.params.mu == 10.0 and res.N == 12
    assert res.t.size == 11 and not (tmp_path / "same.h5.lock").exists()


def test_writer_lock_in_process(tmp_path):
    from counterbend.nonlinear._hdf5 import WriterBusy, WriterLock, writer_alive
    path = tmp_path / "x.h5"
    assert writer_alive(path) is None
    lock = WriterLock(path).acquire()
    assert writer_alive(path) is True
    with pytest.raises(WriterBusy, match=f"process {os.getpid()}"):
        WriterLock(path).acquire()
    with pytest.raises(WriterBusy):
        simulate(BundleParameters(mu=1, gamma=0), Relaxation(duration=1e-3), N=4,
                 output=path, overwrite=True)
    lock.release()
    assert writer_alive(path) is None
    simulate(BundleParameters(mu=1, gamma=0), Relaxation(duration=1e-3), N=4, output=path)
    assert load(path).status == "complete"


# -- full disk -------------------------------------------------------------------------
def _small_tmpfs(tmp_path, size):
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("needs root to mount a small tmpfs")
    mnt = tmp_path / "small"
    mnt.mkdir()
    p = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if p.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {p.stderr.strip()}")
    return mnt


@pytest.mark.slow     # ENOSPC: test_disk_too_full_to_create_the_file is the default run's case
def test_full_disk_exits_3_keeps_frames_and_restarts_once_there_is_room(tmp_path):
    mnt = _small_tmpfs(tmp_path, "600k")
    try:
        scene = tmp_path / "s.toml"
        scene.write_text(LONG_SCENE.replace("periods = 400", "periods = 30")
                         .replace("frames = 4001", "frames = 3001"))
        out = mnt / "run.h5"
        p = _cli("run", scene, "-o", out, "--quiet", timeout=300)
        assert p.returncode == 3, p.stderr
        line = _one_line(p, out, "No space left on device", "--restart")
        assert "solver" not in line
        res = load(out)
        assert res.status.startswith("failed") and "No space left" in res.status
        assert res.t.size > 0 and np.all(np.isfinite(res.theta))
        with h5py.File(out, "r") as f:                   # a plain reader opens it
            assert f["observables/theta/value"].shape[0] >= res.t.size
        subprocess.run(["mount", "-o", "remount,size=64m", str(mnt)], check=True)
        p = _cli("run", "--restart", out, "--quiet", timeout=300)
        assert p.returncode == 0, p.stderr
        whole = load(out)
        assert whole.status == "complete" and whole.t.size == 3001
        assert np.all(np.diff(whole.t) > 0)
    finally:
        subprocess.run(["umount", "-l", str(mnt)])


def test_disk_too_full_to_create_the_file(tmp_path):
    mnt = _small_tmpfs(tmp_path, "64k")
    try:
        p = _cli("run", "-o", mnt / "run.h5", "--quiet")
        assert p.returncode == 3
        _one_line(p, mnt / "run.h5", "No space left on device")
        assert not (mnt / "run.h5").exists() and not list(mnt.glob("*.part"))
    finally:
        subprocess.run(["umount", "-l", str(mnt)])


# -- truncated, foreign, garbage -------------------------------------------------------
def _bad_files(tmp, small):
    data = small.read_bytes()
    files = {"missing": tmp / "missing.h5", "directory": tmp / "adir.h5",
             "empty": tmp / "empty.h5", "garbage": tmp / "garbage.h5",
             "text": tmp / "text.h5", "foreign": tmp / "foreign.h5",
             "trunc_half": tmp / "half.h5", "trunc_header": tmp / "head.h5"}
    files["directory"].mkdir()
    files["empty"].write_bytes(b"")
    files["garbage"].write_bytes(np.random.default_rng(1).bytes(5000))
    files["text"].write_text("t,s,theta\n0,0,0\n")
    with h5py.File(files["foreign"], "w") as f:
        f["data"] = np.arange(10.0)
    files["trunc_half"].write_bytes(data[: len(data) // 2])
    files["trunc_header"].write_bytes(data[:40])
    return files


COMMANDS = {"load": None, "plot": ["plot"], "animate": ["animate"],
            "export": ["export", "--vtk"], "restart": ["run", "--restart"],
            "repair": ["repair"]}


def test_every_command_refuses_bad_files_in_one_line(tmp_path, small, capsys):
    from counterbend.nonlinear.h5md import NotATrajectory
    files = _bad_files(tmp_path, small)
    for kind, path in files.items():
        with pytest.raises(NotATrajectory, match=str(path.name)):
            load(path)
        for name, cmd in COMMANDS.items():
            if cmd is None:
                continue
            argv = cmd[:1] + ([cmd[1]] if cmd[0] == "run" else []) + [str(path)] + \
                (cmd[1:] if cmd[0] != "run" else [])
            code = main(argv)
            err = capsys.readouterr().err.strip().splitlines()
            assert code == 2, (kind, name, err)
            assert len(err) == 1 and path.name in err[0], (kind, name, err)


def test_truncated_files_fail_within_seconds_in_a_fresh_process(tmp_path, small):
    """HDF5's SWMR reader spins uninterruptibly on truncated files: never hand it one."""
    data = small.read_bytes()
    for frac, commands in ((0.5, ("plot", "restart")), (0.9, ("export",))):
        cut = tmp_path / f"cut{int(frac * 100)}.h5"
        cut.write_bytes(data[: int(len(data) * frac)])
        for cmd in ({"plot": ["plot", cut, "-o", tmp_path / "p"],
                     "restart": ["run", "--restart", cut],
                     "export": ["export", cut, "--vtk", "-o", tmp_path / "v"]}[c]
                    for c in commands):
            t0 = time.monotonic()
            p = _cli(*cmd, timeout=60)
            assert time.monotonic() - t0 < 30
            assert p.returncode == 2
            _one_line(p, cut.name, "truncated")


# -- SIGKILL ---------------------------------------------------------------------------
def _kill_while_open(path, swmr):
    """What a SIGKILL inside an append (swmr) or inside the final status write leaves: the
    file marked open for (SWMR) writing."""
    code = textwrap.dedent(f"""
        import os, h5py
        from counterbend.nonlinear._hdf5 import open_swmr_writer
        f = open_swmr_writer({str(path)!r}) if {swmr} else h5py.File({str(path)!r}, "r+")
        os._exit(0)
    """)
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("swmr", [True, False])
def test_killed_while_writing_is_read_repaired_and_restarted(tmp_path, small, capsys, swmr):
    path = tmp_path / "k.h5"
    shutil.copy(small, path)
    before = load(path)
    _kill_while_open(path, swmr)
    with pytest.raises(OSError, match="already open for write"):
        h5py.File(path, "r")
    with pytest.warns(UserWarning, match="counterbend repair"):
        res = load(path)
    np.testing.assert_array_equal(res.theta, before.theta)
    assert main(["plot", str(path), "-o", str(tmp_path / "sheets")]) == 0
    err = capsys.readouterr().err
    assert "counterbend repair" in err and len(err.strip().splitlines()) == 1
    assert main(["repair", str(path)]) == 0
    assert "repaired" in capsys.readouterr().out
    with h5py.File(path, "r") as f:                       # plain readers open it again
        np.testing.assert_array_equal(f["observables/theta/value"][()], before.theta)
        assert f["observables/theta/time"] == f["particles/bundle/position/time"]
    assert main(["repair", str(path)]) == 0
    assert "nothing to repair" in capsys.readouterr().out


@pytest.mark.slow     # a killed run: test_killed_while_writing_is_read_repaired_and_restarted stays
def test_killed_before_its_first_frame_restarts_from_zero(tmp_path):
    path = tmp_path / "zero.h5"
    code = textwrap.dedent(f"""
        import os
        import numpy as np
        from counterbend.nonlinear import Actuation, BundleParameters
        from counterbend.nonlinear.h5md import H5MDWriter
        from counterbend.nonlinear.observers import RunInfo
        from counterbend.nonlinear.xdmf import XDMFWriter
        p, sc = BundleParameters(mu=100, gamma=0, Sp=4), Actuation(periods=1)
        run = RunInfo(params=p, scene=sc, N=10, method="ChainBDF", rtol=1e-5, atol=1e-8,
                      t_span=sc.t_span, frame_times=np.linspace(0, 2 * np.pi, 21),
                      observables=("positions", "sliding", "energies", "fluid"), t_start=0.0)
        for w in (H5MDWriter({str(path)!r}), XDMFWriter({str(path)!r})):
            w.start(run)
        os._exit(0)        # as SIGKILL: no frame, no finish
    """)
    subprocess.run([sys.executable, "-c", code], check=True)
    res = load(path)
    assert res.t.size == 0 and res.status.startswith("failed: interrupted")
    p = _cli("run", "--restart", path, "--quiet")
    assert p.returncode == 0, p.stderr
    whole = load(path)
    assert whole.status == "complete" and whole.t.size == 21 and whole.t[0] == 0.0
    assert np.isfinite(whole.scene_output["upsilon_x"])
    pytest.importorskip("vtkmodules.vtkIOXdmf2")
    from test_file_interop import _vtk_xdmf_frames
    times, frames = _vtk_xdmf_frames(path.with_suffix(".xdmf"))
    assert times.size == 21
    np.testing.assert_array_equal(frames[-1][2][:, :2], whole.positions[-1])


# -- command-line basics ---------------------------------------------------------------
def test_version_and_output_names(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.startswith("counterbend ")
    scene = tmp_path / "x.toml"
    scene.write_text(OTHER_SCENE)
    before = scene.read_text()
    for argv, needle in ((["run", str(scene), "-o", ""], "empty"),
                         (["run", str(scene), "-o", "  "], "empty"),
                         (["run", str(scene), "-o", str(scene), "--force"], "is the scene file"),
                         (["run", "--restart", ""], "empty"),
                         (["run", str(scene), "-o", str(tmp_path)], "directory"),
                         (["run", str(scene), "-o", str(tmp_path / "r.xdmf")], ".xdmf")):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], (argv, err)
    assert scene.read_text() == before


def test_ctrl_c_during_start_up_is_one_line(monkeypatch, capsys):
    import counterbend.nonlinear.cli as cli

    def interrupted(*args):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert cli.main(["run"]) == 130
    assert capsys.readouterr().err.strip() == "counterbend: interrupted"


def test_any_write_error_stops_the_run_naming_the_file(tmp_path, monkeypatch):
    """A write error mid-run (here EIO, injected): OutputFailed naming the file, the frames
    appended before it readable, the status marked, and a restart completes the file."""
    import errno

    import counterbend.nonlinear.h5md as h5md
    from counterbend.nonlinear.restarting import restart
    from counterbend.nonlinear.simulation import OutputFailed

    real, calls = h5md.reserve_space, []

    def flaky(path, nbytes):
        calls.append(path)
        if len(calls) == 3:                 # the second append
            raise OSError(errno.EIO, "Input/output error")
        return real(path, nbytes)
    monkeypatch.setattr(h5md, "reserve_space", flaky)
    monkeypatch.setattr(h5md, "APPEND_INTERVAL", 0.0)      # one append per block
    path = tmp_path / "eio.h5"
    with pytest.raises(OutputFailed, match=r"eio\.h5.*Input/output error"):
        simulate(BundleParameters(mu=100, gamma=0, Sp=4), Actuation(periods=1), N=10,
                 n_frames=30, output=path, block_size=8)
    res = load(path)
    assert 0 < res.t.size < 30 and res.status.startswith("failed: cannot write")
    assert np.all(np.isfinite(res.theta))
    monkeypatch.setattr(h5md, "reserve_space", real)
    restart(path)
    assert load(path).status == "complete" and load(path).t.size == 30


@pytest.mark.parametrize("delay", [1.5, 0.0, 0.05, 0.3])
def test_ctrl_c_at_any_moment_exits_130_with_one_line(tmp_path, delay):
    """From the moment the command runs (its first line: the scene is parsed, the numba
    kernels and the file are still to come) to the end of the run."""
    import signal
    scene = tmp_path / "s.toml"
    # long enough to outlive the latest Ctrl-C on a fast, idle machine (400 beats at N = 30
    # took less than 1.5 s there once the recording was fast)
    scene.write_text(LONG_SCENE.replace("periods = 400", "periods = 9000"))
    out = tmp_path / "c.h5"
    proc = subprocess.Popen(CLI + ["run", str(scene), "-o", str(out)],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    first = proc.stderr.readline()
    assert first.startswith("running actuation scene"), first
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in err, err
    if out.exists():
        res = load(out)
        assert not res.status.startswith("running") and np.all(np.isfinite(res.theta))


# one moment of Ctrl-C in the default run (tests/conftest.py), every moment in the slow step
CORPUS = {"test_ctrl_c_at_any_moment_exits_130_with_one_line": lambda id_, params: "ctrl-c",
          # the writer killed with the file open in SWMR mode (as in an append) by default
          "test_killed_while_writing_is_read_repaired_and_restarted":
              lambda id_, params: "killed-open"}
