"""The free swimmer (issue 14): the active-sliding term, the free head, the swimmer scene.

The simulator converges to the linear theory (counterbend.linear.swimming) at second
order in N at small amplitude; force and torque on the swimmer vanish at round-off; the
analytic Jacobian and the O(N) Newton operator are exact; A -> -A leaves the swimming
speed unchanged (mirror symmetry, at large amplitude too); files hold the head and the
results (read back with h5py, not the writer).
"""
import dataclasses
import math
import subprocess
import sys

import h5py
import numpy as np
import pytest
from scipy.integrate import trapezoid     # np.trapezoid needs numpy >= 2

from counterbend.linear import swimming
from dense_reference import free_base_newton

from counterbend.nonlinear import BundleParameters, _executors, restart, simulate, solvers
from counterbend.nonlinear.analysis import first_harmonic
from counterbend.nonlinear.cli import main
from counterbend.nonlinear.model import Model
from counterbend.nonlinear.scenes import Swimmer, segment_midpoints
from counterbend.nonlinear.simulation import SimulationFailed
from counterbend.nonlinear.terms import (ActiveMoment, ActiveSliding, BaseState, Bending,
                                         FreeBase, Head, RFTDrag, Sliding)

SP = 4.0
#: the swimmer without cross-links (mu = 0: no Sliding term) is a program of its own (its
#: term classes, nonlinear/_assembly.py); the default run covers the free base with the
#: cross-linked swimmer's program, the slow step runs these cases too
NO_CROSS_LINKS = pytest.param(0.0, 1.0, marks=pytest.mark.slow)


def _model(N, mu, gamma, radius, amplitude=30.0, k=3 * math.pi, moment=0.0):
    """The free swimmer: the one Model with the free base condition."""
    head = Head(radius, 2.0, 0.5, SP ** 4)
    terms = (Bending(N), Sliding(N, mu, gamma), ActiveSliding(N, amplitude, k, gamma),
             ActiveMoment(N, moment, k))
    return Model(N, terms, RFTDrag(N, SP ** 4, 0.5 * SP ** 4), FreeBase(head))


def _state(model, rng):
    extra = [0.2] if model.free_angle else []
    return np.concatenate([0.3 * rng.standard_normal(model.N), extra, [0.1, -0.3]])


# ---------------------------------------------------------------------------
# the term and the model
# ---------------------------------------------------------------------------
def test_active_term_is_the_exact_segment_integral_and_its_base_moment():
    N, A, k, t, gamma = 16, 2.5, 7.0, 0.3, 0.4
    term = ActiveSliding(N, A, k, gamma)
    s0 = np.arange(N) / N
    exact = A / k * (np.cos(k * s0 - t) - np.cos(k * (s0 + 1 / N) - t))
    assert np.allclose(term.forces(t), exact, rtol=1e-13, atol=1e-15)
    g = term.gradient(np.zeros(N), BaseState(t, 0.0, np.zeros(2), np.zeros(2)))
    J = exact.sum()
    assert np.allclose(g, gamma * J / N - exact, atol=1e-15)
    # rotation invariance: dU/dtheta_b = -sum dU/dtheta_i = (1 - gamma) J
    assert term.base_gradient_at(t, None, 0.0) == pytest.approx(-g.sum(), abs=1e-14)
    # gamma = 1, uniform drive (k = 0): the basal spring takes it all
    assert np.allclose(ActiveSliding(N, A, 0.0, 1.0).gradient(
        np.zeros(N), BaseState(t, 0.0, np.zeros(2), np.zeros(2))), 0.0, atol=1e-15)


@pytest.mark.parametrize("radius", [0.1, 0.0])
@pytest.mark.parametrize("mu,gamma", [(100.0, 0.5), NO_CROSS_LINKS, (10.0, 0.0)])
def test_force_and_torque_free_and_exact_jacobian_and_newton(radius, mu, gamma):
    rng = np.random.default_rng(1)
    m = _model(12, mu, gamma, radius)
    y = _state(m, rng)
    t = 0.7
    assert y.size == m.state_size == 12 + (3 if radius > 0 else 2)
    (fb, tb), (fh, th) = m.loads(t, y)
    F, T = m.net_load(t, y)
    # rotation invariance, which the rates use: dU/dphi = -sum_i dU/dtheta_i
    base = m.base(t, y)
    g = m.gradient(t, y)[:12]
    g_phi = sum(term.base_gradient_at(t, y[:12], base.theta_b) for term in m.terms)
    assert g_phi == pytest.approx(-g.sum(), abs=1e-10 * np.abs(g).sum())
    scale = np.abs(fb).max() + np.abs(fh).max() + 1.0
    assert np.abs(F).max() < 1e-12 * scale and abs(T) < 1e-12 * scale
    J = m.jac(t, y)
    eps = 1e-6
    Jfd = np.array([(m.rhs(t, y + eps * e) - m.rhs(t, y - eps * e)) / (2 * eps)
                    for e in np.eye(y.size)]).T
    assert np.abs(J - Jfd).max() < 1e-8 * np.abs(Jfd).max()
    c, b = 0.01, rng.standard_normal(y.size)
    x = m.newton_operator(t, y, c, exact=True).solve(b)
    assert np.allclose(x - c * J @ x, b, atol=1e-11)
    # the former LAPACK operator (tests/dense_reference.py): the same, by other code
    assert np.allclose(x, free_base_newton(m, t, y, c, exact=True).solve(b), atol=1e-11)
    assert np.allclose(free_base_newton(m, 0.0, y, 0.0, exact=True).jacobian(), m.jac(0.0, y),
                       rtol=1e-9, atol=1e-9 * np.abs(J).max())
    # the modified operator drops only the O(velocity) geometry: at rest it is exact
    y0 = np.zeros_like(y)
    mod0 = _model(12, mu, gamma, radius, amplitude=0.0)
    x = mod0.newton_operator(t, y0, c).solve(b)
    assert np.allclose(x - c * mod0.jac(t, y0) @ x, b, atol=1e-11)


# ---------------------------------------------------------------------------
# the scene against the linear theory
# ---------------------------------------------------------------------------
def _small(mu, gamma, radius, k=3 * math.pi, theta_amp=0.005, periods=1.0):
    p = BundleParameters(mu=mu, gamma=gamma, Sp=SP)
    unit = Swimmer(amplitude=1.0, wavenumber=k, head_radius=radius).linear(p)
    A = theta_amp / np.abs(unit.theta_tilde(np.linspace(0, 1, 41))).max()
    return p, Swimmer(amplitude=A, wavenumber=k, head_radius=radius, periods=periods)


@pytest.mark.parametrize("radius", [0.0, 0.1])
@pytest.mark.parametrize("mu,gamma", [pytest.param(0.0, 0.0, marks=pytest.mark.slow),
                                      NO_CROSS_LINKS, (100.0, 0.0), (100.0, 1.0)])
def test_converges_to_linear_theory_at_second_order(mu, gamma, radius):
    p, sc = _small(mu, gamma, radius)
    lin = sc.linear(p)
    err_u, err_w = [], []
    for N in (16, 32):
        r = simulate(p, sc, N=N, rtol=1e-10, atol=1e-13, n_frames=65,
                     observables=("positions",))
        U = r.scene_output["swimming_speed"]
        err_u.append(U / lin.swimming_speed - 1)
        # waveform: first harmonic of theta over the beat vs |theta~(s_i)|
        tt, th = r.t[-33:], r.theta[-33:]
        amp, _ = first_harmonic(tt[:-1], th[:-1])
        ref = np.abs(lin.theta_tilde(segment_midpoints(N)))
        err_w.append(np.max(np.abs(amp - ref)) / np.max(ref))
        # zero by symmetry; what is left is the start-up transient's turn (theta ~ 5e-3)
        assert abs(r.scene_output["rotation_rate"]) < 2e-5
    assert 3.0 < err_u[0] / err_u[1] < 5.6, err_u
    assert abs(err_u[1]) < 1.5e-2
    # (pre-asymptotic at gamma = 0, mu = 100: the base layer of width 0.1 L; 64: ratio 3.4)
    assert err_w[1] < 2e-2 and err_w[0] / err_w[1] > 2.5, err_w


def test_large_head_is_held_and_no_head_is_a_bare_bundle():
    p, big = _small(100.0, 0.0, 3.0)
    r = simulate(p, big, N=24, rtol=1e-10, atol=1e-13, n_frames=3)
    lin = big.linear(p)
    assert r.scene_output["swimming_speed"] == pytest.approx(lin.swimming_speed, rel=3e-2)
    # the same drive with a small head swims much faster: the big head is nearly held
    small = Swimmer(amplitude=big.amplitude, wavenumber=big.wavenumber, head_radius=0.1,
                    periods=1.0)
    assert abs(small.linear(p).swimming_speed) > 10 * abs(lin.swimming_speed)
    p, bare = _small(100.0, 0.0, 0.0)
    model = bare.build_model(p, 24)
    assert not model.free_angle and model.state_size == 26
    # the slaved head angle is the torque-free end: dU/dphi = 0
    y = bare.initial_state(p, 24)
    phi = model.head_angle(0.3, y)
    g = sum(term.base_gradient_at(0.3, y[:24], phi) for term in model.terms)
    assert abs(g) < 1e-10


def test_reversed_drive_swims_at_the_same_speed_at_large_amplitude():
    p = BundleParameters(mu=100.0, gamma=0.5, Sp=SP)
    out = []
    for A in (80.0, -80.0):
        sc = Swimmer(amplitude=A, periods=2.0, head_radius=0.1, start="rest")
        r = simulate(p, sc, N=24, rtol=1e-9, atol=1e-12, n_frames=3)
        out.append(r.scene_output)
    assert out[0]["swimming_speed"] > 0
    assert out[1]["swimming_speed"] == pytest.approx(out[0]["swimming_speed"], rel=1e-6)
    # mirror image: the heading's y component and the rotation change sign
    assert out[1]["heading"][1] == pytest.approx(-out[0]["heading"][1], abs=1e-6)
    # nonlinear: well away from the A^2 law
    lin = Swimmer(amplitude=80.0, head_radius=0.1).linear(p).swimming_speed
    assert abs(out[0]["swimming_speed"] / lin - 1) > 0.05


def test_energy_balance_motor_power_equals_dissipation():
    """<int f_a d(Delta/a)/dt> = P (the sign of physics.md's addendum is wrong)."""
    p = BundleParameters(mu=100.0, gamma=0.5, Sp=SP)
    sc = Swimmer(amplitude=40.0, periods=2.0, head_radius=0.1)
    r = simulate(p, sc, N=32, rtol=1e-10, atol=1e-12, n_frames=129,
                 observables=("sliding",))
    model = sc.build_model(p, 32)
    t, d = r.t[-65:], r.sliding[-65:]
    rate = np.gradient(d, t, axis=0, edge_order=2)
    motor = np.array([model.term(ActiveSliding).power(ti, ri) for ti, ri in zip(t, rate)])
    mean_motor = trapezoid(motor, t) / (t[-1] - t[0])
    assert mean_motor == pytest.approx(r.scene_output["power"], rel=2e-3)


@pytest.mark.parametrize("method", ["BDF", "LSODA"])
def test_dense_jacobian_methods_agree_with_chainbdf(method):
    p, sc = _small(100.0, 1.0, 0.1, theta_amp=0.05)
    ref = simulate(p, sc, N=16, rtol=1e-9, atol=1e-12, n_frames=3).scene_output
    other = simulate(p, sc, N=16, rtol=1e-9, atol=1e-12, n_frames=3, method=method).scene_output
    assert other["swimming_speed"] == pytest.approx(ref["swimming_speed"], rel=1e-5)


def test_linear_start_matches_the_linear_head_pose():
    p, sc = _small(100.0, 0.0, 0.1)
    y = sc.initial_state(p, 32)
    lin = sc.linear(p)
    model = sc.build_model(p, 32)
    rc, phi = model.head_pose(0.0, y)
    assert phi == pytest.approx(lin.head_angle(0.0), abs=1e-15)
    assert rc[1] == pytest.approx(lin.head_heave(0.0), abs=1e-9)   # sin phi ~ phi
    assert rc[0] == pytest.approx(-0.1 * math.cos(phi), abs=1e-15)


# ---------------------------------------------------------------------------
# files, CLI, restart
# ---------------------------------------------------------------------------
def test_file_holds_head_group_net_loads_and_results(tmp_path):
    p = BundleParameters(mu=100.0, gamma=0.0, Sp=SP)
    sc = Swimmer(amplitude=60.0, periods=1.5, head_radius=0.1)
    path = tmp_path / "swim.h5"
    r = simulate(p, sc, N=24, rtol=1e-8, atol=1e-11, n_frames=31, output=str(path))
    with h5py.File(path, "r") as f:
        F = f["observables/net_force/value"][()]
        T = f["observables/net_torque/value"][()]
        pos = f["particles/head/position/value"][()]
        ori = f["particles/head/orientation/value"][()]
        assert f["particles/head/box"].attrs["dimension"] == 2
        fluid = f["observables/fluid_force/value"][()]
        U = f["counterbend/results"].attrs["swimming_speed"]
        assert f["particles/head/position/time"].shape == (31,)
    assert F.shape == (31, 2) and T.shape == (31,) and pos.shape == (31, 1, 2)
    assert ori.shape == (31, 1)
    scale = np.abs(fluid).max()
    assert scale > 1.0
    assert np.abs(F).max() < 1e-12 * scale and np.abs(T).max() < 1e-12 * scale
    assert U == r.scene_output["swimming_speed"]
    assert f"swimming_speed={U:.6g}" in repr(r)
    np.testing.assert_allclose(pos[:, 0], r.path)
    # the head centre sits head_radius behind the base joint along the axis
    rc = r.positions[:, 0] - 0.1 * np.stack([np.cos(ori[:, 0]), np.sin(ori[:, 0])], axis=1)
    np.testing.assert_allclose(pos[:, 0], rc, atol=1e-14)


def test_restart_continues_the_swimmer(tmp_path):
    p = BundleParameters(mu=100.0, gamma=0.0, Sp=SP)
    sc = Swimmer(amplitude=40.0, periods=2.0, head_radius=0.1)
    whole = simulate(p, sc, N=16, rtol=1e-9, atol=1e-12, n_frames=41)
    path = tmp_path / "cut.h5"
    with pytest.raises(SimulationFailed):
        simulate(p, sc, N=16, rtol=1e-9, atol=1e-12, n_frames=41, output=str(path),
                 max_steps=60)
    res = restart(str(path))
    assert res.scene_output["swimming_speed"] == pytest.approx(
        whole.scene_output["swimming_speed"], rel=1e-5)


def test_cli_runs_the_shipped_swimmer_and_plots_it(tmp_path, capsys):
    assert main(["scenes", "swimmer"]) == 0
    text = capsys.readouterr().out
    assert 'kind = "swimmer"' in text and "head_radius" in text
    scene = tmp_path / "s.toml"
    scene.write_text(text.replace("periods = 4", "periods = 1.2").replace("N = 80", "N = 24"))
    out = tmp_path / "s.h5"
    assert main(["run", str(scene), "-o", str(out), "--quiet"]) == 0
    assert main(["run", str(scene), "-o", str(out), "--force"]) == 0
    assert "swimming over the last beat" in capsys.readouterr().out
    assert main(["plot", str(out), "-o", str(tmp_path / "plots")]) == 0
    assert any(p.name.endswith("_waveform.png") for p in (tmp_path / "plots").iterdir())


def test_scene_file_selects_compiled_bdf_and_the_cli_runs_it(capsys, tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text('[bundle]\nmu = 100.0\ngamma = 0.0\nSp = 4.0\n[scene]\nkind = "swimmer"\n'
                     'periods = 0.1\n[numerics]\nN = 16\nmethod = "CompiledBDF"\n')
    out = tmp_path / "o.h5"
    assert main(["run", str(scene), "-o", str(out), "--quiet"]) == 0
    with h5py.File(out, "r") as f:
        assert f["counterbend/solver"].attrs["method"] == "CompiledBDF"
        assert f["particles/head/position/value"].shape[1:] == (1, 2)


def test_linear_reference_is_the_same_function():
    p = BundleParameters(mu=100.0, gamma=0.5, Sp=SP)
    sc = Swimmer(amplitude=3.0, wavenumber=5.0, head_radius=0.2, head_aspect=3.0,
                 viscosity=0.7)
    a = sc.linear(p)
    b = swimming(SP, 100.0, 0.5, 3.0, 5.0, head_radius=0.2, head_aspect=3.0, viscosity=0.7)
    assert a.swimming_speed == b.swimming_speed


def test_animation_draws_the_moving_head(tmp_path):
    from counterbend.nonlinear.plotting import _head_outline, animate
    xy = _head_outline(np.array([1.0, 2.0]), math.pi / 2, (0.2, 0.1))
    assert np.ptp(xy[:, 1]) == pytest.approx(0.4, rel=2e-3)    # long axis along phi
    assert np.ptp(xy[:, 0]) == pytest.approx(0.2, rel=1e-2)
    p = BundleParameters(mu=100.0, gamma=0.0, Sp=SP)
    r = simulate(p, Swimmer(amplitude=40.0, periods=0.5), N=16, n_frames=6)
    path, how = animate(r, tmp_path / "m.gif", max_frames=4)
    assert path.exists() and "4 frames" in how


def test_swimmer_results_in_physical_units():
    p = BundleParameters.from_dimensional(E=4e-22, a=1.85e-7, k=2e4, kappa_e=math.inf,
                                          zeta_perp=2.5e-3, zeta_par=1.25e-3, L=5e-5,
                                          omega=2 * math.pi * 35)
    r = simulate(p, Swimmer(amplitude=30.0, periods=1.0), N=40, n_frames=5)
    d = r.to_dimensional("SI")
    L, om = 5e-5, 2 * math.pi * 35
    U = r.scene_output["swimming_speed"]
    assert d.scene_output["swimming_speed"] == pytest.approx(U * L * om, rel=1e-12)
    assert d.output_units["swimming_speed"] == "m s-1"
    assert d.scene_output["rotation_rate"] == pytest.approx(r.scene_output["rotation_rate"] * om)
    assert d.output_units["power"] == "N m s-1"
    np.testing.assert_allclose(d.head_position, r.head_position * L)


@pytest.mark.slow     # a sweep of swimmers (~2 s of CPU): sweeps and swimmers each run by default
def test_sweep_of_swimmers_over_mu(tmp_path):
    from counterbend.nonlinear.sweep.store import read_results
    sweep = tmp_path / "s.toml"
    sweep.write_text('base = "swimmer"\n[axes]\n"bundle.mu" = [10.0, 100.0]\n'
                     '[scene]\namplitude = 5.0\nperiods = 1.0\nhead_radius = 0.05\n'
                     '[numerics]\nN = 16\nrtol = 1e-9\natol = 1e-12\n')
    out = str(tmp_path / "s.nc")
    assert main(["sweep", str(sweep), "-o", out, "--workers", "1", "--quiet"]) == 0
    res = read_results(out)
    assert res.attrs["route"] == "simulate" and res.status.tolist() == ["complete"] * 2
    p = BundleParameters(mu=100.0, gamma=0.0, Sp=4.0)
    one = simulate(p, Swimmer(amplitude=5.0, periods=1.0, head_radius=0.05), N=16,
                   rtol=1e-9, atol=1e-12, n_frames=2).scene_output
    assert res.variables["swimming_speed"][1] == pytest.approx(one["swimming_speed"], rel=1e-6)
    assert np.all(np.abs(res.variables["swimming_speed_deviation"]) < 0.05)


def test_active_moment_is_active_sliding_without_the_basal_shift():
    """m_a at gamma = 0 is the sliding drive (same equations); where the base slides
    (gamma = 1) a uniform m_a still bends the bundle, a uniform f_a does not."""
    kw = dict(periods=0.5, head_radius=0.1, start="rest", wavenumber=4.0)
    p0 = BundleParameters(mu=100.0, gamma=0.0, Sp=SP)
    a = simulate(p0, Swimmer(amplitude=30.0, **kw), N=16, rtol=1e-10, atol=1e-13, n_frames=5)
    b = simulate(p0, Swimmer(amplitude=0.0, active_moment=30.0, **kw), N=16, rtol=1e-10,
                 atol=1e-13, n_frames=5)
    np.testing.assert_allclose(b.theta, a.theta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.path, a.path, rtol=0, atol=1e-9)
    p1 = BundleParameters(mu=100.0, gamma=1.0, Sp=SP)
    kw["wavenumber"] = 0.0
    f = simulate(p1, Swimmer(amplitude=30.0, **kw), N=16, n_frames=5)
    m = simulate(p1, Swimmer(amplitude=0.0, active_moment=30.0, **kw), N=16, n_frames=5)
    assert np.abs(f.theta).max() < 1e-12
    assert np.abs(m.theta - m.theta[:, :1]).max() > 1e-2
    assert np.abs(m.net_force).max() < 1e-12 * np.abs(m.fluid_force).max()
    with pytest.raises(ValueError, match="active_moment"):
        Swimmer(active_moment=1.0)            # start "linear": no linear theory for m_a
    # its energy balance over a beat: the motors' mean power is the dissipation
    sc = Swimmer(amplitude=0.0, active_moment=40.0, periods=2.0, head_radius=0.1, start="rest")
    r = simulate(p1, sc, N=32, rtol=1e-10, atol=1e-12, n_frames=129)
    model = sc.build_model(p1, 32)
    t = r.t[-65:]
    bend = r.theta[-65:] - r.head_orientation[-65:]
    rate = np.gradient(bend, t, axis=0, edge_order=2)
    motor = np.array([model.term(ActiveMoment).power(ti, ri) for ti, ri in zip(t, rate)])
    assert trapezoid(motor, t) / (t[-1] - t[0]) == pytest.approx(r.scene_output["power"],
                                                                    rel=2e-3)


def test_graded_grid_at_large_mu_converges_at_second_order():
    """mu = 1000: grid 'auto' grades the segments (boundary layers ~ mu^-1/2); the
    swimmer's terms take the segment lengths and keep second order."""
    p, sc = _small(1000.0, 0.0, 0.1, k=2 * math.pi)
    lengths = np.linspace(0.5, 1.5, 20)
    model = sc.build_model(p, 20, lengths=lengths / lengths.sum())
    assert model.term(ActiveSliding).forces(0.3).sum() == pytest.approx(
        sc.amplitude / sc.wavenumber * (math.cos(-0.3) - math.cos(sc.wavenumber - 0.3)), rel=1e-12)
    lin = sc.linear(p).swimming_speed
    e = [simulate(p, sc, N=N, rtol=1e-10, atol=1e-13, n_frames=3).scene_output["swimming_speed"]
         / lin - 1 for N in (20, 40)]
    assert 3.5 < e[0] / e[1] < 4.5 and abs(e[1]) < 2e-2, e


def test_to_xarray_carries_the_head():
    pytest.importorskip("xarray")
    p = BundleParameters(mu=100.0, gamma=0.0, Sp=SP)
    r = simulate(p, Swimmer(amplitude=30.0, periods=0.3), N=16, n_frames=4)
    ds = r.to_xarray()
    assert ds["head_position"].shape == (4, 1, 2) and ds["head_position"].attrs["units"] == "L"
    np.testing.assert_allclose(ds["head_orientation"].values, r.head_orientation)
    assert ds["net_torque"].shape == (4,)


# ---------------------------------------------------------------------------
# CompiledBDF: the free base is a base condition of the one assembly (nonlinear/_assembly.py)
# ---------------------------------------------------------------------------
def _driven(N, mu, gamma, radius):
    """A swimmer with both drives (active sliding and an active moment), k = 3 pi (the
    drive's net force J != 0, so gamma matters), from rest."""
    p = BundleParameters(mu=mu, gamma=gamma, Sp=SP)
    sc = Swimmer(amplitude=60.0, wavenumber=3 * math.pi, head_radius=radius, start="rest",
                 active_moment=25.0, periods=1.0)
    return p, sc, sc.build_model(p, N)


@pytest.mark.parametrize("radius", [0.1, 0.0])
@pytest.mark.parametrize("mu", [pytest.param(0.0, marks=pytest.mark.slow), 100.0])
@pytest.mark.parametrize("gamma", [0.0, 1.0])
def test_compiled_swimmer_takes_the_steps_of_chainbdf(radius, mu, gamma):
    p, sc, m = _driven(24, mu, gamma, radius)
    y0 = sc.initial_state(p, 24)
    te = np.linspace(0.0, 1.0, 6)
    a, b = (_executors.integrate(m, (0.0, 1.0), y0, te, rtol=1e-8, atol=1e-10, compiled=c)
            for c in (False, True))
    assert a["success"] and b["success"]
    assert (a["steps"], a["nfev"], a["nlu"]) == (b["steps"], b["nfev"], b["nlu"])
    assert np.abs(b["y"] - a["y"]).max() < 1e-10 * np.abs(a["y"]).max()
    assert np.abs(a["y"][-2:, -1]).max() > 1e-3           # it moved


@pytest.mark.parametrize("radius", [0.1, 0.0])
def test_compiled_swimmer_records_the_chainbdf_frames(radius):
    p, sc, _ = _driven(24, 100.0, 1.0, radius)
    runs = {meth: simulate(p, sc, N=24, rtol=1e-8, atol=1e-10, n_frames=9, method=meth)
            for meth in ("ChainBDF", "CompiledBDF")}
    a, b = runs["ChainBDF"], runs["CompiledBDF"]
    assert (a.stats.method, b.stats.method) == ("ChainBDF", "CompiledBDF")
    assert a.stats.steps == b.stats.steps
    # every array of the result: its own (t, theta, the scene's results) and every frame
    # field it recorded (SimulationResult.frames)
    arrays = [[f.name for f in dataclasses.fields(r) if isinstance(getattr(r, f.name), np.ndarray)]
              + list(r.frames) for r in (a, b)]
    assert arrays[0] == arrays[1]
    assert {"head_position", "head_orientation", "net_force", "net_torque"} <= set(arrays[0])
    for name in arrays[0]:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        # the net loads (and, without a head, the bundle's) are round-off: scale 1
        ref = max(np.abs(x).max(), 1.0 if "force" in name or "torque" in name else 0.0)
        assert np.abs(x - y).max() <= 1e-9 * ref, name
    assert sorted(a.scene_output) == sorted(b.scene_output)
    assert b.scene_output["swimming_speed"] == pytest.approx(
        a.scene_output["swimming_speed"], rel=1e-8)


@pytest.mark.parametrize("radius", [0.1, 0.0])
@pytest.mark.parametrize("mu,gamma", [(100.0, 0.5), NO_CROSS_LINKS])
def test_compiled_newton_operator_is_the_finite_difference_jacobian(radius, mu, gamma):
    rng = np.random.default_rng(3)
    _, _, m = _driven(16, mu, gamma, radius)
    rhs, factor, solve = m.program.compiled()[:3]
    pp = m.packed()
    t, c = 0.7, 0.02
    # driven, off equilibrium: the compiled operator is the interpreted one, and the
    # former LAPACK one (tests/dense_reference.py: FreeBaseNewton)
    y = _state(m, rng)
    fac, info = factor(t, y, c, pp)
    assert info == 0
    assert np.array_equal(rhs(t, y, pp), m.rhs(t, y))
    for b in rng.standard_normal((3, y.size)):
        x = solve(fac, b, pp)
        assert np.array_equal(x, m.newton_operator(t, y, c).solve(b))
        ref = free_base_newton(m, t, y, c).solve(b)
        assert np.abs(x - ref).max() < 1e-12 * np.abs(ref).max()
    # at rest (straight, turned, drive off) the modified Newton matrix is exact:
    # (I - c J) x = b with J the finite differences of the compiled right-hand side
    rest = _model(16, mu, gamma, radius, amplitude=0.0)
    pr = rest.packed()
    y = np.concatenate([np.full(16, 0.4), [0.4] if rest.free_angle else [], [0.3, -0.2]])
    assert np.abs(rhs(t, y, pr)).max() < 1e-10
    eps = 1e-6
    J = np.array([(rhs(t, y + eps * e, pr) - rhs(t, y - eps * e, pr)) / (2 * eps)
                  for e in np.eye(y.size)]).T
    fac, _ = factor(t, y, c, pr)
    for b in rng.standard_normal((3, y.size)):
        x = solve(fac, b, pr)
        assert np.abs(x - c * J @ x - b).max() < 1e-7 * np.abs(b).max()


def test_auto_runs_the_swimmer_compiled_not_on_python(monkeypatch):
    """auto = CompiledBDF for the swimmer, whose compiled loop never calls the model's
    interpreted assembly (a silent fallback to ChainBDF would, and fail here)."""
    p, sc, m = _driven(16, 100.0, 0.0, 0.1)
    assert solvers.compiled_coverage(m) is None
    assert solvers.StiffIntegrator("auto").resolved_method(m) == "CompiledBDF"

    def refuse(*args, **kwargs):
        raise AssertionError("the interpreted assembly was called")

    short = Swimmer(amplitude=60.0, wavenumber=3 * math.pi, active_moment=25.0, start="rest",
                    periods=0.2)
    glue = short.build_model(p, 16).glue
    monkeypatch.setitem(glue, "factor", refuse)
    monkeypatch.setitem(glue, "start", refuse)
    r = simulate(p, short, N=16, n_frames=3)
    assert r.stats.method == "CompiledBDF" and r.stats.steps > 20
    with pytest.raises(SimulationFailed, match="interpreted assembly"):
        simulate(p, short, N=16, n_frames=3, method="ChainBDF")


@pytest.mark.parametrize("radius", [0.1, 0.0])
@pytest.mark.parametrize("mu,gamma", [(100.0, 0.5), NO_CROSS_LINKS])
def test_compiled_exact_newton_operator_is_the_finite_difference_jacobian(radius, mu, gamma):
    """exact_jacobian: the KKT band with the geometry columns, bordered by the head, is
    (I - c J)^{-1} with J the finite differences of the compiled rates, off equilibrium
    with both drives on, and it is FreeBaseNewton's exact operator."""
    rng = np.random.default_rng(4)
    _, _, m = _driven(14, mu, gamma, radius)
    rhs, factor, solve = m.program.compiled()[:3]
    pp = m.packed(exact=True)
    t, c = 0.4, 0.02
    y = _state(m, rng)
    eps = 1e-6
    J = np.array([(rhs(t, y + eps * e, pp) - rhs(t, y - eps * e, pp)) / (2 * eps)
                  for e in np.eye(y.size)]).T
    fac, info = factor(t, y, c, pp)
    assert info == 0
    for b in rng.standard_normal((3, y.size)):
        x = solve(fac, b, pp)
        assert np.abs(x - c * J @ x - b).max() < 1e-7 * np.abs(b).max()
        ref = free_base_newton(m, t, y, c, exact=True).solve(b)
        assert np.abs(x - ref).max() < 1e-11 * np.abs(ref).max()


@pytest.mark.slow     # the swimmers' group loop: a compile of its own; the batch runs held bundles by default
def test_exact_jacobian_runs_take_the_same_steps_and_the_batch_runs_swimmers():
    p, sc, m = _driven(16, 100.0, 1.0, 0.1)
    y0 = sc.initial_state(p, 16)
    a, b = (_executors.integrate(m, (0.0, 1.0), y0, [1.0], rtol=1e-8, atol=1e-10,
                                 exact_jacobian=True, compiled=cc) for cc in (False, True))
    assert a["steps"] == b["steps"] and a["nlu"] == b["nlu"]
    assert np.abs(a["y"] - b["y"]).max() < 1e-10 * np.abs(a["y"]).max()
    # the batch's compiled group loop runs the free base too (one program for all)
    from counterbend.nonlinear import batch
    one = _executors.integrate(m, (0.0, 1.0), y0, [0.5, 1.0])
    out, = batch.integrate_batch([m], [y0], [(0.0, 1.0)], [[0.5, 1.0]])
    assert out["steps"] == one["steps"]
    np.testing.assert_array_equal(out["y"], one["y"])


def test_base_velocity_loads_are_the_drags_generalised_force_and_total_force():
    from counterbend.nonlinear.terms.drag import (base_velocity_loads, drag_forces,
                                                  generalised_force)
    rng = np.random.default_rng(5)
    theta, h = rng.standard_normal(11), rng.uniform(0.5, 1.5, 11)
    h /= h.sum()
    q, total = base_velocity_loads(theta, h, 3.0, 1.3)
    zero = np.zeros(11)
    for j, e in enumerate(np.eye(2)):
        np.testing.assert_allclose(q[j], generalised_force(theta, zero, h, 3.0, 1.3, e),
                                   rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(total[:, j], drag_forces(theta, zero, h, 3.0, 1.3, e)[0]
                                   .sum(axis=0), rtol=1e-13)
