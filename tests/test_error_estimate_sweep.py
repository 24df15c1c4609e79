"""Sweeps with error bars: ``[numerics] error_estimate = true`` (or ``counterbend sweep
--error-estimate``) records every case's extrapolated values with ``<name>_error`` and
``<name>_regime``; batched cases (their coarse levels one more batch) give the numbers of
find_periodic / simulate with error_estimate=True one at a time."""
import math

import numpy as np
import pytest

from counterbend.nonlinear import Actuation, BundleParameters, find_periodic, simulate
from counterbend.nonlinear.cli import main
from counterbend.nonlinear.sweep import SweepFileError, load_sweep_text
from counterbend.nonlinear.sweep.observables import _spec as _spec_of
from counterbend.nonlinear.sweep.observables import run_case, run_cases

pytestmark = pytest.mark.filterwarnings("ignore::counterbend.nonlinear.units.ParameterWarning")

DRIVEN = """base = "actuation"
[axes]
"bundle.Sp" = [2.0, 4.0]
[bundle]
mu = 100.0
[scene]
amplitude = 0.3
[numerics]
N = 32
{extra}
"""


def _spec(text, **kw):
    return load_sweep_text(text, "s.toml", **kw)


def test_batched_cases_are_find_periodic_with_error_bars_one_at_a_time():
    spec = _spec(DRIVEN.format(extra="error_estimate = true"))
    assert spec.error_estimate
    for k in ("upsilon_x_error", "upsilon_x_regime", "tip_amplitude_error", "tip_phase_regime"):
        assert k in spec.observables
    payloads = [spec.payload(i) for i in range(spec.n_cases)]
    batched = run_cases(payloads)
    alone = [run_case(p) for p in payloads]
    for i, (b, a) in enumerate(zip(batched, alone)):
        assert not isinstance(b, BaseException), b
        for k in spec.observables:
            if k in ("wall_s",):
                continue
            if isinstance(a[k], str):
                assert a[k] == b[k], k
            else:
                np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        # and the public find_periodic with error bars says the same
        Sp = spec.case_values(i)["bundle.Sp"]
        res, _ = find_periodic(BundleParameters(mu=100.0, Sp=Sp),
                               Actuation(amplitude=0.3, start="linear"), N=32, rtol=1e-6,
                               atol=1e-8, tol=3e-5 * 0.3, n_frames=2, error_estimate=True)
        assert b["upsilon_x"] == res.upsilon_x
        assert b["upsilon_x_error"] == res.estimated_error["upsilon_x"]
        assert b["tip_amplitude"] == res.scene_output["tip_amplitude"]
        assert b["tip_phase_error"] == res.estimated_error["tip_phase"]
        assert b["upsilon_x_regime"] == res.error_estimate.estimates["upsilon_x"].regime
        assert b["upsilon_x_error"] > 0 and math.isfinite(b["upsilon_x_deviation"])


def test_simulate_route_cases_carry_their_error_bars():
    """Probe (a stop rule: one at a time) and relaxation (its frames' energies)."""
    probe = _spec("""base = "probe"
[axes]
"scene.position" = [0.5, 1.0]
[numerics]
N = 32
error_estimate = true
""")
    for i in range(probe.n_cases):
        out = run_case(probe.payload(i))
        case = _spec_of(probe.payload(i))              # the case's parsed scene file
        res = simulate(case.params, case.scene, N=32, rtol=case.rtol, atol=case.atol,
                       n_frames=2, observables=(), error_estimate=True)
        assert out["counterbend_ratio"] == res.scene_output["counterbend_ratio"]
        assert out["counterbend_ratio_error"] == res.estimated_error["counterbend_ratio"]
        assert out["tip_angle"] == res.scene_output["tip_angle"]
        assert out["tip_angle_error"] == res.estimated_error["tip_angle"] > 0
    relax = _spec("""base = "relaxation"
[axes]
"bundle.mu" = [0.0, 100.0]
[numerics]
N = 32
error_estimate = true
""")
    got = run_cases([relax.payload(i) for i in range(relax.n_cases)])
    for out in got:
        assert not isinstance(out, BaseException), out
        assert out["tip_angle_error"] > 0 and out["tip_angle_regime"]


@pytest.mark.slow     # five sweeps with error bars (~8 s of CPU)
def test_the_command_line_flag_and_the_file_key_give_the_same_file(tmp_path, capsys):
    xr = pytest.importorskip("xarray")
    plain = tmp_path / "plain.toml"
    plain.write_text(DRIVEN.format(extra=""))
    keyed = tmp_path / "keyed.toml"
    keyed.write_text(DRIVEN.format(extra="error_estimate = true"))
    a, b, c = (str(tmp_path / n) for n in ("a.nc", "b.nc", "c.nc"))
    assert main(["sweep", str(plain), "-o", a, "--workers", "1", "--quiet",
                 "--error-estimate"]) == 0
    assert main(["sweep", str(keyed), "-o", b, "--workers", "1", "--quiet"]) == 0
    assert main(["sweep", str(plain), "-o", c, "--workers", "1", "--quiet"]) == 0
    with xr.open_dataset(a) as da, xr.open_dataset(b) as db, xr.open_dataset(c) as dc:
        assert da.attrs["error_estimate"] == db.attrs["error_estimate"] == 1
        assert dc.attrs["error_estimate"] == 0 and "upsilon_x_error" not in dc
        for k in ("upsilon_x", "upsilon_x_error", "tip_amplitude", "tip_phase_error"):
            np.testing.assert_array_equal(da[k].values, db[k].values, err_msg=k)
        assert da["upsilon_x_regime"].values.tolist() == db["upsilon_x_regime"].values.tolist()
        # N = 32 at mu = 100: levels 8, 16, 32 do not resolve the boundary layer yet
        assert all(r == "asymptotic" or r.startswith("pre-asymptotic (observed order")
                   for r in da["upsilon_x_regime"].values.ravel())
        assert da["upsilon_x_error"].dims == ("Sp",)
        assert "extrapolated" in da["upsilon_x_error"].attrs["long_name"]
        assert np.all(da["upsilon_x_error"].values > 0)
        # the extrapolated value is not the plain run's
        assert np.all(da["upsilon_x"].values != dc["upsilon_x"].values)
    # a sweep with error bars is resumed with them (and one without, without)
    assert main(["sweep", str(plain), "-o", a, "--resume", "--quiet"]) == 2
    assert "holds the sweep with error bars; resume it with --error-estimate" in \
        capsys.readouterr().err
    assert main(["sweep", str(plain), "-o", a, "--resume", "--quiet", "--error-estimate"]) == 0
    assert main(["sweep", str(plain), "-o", c, "--resume", "--quiet", "--error-estimate"]) == 2
    assert "without error bars" in capsys.readouterr().err


def test_bad_error_estimate_sweeps_are_refused_naming_the_key():
    with pytest.raises(SweepFileError, match="error_estimate"):
        _spec(DRIVEN.format(extra="error_estimate = true").replace("N = 32", "N = 12"))
    with pytest.raises(SweepFileError, match="numerics.error_estimate"):
        _spec(DRIVEN.format(extra="") + '[[zip]]\n"numerics.error_estimate" = [true, false]\n'
              '"scene.amplitude" = [0.1, 0.2]\n')
    with pytest.raises(SweepFileError, match="error_estimate"):
        _spec(DRIVEN.format(extra='error_estimate = "yes"'))
    # the plain sweep records no error variables
    assert not [k for k in _spec(DRIVEN.format(extra="")).observables if "_error" in k]
