"""Graded segment grids (nonlinear/grid.py): the map, its options and range checks, the
uniform grid unchanged, the graded terms against finite differences, and second order
against the linear theory at mu = 1000 where the uniform grid is not yet there."""
import math

import numpy as np
import pytest
from dense_reference import hessian

from counterbend.linear import actuation
from counterbend.nonlinear import Actuation, BundleParameters, TransverseDrive, simulate
from counterbend.nonlinear import grid as G
from counterbend.nonlinear.cli import main
from counterbend.nonlinear.h5md import load
from counterbend.nonlinear.model import BundleModel
from counterbend.nonlinear.scenefile import load_scene_text
from counterbend.nonlinear import find_periodic
from counterbend.nonlinear.simulation import InputError
from counterbend.nonlinear.terms import Bending, Sliding


# -- the map --------------------------------------------------------------------------
def test_graded_map_is_smooth_symmetric_and_the_same_at_half_n():
    h = G.segment_grid(80, "graded", 1000.0, 12.0)
    assert h.shape == (80,) and np.all(h > 0) and abs(h.sum() - 1) < 1e-14
    np.testing.assert_allclose(h, h[::-1], rtol=1e-9)               # base and tip alike
    assert 9.0 < h.max() / h.min() < 13.0                          # about the ratio asked
    # a smooth image of a uniform grid: neighbouring lengths differ by O(h^2)
    assert np.max(np.abs(np.diff(h))) < 10 * np.max(h) / 80
    # N/2 is the same map sampled at every other joint (Richardson at N/2 stays valid)
    s80 = G.graded_joints(80, 12.0, G.layer_width(1000.0))
    s40 = G.graded_joints(40, 12.0, G.layer_width(1000.0))
    np.testing.assert_allclose(s40, s80[::2], atol=1e-15)
    d = G.layer_width(1000.0)                      # with an interior layer point too
    np.testing.assert_allclose(G.graded_joints(40, 12.0, d, (0.3,)),
                               G.graded_joints(80, 12.0, d, (0.3,))[::2], atol=1e-15)
    # shorter segments in the layers of width ~ mu^-1/2 than in the middle
    assert h[0] < h[40] / 8


def test_auto_grid_is_uniform_at_small_mu_and_continuous_in_mu():
    for mu in (0.0, 10.0, 100.0):
        assert G.segment_grid(40, "auto", mu) is None and G.grid_ratio("auto", mu) == 1.0
    assert G.grid_ratio("auto", 1000.0) == G.GRADING_DEFAULT
    assert G.auto_grading(1e4) == pytest.approx(G.GRADING_DEFAULT * 10 ** 0.2)
    assert G.auto_grading(1e12) == G.GRADING_RANGE[1]
    mus = np.geomspace(100.0, 1e5, 600)
    r = np.array([G.auto_grading(m) for m in mus])
    assert np.all(np.diff(r) > 0) and np.max(np.abs(np.diff(r))) < 0.2      # no jump
    # C^1 where the pieces meet: one-sided slopes (in log mu) agree
    for m0 in (100.0, 1000.0, 1e4):
        lo = (G.auto_grading(m0) - G.auto_grading(m0 / 1.0001)) / math.log(1.0001)
        hi = (G.auto_grading(m0 * 1.0001) - G.auto_grading(m0)) / math.log(1.0001)
        assert abs(hi - lo) < 1e-2 * max(1.0, abs(hi))
    assert G.segment_grid(40, "uniform", 1e4) is None
    assert G.grid_ratio("auto", 10.0, 5.0) == 5.0          # a grading makes "auto" graded


@pytest.mark.parametrize("grid,grading,name", [
    ("chebyshev", None, "grid"), (3, None, "grid"), (None, None, "grid"),
    ("graded", 0.5, "grading"), ("graded", 101.0, "grading"), ("graded", math.nan, "grading"),
    ("graded", True, "grading"), ("graded", "6", "grading"), ("uniform", 4.0, "grid")])
def test_bad_grid_options_give_one_line_naming_the_field(grid, grading, name):
    with pytest.raises(ValueError) as info:
        G.check_grid(grid, grading)
    msg = str(info.value)
    assert msg.startswith(name) and "\n" not in msg
    with pytest.raises(InputError) as info:
        simulate(BundleParameters(mu=10.0, Sp=4.0), Actuation(periods=0.1), N=10, grid=grid,
                 grading=grading)
    assert info.value.key == name
    with pytest.raises(InputError):
        find_periodic(BundleParameters(mu=10.0, Sp=4.0), Actuation(), N=10, grid=grid,
                      grading=grading)


# -- the uniform grid is unchanged -----------------------------------------------------
def test_uniform_terms_keep_the_closed_forms_exactly():
    N, mu, gamma = 17, 300.0, 0.4
    h = 1.0 / N
    Hb = Bending(N).hessian(None, None)
    assert Hb.diag[0] == 3.0 / h and Hb.diag[-1] == 1.0 / h and np.all(Hb.diag[1:-1] == 2.0 / h)
    assert np.all(Hb.off == -1.0 / h)
    Hs = Sliding(N, mu, gamma).hessian(None, None)
    assert np.all(Hs.diag == mu * h)
    np.testing.assert_allclose(Hs.dense(), mu * h * np.eye(N) - mu * gamma * h * h, rtol=1e-14,
                               atol=1e-14 * mu * h)
    th = np.random.default_rng(1).normal(size=N)
    d, d0 = Sliding(N, mu, gamma).displacement(th, 0.3)
    assert d0 == pytest.approx(-gamma * np.mean(th - 0.3), rel=1e-14)


def test_default_run_below_mu_100_is_the_uniform_run():
    p = BundleParameters(mu=100.0, gamma=0.3, Sp=4.0)
    a = simulate(p, Actuation(amplitude=0.05, periods=0.5), N=20, n_frames=5)
    b = simulate(p, Actuation(amplitude=0.05, periods=0.5), N=20, n_frames=5, grid="uniform")
    assert a.segment_lengths is None and np.array_equal(a.theta, b.theta)
    np.testing.assert_array_equal(a.s, (np.arange(20) + 0.5) / 20)


# -- graded terms: energy, gradient, Hessian (the hinged reduced energy too) -------------
@pytest.mark.parametrize("gamma", [0.0, 0.6])
def test_hinged_graded_reduced_energy_gradient_and_hessian(gamma):
    """Hinged base on a graded grid: theta_b minimises U (dU/dtheta_b = 0), the model's
    gradient is that of the reduced energy and its Hessian the Schur complement."""
    N, mu, t = 13, 400.0, 0.0
    m = BundleModel(N, mu, gamma, 1.0, 0.5, None, hinged=True,
                    lengths=G.segment_grid(N, "graded", mu, 8.0))
    th = np.random.default_rng(4).normal(size=N) * 0.4 + np.linspace(0, 1, N)
    U = lambda x: sum(m.energies(t, x))
    eps = 1e-5
    E = np.eye(N)
    tb = m.base_tangent(t, th)
    for dt in (-1e-4, 1e-4):                       # theta_b is the minimiser
        base = lambda b: sum(BundleModel(N, mu, gamma, 1.0, 0.5, lambda s: b,
                                         lengths=m.h).energies(t, th))
        assert base(tb + dt) > base(tb)
    g = m.gradient(t, th)
    gfd = np.array([(U(th + eps * e) - U(th - eps * e)) / (2 * eps) for e in E])
    np.testing.assert_allclose(g, gfd, atol=1e-6 * np.abs(g).max())
    Hfd = np.array([(m.gradient(t, th + eps * e) - m.gradient(t, th - eps * e)) / (2 * eps)
                    for e in E]).T
    np.testing.assert_allclose(hessian(m, t, th), Hfd, atol=1e-6 * np.abs(Hfd).max())


# -- runs on a graded grid ----------------------------------------------------------------
def _periodic_errors(mu, gamma, Sp, N, grid, A=1e-3):
    """(relative error of Upsilon_x, max_s |A_nl - A_lin|/A) of the periodic state."""
    lin = actuation(Sp, mu, gamma, A)
    p = BundleParameters(mu=mu, gamma=gamma, Sp=Sp)
    res, info = find_periodic(p, Actuation(amplitude=A, start="linear"), N=N, rtol=1e-10,
                              atol=1e-10 * A, tol=1e-7 * A, n_frames=2, grid=grid,
                              method="ChainBDF")
    assert info.converged
    amp = np.abs(np.asarray(lin.amplitude_profile(res.s), float))
    ups = float(lin.propulsive_force())
    return abs(res.upsilon_x / ups - 1), float(np.max(np.abs(res.harmonic_amplitude - amp))) / A


def test_graded_grid_is_second_order_at_mu_1000_where_uniform_is_not_yet():
    """Small amplitude, mu = 1000, gamma = 1, Sp = 8 (the worst case of the validation
    table): the default grid reaches 0.5 % on Upsilon_x at N = 80 at second order; the
    uniform grid is off by 4 %."""
    e40, a40 = _periodic_errors(1000.0, 1.0, 8.0, 40, "auto")
    e80, a80 = _periodic_errors(1000.0, 1.0, 8.0, 80, "auto")
    assert e80 <= 5e-3 and a80 <= 5e-3
    assert math.log2(e40 / e80) > 1.9 and math.log2(a40 / a80) > 1.7
    u80, ua80 = _periodic_errors(1000.0, 1.0, 8.0, 80, "uniform")
    assert u80 > 3e-2 and ua80 > 1e-2 and u80 > 5 * e80


def test_graded_run_observables_use_the_true_segment_positions(tmp_path):
    p = BundleParameters(mu=1000.0, gamma=0.5, Sp=4.0)
    path = tmp_path / "g.h5"
    res = simulate(p, Actuation(amplitude=0.2, periods=1.0), N=24, n_frames=9, output=str(path))
    h = res.segment_lengths
    assert h is not None and h.max() / h.min() > 8
    np.testing.assert_allclose(res.s, np.cumsum(h) - h / 2)
    seg = np.linalg.norm(np.diff(res.positions, axis=1), axis=2)       # joint to joint
    np.testing.assert_allclose(seg, np.broadcast_to(h, seg.shape), rtol=1e-12)
    th = res.theta[-1]
    np.testing.assert_allclose(res.positions[-1, -1], [np.sum(h * np.cos(th)),
                                                        np.sum(h * np.sin(th))], atol=1e-14)
    # the file carries the grid; an independent reader (plain h5py) sees it too
    back = load(str(path))
    np.testing.assert_array_equal(back.segment_lengths, h)
    np.testing.assert_array_equal(back.s, res.s)
    import h5py
    with h5py.File(path, "r") as f:
        assert f["parameters"].attrs["grid"] == "auto"
        assert f["parameters"].attrs["grading"] == G.GRADING_DEFAULT
        np.testing.assert_array_equal(f["parameters/segment_lengths"][()], h)


def test_compiled_bdf_on_a_graded_grid_equals_chainbdf():
    p = BundleParameters(mu=1000.0, gamma=0.3, Sp=4.0)
    scene = Actuation(amplitude=0.05, periods=1.0)
    a = simulate(p, scene, N=30, method="ChainBDF", n_frames=11)
    b = simulate(p, scene, N=30, method="CompiledBDF", n_frames=11)
    assert a.segment_lengths is not None
    np.testing.assert_allclose(b.theta, a.theta, atol=1e-12)
    assert b.stats.steps == a.stats.steps


def test_hinged_transverse_drive_runs_graded_and_converges():
    """The hinged, moving base on a graded grid: the tip harmonic converges at second order."""
    p = BundleParameters(mu=1000.0, gamma=0.0, Sp=4.0)
    tips = []
    for N in (20, 40, 80):
        res, _ = find_periodic(p, TransverseDrive(amplitude=0.01, base="hinged", start="linear"),
                               N=N, rtol=1e-10, atol=1e-13, tol=1e-9, n_frames=2,
                               grid="graded", grading=8.0)
        tips.append(res.scene_output["tip_amplitude"])
    d1, d2 = abs(tips[1] - tips[0]), abs(tips[2] - tips[1])
    assert d1 / d2 > 3.0


# -- scene files and the CLI ------------------------------------------------------------------
SCENE = """[bundle]
mu = 1000.0
gamma = 0.0
Sp = 4.0
[scene]
kind = "actuation"
amplitude = 0.05
periods = 0.05
[numerics]
N = 12
{extra}
[output]
frames = 3
"""


def test_scene_file_grid_keys():
    spec = load_scene_text(SCENE.format(extra='grid = "graded"\ngrading = 3.0'), "g.toml")
    assert (spec.grid, spec.grading) == ("graded", 3.0)
    assert spec.simulate_kwargs()["grading"] == 3.0
    spec = load_scene_text(SCENE.format(extra=""), "g.toml")
    assert (spec.grid, spec.grading) == ("auto", None)
    spec = load_scene_text(SCENE.format(extra="grading = 3.0"), "g.toml")    # auto + ratio
    assert (spec.grid, spec.grading) == ("auto", 3.0)
    for extra, where in (('grid = "fine"', "[numerics] grid"), ("grading = 0.5", "[numerics] grading"),
                         ('grid = "uniform"\ngrading = 3.0', "[numerics] grid"),
                         ('grid = "graded"\ngrading = 500.0', "[numerics] grading")):
        with pytest.raises(ValueError) as info:
            load_scene_text(SCENE.format(extra=extra), "g.toml")
        assert where in str(info.value) and "\n" not in str(info.value)


def test_cli_grid_flags(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE.format(extra=""))
    out = tmp_path / "s.h5"
    assert main(["run", str(scene), "-o", str(out), "--quiet", "--grid", "graded",
                 "--grading", "3"]) == 0
    back = load(str(out))
    np.testing.assert_allclose(back.segment_lengths, G.segment_grid(12, "graded", 1000.0, 3.0))
    for argv, field in ((["--grid", "fine"], "--grid"), (["--grading", "0.1"], "--grading"),
                        (["--grid", "uniform", "--grading", "3"], "--grid")):
        code = main(["run", str(scene), "-o", str(tmp_path / "x.h5"), "--quiet", *argv])
        err = capsys.readouterr().err.strip()
        assert code == 2 and field in err and "\n" not in err and "Traceback" not in err


def test_probe_on_a_graded_grid_balances_and_converges_to_the_linear_shape():
    """The probe at mu = 1000: the load makes a third layer of width mu^-1/2 at s_p, which
    the grid refines too (Probe.layer_points). The exact discrete moment balance holds on
    the graded grid, and it is second order towards the linear static shape, ten times
    closer than the uniform grid (measured errors at N = 40, 80, 160: uniform 4.2e-2,
    1.5e-2, 4.3e-3; graded 5.2e-3, 1.4e-3, 3.7e-4)."""
    from counterbend.nonlinear import Probe
    from counterbend.nonlinear.scenes.probe import linear_probe_shape
    mu, gamma, sp, Fy = 1000.0, 0.5, 0.61, 1e-4
    lin = linear_probe_shape(mu, gamma, sp, Fy)
    errs = {}
    for grid in ("uniform", "auto"):
        for N in (40, 80):
            res = simulate(BundleParameters(mu=mu, gamma=gamma), Probe(force=(0.0, Fy),
                           position=sp), N=N, n_frames=2, observables=(), grid=grid)
            out = res.scene_output
            assert out["newton_polished"] and out["balance_residual"] < 1e-10
            th = out["equilibrium_theta"]
            errs[grid, N] = np.max(np.abs(th - lin(res.s))) / np.max(np.abs(lin(res.s)))
    assert errs["auto", 40] / errs["auto", 80] > 3.3
    assert errs["auto", 80] < errs["uniform", 80] / 5
    h = G.segment_grid(80, "auto", mu, points=(sp,))
    k = np.searchsorted(np.cumsum(h), sp)
    assert h[k] < h[20] / 3                       # refined at the load point


def test_restart_of_a_graded_run_keeps_its_grid(tmp_path):
    import h5py

    from counterbend.nonlinear.restarting import restart
    path = str(tmp_path / "r.h5")
    p = BundleParameters(mu=2000.0, gamma=0.2, Sp=4.0)
    full = simulate(p, Actuation(amplitude=0.1, periods=0.5), N=16, n_frames=9, output=path,
                    grid="graded", grading=5.0)
    with h5py.File(path, "r+") as f:                  # as if the run had died half-way
        f["counterbend"].attrs["status"] = "failed: killed"
    res = restart(path)
    np.testing.assert_allclose(res.segment_lengths, full.segment_lengths, rtol=0, atol=1e-16)
    np.testing.assert_allclose(res.theta[-1], full.theta[-1], atol=1e-7)


def test_plots_rebuild_graded_positions_from_theta():
    """A run saved without positions: the plots rebuild the joints from theta with the
    run's own segment lengths."""
    from counterbend.nonlinear import plotting
    p = BundleParameters(mu=1000.0, gamma=0.0, Sp=4.0)
    full = simulate(p, Actuation(amplitude=0.3, periods=0.3), N=20, n_frames=4)
    bare = simulate(p, Actuation(amplitude=0.3, periods=0.3), N=20, n_frames=4,
                    observables=())
    run = plotting._load(bare)
    assert run.reconstructed
    np.testing.assert_allclose(run.positions, full.positions, atol=1e-14)


@pytest.mark.parametrize("method", ["LSODA", "BDF", "Radau"])
def test_dense_jacobian_methods_run_graded_grids(method):
    """scipy's integrators with the model's exact dense Jacobian on a graded grid agree
    with ChainBDF (O(N) banded Newton) to the tolerance."""
    p = BundleParameters(mu=1000.0, gamma=0.5, Sp=4.0)
    scene = Actuation(amplitude=0.1, periods=0.25)
    a = simulate(p, scene, N=16, method="ChainBDF", rtol=1e-9, atol=1e-11, n_frames=3)
    b = simulate(p, scene, N=16, method=method, rtol=1e-9, atol=1e-11, n_frames=3)
    assert a.segment_lengths is not None
    np.testing.assert_allclose(b.theta, a.theta, atol=1e-7)
