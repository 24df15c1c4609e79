"""Smoke test of the validation suite (validation/suite.py): a tiny run writes a
complete report. The suite itself (--quick / full) is not part of the test run."""
import json
import os

import pytest

suite = pytest.importorskip("counterbend.validation.suite")


@pytest.mark.slow     # a validation run (~6 s of CPU); the entry point's wiring runs by default
def test_smoke_suite_writes_a_complete_report(tmp_path):
    out = tmp_path / "report"
    summary = suite.run_suite(str(out), smoke=True)
    for name in ("report.md", "summary.json", "raw.json", "small_amplitude_actuation.csv",
                 "small_amplitude_relaxation.csv", "amplitude_sweep.csv", "work_precision.csv",
                 "extreme_cases.json", "cost_scaling.csv", "error_bars.csv", "motors.csv",
                 "s1_profiles.png", "s1_errors.png",
                 "s1_relaxation.png", "s2_amplitude.png", "s3_work_precision.png", "s5_cost.png"):
        assert (out / name).is_file(), name
    with open(out / "summary.json") as fh:
        on_disk = json.load(fh)
    assert on_disk["sections"].keys() == summary["sections"].keys()
    S = summary["sections"]
    assert set(S) == {"small_amplitude", "amplitude", "work_precision", "extreme", "cost",
                      "error_bars", "motors"}
    for key, sec in S.items():
        assert sec["failed"] is False, (key, sec.get("reason"))
    # headline figures the issue asks for
    s1 = S["small_amplitude"]
    assert s1["N"] and s1["rtol"] and s1["max_err_upsilon"] < 0.1
    assert s1["median_order_upsilon"] is not None
    for pt in S["work_precision"]["points"]:
        assert {"N", "rtol", "solver", "wall_s", "error"} <= set(pt)
    assert set(S["work_precision"]["recommendation"]) == {"0.01", "0.001", "0.0001"}
    for case in S["extreme"]["cases"]:
        assert "finished" in case and "wall_s" in case
        if not case["finished"]:
            assert case.get("reason")
    assert S["cost"]["exponent"] is not None
    eb = S["error_bars"]
    assert eb["passed"] is True and eb["failures"] == [] and eb["observables"] == 3
    assert 0 < eb["worst_ratio"] <= 3.0 and eb["worst_upsilon_relative_error"] < 1e-2
    assert any(h.startswith("Error bars (3 observables") and "check passed" in h
               for h in summary["headlines"])
    mo = S["motors"]
    assert mo["passed"] is True and mo["failures"] == [] and mo["cases"] == 1
    assert mo["worst_power_residual"] < 1e-6 and mo["hopf"] != ["-"]
    report = (out / "report.md").read_text()
    for word in ("date", "numpy", "scipy", "Small-amplitude", "Work–precision", "Cost scaling",
                 "## 6. Error bars", "**Check passed:**"):
        assert word in report
    # every image the report names exists
    import re
    for img in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report):
        assert os.path.isfile(out / img), img


def test_main_parses_quick_and_out(tmp_path, monkeypatch):
    seen = {}

    def fake(out_dir, quick=False, smoke=False, sections=None):
        seen.update(out_dir=out_dir, quick=quick, smoke=smoke)
        return {"headlines": []}

    monkeypatch.setattr(suite, "run_suite", fake)
    assert suite.main(["--quick", "--out", str(tmp_path)]) == 0
    assert seen == dict(out_dir=str(tmp_path), quick=True, smoke=False)


def test_error_bar_section_fails_on_a_tampered_reference(tmp_path, monkeypatch, capsys):
    """The error-bar check can fail: a reference twice the true Upsilon_x (some 25x the
    estimate at N = 32, whose levels 8, 16, 32 are pre-asymptotic: what a far too small
    error bar would look like) fails it, in the report, the summary and the exit status
    of the command."""
    from counterbend.validation import error_estimate as ee
    honest = ee.reference

    def tampered(*args, **kw):
        ref = honest(*args, **kw)
        v, u = ref["upsilon_x"]
        return dict(ref, upsilon_x=(2.0 * v, u))

    monkeypatch.setattr(ee, "reference", tampered)
    out = tmp_path / "report"
    assert suite.main(["--smoke", "--only", "error_bars", "--out", str(out)]) == 1
    assert "checks failed: error_bars" in capsys.readouterr().out
    with open(out / "summary.json") as fh:
        eb = json.load(fh)["sections"]["error_bars"]
    assert eb["failed"] is False and eb["passed"] is False
    assert len(eb["failures"]) == 1 and "upsilon_x" in eb["failures"][0]
    report = (out / "report.md").read_text()
    assert "**Check FAILED:**" in report and "**FAILED**" in report
    assert "check FAILED" in report                     # the headline


def test_error_bar_section_checks_against_the_continuum_too(tmp_path, monkeypatch):
    """Full mode also compares with the independent continuum reference; an off one fails
    the check (here a stand-in continuum at twice the true Upsilon_x, for speed)."""
    from counterbend.validation import continuum_reference, error_estimate as ee
    monkeypatch.setitem(suite.SMOKE, "s6_continuum", True)

    def off(Sp, mu, gamma, amplitude):
        ref = ee.reference(Sp, mu, gamma, N=suite.SMOKE["s6_ref_N"])
        v, u = ref["upsilon_x"]
        return dict(ref, upsilon_x=(2.0 * v, u))

    monkeypatch.setattr(continuum_reference, "converged", off)
    summary = suite.run_suite(str(tmp_path / "r"), smoke=True, sections=["error_bars"])
    eb = summary["sections"]["error_bars"]
    assert eb["passed"] is False and "against the continuum" in eb["failures"][0]
    report = (tmp_path / "r" / "report.md").read_text()
    assert "vs continuum" in report and "independent continuum solution" in report
