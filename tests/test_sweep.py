"""counterbend sweep: sweep files, local pool and Dask backends, resume after SIGKILL,
failures recorded, the netCDF results file read by xarray (a reader other than the writer)."""
import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from counterbend.nonlinear.cli import main
from counterbend.nonlinear.sweep import load_sweep_text, read_results, run_sweep

from counterbend.validation.atlas import sweep_text

#: a small subset of the atlas (validation/atlas.py): 2 x 1 x 2 x 3 cases at N = 12
SMALL = sweep_text(mus=(0.0, 100.0), gammas=(0.5,), n_sp=2, sp_range=(2.0, 8.0), n_amp=3,
                   amp_range=(0.05, 0.4), N=12)


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _numbers(path):
    """All recorded values except the wall time, and the statuses, via xarray."""
    xr = pytest.importorskip("xarray")
    with xr.open_dataset(path) as ds:
        out = {k: ds[k].values.copy() for k in ds.data_vars if k != "wall_s"}
        out.update({f"coord {k}": ds[k].values.copy() for k in ds.coords})
    return out


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        if a[k].dtype.kind in "fc":
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)   # bit-identical, NaN == NaN
        else:
            assert a[k].tolist() == b[k].tolist(), k


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    sweep = _write(d, SMALL)
    out = str(d / "local.nc")
    assert main([ "sweep", sweep, "-o", out, "--workers", "2", "--quiet"]) == 0
    return sweep, out


def test_local_pool_results_file(reference):
    xr = pytest.importorskip("xarray")
    _, out = reference
    with xr.open_dataset(out) as ds:
        assert dict(ds.sizes) == {"mu": 2, "gamma": 1, "Sp": 2, "amplitude": 3}
        assert ds["amplitude"].attrs["sweep_key"] == "scene.amplitude"
        np.testing.assert_allclose(ds["amplitude"].values, [0.05, math.sqrt(0.05 * 0.4), 0.4])
        assert (ds["status"].values == "complete").all()
        assert ds.attrs["cases_complete"] == 12 and ds.attrs["cases_missing"] == 0
        # the linear theory is the yardstick: small at small amplitude, growing with it
        dev = ds["tip_amplitude_deviation"].values[:, 0, 0, :]       # Sp = 2
        assert np.all(np.abs(dev[:, 0]) < 0.05)
        nonlinear = np.abs((1 + dev) / (1 + dev[:, :1]) - 1)    # discretisation error divided out
        assert np.all(nonlinear[:, 2] > nonlinear[:, 1])
        assert np.all(ds["converged"].values == 1) and np.all(ds["periodicity"].values < 1e-4)
        # Upsilon_x / A^2 of the linear theory does not depend on A
        ups = ds["upsilon_x_linear"] / ds["amplitude"] ** 2
        np.testing.assert_allclose(ups.values, ups.isel(amplitude=[0, 0, 0]).values, rtol=1e-12)
        assert ds["upsilon_x_linear"].dims == ("mu", "gamma", "Sp", "amplitude")
        assert np.all(ds["wall_s"].values > 0)
        xr_values = {k: ds[k].values for k in ("upsilon_x", "status", "Sp")}
    # the netCDF C library (Unidata's reference reader, not h5netcdf) reads the same
    netCDF4 = pytest.importorskip("netCDF4")
    with netCDF4.Dataset(out) as nc:
        assert nc.dimensions["amplitude"].size == 3 and nc.getncattr("cases_total") == 12
        np.testing.assert_array_equal(np.ma.filled(nc["upsilon_x"][:], np.nan), xr_values["upsilon_x"])
        assert nc["status"][:].tolist() == xr_values["status"].tolist()
        np.testing.assert_array_equal(nc["Sp"][:], xr_values["Sp"])


@pytest.mark.slow     # a Dask LocalCluster start (~5 s); the string-axis test also runs on Dask
def test_dask_local_cluster_identical(reference, tmp_path):
    """The atlas subset on a 2-worker LocalCluster: the same numbers, bit for bit."""
    pytest.importorskip("distributed")
    sweep, out = reference
    out2 = str(tmp_path / "dask.nc")
    assert main(["sweep", sweep, "-o", out2, "--scheduler", "local:2", "--quiet"]) == 0
    _same(_numbers(out), _numbers(out2))
    from counterbend.validation.atlas import compare
    assert compare(out, out2) == (True, "identical")


@pytest.mark.slow     # a killed sweep and its resume, bit for bit (~8 s of CPU); by default a
# sweep signalled while its workers start is resumed (tests/test_fault_corpus_r3.py)
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_resume_after_sigkill_identical(reference, tmp_path, sig):
    sweep, out = reference
    part = str(tmp_path / "killed.nc")
    cmd = [sys.executable, "-m", "counterbend.nonlinear.cli", "sweep", sweep, "-o", part,
           "--workers", "1", "--quiet", "--write-interval", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    done = 0
    while time.monotonic() < deadline and proc.poll() is None:
        if os.path.exists(part):
            try:
                done = read_results(part).attrs["cases_complete"]
            except Exception:          # never expected: the file is replaced atomically
                raise
            if 2 <= done:
                break
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode()
    proc.send_signal(sig)
    proc.wait(60)
    if sig == signal.SIGTERM:              # stops, writes what finished, says how to resume
        err = proc.stderr.read().decode()
        assert proc.returncode == 143, err
        assert "--resume completes it" in err
    killed = read_results(part)          # the killed sweep left a valid file
    assert 2 <= killed.attrs["cases_complete"] < 12
    kept = killed.status == "complete"
    wall_before = killed.variables["wall_s"][kept]
    assert main(["sweep", sweep, "-o", part, "--resume", "--quiet"]) == 0
    _same(_numbers(out), _numbers(part))
    resumed = read_results(part)
    # only the missing cases ran: the finished ones kept their wall times
    np.testing.assert_array_equal(resumed.variables["wall_s"][kept], wall_before)
    # resuming a complete file runs nothing
    assert main(["sweep", sweep, "-o", part, "--resume", "--quiet"]) == 0


@pytest.mark.slow     # a 1.5 s time limit run out twice (~6 s of CPU); a failed case recorded
# beside complete ones runs by default in tests/test_batch.py
def test_failed_cases_recorded_not_fatal(tmp_path):
    sweep = _write(tmp_path, """
base = "actuation"
[[zip]]
name = "case"
"scene.periods" = [0.5, 4.0, 400.0]   # half a beat has no last-beat values: fails
"numerics.N" = [8, 8, 1000]           # 400 beats at N = 1000 overrun the time limit (> 10 s)
[scene]
start = "rest"
[numerics]
rtol = 1e-9
atol = 1e-11
[run]
route = "simulate"
timeout = 1.5
[record]
observables = ["upsilon_x", "tip_angle", "steps"]
""")
    out = str(tmp_path / "f.nc")
    assert main(["sweep", sweep, "-o", out, "--workers", "1", "--quiet"]) == 0
    res = read_results(out)
    st = res.status
    assert st[0].startswith("failed: RuntimeError: less than one beat")
    assert st[1] == "complete" and math.isfinite(res.variables["upsilon_x"][1])
    assert st[2] == "failed: time limit of 1.5 s exceeded"
    assert np.isnan(res.variables["upsilon_x"][0]) and np.isnan(res.variables["steps"][2])
    assert res.attrs["cases_failed"] == 2
    # --retry-failed reruns them (and they fail again, the same way)
    assert main(["sweep", sweep, "-o", out, "--resume", "--retry-failed", "--quiet"]) == 0
    again = read_results(out)
    assert again.status.tolist() == st.tolist()
    assert again.variables["steps"][1] == res.variables["steps"][1]


def test_worker_killed_mid_case_is_a_failure_and_the_next_case_runs():
    from counterbend.nonlinear.sweep.worker import CaseRunner
    spec = load_sweep_text('base = "actuation"\n[numerics]\nN = 200\n[scene]\nperiods = 2000\n'
                           '[run]\nroute = "simulate"\n', "k.toml")   # > 5 s: still running
    runner = CaseRunner()
    try:
        assert runner._start() is None
        pid = runner.proc.pid
        threading.Timer(0.3, os.kill, (pid, signal.SIGKILL)).start()
        status, values = runner.run(spec.payload(0), timeout=60)
        assert status.startswith("failed: worker process died (killed by signal SIGKILL)")
        fast = load_sweep_text('base = "actuation"\n[numerics]\nN = 8\n', "k.toml")
        status, values = runner.run(fast.payload(0), timeout=60)
        assert status == "complete" and runner.proc.pid != pid
    finally:
        runner.close()


@pytest.mark.slow     # a two-worker sweep of zip and sample groups (~5 s of CPU)
def test_zip_and_sample_dimensions(tmp_path):
    xr = pytest.importorskip("xarray")
    sweep = _write(tmp_path, """
base = "actuation"
[[zip]]
name = "pair"
"bundle.mu" = [0.0, 10.0]
"bundle.gamma" = [0.0, 1.0]
[sample]
method = "lhs"
n = 3
seed = 7
"bundle.Sp" = { log = [2, 8] }
[numerics]
N = 8
[record]
observables = ["upsilon_x", "upsilon_x_linear"]
trajectories = true
""")
    spec = load_sweep_text(open(sweep).read(), sweep)
    sp = np.array(spec.factors[1].values["bundle.Sp"])
    strata = np.floor(np.log(sp / 2) / np.log(4) * 3)       # one LHS sample per stratum
    assert sorted(strata) == [0, 1, 2]
    again = load_sweep_text(open(sweep).read(), sweep)
    assert again.factors[1].values == spec.factors[1].values    # the seed fixes the samples
    out = str(tmp_path / "z.nc")
    assert main(["sweep", sweep, "-o", out, "--workers", "2", "--quiet"]) == 0
    with xr.open_dataset(out) as ds:
        assert dict(ds.sizes) == {"pair": 2, "sample": 3}
        assert ds["gamma"].dims == ("pair",) and ds["Sp"].dims == ("sample",)
        assert "mu" in ds["upsilon_x"].coords and "Sp" in ds["upsilon_x"].coords
        np.testing.assert_allclose(ds["Sp"].values, sp)
        assert (ds["status"].values == "complete").all()
        from counterbend.linear import propulsive_force
        for i, (mu, g) in enumerate([(0.0, 0.0), (10.0, 1.0)]):
            for j in range(3):
                lin = float(propulsive_force(sp[j], mu, g, 0.4362))
                assert ds["upsilon_x_linear"].values[i, j] == pytest.approx(lin, rel=1e-12)
        # each case's trajectory, an H5MD file named relative to the results file
        from counterbend.nonlinear.h5md import load
        rel = ds["trajectory"].values[1, 2]
        traj = load(os.path.join(tmp_path, rel))
        assert rel.startswith("z_cases") and traj.N == 8 and traj.t.size == 101
        assert traj.params.mu == 10.0 and traj.params.Sp == pytest.approx(sp[2])
    paths = [p for p in main_plot(out, tmp_path / "zp")]
    assert any(p.endswith("upsilon_x.png") for p in paths)


@pytest.mark.slow     # a Dask LocalCluster start (~7 s of CPU), as the other Dask test
def test_transverse_string_axis_and_relaxation(tmp_path):
    """Other scenes: the transverse drive against its linear solution, over a string axis, on
    a running Dask cluster joined by its tcp:// address;
    a relaxation (no periodic orbit) on the "simulate" route."""
    from counterbend.nonlinear.scenes.transverse import LinearTransverse
    sweep = _write(tmp_path, """
base = "transverse"
[axes]
"scene.base" = ["clamped", "hinged"]
[bundle]
mu = 10.0
[scene]
amplitude = 0.01
[numerics]
N = 16
""")
    out = str(tmp_path / "t.nc")
    distributed = pytest.importorskip("distributed")
    import logging
    # a running cluster joined by its address (--scheduler tcp://HOST:PORT)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        assert cluster.scheduler_address.startswith("tcp://")
        assert main(["sweep", sweep, "-o", out, "--scheduler", cluster.scheduler_address,
                     "--quiet"]) == 0
    res = read_results(out)
    assert res.coords["base"][1].tolist() == ["clamped", "hinged"]
    for i, base in enumerate(("clamped", "hinged")):
        lin = LinearTransverse(4.0, 10.0, 0.0, 0.01, base)
        assert res.variables["upsilon_x_linear"][i] == pytest.approx(lin.upsilon_x(), rel=1e-12)
        assert abs(res.variables["tip_amplitude_deviation"][i]) < 0.02
    relax = _write(tmp_path, """
base = "relaxation"
[axes]
"bundle.mu" = [0.0, 100.0]
[scene]
duration = 0.01
[numerics]
N = 8
[run]
memory = 1500
""", "r.toml")
    out = str(tmp_path / "r.nc")
    assert main(["sweep", relax, "-o", out, "--workers", "1", "--quiet"]) == 0
    res = read_results(out)
    assert res.attrs["route"] == "simulate" and res.status.tolist() == ["complete"] * 2
    assert np.all(np.isfinite(res.variables["tip_angle"])) and "upsilon_x" not in res.variables


def test_memory_limit_applies_to_the_worker():
    """[run] memory sets the worker's address-space limit (a case beyond it fails with
    MemoryError, recorded as failed: MemoryError: out of memory); normal cases still run."""
    from counterbend.nonlinear.sweep.worker import CaseRunner
    spec = load_sweep_text('base = "actuation"\n[numerics]\nN = 8\n[run]\nmemory = 1500\n', "m.toml")
    runner = CaseRunner()
    try:
        status, _ = runner.run(spec.payload(0), timeout=60)
        assert status == "complete"
        with open(f"/proc/{runner.proc.pid}/limits") as fh:
            line = next(ln for ln in fh if ln.startswith("Max address space"))
        assert line.split()[3] == str(1500 * 2 ** 20)
    finally:
        runner.close()


def main_plot(results, out):
    from counterbend.nonlinear.sweep import plot_sweep
    return plot_sweep(results, str(out))


def test_plot_lines_and_heat_maps(reference, tmp_path, capsys):
    _, out = reference
    d = tmp_path / "plots"
    assert main(["sweep", "--plot", out, "-o", str(d), "--only", "tip_amplitude_deviation",
                 "upsilon_x"]) == 0
    printed = capsys.readouterr().out.split()
    assert str(d / "tip_amplitude_deviation.png") in printed
    assert os.path.getsize(d / "tip_amplitude_deviation.png") > 10_000
    assert "1 %" in (d / "tip_amplitude_deviation.txt").read_text()
    assert sorted(os.listdir(d)) == ["tip_amplitude_deviation.png", "tip_amplitude_deviation.txt",
                                     "upsilon_x.png", "upsilon_x.txt"]
    assert main(["sweep", "--plot", out, "-o", str(d), "--only", "upsilon"]) == 2
    assert "did you mean 'upsilon_x'?" in capsys.readouterr().err
    # the atlas figure of validation/atlas.py, from the atlas subset
    from counterbend.validation.atlas import draw
    png = draw(out, str(tmp_path / "atlas.png"), wall_s=10.0, how="test")
    assert os.path.getsize(png) > 20_000
    caption = (tmp_path / "atlas.txt").read_text()
    assert "12 actuation cases" in caption and "failed cases: 0" in caption
    assert "Run time: 10 s for 12 cases on test" in caption


def test_plot_one_axis_lines_with_failures_marked(tmp_path):
    from counterbend.nonlinear.sweep import plot_sweep
    from counterbend.nonlinear.sweep.store import ResultStore
    spec = load_sweep_text('base = "actuation"\n[axes]\n"scene.amplitude" = { log = [0.05, 1.2, 5] }\n'
                           '"bundle.mu" = [10.0]\n[record]\nobservables = ["upsilon_x_deviation"]\n',
                           "one.toml")
    store = ResultStore(spec, str(tmp_path / "one.nc"))
    for i in range(5):
        store.record(i, "complete" if i != 3 else "failed: test", {"upsilon_x_deviation": 10.0 ** (i - 4)})
    store.write()
    res = read_results(tmp_path / "one.nc")
    assert res.status.shape == (5, 1) and res.status[3, 0] == "failed: test"
    assert np.isnan(res.variables["upsilon_x_deviation"][3, 0])
    paths = plot_sweep(tmp_path / "one.nc", str(tmp_path / "p"))
    assert paths[0].endswith("upsilon_x_deviation.png") and os.path.getsize(paths[0]) > 5000
    assert "1 failed cases marked x" in open(paths[1]).read()


def test_progress_line():
    import io
    from counterbend.nonlinear.sweep.run import SweepProgress
    stream = io.StringIO()
    bar = SweepProgress(10, 2, stream=stream, force=True, width=10)
    bar.t0 -= 30.0                       # 30 s for 3 new cases: 50 s for the 5 left
    bar.update(5, 1, final=True)
    line = stream.getvalue()
    assert line.startswith("\r[#####     ] 5/10 cases (1 failed)") and line.endswith("\n")
    assert "30 s elapsed, 50 s remaining" in line
    quiet = io.StringIO()
    SweepProgress(10, 0, stream=quiet).update(5, 0, final=True)   # not a terminal: silent
    assert quiet.getvalue() == ""


def test_the_issues_form_scene_name_and_scene_table():
    """scene = "actuation" and a [scene] table (strictly not TOML) read as base = ..."""
    text = ('scene = "actuation"                  # a shipped scene name\n[axes]\n'
            '"bundle.mu" = [0.0, 100.0]\n"bundle.Sp" = { log = [1, 16, 9] }\n'
            '"scene.amplitude" = [0.05, 0.4362]\n[scene]\nperiods = 3\n[numerics]\nN = 40\n'
            '[record]\nobservables = ["upsilon_x"]\n')
    spec = load_sweep_text(text, "issue.toml")
    assert spec.base_name == "actuation" and spec.shape == (2, 9, 2)
    assert spec.base_data["scene"]["periods"] == 3 and spec.observables == ("upsilon_x",)
    np.testing.assert_allclose(spec.factors[1].values["bundle.Sp"], np.geomspace(1, 16, 9))
    assert load_sweep_text('scene = "actuation"\n', "x.toml").base_name == "actuation"
    with pytest.raises(ValueError, match="not valid TOML"):
        load_sweep_text('scene = "actuation"\n[scene]\nperiods = 3\nperiods = 4\n', "x.toml")


def test_base_scene_file_beside_the_sweep_and_dimensional_axes(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "dim.toml").write_text("""
[bundle.dimensional]
E = 1.0
a = 0.1
k = 100.0
kappa_e = "inf"
zeta_perp = 1.0
zeta_par = 0.5
L = 1.0
omega = 256.0
[scene]
kind = "actuation"
amplitude = 0.1
""")
    path = sub / "s.toml"
    text = 'base = "dim.toml"\n[axes]\n"bundle.dimensional.k" = [100.0, 10000.0]\n'
    path.write_text(text)
    spec = load_sweep_text(text, str(path))
    assert spec.dims == ("k",) and spec.n_cases == 2
    from counterbend.nonlinear.scenefile import parse_scene, KeyReader
    mus = [parse_scene(spec.case_data(i), KeyReader("x")).params.mu for i in range(2)]
    assert mus == pytest.approx([1.0, 100.0])              # mu = a^2 L^2 k / E
    assert parse_scene(spec.case_data(0), KeyReader("x")).params.Sp == pytest.approx(4.0)
    with pytest.raises(ValueError, match=r"\[axes\] bundle.mu: unknown key; did you mean "
                                         r"'bundle.dimensional.k'|\[axes\] bundle.mu: unknown key"):
        load_sweep_text('base = "dim.toml"\n[axes]\n"bundle.mu" = [1.0]\n', str(path))
    with pytest.raises(ValueError, match=r"\[zip zip1\] bundle.dimensional.k = -1.0: "
                                         r"\[bundle.dimensional\] k"):
        load_sweep_text('base = "dim.toml"\n[[zip]]\n"bundle.dimensional.k" = [1.0, -1.0]\n'
                        '"scene.amplitude" = [0.1, 0.2]\n', str(path))


BAD = [
    ('base = "actuation"\n[axes]\n"bundle.muu" = [1.0]\n', "[axes] bundle.muu: unknown key; did you mean 'bundle.mu'?"),
    ('base = "actuation"\n[axes]\nmu = [1.0]\n', "[axes] mu: unknown key; did you mean 'bundle.mu'?"),
    ('base = "actuation"\n[axes]\n"bundle.mu" = []\n', "[axes] bundle.mu: empty axis"),
    ('base = "actuation"\n[axes]\n"bundle.mu" = "abc"\n', "[axes] bundle.mu: expected a list"),
    ('base = "actuation"\n[axes]\n"bundle.mu" = ["abc"]\n', "[axes] bundle.mu = 'abc': [bundle] mu: expected a number"),
    ('base = "actuation"\n[axes]\n"bundle.mu" = [nan]\n', "[axes] bundle.mu[0]: expected a finite number, got nan"),
    ('base = "actuation"\n[axes]\n"bundle.mu" = [true]\n', "[axes] bundle.mu[0]: expected a number or a string"),
    ('base = "actuation"\n[axes]\n"bundle.gamma" = [0.5, 1.5]\n', "[axes] bundle.gamma = 1.5: [bundle] gamma: "),
    ('base = "actuation"\n[axes]\n"bundle.mu" = [1.0, 1.0]\n', "[axes] bundle.mu: repeated value 1.0"),
    ('base = "actuation"\n[axes]\n"bundle.Sp" = { log = [0, 16, 9] }\n', "{log = [a, b, n]} needs a > 0"),
    ('base = "actuation"\n[axes]\n"bundle.Sp" = { log = [1, 16] }\n', "expected 3 entries"),
    ('base = "actuation"\n[axes]\n"bundle.Sp" = { lin = [1, 16, 0] }\n', "the number of values must be >= 1"),
    ('base = "actuation"\n[axes]\n"bundle.Sp" = { lin = [1, 16, 2.5] }\n', "expected an integer"),
    ('base = "actuation"\n[axis]\n"bundle.mu" = [1.0]\n', "[file] axis: unknown key; did you mean 'axes'?"),
    ('base = "actuaton"\n', "did you mean 'actuation'?"),
    ('[axes]\n"bundle.mu" = [1.0]\n', "base: missing key"),
    ('base = "actuation"\n[scene]\nperiod = 3\n', "[scene] period: unknown key; did you mean 'periods'?"),
    ('base = "actuation"\n[numerics]\nN = 1\n', "[numerics] N: must be an integer"),
    ('base = "actuation"\n[record]\nobservables = ["upsilon"]\n', "did you mean 'upsilon_x'?"),
    ('base = "actuation"\n[record]\nobservabels = ["upsilon_x"]\n', "did you mean 'observables'?"),
    ('base = "actuation"\n[run]\ntimeout = -1\n', "[run] timeout: must be in (0, inf)"),
    ('base = "actuation"\n[run]\ntimeout = nan\n', "[run] timeout: "),
    ('base = "actuation"\n[run]\nroute = "periodical"\n', "did you mean 'periodic'?"),
    ('base = "relaxation"\n[run]\nroute = "periodic"\n', "'periodic' needs a periodically driven scene"),
    ('base = "relaxation"\n[axes]\n"bundle.Sp" = [1.0]\n', "[axes] bundle.Sp: unknown key"),
    ('base = "actuation"\n[[zip]]\n"bundle.mu" = [1.0, 2.0]\n"bundle.gamma" = [0.5]\n', "zipped lists must have equal lengths"),
    ('base = "actuation"\n[sample]\nn = 3\n"bundle.Sp" = [1, 16]\n', "[sample] seed: missing key"),
    ('base = "actuation"\n[sample]\nn = 3\nseed = 1\n"bundle.Sp" = [16, 1]\n', "expected lo < hi"),
    ('base = "actuation"\n[sample]\nn = 3\nseed = 1\n"numerics.N" = [8, 16]\n', "[sample] numerics.N: unknown key"),
    ('base = "actuation"\n[axes]\n"bundle.mu" = [1.0]\n[[zip]]\n"bundle.mu" = [1.0]\n', "varied twice"),
    ('base = "actuation"\n[axes]\n"bundle.mu" = [1.0, 2.0\n', "not valid TOML"),
    ('base = "actuation"\n[axes]\n"scene.start" = ["rest", "lineer"]\n', "[axes] scene.start = 'lineer'"),
]


@pytest.mark.parametrize("text,expected", BAD)
def test_bad_sweep_files_one_line_exit_2(tmp_path, capsys, text, expected):
    sweep = _write(tmp_path, text)
    code = main(["sweep", sweep, "-o", str(tmp_path / "x.nc"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(f"counterbend: error: {sweep}: ") and expected in err, err
    assert not os.path.exists(tmp_path / "x.nc")


def test_existing_results_and_foreign_files(reference, tmp_path, capsys):
    sweep, out = reference
    assert main(["sweep", sweep, "-o", out, "--quiet"]) == 2
    assert "use --resume" in capsys.readouterr().err
    other = _write(tmp_path, SMALL.replace("N = 12", "N = 10"), "other.toml")
    assert main(["sweep", other, "-o", out, "--resume", "--quiet"]) == 2
    assert "holds a different sweep" in capsys.readouterr().err
    junk = tmp_path / "junk.nc"
    junk.write_bytes(b"not a netCDF file at all")
    assert main(["sweep", sweep, "-o", str(junk), "--resume", "--quiet"]) == 2
    assert "not a readable netCDF-4/HDF5 file" in capsys.readouterr().err
    assert main(["sweep", "--plot", str(junk)]) == 2
    assert main(["sweep", sweep, "-o", str(tmp_path / "y.nc"), "--resume", "--quiet"]) == 2
    assert main(["sweep", sweep, "--workers", "0"]) == 2
    capsys.readouterr()
    # a process per worker: 100000 would start hundreds of processes at once
    assert main(["sweep", sweep, "--workers", "100000", "-o", str(tmp_path / "w.nc")]) == 2
    err = capsys.readouterr().err
    assert "workers must be an integer in [1, " in err and err.count("\n") == 1
    assert not (tmp_path / "w.nc").exists()
    assert main(["sweep", sweep, "--scheduler", "local:x", "-o", str(tmp_path / "z.nc")]) == 2
    capsys.readouterr()


def test_resume_of_a_complete_sweep_says_nothing_was_left(reference, tmp_path, capsys):
    """`--out` as for `counterbend run`; a resume with every case done runs nothing and says so."""
    import shutil
    sweep, out = reference
    done = str(tmp_path / "done.nc")
    shutil.copy(out, done)
    capsys.readouterr()
    assert main(["sweep", sweep, "--out", done, "--resume"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last == f"12 of 12 cases complete, 0 failed, 0 missing; nothing left to run -> {done}"


@pytest.mark.parametrize("workers", [0, -1, 10**6, 2.5, True, "2"])
def test_local_pool_size_is_checked(workers):
    from counterbend.nonlinear.sweep.run import LocalPool
    with pytest.raises(ValueError, match=r"workers must be an integer in \[1, \d+\]"):
        LocalPool(workers)
    assert LocalPool(None).workers >= 1 and LocalPool(1).workers == 1
