"""The fit's 95 % intervals: profile likelihood (checked against a brute-force profile),
the mu interval when gamma is unidentifiable (union over gamma), MCMC (if emcee is
installed), and the interval options' errors."""
import json
import math
import sys

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from counterbend.nonlinear.cli import main
from counterbend.nonlinear.fitting import (ProbeProblem, build_result, compute_intervals,
                                           estimate, fit_probe, shape_data)
from counterbend.nonlinear.fitting.profile import GAMMA_GRID
from counterbend.nonlinear.scenes.probe import linear_probe_shape

S = np.linspace(0, 1, 21)
FORCE, POSITION = (0.0, 1.0), 0.6


def probe(mu, gamma, noise, seed):
    th = linear_probe_shape(mu, gamma, POSITION, FORCE[1])(S)
    return shape_data(S, th + noise * np.random.default_rng(seed).standard_normal(S.size))


def brute_deviance(res, mu_x=None, gamma=None):
    """min over the clamp angle (1-D) and over a fine grid of the other parameter of the
    RSS, minus the optimum, over s^2: the profile deviance without any approximation."""
    pb, st = res.estimate.problem, res.estimate.final
    s2 = st.rss / st.dof * (1 + st.rho) / (1 - st.rho)
    mus = [mu_x] if mu_x is not None else np.linspace(0.0, 5.0, 501)
    gammas = [gamma] if gamma is not None else np.linspace(0.0, 1.0, 201)
    best = math.inf
    for m in mus:
        for g in gammas:
            def rss(alpha):
                r = pb.residuals(np.array([m, g, alpha]), 0, "linear")
                return float(r @ r)
            best = min(best, minimize_scalar(rss, bracket=(st.x[2] - 0.01, st.x[2] + 0.01)).fun)
    return (best - st.rss) / s2


def test_profile_interval_is_the_profile_likelihood():
    """A weakly determined probe (mu = 10, gamma = 0.2, noise 3e-3 over 21 points): the
    log-likelihood is far from quadratic, the Laplace interval of mu is 3x too low at its
    lower end; the reported ci95 is the profile's: the brute-force deviance is 1.96^2 at
    each end that is not a bound."""
    res = fit_probe(probe(10.0, 0.2, 3e-3, 1), FORCE, POSITION, model="linear")
    assert res.info["interval_method"] == "profile"
    assert "profile likelihood" in res.info["interval"]
    lo, hi = res.ci95("mu")
    lo_l, hi_l = res["mu"]["ci95_laplace"]
    assert lo > lo_l + 1.0                      # profile and Laplace differ here ...
    assert lo <= 10.0 <= hi
    for v in (lo, hi):                          # ... and the profile is right
        assert brute_deviance(res, mu_x=math.log1p(v)) == pytest.approx(1.959964 ** 2, abs=0.1)
    g_lo, g_hi = res.ci95("gamma")
    assert g_lo == 0.0
    assert brute_deviance(res, gamma=g_hi) == pytest.approx(1.959964 ** 2, abs=0.1)


def test_profile_equals_laplace_for_a_nearly_linear_fit():
    res = fit_probe(probe(30.0, 0.5, 2e-4, 2), FORCE, POSITION, model="linear")
    for name in ("mu", "gamma"):
        (lo, hi), (lo_l, hi_l) = res.ci95(name), res[name]["ci95_laplace"]
        assert (hi - lo) == pytest.approx(hi_l - lo_l, rel=0.03), name
    assert res.info["interval_details"]["evaluations"] < 60


def _fit_within(data, gamma_range, method):
    """A fit whose gamma is confined to ``gamma_range`` while it is fitted (start in the
    middle of it), then given gamma's whole range [0, 1] back for its intervals: where
    the fit leaves gamma is then known by construction, not by where an optimiser on
    this CPU happens to land."""
    pb = ProbeProblem(data, FORCE, POSITION)
    j = pb.free.index("gamma")
    start = pb.start()
    pb.start = lambda: {**start, "mu": 0.0, "gamma": sum(gamma_range) / 2}
    lo, hi = pb.bounds()
    lo[j], hi[j] = gamma_range
    pb.bounds = lambda: (lo.copy(), hi.copy())
    est = estimate(pb, model="linear")
    del pb.bounds                                    # the class's bounds: gamma in [0, 1]
    assert gamma_range[0] <= est.final.x[j] <= gamma_range[1]
    assert tuple(pb.bounds()[k][j] for k in (0, 1)) == (0.0, 1.0)
    return build_result(est, None, compute_intervals(est, method))


@pytest.mark.parametrize("method", ["profile", "laplace"])
def test_mu_interval_does_not_depend_on_where_gamma_lands(method):
    """mu = 0: gamma is not identifiable (it changes nothing at mu = 0), so a fit may
    leave it anywhere in [0, 1].  Two fits made to leave it apart (gamma <= 0.1 and
    gamma >= 0.9) must give the same mu interval: the union over gamma's range, covering
    the fits with gamma known to be 0 and 1."""
    data = probe(0.0, 0.5, 5e-3, 3)
    a, b = _fit_within(data, (0.0, 0.1), method), _fit_within(data, (0.9, 1.0), method)
    assert abs(a.value("gamma") - b.value("gamma")) >= 0.8        # apart by construction
    for r in (a, b):
        assert r["gamma"]["identifiable"] is False
        assert r.info["interval_details"]["gamma_grid"]["grid"] == list(GAMMA_GRID)
        assert r.ci95("mu")[0] == 0.0
    assert a.ci95("mu")[1] == pytest.approx(b.ci95("mu")[1], rel=0.02)
    for g in (0.0, 1.0):
        known = fit_probe(data, FORCE, POSITION, model="linear", known={"gamma": g},
                          method=method)
        assert a.ci95("mu")[1] >= 0.98 * known.ci95("mu")[1], (g, known.ci95("mu"))
    # the interval at the fitted gamma alone depends on where gamma was left (the union
    # is what makes the reported one not): the fit left at gamma <= 0.1 gives less
    assert a["mu"]["ci95_laplace"][1] < 0.9 * a.ci95("mu")[1]


def test_mcmc_interval_matches_profile():
    pytest.importorskip("emcee")
    data = probe(30.0, 0.5, 2e-3, 4)
    prof = fit_probe(data, FORCE, POSITION, model="linear")
    mc = fit_probe(data, FORCE, POSITION, model="linear", method="mcmc", mcmc_steps=400)
    assert mc.info["interval_method"] == "mcmc"
    det = mc.info["interval_details"]
    assert 0.15 < det["acceptance_fraction"] < 0.8 and det["evaluations"] > 1000
    for name in ("mu", "gamma"):
        (lo, hi), (plo, phi) = mc.ci95(name), prof.ci95(name)
        w = phi - plo
        assert abs(lo - plo) < 0.25 * w and abs(hi - phi) < 0.25 * w, (name, mc.ci95(name),
                                                                         prof.ci95(name))


def test_mcmc_without_emcee_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "emcee", None)              # import emcee fails
    path = tmp_path / "p.csv"
    d = probe(30.0, 0.5, 2e-3, 4)
    path.write_text("s,theta\n" + "".join(f"{a},{b}\n" for a, b in zip(d.s, d.theta)))
    code = main(["fit", "probe", str(path), "--force", "0,1", "--position", "0.6",
                 "--method", "mcmc", "--model", "linear"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "counterbend[mcmc]" in err[0], err


def test_interval_options_checked():
    data = probe(30.0, 0.5, 2e-3, 4)
    with pytest.raises(ValueError, match="method must be one of profile, laplace, mcmc"):
        fit_probe(data, FORCE, POSITION, method="bootstrap")
    with pytest.raises(ValueError, match="mcmc steps must be an integer >= 20"):
        fit_probe(data, FORCE, POSITION, method="mcmc", mcmc_steps=5)


def test_cli_method_laplace_in_json(tmp_path):
    path, out = tmp_path / "p.csv", tmp_path / "o.json"
    d = probe(30.0, 0.5, 2e-3, 4)
    path.write_text("s,theta\n" + "".join(f"{a},{b}\n" for a, b in zip(d.s, d.theta)))
    assert main(["fit", "probe", str(path), "--force", "0,1", "--position", "0.6",
                 "--method", "laplace", "--model", "linear", "--json", str(out),
                 "--quiet"]) == 0
    rep = json.loads(out.read_text())
    assert rep["interval_method"] == "laplace"
    mu = rep["parameters"]["mu"]
    assert mu["ci95"] == mu["ci95_laplace"]


def test_linear_probe_shape_accurate_at_small_mu():
    """The exponential form cancels terms ~ F/mu: below MU_SERIES the shape is
    interpolated in mu, so d theta / d mu stays finite and smooth down to mu -> 0 (it was
    off by 2e-2 at mu = 1e-14, which broke the fits' Jacobians at mu ~ 0)."""
    s = np.linspace(0, 1, 11)
    t0 = linear_probe_shape(0.0, 0.25, 0.6, 1.0)(s)
    slope = (linear_probe_shape(1e-3, 0.25, 0.6, 1.0)(s) - t0) / 1e-3
    for mu in (1e-14, 1e-10, 1e-6, 9.9e-5, 1.01e-4):
        d = (linear_probe_shape(mu, 0.25, 0.6, 1.0)(s) - t0) / mu
        assert np.max(np.abs(d - slope)) < 2e-4 + 1e-9 / mu, mu
