"""Trajectory pictures: figure sheets and movies (counterbend.nonlinear.plotting)."""
import subprocess
import sys

import numpy as np
import pytest

from counterbend.nonlinear import Actuation, BundleParameters, Relaxation, simulate
from counterbend.nonlinear import plotting
from counterbend.nonlinear.h5md import NotATrajectory, load
from counterbend.nonlinear.plotting import SHEETS, animate, plot_trajectory

N = 20


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("traj")
    out = {}
    out["act_path"] = d / "act.h5"
    out["act"] = simulate(BundleParameters(mu=100, gamma=0, Sp=4), Actuation(periods=1.5, start="linear"),
                          N=N, n_frames=31, output=out["act_path"])
    out["rel_path"] = d / "rel.h5"
    simulate(BundleParameters(mu=100, gamma=0.5), Relaxation(initial=("mode", 1, 0.5), duration=0.02),
             N=N, n_frames=21, output=out["rel_path"])
    out["en_path"] = d / "energies_only.h5"
    simulate(BundleParameters(mu=100, gamma=0, Sp=4), Actuation(periods=1, start="linear"), N=N,
             n_frames=15, observables=("energies",), output=out["en_path"])
    return out


def _check_png(path, min_w=800, min_h=400):
    from matplotlib.image import imread
    assert path.suffix == ".png" and path.stat().st_size > 10_000
    img = imread(path)
    h, w = img.shape[:2]
    assert w >= min_w and h >= min_h and w < 5000 and h < 5000
    grey = img[..., :3].mean(axis=-1)
    assert grey.std() > 0.05                       # not blank
    assert np.mean(grey < 0.9) > 0.01              # a fair share of drawn (non-white) pixels


def _names(paths):
    return sorted(p.name for p in paths)


def _expected(stem):
    return sorted(f"{stem}_{s}.{e}" for s in SHEETS for e in ("png", "txt"))


def test_sheets_from_path(runs, tmp_path):
    out = tmp_path / "new" / "dir"                 # created on demand
    paths = plot_trajectory(runs["act_path"], out)
    assert _names(paths) == _expected("act")
    for p in paths:
        assert p.exists() and p.parent == out
        if p.suffix == ".png":
            _check_png(p)
        else:
            text = p.read_text(encoding="utf-8")
            assert "1/omega" in text or "1/ω" in text   # time unit of the actuated scene
    caption = (out / "act_waveform.txt").read_text(encoding="utf-8")
    assert "μ = 100" in caption and "Sp = 4" in caption


@pytest.mark.slow     # the sheets of test_sheets_from_path again, from results (~4 s of CPU)
def test_sheets_from_result(runs, tmp_path):
    # an in-memory result (no file): stem "trajectory"
    paths = plot_trajectory(runs["act"], tmp_path)
    assert _names(paths) == _expected("trajectory")
    for p in paths:
        if p.suffix == ".png":
            _check_png(p)
    # a loaded result keeps its file's name
    paths = plot_trajectory(load(runs["rel_path"]), tmp_path)
    assert _names(paths) == _expected("rel")
    for p in paths:
        if p.suffix == ".png":
            _check_png(p)
    assert "ζ⊥L⁴/E" in (tmp_path / "rel_timeseries.txt").read_text(encoding="utf-8")


@pytest.mark.slow     # a partial trajectory's sheets; test_sheets_from_path stays
def test_energies_only_trajectory(runs, tmp_path):
    res = load(runs["en_path"])
    assert res.positions is None and res.sliding is None and res.fluid_force is None
    paths = plot_trajectory(runs["en_path"], tmp_path)
    assert _names(paths) == _expected("energies_only")
    for p in paths:
        if p.suffix == ".png":
            _check_png(p, min_h=300)
    ts = (tmp_path / "energies_only_timeseries.txt").read_text(encoding="utf-8")
    assert "fluid force/torque not saved" in ts
    wf = (tmp_path / "energies_only_waveform.txt").read_text(encoding="utf-8")
    assert "sliding was not saved" in wf and "reconstructed" in wf
    # the reconstruction from theta is the chain geometry itself
    act = load(runs["act_path"])
    run = plotting._Run(act, "x", "actuation", "1/ω")
    assert np.allclose(run._positions_from_theta(), act.positions, atol=1e-12)
    # and a movie still comes out (black filaments)
    path, fmt = animate(runs["en_path"], tmp_path / "e.gif", max_frames=4)
    from PIL import Image
    assert Image.open(path).n_frames == 4


@pytest.mark.slow     # a third scene's sheets (~2 s of CPU)
def test_probe_sheets(tmp_path):
    from counterbend.nonlinear.scenes.probe import Probe
    res = simulate(BundleParameters(mu=100, gamma=0.5), Probe(force=(0.0, 20.0), position=0.5), N=N,
                   output=tmp_path / "probe.h5")
    assert "equilibrium_positions" in res.scene_output
    paths = plot_trajectory(tmp_path / "probe.h5", tmp_path)
    assert _names(paths) == _expected("probe")
    for p in paths:
        if p.suffix == ".png":
            _check_png(p, min_h=300)
    caption = (tmp_path / "probe_waveform.txt").read_text(encoding="utf-8")
    assert "force F" in caption and "s_p = 0.5" in caption


@pytest.mark.slow     # the movie's frames in detail; `counterbend animate` runs by default
def test_gif_movie(runs, tmp_path):
    from PIL import Image
    path, fmt = animate(runs["act_path"], tmp_path / "movie.gif", scale=0.03, fps=10, max_frames=6)
    assert path == tmp_path / "movie.gif" and path.stat().st_size > 5_000
    assert fmt.startswith("GIF")
    im = Image.open(path)
    assert im.n_frames == 6                        # subsampled from 31 frames
    assert im.size[0] >= 400 and im.size[1] >= 300
    frames = []
    for k in (0, 3):
        im.seek(k)
        frames.append(np.asarray(im.convert("L"), float))
    assert frames[0].std() > 10                    # drawn
    assert np.abs(frames[0] - frames[1]).max() > 0  # the bundle moves
    # from a result, fewer frames than max_frames: all of them
    path, _ = animate(load(runs["rel_path"]), tmp_path / "r.gif", max_frames=300)
    assert Image.open(path).n_frames == 21


def test_mp4_falls_back_to_gif_without_ffmpeg(runs, tmp_path, monkeypatch):
    from PIL import Image
    monkeypatch.setattr(plotting, "_ffmpeg_writer", lambda: (None, None))
    path, fmt = animate(runs["act_path"], tmp_path / "movie.mp4", max_frames=3)
    assert path == tmp_path / "movie.gif"
    assert "GIF" in fmt and "no ffmpeg" in fmt and "movie.mp4" in fmt
    assert Image.open(path).n_frames == 3
    assert not (tmp_path / "movie.mp4").exists()


def test_mp4_when_ffmpeg_is_available(runs, tmp_path):
    writer, _ = plotting._ffmpeg_writer()
    if writer is None:
        pytest.skip("no ffmpeg writer in this environment")
    path, fmt = animate(runs["act_path"], tmp_path / "movie.mp4", max_frames=5)
    assert path.suffix == ".mp4" and fmt.startswith("MP4") and path.stat().st_size > 1000


def test_not_a_trajectory(tmp_path):
    import h5py
    text = tmp_path / "notes.txt"
    text.write_text("not a trajectory\n")
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.arange(3)
    for bad in (text, other, tmp_path / "missing.h5"):
        with pytest.raises(ValueError, match="trajectory|HDF5|no such file"):
            plot_trajectory(bad, tmp_path / "out")
        with pytest.raises(NotATrajectory):
            animate(bad, tmp_path / "m.gif")
    with pytest.raises(ValueError, match="source must be"):
        plot_trajectory(42, tmp_path)
    assert not (tmp_path / "m.gif").exists()


def test_bad_movie_arguments(runs, tmp_path):
    with pytest.raises(ValueError, match="mp4 or .gif"):
        animate(runs["act_path"], tmp_path / "movie.avi")
    with pytest.raises(ValueError, match="scale"):
        animate(runs["act_path"], tmp_path / "movie.gif", scale=-1)
    with pytest.raises(ValueError, match="fps"):
        animate(runs["act_path"], tmp_path / "movie.gif", fps=0)
    with pytest.raises(ValueError, match="max_frames"):
        animate(runs["act_path"], tmp_path / "movie.gif", max_frames=0)


def test_import_is_cheap():
    code = ("import sys, counterbend.nonlinear.plotting; "
            "sys.exit(int(any(m.startswith('matplotlib') for m in sys.modules)))")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_cli_plot_animate_validate_wiring(tmp_path, monkeypatch, capsys):
    from counterbend.nonlinear import BundleParameters, Relaxation, simulate
    from counterbend.nonlinear.cli import main
    import counterbend.validation.suite as suite

    path = tmp_path / "r.h5"
    simulate(BundleParameters(mu=100, gamma=0), Relaxation(initial=("arc", 1.0), duration=0.01),
             N=12, n_frames=12, output=path)
    assert main(["plot", str(path), "-o", str(tmp_path / "sheets")]) == 0
    assert len(list((tmp_path / "sheets").glob("*.png"))) == 3
    assert main(["animate", str(path), "-o", str(tmp_path / "m.gif"), "--max-frames", "5"]) == 0
    assert (tmp_path / "m.gif").stat().st_size > 1000 and "GIF" in capsys.readouterr().out
    (tmp_path / "t.txt").write_text("not hdf5")
    assert main(["plot", str(tmp_path / "t.txt")]) == 2
    assert "t.txt: not an HDF5 file" in capsys.readouterr().err
    seen = {}
    monkeypatch.setattr(suite, "main", lambda argv: seen.setdefault("argv", argv) and 0)
    assert main(["validate", "--quick", "--out", str(tmp_path / "v")]) == 0
    assert seen["argv"] == ["--out", str(tmp_path / "v"), "--quick"]
