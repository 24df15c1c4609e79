"""Discrete model internals: O(N) resistance solve, exact Jacobian, energy; on the
uniform grid and on a graded one (segment lengths h_i, every term)."""
import numpy as np
import pytest

from dense_reference import banded_newton, elastic_hessian, exact_jacobian, hessian
from dense_reference import resistance as resistance_matrix_dense

from counterbend.nonlinear.grid import segment_grid
from counterbend.nonlinear.model import BundleModel
from counterbend.nonlinear.terms import drag as D
from counterbend.nonlinear.terms import sliding as S

U0 = np.zeros(2)

CASES = [(0.0, 0.0, 1.0, 0.5), (100.0, 0.0, 256.0, 0.5), (37.0, 0.6, 3.0, 1.7), (5.0, 1.0, 1.0, 0.2)]

#: grids: uniform, and a strongly graded one (ratio 8, layers of mu = 400)
GRIDS = ["uniform", "graded"]


def _lengths(N, grid):
    """None (uniform) or graded segment lengths (random-looking, smooth, sum 1)."""
    return None if grid == "uniform" else segment_grid(N, "graded", 400.0, 8.0)


def _h(N, grid):
    return np.full(N, 1.0 / N) if grid == "uniform" else _lengths(N, grid)


def _model(N, mu, gamma, zp, ratio, A=0.3, grid="uniform"):
    return BundleModel(N, mu, gamma, zp, ratio, lambda t: A * np.cos(t),
                       lengths=_lengths(N, grid))


def _resistance_reference(theta, zeta_perp, zeta_par, h=None):
    """Dense R(theta) = sum_i h_i J_i^T Z_i J_i + zeta_perp h_i^3/12 I, J_i = d v_i / d thetadot
    (written independently of the drag module)."""
    N = theta.size
    h = np.full(N, 1.0 / N) if h is None else np.asarray(h, float)
    nvec = np.stack([-np.sin(theta), np.cos(theta)], axis=1)
    tvec = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    R = zeta_perp * np.diag(h**3) / 12.0
    for i in range(N):
        J = np.zeros((2, N))
        J[:, :i] = h[:i] * nvec[:i].T
        J[:, i] = 0.5 * h[i] * nvec[i]
        Z = zeta_perp * np.outer(nvec[i], nvec[i]) + zeta_par * np.outer(tvec[i], tvec[i])
        R += h[i] * J.T @ Z @ J
    return R


def _state(N, seed=0, scale=1.0):
    rng = np.random.default_rng(seed)
    return scale * rng.normal(size=N) + np.linspace(0.0, 2.0, N)


@pytest.mark.parametrize("grid", GRIDS)
@pytest.mark.parametrize("mu,gamma,zp,ratio", CASES)
@pytest.mark.parametrize("N", [1, 2, 17])
def test_chain_solve_matches_dense_resistance(N, mu, gamma, zp, ratio, grid):
    m = _model(N, mu, gamma, zp, ratio, grid=grid)
    th = _state(N)
    g = m.gradient(0.4, th)
    h = _h(N, grid)
    R = resistance_matrix_dense(th, zp, ratio * zp, _lengths(N, grid))
    assert np.allclose(R, _resistance_reference(th, zp, ratio * zp, h), rtol=1e-12,
                       atol=1e-14 * np.abs(R).max())
    assert np.allclose(R, R.T)
    assert np.all(np.linalg.eigvalsh(R) > 0)
    w_dense = np.linalg.solve(R, -g)
    w = m.rhs(0.4, th)
    assert np.max(np.abs(w - w_dense)) <= 1e-10 * np.max(np.abs(w_dense))
    # many right-hand sides at once
    G = np.random.default_rng(1).normal(size=(N, 5))
    W = D.chain_solve(th, G, h, zp, ratio * zp, U0)
    assert np.allclose(W, np.linalg.solve(R, -G), rtol=1e-10, atol=1e-12 * np.abs(W).max())


@pytest.mark.parametrize("grid", GRIDS)
@pytest.mark.parametrize("mu,gamma,zp,ratio", CASES)
def test_analytic_jacobian_matches_finite_differences(mu, gamma, zp, ratio, grid):
    """The assembly's dense Jacobian (the exact operator's columns) against finite
    differences of the right-hand side and the dense reference R J = dQ/dtheta - H."""
    N = 12
    m = _model(N, mu, gamma, zp, ratio, grid=grid)
    th = _state(N, seed=3, scale=0.7)
    J = m.jac(0.9, th)
    assert np.allclose(J, exact_jacobian(m, 0.9, th), rtol=1e-9, atol=1e-9 * np.abs(J).max())
    eps = 1e-6
    Jfd = np.empty((N, N))
    for k in range(N):
        e = np.zeros(N)
        e[k] = eps
        Jfd[:, k] = (m.rhs(0.9, th + e) - m.rhs(0.9, th - e)) / (2 * eps)
    assert np.linalg.norm(J - Jfd) <= 1e-6 * np.linalg.norm(J)


@pytest.mark.parametrize("grid", GRIDS)
@pytest.mark.parametrize("mu,gamma", [(0.0, 0.0), (100.0, 0.3), (10.0, 1.0)])
def test_gradient_and_hessian_of_elastic_energy(mu, gamma, grid):
    N = 9
    m = _model(N, mu, gamma, 1.0, 0.5, grid=grid)
    th = _state(N, seed=5)
    t = 0.3
    U = lambda x: sum(m.energies(t, x))
    eps = 1e-5
    gfd = np.array([(U(th + eps * e) - U(th - eps * e)) / (2 * eps) for e in np.eye(N)])
    g = m.gradient(t, th)
    assert np.allclose(g, gfd, rtol=1e-7, atol=1e-7 * np.abs(g).max())
    Hfd = np.array([(m.gradient(t, th + eps * e) - m.gradient(t, th - eps * e)) / (2 * eps)
                    for e in np.eye(N)]).T
    H = m.hessian_structure(t, th).dense()
    assert np.allclose(H, Hfd, atol=1e-6 * np.abs(H).max())
    assert np.allclose(elastic_hessian(N, mu, gamma, lengths=_lengths(N, grid)), H)


@pytest.mark.parametrize("grid", GRIDS)
def test_sliding_energy_closed_form(grid):
    """U_s + U_0 = (mu / 2)[sum h_i phi_i^2 - gamma I^2], I = sum h_i phi_i
    (uniform: (mu h / 2)[sum phi^2 - gamma N mean(phi)^2])."""
    N, mu, gamma, tb = 11, 50.0, 0.4, 0.2
    h = _h(N, grid)
    th = _state(N, seed=7)
    us, u0 = S.sliding_energy(th, tb, h, mu, gamma)
    phi = th - tb
    big_i = np.sum(h * phi)
    assert np.isclose(us + u0, mu / 2 * (np.sum(h * phi**2) - gamma * big_i ** 2))
    if grid == "uniform":
        assert np.isclose(us + u0, mu / (2 * N) * (np.sum(phi**2) - gamma * N * phi.mean() ** 2))
    d, d0 = S.sliding_displacement(th, tb, h, gamma)
    assert np.isclose(d0, -gamma * big_i)
    assert np.allclose(d, d0 + phi)


@pytest.mark.parametrize("grid", GRIDS)
def test_dissipation_balances_energy_rate(grid):
    """dU/dt = grad U . thetadot = fluid power = -thetadot . R thetadot < 0
    (clamped base, theta_b constant)."""
    N = 15
    m = BundleModel(N, 80.0, 0.5, 1.0, 0.5, lambda t: 0.1, lengths=_lengths(N, grid))
    th = _state(N, seed=2)
    w = m.rhs(0.0, th)
    f, tq = D.drag_forces(th, w, _h(N, grid), 1.0, 0.5, U0)
    v = D.midpoint_velocities(th, w, _h(N, grid), U0)
    power = np.sum(f * v) + np.sum(tq * w)
    dUdt = m.gradient(0.0, th) @ w
    assert dUdt < 0
    assert np.isclose(power, dUdt, rtol=1e-10)


@pytest.mark.parametrize("grid", GRIDS)
@pytest.mark.parametrize("exact", [True, False])
@pytest.mark.parametrize("mu,gamma", [(0.0, 0.0), (100.0, 0.0), (40.0, 0.7), (10.0, 1.0)])
@pytest.mark.parametrize("N", [1, 2, 23])
def test_chain_newton_matrix_matches_dense(N, mu, gamma, exact, grid):
    """The model's O(N) banded Newton operator (I - c J)^{-1} b against dense algebra:
    exact J (the analytic Jacobian) or its elastic part -R^{-1} H."""
    zp, ratio, c, t = 7.0, 0.5, 0.013, 0.7
    m = _model(N, mu, gamma, zp, ratio, grid=grid)
    th = _state(N, seed=11)
    if exact:
        J = exact_jacobian(m, t, th)
    else:
        J = -np.linalg.solve(resistance_matrix_dense(th, zp, ratio * zp, _lengths(N, grid)),
                             hessian(m, t, th))
    b = np.random.default_rng(4).normal(size=N)
    x_dense = np.linalg.solve(np.eye(N) - c * J, b)
    x = m.newton_operator(t, th, c, exact).solve(b)
    assert np.allclose(x, x_dense, rtol=1e-9, atol=1e-9 * np.abs(x_dense).max())
    # and the former LAPACK band operator (an independent O(N) implementation)
    ref = banded_newton(m, t, th, c, exact).solve(b)
    assert np.allclose(x, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_elastic_jacobian_is_exact_at_rest():
    """At rest (thetadot = 0) the drag-geometry term vanishes: J = -R^{-1} H."""
    N = 10
    m = BundleModel(N, 30.0, 0.4, 1.0, 0.5, lambda t: 0.2)
    th = np.full(N, 0.2)
    R = resistance_matrix_dense(th, 1.0, 0.5)
    assert np.allclose(m.jac(0.0, th), -np.linalg.solve(R, hessian(m, 0.0, th)), atol=1e-9)


@pytest.mark.parametrize("grid", GRIDS)
@pytest.mark.parametrize("hinged", [False, True])
@pytest.mark.parametrize("mu,gamma", [pytest.param(0.0, 0.0, marks=pytest.mark.slow),  # a
                                      (40.0, 0.7), (10.0, 1.0)])      # program of its own
def test_hessian_structure_matvec_solve_and_dense_agree(mu, gamma, hinged, grid):
    """The model's Hessian declaration (tridiagonal + low rank, load included): its
    product and O(N) solve against the dense matrix it stands for."""
    N = 13
    m = BundleModel(N, mu, gamma, 1.0, 0.5, lambda t: 0.1, hinged=hinged,
                    point_force=(0.3, -0.8), force_position=0.6, lengths=_lengths(N, grid))
    th = _state(N, seed=9, scale=0.3)
    H = m.hessian_structure(0.0, th)
    Hd = hessian(m, 0.0, th)
    assert np.allclose(H.dense(), Hd)
    b = np.random.default_rng(2).normal(size=N)
    assert np.allclose(H.matvec(b), Hd @ b)
    if not hinged:             # the hinged Hessian has the rigid-rotation zero mode
        assert np.allclose(H.solve(b), np.linalg.solve(Hd, b), rtol=1e-9)
