"""The free swimmer's linear theory: independent BVP, balances, power, symmetry, limits."""
import numpy as np
import pytest
from scipy.integrate import solve_bvp

from counterbend.linear import head_drag_coefficients, swimming

TWO_PI = 2 * np.pi


# ---------------------------------------------------------------------------------
# Independent reference: scipy's solve_bvp on the physical form of the problem.
# Unknowns y~, y~', y~'', y~''' plus running integrals Phi = int_0^s (theta - theta0),
# G = int_0^s F and H = int_0^s f_a; the non-local I, theta0 and J are solve_bvp
# parameters.  The moment is taken in its defining form m(0) = theta_s(0) + int_0^1 F,
# not in the closed form the module uses; no exponential modes.
# ---------------------------------------------------------------------------------
def _reference(Sp, mu, gamma, A, k, b=0.0, drags=(0.0, 0.0, 0.0), clamped=False):
    q = 1j * Sp ** 4
    _, c_perp, c_rot = drags

    def split(z):
        return z[:7] + 1j * z[7:]

    def join(c):
        return np.concatenate([c.real, c.imag])

    def fa(s):
        return -1j * A * np.exp(1j * k * s)

    def fun(s, z, p):
        w = split(z)
        I, th0, J = p[0] + 1j * p[3], p[1] + 1j * p[4], p[2] + 1j * p[5]
        F = mu * (w[1] - th0 - gamma * I) + gamma * J - fa(s)
        d = np.array([w[1], w[2], w[3],
                      mu * w[2] + q * w[0] - k * A * np.exp(1j * k * s),   # y'''' = mu y'' + q y - f_a'
                      w[1] - th0, F, fa(s)])
        return join(d)

    def bc(za, zb, p):
        wa, wb = split(za), split(zb)
        I, th0, J = p[0] + 1j * p[3], p[1] + 1j * p[4], p[2] + 1j * p[5]
        F0 = mu * (0.0 - gamma * I) + gamma * J - fa(0.0)
        F1 = mu * (wb[1] - th0 - gamma * I) + gamma * J - fa(1.0)
        n0, n1 = -wa[3] + F0, -wb[3] + F1
        m0 = wa[2] + wb[5]                                  # theta_s(0) + int_0^1 F
        if clamped:
            head = [wa[0], wa[1]]
        else:
            head = [n0 + q * c_perp * (wa[0] - b * wa[1]), m0 + b * n0 + q * c_rot * wa[1]]
        res = [wa[4], wa[5], wa[6], th0 - wa[1], I - wb[4], J - wb[6], wb[2], n1] + head
        return join(np.array(res))

    s = np.linspace(0, 1, 400)
    sol = solve_bvp(fun, bc, s, np.zeros((14, s.size)), p=np.zeros(6), tol=1e-10, max_nodes=200000)
    assert sol.status == 0, sol.message
    return lambda x: sol.sol(x)[0] + 1j * sol.sol(x)[7]


REFERENCE_CASES = [
    # Sp, mu, gamma, A, k, head_radius, head_aspect
    (4.0, 0.0, 0.0, 1.0, TWO_PI, 0.0, 1.0),
    (4.0, 100.0, 0.0, 1.0, TWO_PI, 0.0, 1.0),
    (4.0, 100.0, 1.0, 0.7, TWO_PI, 0.05, 1.0),
    (2.0, 30.0, 0.5, -1.3, 9.0, 0.1, 2.0),
    (7.0, 100.0, 1.0, 1.0, 3.0, 0.2, 3.0),
    (1.0, 0.0, 0.0, 1.0, -4.0, 0.05, 1.5),
]


@pytest.mark.parametrize("Sp,mu,gamma,A,k,b,aspect", [   # one (sliding, basal, head) by default
    case if case == REFERENCE_CASES[2] else pytest.param(*case, marks=pytest.mark.slow)
    for case in REFERENCE_CASES])
def test_waveform_matches_independent_bvp(Sp, mu, gamma, A, k, b, aspect):
    sol = swimming(Sp, mu, gamma, A, k, head_radius=b, head_aspect=aspect)
    ref = _reference(Sp, mu, gamma, A, k, b, sol.head_drag)
    s = np.linspace(0, 1, 41)
    y = sol.y_tilde(s)
    assert np.max(np.abs(y - ref(s))) / np.max(np.abs(y)) < 1e-7
    # theta~ = y~' (head pitch) at the base, by finite differences of the reference
    h = 1e-4
    th0_ref = (-3 * ref(0.0) + 4 * ref(h) - ref(2 * h)) / (2 * h)
    assert abs(sol.theta_tilde(np.array([0.0]))[0] - th0_ref) / np.max(np.abs(sol.theta_tilde(s))) < 1e-5


BALANCE_CASES = [(Sp, mu, g, b) for Sp in (0.3, 4.0, 20.0) for mu in (0.0, 100.0, 1e4)
                 for g in (0.0, 0.5, 1.0) for b in (0.0, 0.05, 0.5)]


@pytest.mark.parametrize("Sp,mu,gamma,b", BALANCE_CASES)
def test_force_and_torque_free_and_power_balance(Sp, mu, gamma, b):
    sol = swimming(Sp, mu, gamma, 1.0, TWO_PI, head_radius=b, head_aspect=1.7)
    force, torque, scale = sol.net_force_and_torque()
    # fluid force and torque on head + bundle, from the interior solution by quadrature
    assert abs(force) / scale < 1e-11
    assert abs(torque) / scale < 1e-9
    # the motors' mean power +<int f_a d_t Delta> equals the mean dissipation
    assert sol.motor_power() == pytest.approx(sol.power, rel=1e-9 / min(Sp, 1.0) ** 4)
    assert sol.power > 0


@pytest.mark.parametrize("Sp,mu,gamma,b", [(0.3, 0.0, 0.0, 0.0), (4.0, 100.0, 0.5, 0.05), (4.0, 100.0, 1.0, 0.3),
                                          (20.0, 1e4, 0.0, 0.1), (1.0, 30.0, 1.0, 2.0)])
def test_local_head_conditions_hold(Sp, mu, gamma, b):
    """The solver imposes the global force and torque balance; the head's local conditions
    n(0) = zeta_h,perp y_c,t and m(0) + b n(0) = zeta_hr theta_t(0) must follow, with the
    moment in its defining form m(0) = theta_s(0) + int_0^1 F (F by quadrature)."""
    sol = swimming(Sp, mu, gamma, 0.8, 7.0, head_radius=b, head_aspect=1.5)
    _, c_perp, c_rot = sol.head_drag
    q = 1j * Sp ** 4
    zero = np.array([0.0])
    d = [sol.derivative(zero, j)[0] for j in range(4)]
    I, J = sol._integrals()
    x, w = np.polynomial.legendre.leggauss(200)
    s = 0.5 * (x + 1); w = 0.5 * w
    F = mu * (sol.theta_tilde(s) - d[1] - gamma * I) + gamma * J - sol.active_tilde(s)
    F0 = mu * (-gamma * I) + gamma * J - sol.active_tilde(zero)[0]
    n0 = -d[3] + F0
    m0 = d[2] + F @ w
    yc = d[0] - b * d[1]
    scale = abs(d[3]) + abs(F0) + abs(q * c_perp * yc) + abs(sol.amplitude)
    assert abs(n0 + q * c_perp * yc) / scale < 1e-10
    scale_m = abs(d[2]) + np.abs(F) @ w + b * scale + abs(q * c_rot * d[1])
    assert abs(m0 + b * n0 + q * c_rot * d[1]) / scale_m < 1e-10


def test_small_sp_limit_is_exact():
    # quasi-static stroke: U tends to a constant as Sp -> 0 (the rigid heave and pitch are
    # fixed by O(1) global balances, not by O(Sp^4) local terms)
    for mu, gamma, b in ((0.0, 0.0, 0.0), (100.0, 0.5, 0.05), (1e4, 1.0, 0.1)):
        u = [swimming(Sp, mu, gamma, 1.0, TWO_PI, head_radius=b).swimming_speed for Sp in (1e-3, 1e-2, 0.1)]
        assert u[0] == pytest.approx(u[1], rel=1e-9) and u[1] == pytest.approx(u[2], rel=1e-6)


def test_ode_and_tip_conditions_hold():
    sol = swimming(4.0, 100.0, 0.5, 1.0, 7.0, head_radius=0.1)
    s = np.linspace(0, 1, 201)
    one = np.array([1.0])
    assert abs(sol.derivative(one, 2)[0]) / np.max(np.abs(sol.derivative(s, 2))) < 1e-10
    # integrated ODE between two points: y''' |_a^b = mu y' |_a^b + q int y + int (-f_a')
    a, c = np.array([0.2]), np.array([0.7])
    xs, ws = np.polynomial.legendre.leggauss(40)
    x = 0.45 + 0.25 * xs
    integral = 0.25 * ws @ sol.y_tilde(x)
    lhs = sol.derivative(c, 3)[0] - sol.derivative(a, 3)[0]
    rhs = (100 * (sol.derivative(c, 1)[0] - sol.derivative(a, 1)[0]) + 1j * 4.0 ** 4 * integral
           - (sol.active_tilde(c)[0] - sol.active_tilde(a)[0]))
    assert abs(lhs - rhs) / abs(lhs) < 1e-10


@pytest.mark.parametrize("mu,gamma,b", [(0.0, 0.0, 0.0), (100.0, 0.0, 0.05), (100.0, 1.0, 0.1), (1e3, 0.5, 0.0)])
def test_speed_scales_as_amplitude_squared_and_is_even(mu, gamma, b):
    base = swimming(4.0, mu, gamma, 1.0, TWO_PI, head_radius=b)
    for A in (1e-3, 0.3, 2.0, -0.3, -1.0):
        sol = swimming(4.0, mu, gamma, A, TWO_PI, head_radius=b)
        assert sol.swimming_speed == pytest.approx(A * A * base.swimming_speed, rel=1e-12)
        assert sol.efficiency == pytest.approx(A * A * base.efficiency, rel=1e-12)
        assert sol.power == pytest.approx(A * A * base.power, rel=1e-12)
    # A -> -A mirrors the waveform (y -> -y), i.e. the same beat half a period later
    plus, minus = swimming(4.0, mu, gamma, 0.3, TWO_PI, head_radius=b), swimming(4.0, mu, gamma, -0.3, TWO_PI, head_radius=b)
    s, t = np.linspace(0, 1, 11), 0.37
    assert np.allclose(minus.y(s, t), -plus.y(s, t), rtol=0, atol=1e-14 * np.max(np.abs(plus.y_tilde(s))))
    assert np.allclose(minus.y(s, t), plus.y(s, t + np.pi), rtol=0, atol=1e-13 * np.max(np.abs(plus.y_tilde(s))))
    assert minus.swimming_speed == plus.swimming_speed and plus.rotation_rate == 0.0


def test_direction_of_swimming():
    # a base-to-tip wave (k > 0) drives the bare Euler-Bernoulli bundle head (base) first
    assert swimming(4.0, 0.0, 0.0, 1.0, TWO_PI).swimming_speed > 0
    assert swimming(4.0, 0.0, 0.0, 1.0, -TWO_PI).swimming_speed < 0
    # isotropic drag: no propulsion at this order
    assert abs(swimming(4.0, 100.0, 0.0, 1.0, TWO_PI, head_radius=0.1, drag_ratio=1.0).swimming_speed) < 1e-18


def test_uniform_drive_is_absorbed_by_a_free_base():
    # k = 0: f_a uniform; with gamma = 1 the basal sliding takes it all, nothing moves
    sol = swimming(4.0, 100.0, 1.0, 1.0, 0.0, head_radius=0.1)
    assert np.max(np.abs(sol.y_tilde(np.linspace(0, 1, 21)))) < 1e-14
    assert abs(swimming(4.0, 100.0, 0.5, 1.0, 0.0).swimming_speed) >= 0   # defined for gamma < 1
    assert np.max(np.abs(swimming(4.0, 100.0, 0.5, 1.0, 0.0).y_tilde(np.linspace(0, 1, 5)))) > 1e-6


@pytest.mark.parametrize("r", [0.5, 0.8, 2.0])
def test_sliding_controlled_limit_is_gray_hancock(r):
    """Classical limit.  With stiff cross-links and a free base (mu -> infinity, gamma = 1)
    the motors set the sliding, mu theta = f_a: the bundle carries the travelling wave
    y = h cos(k s - t), h = k A / |k^4 + mu k^2 - i Sp^4| ~ A/(mu k), with no end loads.
    Resistive-force theory then gives the classical small-amplitude speed of a waving
    filament, U = (zeta_perp - zeta_par) h^2 k / (2 zeta_par) (Gray & Hancock
    1955, J. Exp. Biol. 32, 802; reviewed by Lauga & Powers 2009, Rep. Prog. Phys. 72,
    096601).  Whole wavelengths (k = 2 pi n) leave only the recoil of the finite filament,
    a relative correction O(1/k^2).  (A head is not in this limit: glued to the wave's base
    slope it heaves by ~k b h and the recoil stays O(1).)"""
    Sp, mu = 4.0, 1e6
    errs = []
    for n in (2, 4, 8, 16):
        k = TWO_PI * n
        sol = swimming(Sp, mu, 1.0, 1.0, k, drag_ratio=r)
        h = k / abs(k ** 4 + mu * k * k - 1j * Sp ** 4)
        gray_hancock = (1 - r) * h * h * k / 2 / r
        errs.append(abs(sol.swimming_speed / gray_hancock - 1))
    assert errs[-1] < 2e-3
    assert all(3.5 < a / b < 4.5 for a, b in zip(errs, errs[1:]))      # O(1/k^2)


def test_huge_head_holds_the_base():
    """head_radius -> infinity: head heave and pitch vanish, the bundle becomes a clamped
    bundle driven by active sliding (independent BVP with y(0) = y'(0) = 0), U -> 0."""
    Sp, mu, gamma, k = 4.0, 100.0, 0.5, TWO_PI
    ref = _reference(Sp, mu, gamma, 1.0, k, clamped=True)
    s = np.linspace(0, 1, 21)
    errs, speeds = [], []
    for b in (1.0, 10.0, 100.0):
        sol = swimming(Sp, mu, gamma, 1.0, k, head_radius=b)
        errs.append(np.max(np.abs(sol.y_tilde(s) - ref(s))) / np.max(np.abs(ref(s))))
        speeds.append(abs(sol.swimming_speed))
    assert errs[-1] < 1e-3 and errs[0] > errs[1] > errs[2]
    assert speeds[0] > speeds[1] > speeds[2]


def test_head_drag_coefficients():
    eta = 0.5
    c = head_drag_coefficients(0.1, 1.0, eta)
    assert c == pytest.approx((6 * np.pi * eta * 0.1, 6 * np.pi * eta * 0.1, 8 * np.pi * eta * 1e-3), rel=1e-14)
    # nearly spherical: continuous onto the sphere (series branch)
    assert head_drag_coefficients(0.1, 1.0 + 1e-9, eta) == pytest.approx(c, rel=1e-8)
    # the series (e <= 1/2) and the closed form agree where they meet
    e = 0.5
    asp = 1 / np.sqrt(1 - e * e)
    lo, hi = head_drag_coefficients(1.0, asp * (1 - 1e-12)), head_drag_coefficients(1.0, asp * (1 + 1e-12))
    assert lo == pytest.approx(hi, rel=1e-10)
    # slender limit (Batchelor 1970): 4 pi eta a/(ln(2a/b) - 1/2), 8 pi eta a/(ln(2a/b) + 1/2),
    # (8/3) pi eta a^3/(ln(2a/b) - 1/2), with relative corrections O(1/ln^2)
    a, asp = 1.0, 1e6
    lg = np.log(2 * asp)
    par, perp, rot = head_drag_coefficients(a, asp, eta)
    assert par == pytest.approx(4 * np.pi * eta * a / (lg - 0.5), rel=2 / lg ** 2)
    assert perp == pytest.approx(8 * np.pi * eta * a / (lg + 0.5), rel=2 / lg ** 2)
    assert rot == pytest.approx(8 / 3 * np.pi * eta * a ** 3 / (lg - 0.5), rel=2 / lg ** 2)
    # prolate: parallel drag below perpendicular
    assert head_drag_coefficients(1.0, 3.0)[0] < head_drag_coefficients(1.0, 3.0)[1]


def test_explicit_head_drag_and_bare_bundle():
    a = swimming(4.0, 100.0, 0.0, 1.0, TWO_PI, head_radius=0.1, head_aspect=2.0)
    b = swimming(4.0, 100.0, 0.0, 1.0, TWO_PI, head_radius=0.1, head_drag=a.head_drag)
    assert b.swimming_speed == a.swimming_speed
    assert swimming(4.0, 100.0, 0.0, 1.0, TWO_PI).head_drag == (0.0, 0.0, 0.0)


def test_sliding_includes_basal_part():
    sol = swimming(4.0, 100.0, 0.5, 1.0, 5.0, head_radius=0.05)
    I, J = sol._integrals()
    d0 = sol.sliding_tilde(np.array([0.0]))[0]
    assert d0 == pytest.approx(-0.5 * I + 0.5 / 100.0 * J, rel=1e-12)
    with pytest.raises(ValueError, match="unbounded"):
        swimming(4.0, 0.0, 1.0, 1.0, 5.0).sliding(0.5, 0.0)
    assert np.isfinite(swimming(4.0, 0.0, 1.0, 1.0, 5.0).motor_power())


@pytest.mark.parametrize("kwargs,field", [
    (dict(Sp=0.0), "Sp"), (dict(mu=-1.0), "mu"), (dict(gamma=1.5), "gamma"),
    (dict(amplitude=np.nan), "amplitude"), (dict(wavenumber=np.inf), "wavenumber"),
    (dict(head_radius=-0.1), "head_radius"), (dict(head_aspect=0.5), "head_aspect"),
    (dict(drag_ratio=0.0), "drag_ratio"), (dict(viscosity=0.0), "viscosity"),
    (dict(head_drag=(1.0, -1.0, 0.0)), "head_drag"), (dict(head_drag=(1.0, 2.0)), "head_drag"),
    (dict(amplitude="big"), "amplitude"), (dict(Sp=[1.0, 2.0]), "Sp"),
    (dict(wavenumber=1e9), "wavenumber"), (dict(head_drag=("a", "b", "c")), "head_drag"),
    (dict(head_drag="abc"), "head_drag"), (dict(head_drag=(1.0, np.nan, 0.0)), "head_drag"),
    (dict(amplitude=True), "amplitude"), (dict(mu=np.inf), "mu"),
])
def test_bad_input_names_the_field(kwargs, field):
    args = dict(Sp=4.0, mu=100.0, gamma=0.0, amplitude=1.0, wavenumber=TWO_PI)
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        swimming(**args)


def test_cli_swimmer(capsys):
    import json
    from counterbend.nonlinear.cli import main
    assert main(["linear", "swimmer", "--mu", "100", "--gamma", "1", "--head-radius", "0.05",
                 "--head-aspect", "1.67", "--points", "3"]) == 0
    out = capsys.readouterr().out
    u = swimming(4.0, 100.0, 1.0, 1.0, TWO_PI, head_radius=0.05, head_aspect=1.67).swimming_speed
    assert "Free swimmer (linear theory)" in out and f"swimming_speed U = {u:.10g} L omega" in out
    assert main(["linear", "swimmer", "--mu", "0", "--gamma", "1", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["swimming_speed"] > 0 and len(rep["s"]) == 11
    assert main(["linear", "swimmer", "--head-aspect", "0.5"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "head_aspect" in err


def test_second_order_means_by_time_sampling():
    """U, P and the efficiency from the real fields sampled in s and t (trapezoid in t is
    exact for trigonometric polynomials), against the complex-amplitude averages."""
    sol = swimming(4.0, 100.0, 0.5, 1.0, 9.0, head_radius=0.08, head_aspect=2.0)
    c_par, c_perp, c_rot = sol.head_drag
    r, b, q4 = sol.drag_ratio, sol.head_radius, sol.Sp ** 4
    x, w = np.polynomial.legendre.leggauss(120)
    s, w = 0.5 * (x + 1), 0.5 * w
    t = np.linspace(0, TWO_PI, 64, endpoint=False)[:, None]
    dt = 1e-5                                           # y_t by a central difference in t
    y_t = (sol.y(s, t + dt) - sol.y(s, t - dt)) / (2 * dt)
    th = sol.theta(s, t)
    th0 = sol.head_angle(t)[:, 0]
    yc_t = (sol.head_heave(t + dt) - sol.head_heave(t - dt))[:, 0] / (2 * dt)
    th0_t = (sol.head_angle(t + dt) - sol.head_angle(t - dt))[:, 0] / (2 * dt)
    thrust = (1 - r) * np.mean((th * y_t) @ w) + (c_perp - c_par) * np.mean(th0 * yc_t)
    V = thrust / (r + c_par)
    assert -V == pytest.approx(sol.swimming_speed, rel=1e-8)
    P = q4 * (np.mean((y_t ** 2) @ w) + c_perp * np.mean(yc_t ** 2) + c_rot * np.mean(th0_t ** 2))
    assert P == pytest.approx(sol.power, rel=1e-8)
    assert (r + c_par) * V * V * q4 / P == pytest.approx(sol.efficiency, rel=1e-8)
    # motors' power from the sampled sliding and drive
    d_t = (sol.sliding(s, t + dt) - sol.sliding(s, t - dt)) / (2 * dt)
    assert np.mean((sol.active_force(s, t) * d_t) @ w) == pytest.approx(P, rel=1e-7)


def test_linear_study_script(capsys):
    import importlib.util
    import os
    path = os.path.join(os.path.dirname(__file__), "..", "validation", "swimmer_linear_study.py")
    spec = importlib.util.spec_from_file_location("swimmer_linear_study", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.main([])
    out = capsys.readouterr().out
    assert "free swimmer, linear theory" in out
    res = mod.study(4.0, TWO_PI, 0.05, 1.67, np.array([0.0, 100.0, 1000.0]))
    for g in mod.GAMMAS:
        U = res[g][0]
        assert U[0] > U[1] > U[2] > 0 and 40 < U[1] / U[2] < 100     # -> 1/mu^2 for stiff links (52-58 here)
