"""counterbend fit: data checks, estimator honesty (coverage, identifiability, discretisation),
fits of continuum (linear-theory) data and large-amplitude simulator data, CLI and plots."""
import json
import math
import os

import numpy as np
import pytest

from counterbend.linear import actuation, relaxation_mode
from counterbend.nonlinear.cli import main
from counterbend.nonlinear.fitting import (DataError, fit_beat, fit_probe, fit_relaxation,
                                           read_probe, read_relaxation, shape_data)
from counterbend.nonlinear.fitting.data import angles_from_positions
from counterbend.nonlinear.fitting.estimator import laplace_covariance
from counterbend.nonlinear.fitting.synthetic import probe_data, relaxation_data, write_csv
from counterbend.nonlinear.scenes.probe import linear_probe_shape


def inside(res, name, true):
    lo, hi = res.ci95(name)
    return (lo is None or lo <= true) and (hi is None or true <= hi)


# ---------------------------------------------------------------------------
# data files
# ---------------------------------------------------------------------------
GOOD = "t,s,theta\n" + "".join(f"{t},{s},{0.1 * s * (1 - t)}\n" for t in (0, 0.25, 0.5, 0.75, 1)
                                for s in (0, 0.25, 0.5, 0.75, 1))

BAD = {
    "missing_column": ("t,s\n0,0\n0,1\n", r"missing column\(s\) theta"),
    "nan": ("t,s,theta\n0,0,0\n0,0.5,nan\n", r"line 3: column theta must be finite, got nan"),
    "inf": ("t,s,theta\n0,0,0\n0,0.5,inf\n", r"column theta must be finite"),
    "unsorted_times": (GOOD.replace("t,s,theta\n", "t,s,theta\n2,0,0\n2,0.3,0\n2,0.6,0\n2,1,0\n"),
                       r"times must not decrease"),
    "single_time": ("t,s,theta\n0,0,0\n0,0.3,0.1\n0,0.6,0.2\n0,1,0.3\n",
                    r"a single time; at least 2 distinct times"),
    "s_above_1": (GOOD.replace("0,1,0.1\n", "0,1.5,0.1\n"), r"s must be in \[0, 1\].*got 1.5"),
    "s_negative": (GOOD.replace("0,0,0.0\n", "0,-0.2,0.0\n"), r"s must be in \[0, 1\].*got -0.2"),
    "s_unsorted": (GOOD.replace("0,0.5,0.05\n0,0.75", "0,0.9,0.05\n0,0.75"),
                   r"s must increase strictly"),
    "too_few_points": ("t,s,theta\n0,0,0\n0,0.5,0.1\n1,0,0\n1,0.5,0.1\n",
                       r"too few points: 2 arclength points"),
    "not_a_number": ("t,s,theta\n0,0,zero\n", r"line 2: not a number: 'zero'"),
    "ragged": ("t,s,theta\n0,0\n", r"line 2: 2 fields, the header has 3"),
    "no_header": ("0,0,0\n0,1,1\n", r"expected a header line"),
    "empty": ("", r"empty data file"),
    "comments_only": ("# nothing\n\n# here\n", r"empty data file"),
    "header_only": ("t,s,theta\n", r"no data rows"),
    "binary": (b"\x00\x01\x02garbage\xff", r"not a text CSV file"),
    "latin1": ("t,s,theta\n0,0,\xe9\n".encode("latin-1"), r"not UTF-8 text: byte 0xe9 at offset 14"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_relaxation_data(tmp_path, case, capsys):
    text, match = BAD[case]
    path = tmp_path / "d.csv"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(DataError, match=match):
        read_relaxation(path)
    code = main(["fit", "relaxation", str(path), "--json", str(tmp_path / "o.json")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("counterbend: error: ") and err.count("\n") == 1
    assert "Traceback" not in err and not (tmp_path / "o.json").exists()


@pytest.mark.parametrize("args,match", [
    (["fit", "relaxation", "{missing}"], "cannot read the data file"),
    (["fit", "relaxation", "{dir}"], "is a directory"),
    (["fit", "relaxation", "{good}", "--known", "beta=1"], "not a parameter of the relaxation fit"),
    (["fit", "relaxation", "{good}", "--known", "gamma=2"], r"gamma must be in \[0, 1\]"),
    (["fit", "relaxation", "{good}", "--known", "gamma"], "NAME=VALUE"),
    (["fit", "relaxation", "{good}", "--drag-ratio", "0"], r"drag_ratio must be in \(0, 10\]"),
    (["fit", "relaxation", "{good}", "--N", "4"], "N must be an integer >= 8"),
    (["fit", "relaxation", "{good}", "--N", "32", "--N-max", "40"], "N_max must be >= 2 N"),
    (["fit", "probe", "{good}", "--force", "0,1", "--position", "0.5"], "one static shape"),
    (["fit", "probe", "{probe}", "--force", "0,1", "--position", "1.5"],
     r"position must be in \(0, 1\]"),
    (["fit", "probe", "{probe}", "--force", "0,0", "--position", "0.5"], "must not be zero"),
    (["fit", "beat", "{good}", "--frequency", "0.5"], "less than one period"),
    (["fit", "beat", "{good}", "--frequency", "-1"], r"frequency must be in \(0, inf\)"),
    (["fit", "relaxation", "{good}", "--json", "{dir}"], "is a directory"),
    (["fit", "relaxation", "{good}", "--json", "{dir}/no/such/out.json"], "does not exist"),
    (["fit", "relaxation", "{good}", "--plot", "{good}"], "not a directory"),
])
def test_bad_arguments(tmp_path, capsys, args, match):
    good = tmp_path / "good.csv"
    good.write_text(GOOD)
    probe = tmp_path / "probe.csv"
    probe.write_text("s,theta\n" + "".join(f"{s},{0.1 * s}\n" for s in np.linspace(0, 1, 9)))
    (tmp_path / "adir").mkdir()
    sub = dict(missing=str(tmp_path / "nope.csv"), dir=str(tmp_path / "adir"), good=str(good),
               probe=str(probe))
    code = main([a.format(**sub) for a in args])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    import re
    assert re.search(match, err), err


def test_reader_columns_comments_and_positions(tmp_path):
    path = tmp_path / "d.csv"
    path.write_text("# comment\nT, S ,Theta,extra\n# another\n" + "\n".join(
        f"{t},{s},{0.2 * s},9" for t in (0.0, 1.0) for s in np.linspace(0, 1, 6)) + "\n")
    d = read_relaxation(path)
    assert d.n == 12 and d.times.tolist() == [0.0, 1.0]
    # x,y of a circular arc of curvature k, in units of a length 2: chord angles = k s
    k, L = 1.3, 2.0
    s = np.linspace(0, 1, 30)
    x, y = np.sin(k * s) / k, (1 - np.cos(k * s)) / k
    ss, th = angles_from_positions(L * x, L * y, L)
    assert np.allclose(th, k * ss, atol=1e-10)    # exact on a circle
    # a spiral past pi is unwrapped
    s = np.linspace(0, 1, 80)
    x, y = np.sin(8 * s) / 8, (1 - np.cos(8 * s)) / 8
    ss, th = angles_from_positions(x, y)
    assert np.allclose(th, 8 * ss, atol=1e-10) and th[-1] > 7.5
    path.write_text("x,y\n" + "\n".join(f"{a},{b}" for a, b in zip(L * x, L * y)))
    with pytest.raises(DataError, match=r"s must be in \[0, 1\].*--length"):
        read_probe(path)
    assert read_probe(path, length=L).n == 79
    path.write_text("x,y\n0,0\n0,0\n1,0\n2,0\n3,0\n")
    with pytest.raises(DataError, match="coincide"):
        read_probe(path)


# ---------------------------------------------------------------------------
# estimator honesty
# ---------------------------------------------------------------------------
def test_laplace_covariance_null_direction():
    rng = np.random.default_rng(0)
    J = rng.standard_normal((50, 3))
    J[:, 1] = 0.0                                  # parameter 1 does nothing
    cov = laplace_covariance(J, 50.0, 50)
    assert math.isinf(cov[1, 1]) and np.isfinite(cov[0, 0]) and np.isfinite(cov[2, 2])
    J[:, 1] = J[:, 0]                              # 0 and 1 only as their sum
    cov = laplace_covariance(J, 50.0, 50)
    assert math.isinf(cov[0, 0]) and math.isinf(cov[1, 1]) and np.isfinite(cov[2, 2])


def test_probe_coverage_linear_model():
    """Laplace intervals of the linear probe model cover the truth in >= 90 % of 40 draws."""
    mu, gamma, F, sp = 30.0, 0.5, 1.0, 0.6
    s = np.linspace(0, 1, 31)
    clean = linear_probe_shape(mu, gamma, sp, F)(s)
    hits = {"mu": 0, "gamma": 0}
    for seed in range(40):
        th = clean + 2e-3 * np.random.default_rng(seed).standard_normal(s.size)
        res = fit_probe(shape_data(s, th), (0.0, F), sp, model="linear")
        for name, true in (("mu", mu), ("gamma", gamma)):
            hits[name] += inside(res, name, true)
    assert hits["mu"] >= 36 and hits["gamma"] >= 36, hits


@pytest.fixture(scope="module")
def relax_clean():
    # small amplitude: linear and nonlinear agree to 1e-4 of the noise below
    return relaxation_data(10.0, 0.5, time_scale=3.0, initial=("arc", 0.3), n_times=8, n_s=21,
                           relaxation_times=1.5, N=160)[1]


@pytest.mark.slow                       # a coverage study: 20 fits (~80 s of CPU)
def test_relaxation_coverage_discrete_linear_model(relax_clean):
    """Simulator data (N = 160) + noise, fitted from N = 12 upwards: the intervals (noise +
    discretisation) cover mu, gamma and time_scale in >= 90 % of 20 draws."""
    rows = relax_clean
    hits = dict(mu=0, gamma=0, time_scale=0)
    for seed in range(20):
        th = rows[:, 2] + 3e-3 * np.random.default_rng(100 + seed).standard_normal(len(rows))
        res = fit_relaxation(shape_data(rows[:, 1], th, t=rows[:, 0]), model="linear", N=12,
                             N_max=96)
        for name, true in (("mu", 10.0), ("gamma", 0.5), ("time_scale", 3.0)):
            hits[name] += inside(res, name, true)
    assert min(hits.values()) >= 18, hits


def test_discretisation_error_enters_the_interval(relax_clean):
    """Noise-free data: the statistical sigma alone is tiny; the interval is carried by the
    measured N -> 2N change and still covers the truth, from a coarse N."""
    rows = relax_clean
    res = fit_relaxation(shape_data(rows[:, 1], rows[:, 2], t=rows[:, 0]), model="linear",
                         N=8, N_max=16)
    p = res["mu"]
    assert p["discretisation_error"] > 5 * p["std_fit_coordinate"]
    for name, true in (("mu", 10.0), ("gamma", 0.5), ("time_scale", 3.0)):
        assert inside(res, name, true), (name, res[name])


@pytest.mark.slow     # a validation of the Laplace intervals: 200 refits (~3 s of CPU)
def test_laplace_matches_bootstrap():
    """The Laplace standard errors agree with a residual bootstrap (200 refits)."""
    mu, gamma, F, sp = 30.0, 0.5, 1.0, 0.6
    s = np.linspace(0, 1, 31)
    clean = linear_probe_shape(mu, gamma, sp, F)(s)
    rng = np.random.default_rng(11)
    th = clean + 2e-3 * rng.standard_normal(s.size)
    res = fit_probe(shape_data(s, th), (0.0, F), sp, model="linear")
    st = res.estimate.final
    fitted = th - st.residuals
    boot = []
    for _ in range(200):
        tb = fitted + rng.choice(st.residuals, s.size) * math.sqrt(s.size / st.dof)
        boot.append(fit_probe(shape_data(s, tb), (0.0, F), sp, model="linear",
                              method="laplace").estimate.final.x)
    ratio = np.std(boot, axis=0)[:2] / st.sigma[:2]
    assert np.all((ratio > 0.75) & (ratio < 1.33)), ratio


def test_unidentifiable_gamma_flagged():
    """mu = 0: gamma changes nothing; it is flagged and its interval is the whole range,
    while mu is confined near 0."""
    s = np.linspace(0, 1, 31)
    th = linear_probe_shape(0.0, 0.3, 0.5, 0.5)(s)
    th = th + 1e-3 * np.random.default_rng(1).standard_normal(s.size)
    res = fit_probe(shape_data(s, th), (0.0, 0.5), 0.5, model="linear")
    g = res["gamma"]
    assert g["identifiable"] is False and g["ci95"][0] <= 0.05 and g["ci95"][1] >= 0.95
    assert res["mu"]["identifiable"] is True and res.ci95("mu")[1] < 5.0


def test_known_parameter_is_fixed():
    s = np.linspace(0, 1, 31)
    th = linear_probe_shape(20.0, 0.0, 0.5, 0.5)(s)
    res = fit_probe(shape_data(s, th), (0.0, 0.5), 0.5, model="linear", known={"gamma": 0.0})
    assert res["gamma"] == {"value": 0.0, "ci95": [0.0, 0.0], "identifiable": True,
                            "fixed": True, "at_bound": False}
    assert abs(res.value("mu") - 20.0) < 1e-4 * 20


# ---------------------------------------------------------------------------
# continuum data (the linear theory as an independent solver), fitted by the simulator
# ---------------------------------------------------------------------------
def test_relaxation_continuum_modes_fitted_by_simulator():
    """Two linear-theory modes (exact continuum solution) on an irregular s grid that
    misses s = 0 and 1, time in seconds: mu within 10 % and every truth inside ci95."""
    mu, gamma, tau = 50.0, 0.7, 0.4
    m1, m2 = relaxation_mode(mu, gamma, 1), relaxation_mode(mu, gamma, 2)
    rng = np.random.default_rng(5)
    s = np.sort(rng.uniform(0.02, 0.98, 25))
    t = np.linspace(0, 1.2 / m1.decay_rate, 7) * tau + 3.0
    rows = np.array([(ti, si, 0.02 * m1.theta(si, (ti - 3.0) / tau)
                      + 0.008 * m2.theta(si, (ti - 3.0) / tau)) for ti in t for si in s])
    rows[:, 2] += 2e-5 * rng.standard_normal(len(rows))
    res = fit_relaxation(shape_data(rows[:, 1], rows[:, 2], t=rows[:, 0]), model="nonlinear",
                         N=12, N_max=48)
    assert abs(res.value("mu") / mu - 1) < 0.1
    for name, true in (("mu", mu), ("gamma", gamma), ("time_scale", tau)):
        assert inside(res, name, true), (name, res[name])


def test_relaxation_new_irregular_grid_each_frame_noise_free():
    """Noise-free linear-theory relaxation on a NEW irregular s grid in every frame (as in
    validation/fit_independent.py relax_linear): the interpolation from the segment
    midpoints and the initial-shape basis leave no bias (a lean here would be a model
    error; measured: mu -0.002 %, i.e. 0.02 sigma of the noisy case)."""
    mu, gamma, tau, t_off = 50.0, 0.7, 0.4, 3.0
    m1, m2 = relaxation_mode(mu, gamma, 1), relaxation_mode(mu, gamma, 2)
    rng = np.random.default_rng(5)
    t = t_off + tau * np.linspace(0, 1.2 / m1.decay_rate, 8)
    rows = np.array([(ti, si, 0.03 * m1.theta(si, (ti - t_off) / tau)
                      + 0.01 * m2.theta(si, (ti - t_off) / tau))
                     for ti in t for si in np.sort(rng.uniform(0.015, 0.985, 25))])
    res = fit_relaxation(shape_data(rows[:, 1], rows[:, 2], t=rows[:, 0]), model="linear",
                         N=32, N_max=64, method="laplace")
    assert abs(res.value("mu") / mu - 1) < 2e-3, res.value("mu")
    assert abs(res.value("gamma") - gamma) < 2e-3, res.value("gamma")
    assert abs(res.value("time_scale") / tau - 1) < 2e-3, res.value("time_scale")


@pytest.mark.slow     # a continuum-data fit (~2 s of CPU); the relaxation one runs by default
def test_beat_continuum_fitted_quick(tmp_path):
    """As below with gamma known and N = 8 -> 16 (default run)."""
    mu, gamma, Sp, f, A = 40.0, 0.2, 3.0, 25.0, 0.05
    sol = actuation(Sp, mu, gamma, A)
    s = np.linspace(0, 1, 11)
    t = np.arange(12) / (12 * f)
    rows = np.array([(ti, si, float(sol.theta(si, 2 * np.pi * f * ti + 0.4)))
                     for ti in t for si in s])
    rows[:, 2] += 2e-4 * np.random.default_rng(3).standard_normal(len(rows))
    data = shape_data(rows[:, 1], rows[:, 2], t=rows[:, 0])
    res = fit_beat(data, f, model="nonlinear", N=8, N_max=16, known={"gamma": gamma})
    assert res.model == "nonlinear" and res.N == 16
    assert abs(res.value("mu") / mu - 1) < 0.1
    for name, true in (("mu", mu), ("Sp", Sp)):
        assert inside(res, name, true), (name, res[name])


@pytest.mark.slow
def test_beat_continuum_fitted(tmp_path):
    """The linear periodic solution (continuum), base angle read from the data, t in seconds:
    mu within 10 %, mu, gamma, Sp inside ci95."""
    mu, gamma, Sp, f, A = 40.0, 0.2, 3.0, 25.0, 0.02
    sol = actuation(Sp, mu, gamma, A)
    s = np.linspace(0, 1, 13)
    t = np.arange(16) / (16 * f)
    rows = np.array([(ti, si, float(sol.theta(si, 2 * np.pi * f * ti + 0.4)))
                     for ti in t for si in s])
    rows[:, 2] += 1e-4 * np.random.default_rng(2).standard_normal(len(rows))
    path = write_csv(tmp_path / "beat.csv", "linear beat", rows, ["t", "s", "theta"])
    res = fit_beat(path, f, model="nonlinear", N=12, N_max=24)
    assert abs(res.value("mu") / mu - 1) < 0.1
    for name, true in (("mu", mu), ("gamma", gamma), ("Sp", Sp)):
        assert inside(res, name, true), (name, res[name])
    assert abs(res.nuisance["phi"]["value"] - 0.4) < 0.01


# ---------------------------------------------------------------------------
# large amplitude: the simulator is needed
# ---------------------------------------------------------------------------
def test_large_amplitude_probe_needs_nonlinear_model():
    head, rows = probe_data(30.0, 0.5, force=(0.0, 10.0), position=0.7, n_s=31, noise=2e-3,
                            seed=4, N=160)
    data = shape_data(rows[:, 0], rows[:, 1])
    res = fit_probe(data, (0.0, 10.0), 0.7, model="auto", N=16, N_max=64)
    assert res.model == "nonlinear"
    for name, true in (("mu", 30.0), ("gamma", 0.5)):
        assert inside(res, name, true), (name, res[name])
    lin = fit_probe(data, (0.0, 10.0), 0.7, model="linear")
    assert not inside(lin, "mu", 30.0) or not inside(lin, "gamma", 0.5)
    assert res.info["linear_fit"]["parameters"]["mu"]["value"] == pytest.approx(lin.value("mu"),
                                                                               rel=1e-3)


# ---------------------------------------------------------------------------
# the command
# ---------------------------------------------------------------------------
def test_cli_synthesize_fit_json_and_plots(tmp_path, capsys):
    data = tmp_path / "probe.csv"
    assert main(["fit", "synthesize", "probe", "-o", str(data), "--mu", "20", "--gamma", "0.4",
                 "--force", "0,0.5", "--noise", "0.002", "--N", "80", "--points", "31"]) == 0
    assert main(["fit", "synthesize", "probe", "-o", str(data)]) == 2      # no overwrite
    out, plots = tmp_path / "fit.json", tmp_path / "plots"
    code = main(["fit", "probe", str(data), "--force", "0,0.5", "--position", "0.5",
                 "--json", str(out), "--plot", str(plots), "--N", "16", "--N-max", "32"])
    assert code == 0
    rep = json.loads(out.read_text())
    assert set(rep["parameters"]) == {"mu", "gamma"}
    for p in rep["parameters"].values():
        lo, hi = p["ci95"]
        assert lo <= p["value"] <= hi and isinstance(p["identifiable"], bool)
    assert rep["model"] in ("linear", "nonlinear") and rep["residual_rms"] > 0
    assert rep["correlation"]["parameters"] == ["mu", "gamma"]
    for name in ("fit_waveforms.png", "fit_residuals.png", "fit_correlation.png"):
        assert (plots / name).stat().st_size > 5000
    text = capsys.readouterr().out
    assert "mu" in text and "95%" in text


@pytest.mark.slow     # a nonlinear relaxation fit N = 12..48 through the CLI (~13 s of CPU)
def test_cli_relaxation_positions(tmp_path):
    data = tmp_path / "relax.csv"
    assert main(["fit", "synthesize", "relaxation", "-o", str(data), "--mu", "5",
                 "--arc", "0.4", "--positions", "--N", "160", "--points", "21", "--times", "6",
                 "--time-scale", "2", "--noise", "1e-3"]) == 0
    out = tmp_path / "r.json"
    assert main(["fit", "relaxation", str(data), "--json", str(out), "--N", "12",
                 "--N-max", "48", "--quiet"]) == 0
    rep = json.loads(out.read_text())
    assert rep["data_columns"] == "x,y"
    ts = rep["parameters"]["time_scale"]
    assert ts["ci95"][0] <= 2.0 <= ts["ci95"][1]


@pytest.mark.slow
@pytest.mark.parametrize("experiment", ["probe", "relaxation", "beat"])
def test_nonlinear_coverage_validation(experiment):
    """validation/fit_coverage.py: simulator data (large amplitude; the beat small), 20
    noise draws, profile-likelihood intervals."""
    from counterbend.validation._coverage import coverage_consistent
    from counterbend.validation.fit_coverage import run
    out = run(experiment, 20)
    # 17 of 20 happens in 7.5 % of honest runs: judge the count by the binomial law
    for name, fraction in out["coverage"].items():
        assert coverage_consistent(round(fraction * 20), 20), (name, out)


@pytest.mark.slow
def test_independent_solver_validation():
    """validation/fit_independent.py --quick: data from the linear continuum theory and
    the simulator at N = 400 (Radau), x,y and theta, fitted with the defaults; four noise
    realisations per case (one cannot fail an honest 95 % interval)."""
    from counterbend.validation.fit_independent import main as independent
    assert independent(["--quick", "--seeds", "4"]) == 0
