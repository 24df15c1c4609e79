"""Bad inputs raise ValueError naming the field and the allowed range."""
import numpy as np
import pytest

from counterbend.nonlinear import Actuation, BundleParameters, Relaxation, simulate


@pytest.mark.parametrize("kw,match", [
    (dict(gamma=1.5), r"gamma must be in \[0, 1\], got 1.5"),
    (dict(gamma=-0.1), r"gamma must be in \[0, 1\]"),
    (dict(mu=-1.0), r"mu must be in \[0, 1e\+11\]"),
    (dict(mu=float("nan")), r"mu must be"),
    (dict(mu=float("inf")), r"mu must be"),
    (dict(Sp=0.0), r"Sp must be in \(0, inf\)"),
    (dict(drag_ratio=0.0), r"drag_ratio must be in \(0, 10\]"),
    (dict(drag_ratio=11.0), r"drag_ratio must be in \(0, 10\]"),
    (dict(mu="abc"), r"mu must be a real number"),
])
def test_parameter_validation(kw, match):
    with pytest.raises(ValueError, match=match):
        BundleParameters(**kw)


def test_from_dimensional_roundtrip():
    E, a, k, kappa_e, zp, zpar, L, omega = 2.0, 0.1, 50.0, 30.0, 3.0, 1.5, 2.0, 5.0
    p = BundleParameters.from_dimensional(E, a, k, kappa_e, zp, zpar, L, omega)
    assert np.isclose(p.mu, a * a * L * L * k / E)
    assert np.isclose(p.gamma, k * L / (k * L + kappa_e))
    assert np.isclose(p.Sp, L * (zp * omega / E) ** 0.25)
    assert np.isclose(p.drag_ratio, 0.5)
    d = p.as_dict()
    assert d["mu"] == p.mu and np.isclose(d["crosslink_length"], 1 / np.sqrt(p.mu))
    assert BundleParameters.from_dimensional(E, a, k, float("inf"), zp, zpar, L).gamma == 0.0
    with pytest.raises(ValueError, match="zeta_perp"):
        BundleParameters.from_dimensional(E, a, k, kappa_e, -1.0, zpar, L, omega)
    with pytest.raises(ValueError, match="omega"):
        BundleParameters.from_dimensional(E, a, k, kappa_e, zp, zpar, L, 0.0)


@pytest.mark.parametrize("make,match", [
    (lambda: Actuation(periods=0), r"periods must be in \(0, 10000\]"),
    (lambda: Actuation(amplitude=float("nan")), r"amplitude must be finite"),
    (lambda: Actuation(start="periodic"), r"start must be one of"),
    (lambda: Relaxation(duration=-1.0), r"duration must be in \(0, 10000\]"),
    (lambda: Relaxation(clamp_angle=float("inf")), r"clamp_angle must be finite"),
    (lambda: Relaxation(initial=("spiral", 1.0)), r"initial kind must be"),
    (lambda: Relaxation(initial=("mode", 0, 0.1)), r"initial mode number"),
    (lambda: Relaxation(initial=[0.0, np.nan]), r"initial must contain only finite"),
    (lambda: Relaxation(initial=["arc", 3.0]), r"initial must be \(.mode., n, amplitude\)"),
])
def test_scene_validation(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_simulate_validation():
    p = BundleParameters()
    with pytest.raises(ValueError, match=r"initial array length must equal N = 10, got 3"):
        simulate(p, Relaxation(initial=[0.1, 0.2, 0.3]), N=10)
    with pytest.raises(ValueError, match=r"N must be an integer in \[2, 20000\]"):
        simulate(p, Relaxation(), N=1)
    with pytest.raises(ValueError, match="method must be one of"):
        simulate(p, Relaxation(), N=10, method="RK45")
    with pytest.raises(ValueError, match="rtol must be in"):
        simulate(p, Relaxation(), N=10, rtol=-1)
    with pytest.raises(ValueError, match="n_frames"):
        simulate(p, Relaxation(), N=10, n_frames=1)


def test_a_crawling_integration_fails_with_a_reason_instead_of_hanging():
    """LSODA stuck in its explicit phase on a stiff state (measured: ~1e6 steps of 6e-8
    for 1 % of a beat); max_steps turns it into a clear failure, and "auto" (CompiledBDF)
    does not crawl at all."""
    from counterbend.nonlinear import Actuation, SimulationFailed
    from counterbend.nonlinear.simulation import period_map
    p = BundleParameters(mu=1000, gamma=0.5, Sp=1)
    sc = Actuation(amplitude=1e-3, periods=1, start="linear")
    # the uniform grid, where it was found (LSODA does not crawl on the default graded one)
    x1 = period_map(p, sc, 20, sc.initial_state(p, 20), 1e-10, 1e-13, method="ChainBDF",
                    grid="uniform")
    kw = dict(N=20, rtol=1e-10, atol=1e-13, n_frames=2, initial=x1, grid="uniform")
    with pytest.raises(SimulationFailed, match="took more than 20000 steps"):
        simulate(p, sc, method="LSODA", max_steps=20000, **kw)
    res = simulate(p, sc, **kw)
    assert res.stats.method == "CompiledBDF" and res.stats.steps < 5000 and res.periodicity < 1e-6


def test_numba_cache_lives_outside_the_package():
    """In-tree caches inside site-packages outlive `pip uninstall` and shadow a later
    editable install (found installing the README's two commands one after the other)."""
    import os

    from counterbend.nonlinear.terms import bending as kernels
    pkg = os.path.dirname(os.path.dirname(os.path.abspath(kernels.__file__)))
    cache = os.path.abspath(kernels.bending_energy._cache.cache_path)
    assert os.path.commonpath([cache, pkg]) != pkg


def test_total_drag_forces_refuses_mismatched_shapes_in_one_line():
    """The compiled sum reads M rows of every argument without bounds checks: mismatched
    shapes are refused before it runs, and matching ones give the sum of the segments'."""
    from counterbend.nonlinear.terms import RFTDrag
    drag = RFTDrag(6, 1.0, 0.5)
    rng = np.random.default_rng(1)
    theta, omega, u0 = rng.normal(size=(3, 6)), rng.normal(size=(3, 6)), rng.normal(size=(3, 2))
    for args in ((theta, omega[:2], u0), (theta, omega, u0[:2]), (theta[:, :5], omega[:, :5], u0),
                 (theta[0], omega[0], u0[0])):
        with pytest.raises(ValueError, match=r"^total_forces needs theta and omega of shape "
                                             r"\(M, 6\) and u0 of shape \(M, 2\), got [^\n]*$"):
            drag.total_forces(*args)
    total = drag.total_forces(theta, omega, u0)
    assert np.allclose(total, [drag.forces(theta[k], omega[k], u0[k])[0].sum(axis=0)
                               for k in range(3)], rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("call,line", [
    (lambda: BundleParameters(gamma=1 + 0.1 + 0.2), r"gamma must be in \[0, 1\], got 1\.3"),
    (lambda: simulate(BundleParameters(Sp=4), Actuation(periods=1), N=8, rtol=-(0.1 + 0.2)),
     r"rtol must be in \[1e-13, 0\.1\], got -0\.3"),
    (lambda: simulate(BundleParameters(Sp=4), Actuation(periods=1), N=8,
                      frame_interval=-(0.1 + 0.2)), r"frame_interval must be in \(0, inf\], got -0\.3"),
    # six digits would print it as the bound it exceeds: every digit it takes instead
    (lambda: BundleParameters(gamma=1.0000000000000002),
     r"gamma must be in \[0, 1\], got 1\.0000000000000002"),
    (lambda: simulate(BundleParameters(Sp=4), Actuation(periods=1), N=8, rtol=0.1 + 1e-12),
     r"rtol must be in \[1e-13, 0\.1\], got 0\.10000000000100001"),
], ids=["gamma", "rtol", "frame_interval", "gamma-at-bound", "rtol-at-bound"])
def test_range_messages_print_numbers_as_written_not_their_binary_expansion(call, line):
    """0.1 + 0.2 is refused as 0.3 (``{:g}``), not 0.30000000000000004; a value that six
    digits would show on its bound keeps the digits that tell it apart."""
    with pytest.raises(ValueError, match=f"^{line}$"):
        call()

