"""Streamed H5MD trajectory files: layout, load, kill -9, restart, failure, no overwrite."""
import os
import signal
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from counterbend.nonlinear import Actuation, BundleParameters, Relaxation, simulate
from counterbend.nonlinear.h5md import H5MDWriter, NotATrajectory, load
from counterbend.nonlinear.restarting import restart
from counterbend.nonlinear.xdmf import XDMFWriter
from counterbend.nonlinear.simulation import SimulationFailed

P = BundleParameters(mu=100.0, gamma=0.0, Sp=4.0)


def test_complete_run_round_trips(tmp_path):
    path = tmp_path / "run.h5"
    res = simulate(P, Actuation(periods=1.5), N=24, n_frames=97, output=path, block_size=16)
    back = load(path)
    assert back.status == "complete" and res.status == "complete"
    for name in ("t", "theta", "positions", "sliding", "basal_sliding", "energy_bending",
                 "energy_sliding", "energy_basal", "fluid_force", "fluid_torque"):
        assert np.array_equal(getattr(back, name), getattr(res, name)), name
    assert back.upsilon_x == res.upsilon_x
    assert np.array_equal(back.harmonic_amplitude, res.harmonic_amplitude)
    assert back.scene == res.scene and back.params == res.params and back.N == 24
    assert back.stats.nfev == res.stats.nfev and back.stats.method == res.stats.method
    with h5py.File(path, "r") as f:
        assert list(f["h5md"].attrs["version"]) == [1, 1]
        assert f["particles/bundle/position/value"].shape == (97, 25, 2)
        assert f["observables/theta/value"].chunks[0] == 64
        assert f["observables/theta/value"].compression == "gzip"
        assert f["observables/theta/time"] == f["particles/bundle/position/time"]  # hard link
        assert f["parameters"].attrs["mu"] == 100.0
        assert "Sp" in f["parameters"].attrs["needs"]
        assert f["counterbend"].attrs["time_unit"] == "1/omega"
        assert f["counterbend"].attrs["ended"] >= f["counterbend"].attrs["started"]
    xdmf = ET.parse(tmp_path / "run.xdmf").getroot()
    grids = xdmf.findall(".//Grid[@GridType='Uniform']")
    assert len(grids) == 97
    assert grids[-1].find("Time").get("Value") == f"{res.t[-1]:.17g}"


def test_observables_not_asked_for_are_not_written(tmp_path):
    path = tmp_path / "thin.h5"
    res = simulate(P, Relaxation(initial=("arc", 1.0), duration=0.01), N=12, n_frames=5,
                   observables=("energies",), output=path)
    assert res.positions is None and res.sliding is None and res.energy_bending is not None
    with h5py.File(path, "r") as f:
        assert "observables/sliding" not in f and "particles/bundle/position/value" not in f
        assert f["observables/theta/value"].shape == (5, 12)
    back = load(path)
    assert back.positions is None and np.array_equal(back.energy, res.energy)
    assert back.params.Sp == P.Sp and back.scene.kind == "relaxation"


def test_existing_output_is_never_overwritten(tmp_path):
    path = tmp_path / "keep.h5"
    path.write_bytes(b"precious")
    with pytest.raises(ValueError, match="exists"):
        simulate(P, Relaxation(duration=0.01), N=8, n_frames=3, output=path)
    assert path.read_bytes() == b"precious"


def test_failed_run_keeps_its_frames_and_says_why(tmp_path, monkeypatch):
    from counterbend.nonlinear import model as model_mod
    path = tmp_path / "fail.h5"
    orig = model_mod.BundleModel.rhs

    def exploding(self, t, theta):
        if t > 0.005:
            raise FloatingPointError("synthetic blow-up")
        return orig(self, t, theta)

    monkeypatch.setattr(model_mod.BundleModel, "rhs", exploding)
    with pytest.raises(SimulationFailed, match="synthetic blow-up") as info:
        simulate(P, Relaxation(initial=("arc", 1.0), duration=0.01), N=10, n_frames=41,
                 output=path, block_size=4, method="LSODA")
    back = load(path)
    assert back.status.startswith("failed: ") and "synthetic blow-up" in back.status
    assert 4 <= back.t.size < 41 and np.all(back.t <= 0.0051)
    assert info.value.result.t.size == back.t.size


def test_not_a_trajectory(tmp_path):
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    with pytest.raises(NotATrajectory, match="not a counterbend trajectory"):
        load(other)
    junk = tmp_path / "junk.h5"
    junk.write_text("hello")
    with pytest.raises(NotATrajectory, match="junk.h5: not an HDF5 file"):
        load(junk)
    with pytest.raises(NotATrajectory, match="no such file"):
        load(tmp_path / "missing.h5")


from counterbend.validation.kill_stress import RUN as LONG_RUN  # noqa: E402  (shared with the stress script)
from counterbend.validation.kill_stress import frames_in as _frames_in  # noqa: E402


def _start_and_kill(path, min_frames):
    proc = subprocess.Popen([sys.executable, "-c", LONG_RUN, str(path)])
    deadline = time.time() + 120
    while _frames_in(path) < min_frames:
        assert proc.poll() is None, "the run ended before it could be killed"
        assert time.time() < deadline
        time.sleep(0.02)
    time.sleep(np.random.default_rng().uniform(0, 0.05))   # kill at an arbitrary moment
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()


def test_killed_run_leaves_readable_file_and_restart_completes_it(tmp_path):
    path = tmp_path / "killed.h5"
    # killed soon after its first append (one block of 8 frames; the next comes a second
    # later, and the whole run may take little more than that)
    _start_and_kill(path, 8)
    back = load(path)
    assert back.status.startswith("failed: interrupted")   # marked running, writer dead
    n = back.t.size
    assert n >= 8 and n < 4001
    assert np.all(np.diff(back.t) > 0) and np.all(np.isfinite(back.theta))
    assert back.theta.shape == (n, 30) and back.positions.shape == (n, 31, 2)
    # restart continues from the last frame to the end, appending
    res = restart(path)
    assert res.status == "complete"
    full = load(path)
    assert full.status == "complete" and full.t.size == 4001
    assert np.allclose(full.t, np.linspace(0, 80 * np.pi, 4001))
    assert np.array_equal(full.theta[:n], back.theta)
    assert full.upsilon_x is not None and np.isfinite(full.upsilon_x)
    with h5py.File(path, "r") as f:
        assert f["counterbend"].attrs["restarts"] == 1
    # the continued trajectory is the uninterrupted one, to the integrator's tolerance
    ref = simulate(P, Actuation(periods=40), N=30, n_frames=4001, observables=())
    assert np.max(np.abs(full.theta[-1] - ref.theta[-1])) < 1e-4
    with pytest.raises(ValueError, match="already complete"):
        restart(path)


def test_repair_keeps_everything_and_the_shared_time_axis(tmp_path):
    from counterbend.nonlinear.h5md import repair
    path = tmp_path / "r.h5"
    res = simulate(P, Relaxation(initial=("arc", 1.0), duration=0.01), N=10, n_frames=9, output=path)
    repair(path)
    back = load(path)
    assert back.status == "complete" and np.array_equal(back.theta, res.theta)
    with h5py.File(path, "r") as f:
        assert f["observables/theta/time"] == f["particles/bundle/position/time"]
        assert f["observables/sliding/step"] == f["particles/bundle/position/step"]


def test_progress_bar_on_a_terminal_and_quiet_otherwise():
    import io

    from counterbend.nonlinear import ProgressBar, load as load_api

    class Tty(io.StringIO):
        def isatty(self):
            return True

    tty, pipe = Tty(), io.StringIO()
    simulate(P, Relaxation(duration=0.01), N=8, n_frames=3,
             trackers=[ProgressBar(stream=tty, interval=0.0), ProgressBar(stream=pipe, interval=0.0)])
    text = tty.getvalue()
    assert "t = " in text and "wall" in text and "remaining" in text and text.endswith("complete\x1b[K\n")
    assert pipe.getvalue() == ""
    assert load_api is load


# -- found in review: readers, torn appends, restart edge cases, SIGTERM -----------------
READER = textwrap.dedent("""
    import sys, time, h5py
    while True:                    # between two appends a plain reader can open the file
        try:
            f = h5py.File(sys.argv[1], "r")
            break
        except OSError:
            time.sleep(0.001)
    print("open", flush=True)
    time.sleep(1.5)                # ... and hold it while the run goes on
""")


def test_a_reader_holding_the_file_does_not_abort_the_run(tmp_path):
    path = tmp_path / "shared.h5"
    proc = subprocess.Popen([sys.executable, "-c", LONG_RUN.replace("periods=40", "periods=12")
                             .replace("n_frames=4001", "n_frames=1201"), str(path)])
    while _frames_in(path) < 16:
        assert proc.poll() is None
        time.sleep(0.01)
    reader = subprocess.Popen([sys.executable, "-c", READER, str(path)], stdout=subprocess.PIPE, text=True)
    assert reader.stdout.readline().strip() == "open"
    assert proc.wait(timeout=120) == 0
    reader.wait()
    res = load(path)
    assert res.status == "complete" and res.t.size == 1201 and np.all(np.diff(res.t) > 0)


def _copy_with_status(src, dst, status, keep=None, keep_values=None):
    import shutil
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        f["counterbend"].attrs["status"] = status
        g = f["particles/bundle/position"]
        if keep is not None:
            for name in ("time", "step"):
                g[name].resize((keep,))
        if keep_values is not None:
            for p in ("particles/bundle/position", "observables/theta", "observables/sliding",
                      "observables/basal_sliding", "observables/energy_bending",
                      "observables/energy_sliding", "observables/energy_basal",
                      "observables/fluid_force", "observables/fluid_torque"):
                ds = f[p + "/value"]
                ds.resize((keep_values,) + ds.shape[1:])
        del f["counterbend/results"]


def test_torn_append_is_read_consistently_and_restarted_correctly(tmp_path):
    full = tmp_path / "full.h5"
    ref = simulate(P, Relaxation(initial=("arc", 1.0), duration=0.01), N=12, n_frames=41, output=full)
    torn = tmp_path / "torn.h5"
    _copy_with_status(full, torn, "running", keep=30, keep_values=20)   # time axis ahead of values
    back = load(torn)
    assert back.t.size == 20 and back.theta.shape == (20, 12) and back.positions.shape[0] == 20
    restart(torn)
    done = load(torn)
    assert done.status == "complete" and done.t.size == 41 and np.all(np.isfinite(done.theta))
    assert np.allclose(done.theta, ref.theta, atol=1e-6)


def test_restart_when_the_last_frame_is_the_end_and_inside_the_last_beat(tmp_path):
    full = tmp_path / "a.h5"
    ref = simulate(P, Actuation(periods=2), N=16, n_frames=65, output=full)
    # killed after the last block but before finish: every frame is there
    whole = tmp_path / "whole.h5"
    _copy_with_status(full, whole, "running")
    restart(whole)
    back = load(whole)
    assert back.status == "complete" and back.t.size == 65
    assert back.upsilon_x == pytest.approx(ref.upsilon_x, rel=1e-4)
    # interrupted inside the last beat: the beat is recomputed, so Upsilon_x is there
    part = tmp_path / "part.h5"
    _copy_with_status(full, part, "failed: interrupted", keep=50, keep_values=50)
    restart(part)
    back = load(part)
    assert back.status == "complete" and back.t.size == 65
    assert back.upsilon_x == pytest.approx(ref.upsilon_x, rel=1e-4)
    assert np.allclose(back.theta[:33], ref.theta[:33])


def test_sidecar_and_output_directory_are_checked(tmp_path):
    with pytest.raises(ValueError, match="must not end in .xdmf"):
        H5MDWriter(tmp_path / "run.xdmf")
    (tmp_path / "run.xdmf").write_text("someone's file")
    with pytest.raises(ValueError, match="run.xdmf exists"):
        XDMFWriter(tmp_path / "run.h5")
    with pytest.raises(ValueError, match="run.xdmf exists"):
        simulate(BundleParameters(mu=1, gamma=0), Relaxation(duration=1e-3), N=4,
                 output=tmp_path / "run.h5")
    assert not (tmp_path / "run.h5").exists()
    with pytest.raises(ValueError, match="does not exist"):
        H5MDWriter(tmp_path / "no" / "run.h5")


def test_sigterm_marks_the_file_and_exits_143(tmp_path):
    scene = tmp_path / "long.toml"
    scene.write_text('[bundle]\nmu = 100.0\ngamma = 0.0\nSp = 4.0\n[scene]\nkind = "actuation"\n'
                     'periods = 60\n[numerics]\nN = 30\n[output]\nframes = 601\n')
    out = tmp_path / "long.h5"
    proc = subprocess.Popen([sys.executable, "-m", "counterbend.nonlinear.cli", "run", str(scene),
                             "-o", str(out), "--quiet"], stderr=subprocess.PIPE, text=True)
    while _frames_in(out) < 64:
        assert proc.poll() is None
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143
    assert "terminated (SIGTERM)" in proc.stderr.read()
    res = load(out)
    assert res.status == "failed: terminated (SIGTERM)" and res.t.size >= 64
    restart(out)
    assert load(out).status == "complete"
