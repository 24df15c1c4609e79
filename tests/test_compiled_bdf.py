"""The compiled BDF (nonlinear/_ndf.py), the model assembly it runs (nonlinear/_assembly.py)
and its two executors (nonlinear/_executors.py: compiled and interpreted)."""
import math
import subprocess
import sys

import numpy as np
import pytest
from numba import types
from scipy.integrate import solve_ivp
from scipy.linalg import lapack

from dense_reference import banded_newton, exact_jacobian, hessian, resistance

from counterbend.nonlinear import Actuation, BundleParameters, Relaxation, simulate
from counterbend.nonlinear import _assembly, _executors, _ndf, odesolvers
from counterbend.nonlinear._jit import jit_address, njit
from counterbend.nonlinear.simulation import SimulationFailed
from counterbend.nonlinear.solvers import StiffIntegrator


# --- a small stiff linear test problem: y' = A y + b sin t, A with eigenvalues -1..-1e4
@njit(cache=True)
def lin_rhs(t, y, p):
    n = y.shape[0]
    a = p[:n * n].reshape((n, n))
    return a @ y + p[n * n:] * np.sin(t)


@njit(cache=True)
def lin_factor(m, t, y, c, p):
    n = y.shape[0]
    a = np.eye(n) - c * p[:n * n].reshape((n, n))
    return (np.linalg.inv(a),), 0


@njit(cache=True)
def lin_solve(fac, b, p):
    return fac[0] @ b


# a problem of another factors type than the assembly's, run by the loop over addresses
LIN_FACTORS = types.Tuple((types.Array(types.float64, 2, "F"),))     # LAPACK's inverse
_sigs = _ndf.pointer_signatures(LIN_FACTORS)
lin_start, lin_advance = _ndf.pointer_loop(LIN_FACTORS)


def lin_problem():
    return np.array([jit_address(f, s) for f, s in zip((lin_rhs, lin_factor, lin_solve), _sigs)],
                    dtype=np.int64)


def linear_problem(n=6, seed=1):
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    a = q @ np.diag(-np.logspace(0, 4, n)) @ q.T
    b = rng.standard_normal(n)
    return a, b, np.concatenate([a.ravel(), b])


def run_linear(p, y0, t1, t_eval, rtol, atol, max_steps=10**9, max_step=np.inf,
               first_step=0.0):
    n = y0.size
    st = np.zeros(_ndf.ST_SIZE)
    cnt = np.zeros(_ndf.CNT_SIZE, dtype=np.int64)
    D = np.zeros((_ndf.MAX_ORDER + 3, n))
    yj = np.zeros(n)
    m = lin_problem()
    lin_start(m, p, 0.0, y0, t1, rtol, atol, max_step, first_step, st, cnt, D, yj)
    y_eval = np.full((t_eval.size, n), np.nan)
    k = 64
    orders = []
    while cnt[_ndf.CNT_STATUS] == _ndf.RUNNING:
        taken = lin_advance(m, p, st, cnt, D, yj, t1, max_steps, t_eval, y_eval, np.empty(k),
                            np.empty(k), np.empty(k, dtype=np.int64),
                            np.empty((k, _ndf.MAX_ORDER + 1, n)))
        orders.append(int(st[_ndf.ST_ORDER]))
        if taken == 0:
            break
    return y_eval, cnt, orders


def test_linear_problem_matches_scipy_bdf_at_tolerance():
    a, b, p = linear_problem()
    y0 = np.ones(6)
    t_eval = np.linspace(0.0, 10.0, 41)
    y, cnt, orders = run_linear(p, y0, 10.0, t_eval, 1e-8, 1e-10)
    assert cnt[_ndf.CNT_STATUS] == _ndf.FINISHED
    ref = solve_ivp(lambda t, y: a @ y + b * np.sin(t), (0, 10), y0, method="BDF",
                    jac=a, rtol=1e-12, atol=1e-14, t_eval=t_eval)
    err = np.max(np.abs(y - ref.y.T))
    assert err < 1e-6, err
    # same algorithm as scipy's BDF at the same tolerance: same work within a few %
    same = solve_ivp(lambda t, y: a @ y + b * np.sin(t), (0, 10), y0, method="BDF",
                     jac=a, rtol=1e-8, atol=1e-10)
    assert abs(cnt[_ndf.CNT_NFEV] - same.nfev) <= 0.05 * same.nfev
    assert abs(cnt[_ndf.CNT_STEPS] - (len(same.t) - 1)) <= 0.05 * len(same.t)
    # order selection reaches high orders at tight tolerance; stats are sane
    assert max(orders) >= 3
    assert cnt[_ndf.CNT_NLU] < cnt[_ndf.CNT_NFEV]
    assert cnt[_ndf.CNT_STEPS] < 2000


def test_error_scales_with_tolerance():
    a, b, p = linear_problem()
    y0 = np.ones(6)
    t_eval = np.array([5.0])
    ref = solve_ivp(lambda t, y: a @ y + b * np.sin(t), (0, 5), y0, method="BDF",
                    jac=a, rtol=1e-12, atol=1e-14, t_eval=t_eval).y[:, -1]
    errs, steps = [], []
    for rtol in (1e-4, 1e-6, 1e-8):
        y, cnt, _ = run_linear(p, y0, 5.0, t_eval, rtol, rtol * 1e-2)
        errs.append(np.max(np.abs(y[-1] - ref)))
        steps.append(cnt[_ndf.CNT_STEPS])
    assert errs[0] > errs[1] > errs[2]
    assert steps[0] < steps[1] < steps[2]


def test_max_steps_stops_cleanly():
    a, b, p = linear_problem()
    y, cnt, _ = run_linear(p, np.ones(6), 10.0, np.array([10.0]), 1e-10, 1e-12,
                           max_steps=25)
    assert cnt[_ndf.CNT_STATUS] == _ndf.MAX_STEPS
    assert cnt[_ndf.CNT_STEPS] == 25
    assert np.isnan(y).all()


# the loop specialised to three problem functions (_ndf.specialise), which take the problem
# value m (unused here) first
@njit(cache=True)
def blowup_rhs(m, t, y, p):
    return p[0] * y * y          # y' = y^2: y = 1/(1 - t), singular at t = 1


@njit(cache=True)
def blowup_factor(m, t, y, c, p):
    return (np.array([c * 2.0 * p[0] * y[0]]),), 0


@njit(cache=True)
def blowup_solve(m, fac, b, p):
    return b / (1.0 - fac[0][0])


blow_start, blow_advance = _ndf.specialise("test_blowup", blowup_rhs, blowup_factor,
                                           blowup_solve)


def test_step_size_underflow_fails_instead_of_hanging():
    st = np.zeros(_ndf.ST_SIZE)
    cnt = np.zeros(_ndf.CNT_SIZE, dtype=np.int64)
    D = np.zeros((_ndf.MAX_ORDER + 3, 1))
    yj = np.zeros(1)
    p = np.ones(1)
    m = np.zeros(0, dtype=np.int64)
    blow_start(m, p, 0.0, np.ones(1), 2.0, 1e-6, 1e-8, np.inf, 0.0, st, cnt, D, yj)
    none = np.zeros(0)
    blow_advance(m, p, st, cnt, D, yj, 2.0, 10**6, none, np.zeros((0, 1)), none, none,
                 np.zeros(0, dtype=np.int64), np.zeros((0, 1, 1)))
    assert cnt[_ndf.CNT_STATUS] in (_ndf.TOO_SMALL_STEP, _ndf.NOT_FINITE)
    assert st[_ndf.ST_T] < 1.0
    assert cnt[_ndf.CNT_STEPS] < 10**5


def test_band_lu_matches_lapack():
    rng = np.random.default_rng(3)
    n, kl, ku = 40, 3, 2
    a = np.zeros((n, n))
    for i in range(n):
        for j in range(max(0, i - kl), min(n, i + ku + 1)):
            a[i, j] = rng.standard_normal()
    ab = np.zeros((2 * kl + ku + 1, n))
    for j in range(n):
        for i in range(max(0, j - ku), min(n, j + kl + 1)):
            ab[kl + ku + i - j, j] = a[i, j]
    b = rng.standard_normal(n)
    lu, piv, info = lapack.dgbtrf(ab.copy(), kl, ku)
    x_ref, _ = lapack.dgbtrs(lu, kl, ku, b, piv)
    mine = np.ascontiguousarray(ab.T)
    mpiv, minfo = _ndf.band_factor(mine, kl, ku)
    x = _ndf.band_solve(mine, kl, ku, mpiv, b.copy())
    assert minfo == info == 0
    np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(x, x_ref, rtol=1e-12, atol=1e-13)
    sing = np.zeros_like(ab.T)
    assert _ndf.band_factor(sing, kl, ku)[1] == 1


# --- the bundle --------------------------------------------------------------------
@pytest.mark.parametrize("mu,gamma", [(0.0, 0.0), (100.0, 0.3)])
def test_bundle_matches_solve_ivp_bdf(mu, gamma):
    p = BundleParameters(mu=mu, gamma=gamma, Sp=4)
    scene = Actuation(amplitude=0.3, periods=1, start="rest")
    model = scene.build_model(p, 20)
    y0 = scene.initial_state(p, 20)
    t_eval = np.linspace(0, 2 * math.pi, 9)
    r = _executors.integrate(model, (0, 2 * math.pi), y0, t_eval=t_eval, rtol=1e-7, atol=1e-9)
    assert r["success"], r["message"]
    ref = solve_ivp(model.rhs, (0, 2 * math.pi), y0, method="BDF", jac=model.jac,
                    rtol=1e-11, atol=1e-13, t_eval=t_eval)
    err = np.max(np.abs(r["y"] - ref.y))
    assert err < 3e-6, err
    assert 0 < r["nlu"] < r["nfev"] and r["steps"] > 10


@pytest.mark.parametrize("exact", [False, True])
def test_chain_newton_solve_is_the_dense_algebra(exact):
    p = BundleParameters(mu=50.0, gamma=0.4, Sp=3)
    scene = Actuation(amplitude=0.4, periods=1)
    model = scene.build_model(p, 12)
    rng = np.random.default_rng(0)
    theta = 0.4 + 0.3 * rng.standard_normal(12)
    t, c = 0.7, 0.013
    rhs, factor, solve = model.program.compiled()[:3]
    pp = model.packed(exact)
    fac, info = factor(t, theta, c, pp)
    b = rng.standard_normal(12)
    x = solve(fac, b, pp)
    if exact:
        jac = exact_jacobian(model, t, theta)
    else:   # modified Newton: J ~ -R^{-1} H
        R = resistance(theta, model.zeta_perp, model.zeta_par)
        jac = -np.linalg.solve(R, hessian(model, t, theta))
    assert info == 0
    np.testing.assert_allclose(x, np.linalg.solve(np.eye(12) - c * jac, b), rtol=1e-8)
    np.testing.assert_allclose(rhs(t, theta, pp), model.rhs(t, theta))


def _scene_models(N=12):
    """A model of every shipped scene (and the body force), with low-rank Hessian parts."""
    from counterbend.nonlinear.model import Model
    from counterbend.nonlinear.scenes.probe import Probe
    from counterbend.nonlinear.scenes.transverse import TransverseDrive
    from counterbend.nonlinear.terms import Bending, Clamped, RFTDrag, Sliding
    from counterbend.nonlinear.terms.body_force import BodyForce
    from counterbend.nonlinear.grid import segment_grid
    from counterbend.nonlinear.scenes.base import scene_model
    p = BundleParameters(mu=50.0, gamma=0.4, Sp=3)
    p0 = BundleParameters(mu=0.0, gamma=0.0, Sp=3)
    h = segment_grid(N, "graded", 1000.0, 12.0)
    assert h.max() / h.min() > 5
    return {
        "actuation": Actuation(amplitude=0.4).build_model(p, N),
        "relaxation": Relaxation(clamp_angle=0.3).build_model(p, N),
        "probe": Probe(force=(0.4, -1.5), position=0.7).build_model(p, N),
        "transverse": TransverseDrive(amplitude=0.3).build_model(p, N),
        "hinged": TransverseDrive(amplitude=0.3, base="hinged").build_model(p, N),
        "hinged_mu0": TransverseDrive(amplitude=0.3, base="hinged").build_model(p0, N),
        "body_force": Model(N, (Bending(N), Sliding(N, 20.0, 0.3), BodyForce(N, (0.5, -2.0))),
                            RFTDrag(N, 2.0, 1.0), Clamped(0.2)),
        # graded segment lengths (nonlinear/grid.py): every kernel takes h_i
        "probe_graded": scene_model(Probe(force=(0.4, -1.5), position=0.7), p, N, h),
        "hinged_graded": scene_model(TransverseDrive(amplitude=0.3, base="hinged"), p, N, h),
        "actuation_graded": scene_model(Actuation(amplitude=0.4), p, N, h),
    }


@pytest.mark.parametrize("name", list(_scene_models()))
@pytest.mark.parametrize("exact", [False, True])
def test_compiled_assembly_is_the_interpreted_one_and_the_references(name, exact):
    """rhs and the Newton solve of the compiled assembly equal the interpreted one (the
    model's rhs, newton_operator: the same glue run by Python) bit for bit, and the
    independent references: the LAPACK band operator (tests/dense_reference.py) and, for
    the modified operator, dense algebra from the generalised force."""
    model = _scene_models()[name]
    rng = np.random.default_rng(1)
    theta = 0.3 + 0.3 * rng.standard_normal(12)
    t, c = 0.7, 0.013
    rhs, factor, solve = model.program.compiled()[:3]
    pp = model.packed(exact)
    assert np.array_equal(rhs(t, theta, pp), model.rhs(t, theta))
    fac, info = factor(t, theta, c, pp)
    assert info == 0
    b = rng.standard_normal(12)
    x = solve(fac, b, pp)
    assert np.array_equal(x, model.newton_operator(t, theta, c, exact).solve(b))
    ref = banded_newton(model, t, theta, c, exact).solve(b)
    np.testing.assert_allclose(x, ref, rtol=1e-9, atol=1e-12)
    if not exact:
        R = resistance(theta, model.zeta_perp, model.zeta_par, model.h)
        dense = np.linalg.solve(np.eye(12) + c * np.linalg.solve(R, hessian(model, t, theta)),
                                b)
        np.testing.assert_allclose(x, dense, rtol=1e-9, atol=1e-12)


def test_chain_elimination_is_the_dense_solve_and_refuses_indefinite():
    from counterbend.nonlinear.terms import Bending, RFTDrag
    from counterbend.nonlinear.terms.drag import chain_newton_factor, chain_newton_solve
    rng = np.random.default_rng(2)
    for N in (1, 2, 9, 120):
        theta = rng.standard_normal(N)
        lengths = rng.uniform(0.5, 2.0, N)             # graded segments too
        drag = RFTDrag(N, 30.0, 15.0, lengths / lengths.sum())
        H = Bending(N).hessian(None, None)
        rdiag = rng.uniform(0.0, 1.0, N) * (N > 2)     # a resistance diagonal (friction)
        for c in (1e-7, 1e-2, 1.0):
            M = drag.resistance_dense(theta) + np.diag(rdiag) + c * H.dense()
            fac = np.empty((N, 6))
            assert chain_newton_factor(theta, c, drag.h, 30.0, 15.0, H.diag, H.off, rdiag,
                                       fac) == 0
            q = rng.standard_normal(N)
            y = chain_newton_solve(fac, q, np.empty(N))
            np.testing.assert_allclose(y, np.linalg.solve(M, q), rtol=1e-9,
                                       atol=1e-9 * np.abs(y).max())
    # a negative-definite stiffness: a pivot is not positive, reported (the adapter then
    # takes the pivoting band LU)
    fac = np.empty((9, 6))
    assert chain_newton_factor(np.zeros(9), 1.0, np.full(9, 1 / 9), 1.0, 0.5, -np.ones(9),
                               np.zeros(8), np.zeros(9), fac) > 0


def test_compressed_probe_falls_back_to_the_band_lu():
    """A strong compressive tip load makes R + c H_s indefinite for large c: the factor
    then takes the band LU, and the solve is still (I - c J)^{-1}.  (Cross-linked: the
    probe's program of the default run; a weak load keeps the chain's own factor.)"""
    from counterbend.nonlinear.model import BundleModel
    from counterbend.nonlinear.scenes.base import ConstantBase
    weak = BundleModel(10, 30.0, 0.5, 1.0, 0.5, ConstantBase(0.0), point_force=(-1.0, 0.0))
    m = BundleModel(10, 30.0, 0.5, 1.0, 0.5, ConstantBase(0.0), point_force=(-400.0, 0.0))
    _, factor, solve = m.program.compiled()[:3]
    pp = m.packed()
    theta = np.full(10, 0.01)
    assert factor(0.0, theta, 0.5, weak.packed())[0][2].shape[0] == 0   # the chain's
    fac, info = factor(0.0, theta, 0.5, pp)
    assert info == 0 and fac[2].shape[0] == 50          # the band factors are in use
    b = np.arange(10.0)
    np.testing.assert_allclose(solve(fac, b, pp), banded_newton(m, 0.0, theta, 0.5).solve(b),
                               rtol=1e-9)


def _every_scene():
    from counterbend.nonlinear.scenes.probe import Probe
    from counterbend.nonlinear.scenes.transverse import TransverseDrive
    return [Actuation(amplitude=0.2, periods=1), Relaxation(), Probe(),
            TransverseDrive(amplitude=0.2, periods=1),
            TransverseDrive(amplitude=0.2, periods=1, base="hinged")]


@pytest.mark.parametrize("k", range(5))
def test_every_scene_compiled_equals_chainbdf_and_lsoda(k):
    """auto runs every shipped scene on CompiledBDF; ChainBDF (the same loop interpreted
    on the model's Python interface) takes exactly the same steps; LSODA (dense exact
    Jacobian, another algorithm) agrees to the tolerance."""
    scene = _every_scene()[k]
    p = BundleParameters(mu=50.0, gamma=0.3, Sp=4)
    kw = dict(N=16, n_frames=5, rtol=1e-8, atol=1e-10)
    a = simulate(p, scene, method="auto", **kw)
    c = simulate(p, scene, method="ChainBDF", **kw)
    lsoda = simulate(p, scene, method="LSODA", **kw)
    assert a.stats.method == "CompiledBDF" and c.stats.method == "ChainBDF"
    assert a.status == c.status and (a.stats.steps, a.stats.nfev) == (c.stats.steps,
                                                                      c.stats.nfev)
    np.testing.assert_allclose(a.theta, c.theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.theta[-1], lsoda.theta[-1], rtol=0, atol=1e-6)
    assert a.status.split(" at ")[0] == lsoda.status.split(" at ")[0]


def _python_body_force():
    """A body force whose kernels are plain Python (not numba): a term no compiled
    executor can run; the same physics as BodyForce (its kernels' Python functions)."""
    from counterbend.nonlinear.terms import Term, TermKernels
    from counterbend.nonlinear.terms.body_force import (BodyForce, body_force_term_gradient,
                                                        body_force_term_stiffness)

    class PythonWeight(BodyForce):
        kernels = TermKernels(gradient=body_force_term_gradient.py_func,
                              stiffness=body_force_term_stiffness.py_func)

    assert issubclass(PythonWeight, Term)
    return PythonWeight


def test_auto_falls_back_to_chainbdf_for_what_is_not_compiled():
    """A term whose kernels are plain Python, or a base angle without declared harmonics,
    runs under auto on ChainBDF (the same assembly interpreted) with a one-line notice;
    CompiledBDF refuses it in one line; a subclass keeping its parent's kernels runs
    compiled (the kernels are the physics)."""
    from counterbend.nonlinear.model import BundleModel, Model
    from counterbend.nonlinear.solvers import InterpretedNotice, compiled_coverage
    from counterbend.nonlinear.terms import Bending, Clamped, RFTDrag, Sliding
    from counterbend.nonlinear.terms.body_force import BodyForce

    class Heavier(BodyForce):           # the parent's kernels: compiled
        pass

    N = 12

    def with_term(term):
        return Model(N, (Bending(N), Sliding(N, 10.0, 0.0), term), RFTDrag(N, 2.0, 1.0),
                     Clamped(0.1))

    assert compiled_coverage(with_term(Heavier(N, (0.0, -1.0)))) is None
    python_term = with_term(_python_body_force()(N, (0.0, -1.0)))
    lam = BundleModel(N, 10.0, 0.0, 2.0, 0.5, lambda t: 0.2 * math.sin(2 * t))
    compiled = {id(python_term): with_term(BodyForce(N, (0.0, -1.0))),
                id(lam): None}
    for model, why in ((python_term, "are not numba functions"),
                       (lam, "declares no harmonics")):
        assert why in compiled_coverage(model)
        with pytest.raises(ValueError, match=why):
            StiffIntegrator("CompiledBDF").integrate(model, (0, 0.3), np.zeros(N))
        auto = StiffIntegrator("auto", rtol=1e-9, atol=1e-11)
        with pytest.warns(InterpretedNotice, match=why):
            assert auto.resolved_method(model) == "ChainBDF"
        with pytest.warns(InterpretedNotice):
            sol, stats = auto.integrate(model, (0, 0.3), np.zeros(N))
        ref = solve_ivp(model.rhs, (0, 0.3), np.zeros(N), method="LSODA", jac=model.jac,
                        rtol=1e-11, atol=1e-13)
        assert stats.method == "ChainBDF"
        np.testing.assert_allclose(sol.y[:, -1], ref.y[:, -1], atol=1e-8)
        twin = compiled[id(model)]
        if twin is not None:            # the Python kernels are the compiled term's
            c = StiffIntegrator("CompiledBDF", rtol=1e-9, atol=1e-11).integrate(
                twin, (0, 0.3), np.zeros(N))
            np.testing.assert_allclose(sol.y[:, -1], c[0].y[:, -1], rtol=0, atol=1e-12)
            assert c[1].steps == stats.steps


def test_what_no_executor_can_run_is_refused_in_one_line():
    """Another drag law (even a subclass of RFTDrag that does not declare it), a free base
    with an external load, a model class overriding its assembled methods: refused in one
    line, by both executors -- never run as different physics."""
    from counterbend.nonlinear.model import BundleModel, Model
    from counterbend.nonlinear.terms import (Bending, FreeBase, Head, PointLoad, RFTDrag,
                                             Sliding)

    class Lubricated(RFTDrag):          # may change the law: not declared as RFT
        pass

    N = 8
    with pytest.raises(ValueError, match="drag must be resistive force theory"):
        Model(N, (Bending(N),), Lubricated(N, 1.0, 0.5))
    with pytest.raises(ValueError, match="free base takes internal terms only.*PointLoad"):
        Model(N, (Bending(N), PointLoad(N, (0.0, 1.0))), RFTDrag(N, 1.0, 0.5),
              FreeBase(Head(0.1, 2.0, 0.5, 1.0)))

    class Subclassed(BundleModel):
        def rhs(self, t, theta):
            return 2.0 * super().rhs(t, theta)

    m = Subclassed(N, 1.0, 0.0, 1.0, 0.5, None)
    for method in ("CompiledBDF", "ChainBDF", "auto"):
        with pytest.raises(ValueError, match="overrides Model.rhs"):
            StiffIntegrator(method).integrate(m, (0, 0.1), np.zeros(N))
    Model(N, (Bending(N), Sliding(N, 1.0, 0.5)), RFTDrag(N, 1.0, 0.5))     # fine


@pytest.mark.parametrize("cls", ["CompiledBDF", "ChainBDF"])
def test_solvers_are_public_odesolvers_for_solve_ivp(cls):
    from scipy.integrate import OdeSolver
    p = BundleParameters(mu=20.0, gamma=0.2, Sp=3)
    model = Actuation(amplitude=0.3).build_model(p, 10)
    solver = getattr(odesolvers, cls)       # one class: the loop solver, an OdeSolver
    assert issubclass(solver, _executors.LoopSolver) and issubclass(solver, OdeSolver)
    assert isinstance(solver(model, 0.0, np.zeros(10), 1.0), OdeSolver)
    t_eval = np.linspace(0, 2.0, 7)
    sol = solve_ivp(model.rhs, (0, 2.0), np.zeros(10), method=solver, model=model,
                    rtol=1e-9, atol=1e-11, t_eval=t_eval, dense_output=True)
    ref = solve_ivp(model.rhs, (0, 2.0), np.zeros(10), method="BDF", jac=model.jac,
                    rtol=1e-11, atol=1e-13, t_eval=t_eval)
    assert sol.success and sol.nlu > 0
    np.testing.assert_allclose(sol.y, ref.y, atol=1e-7)
    np.testing.assert_allclose(sol.sol(t_eval), sol.y, atol=1e-12)
    with pytest.raises(ValueError, match="model="):
        solve_ivp(model.rhs, (0, 1.0), np.zeros(10), method=solver)


@pytest.mark.parametrize("compiled", [True, False])
def test_not_finite_state_fails_cleanly(compiled):
    model = Actuation(amplitude=0.3).build_model(BundleParameters(Sp=3), 8)
    y0 = np.zeros(8)
    y0[3] = np.nan
    r = _executors.integrate(model, (0, 1.0), y0, compiled=compiled)
    assert not r["success"] and "not finite" in r["message"] and r["steps"] == 0
    with pytest.raises(RuntimeError, match="not finite"):
        StiffIntegrator("CompiledBDF" if compiled else "ChainBDF").integrate(model, (0, 1.0), y0)
    with pytest.raises(ValueError, match="must be finite"):     # OdeSolver's own check
        (odesolvers.CompiledBDF if compiled else odesolvers.ChainBDF)(model, 0.0, y0, 1.0)


def test_refresh_policy_off_is_scipys_jacobian_reuse():
    """With the fresh-Jacobian policy off the loop reuses J as scipy's BDF does (one
    Jacobian for this gentle run); on, it takes a new one with each factorisation."""
    model = Actuation(amplitude=0.05).build_model(BundleParameters(Sp=4), 20)
    y0 = np.full(20, 0.05)
    out = {}
    start, advance = model.program.compiled()[3:]
    for refresh in (False, True):
        st = _executors._State(start, model.packed(), 0.0, y0, 2.0, 1e-6, 1e-8,
                               refresh=refresh)
        advance(st.p, st.st, st.cnt, st.D, st.yj, 2.0, 10**6,
                                 np.zeros(0), np.zeros((0, 1)), np.zeros(0), np.zeros(0),
                                 np.zeros(0, dtype=np.int64), np.zeros((0, 1, 1)))
        assert st.status == _ndf.FINISHED
        out[refresh] = st.cnt.copy(), st.D[0].copy()
    assert out[False][0][_ndf.CNT_NJEV] == 1
    assert out[True][0][_ndf.CNT_NJEV] == out[True][0][_ndf.CNT_NLU]
    np.testing.assert_allclose(out[True][1], out[False][1], atol=1e-6)


def test_chainbdf_builds_no_dense_matrix():
    """ChainBDF holds no N x N array (O(N) memory): neither its state nor the model."""
    from counterbend.nonlinear.model import BundleModel
    N = 200
    m = BundleModel(N, 100.0, 0.0, 256.0, 0.5, lambda t: 0.05 * np.cos(t))
    s = odesolvers.ChainBDF(m, 0.0, np.full(N, 0.05), 0.1, rtol=1e-6, atol=1e-8)
    s.step()
    for name, value in list(vars(s).items()) + list(vars(s._st).items()) + list(
            vars(m).items()):
        assert not (isinstance(value, np.ndarray) and value.ndim == 2 and value.shape[1] == N
                    and value.shape[0] >= N), name


def test_simulate_compiled_relaxation_and_small_chunks():
    p = BundleParameters(mu=10.0, gamma=0.5)
    scene = Relaxation(clamp_angle=0.2)
    a = simulate(p, scene, N=16, method="ChainBDF", n_frames=11)
    b = simulate(p, scene, N=16, method="CompiledBDF", n_frames=11)
    np.testing.assert_allclose(b.theta, a.theta, atol=1e-10)
    # chunks of 3 steps: dense output spans several steps per call
    model = scene.build_model(p, 16)
    y0 = scene.initial_state(p, 16)
    s = odesolvers.CompiledBDF(model, 0.0, y0, 0.05, rtol=1e-8, atol=1e-10, chunk_steps=3)
    t_q, y_q = [], []
    while s.status == "running":
        t_old = s.t
        s.step()
        assert 0 < s.steps_taken <= 3
        tq = np.linspace(t_old, s.t, 4)[1:]
        t_q.extend(tq)
        y_q.extend(s.dense_output()(tq).T)
    ref = solve_ivp(model.rhs, (0, 0.05), y0, method="BDF", jac=model.jac, rtol=1e-11,
                    atol=1e-13, t_eval=np.array(t_q))
    assert np.max(np.abs(np.array(y_q) - ref.y.T)) < 1e-6


@pytest.mark.parametrize("method", ["CompiledBDF", "ChainBDF"])
def test_max_steps_fails_the_run(method):
    p = BundleParameters(mu=100.0, Sp=4)
    with pytest.raises(SimulationFailed, match="took more than 20 steps"):
        simulate(p, Actuation(amplitude=0.05, periods=1), N=20, method=method,
                 max_steps=20, n_frames=3)


def test_find_periodic_with_compiled_bdf():
    from counterbend.nonlinear import find_periodic
    p = BundleParameters(mu=100.0, Sp=4)
    scene = Actuation(amplitude=0.05, periods=1, start="linear")
    a, ia = find_periodic(p, scene, N=24, method="ChainBDF", rtol=1e-8, atol=1e-10, tol=1e-8)
    b, ib = find_periodic(p, scene, N=24, method="CompiledBDF", rtol=1e-8, atol=1e-10,
                          tol=1e-8)
    assert ib.converged and ib.residual < 1e-8
    np.testing.assert_allclose(b.harmonic_amplitude, a.harmonic_amplitude, rtol=1e-7)


def test_scene_file_and_cli_select_compiled_bdf(tmp_path, capsys):
    from pathlib import Path

    from counterbend.nonlinear.cli import main
    text = (Path(__file__).parents[1] / "nonlinear" / "examples" / "actuation.toml").read_text()
    lines = []
    for line in text.splitlines():
        key = line.split("=")[0].strip()
        if key == "method":
            line = 'method = "CompiledBDF"'
        elif key == "N":
            line = "N = 24"
        elif key == "periods":
            line = "periods = 1"
        lines.append(line)
    scene = tmp_path / "a.toml"
    scene.write_text("\n".join(lines) + "\n")
    assert main(["run", str(scene), "-o", str(tmp_path / "a.h5")]) == 0
    out = capsys.readouterr().out
    assert "solver CompiledBDF" in out and "complete" in out


def test_specialisations_are_cached_and_named_by_their_kernels():
    # the BDF loop is one for every program (it calls a program's functions through their
    # addresses), cached on disk (no "dynamic globals" refusal), and its name carries the
    # digest of everything it runs: editing a kernel anywhere gives a new cache entry
    model = Actuation(amplitude=0.05).build_model(BundleParameters(Sp=4), 8)
    start, advance = (f.func for f in model.program.compiled()[3:])
    assert advance._cache.__class__.__name__ == "_FunctionCache"
    assert advance.py_func.__name__.startswith("_bdf_advance_pointer")
    # models with the same term classes and features share the program (another size,
    # other parameters); a free base is another program, which compiles the assembly with
    # every feature (its bordered unknowns among them), and runs the same loop
    other = Actuation(amplitude=0.2).build_model(BundleParameters(Sp=6), 12)
    assert other.program is model.program
    from counterbend.nonlinear import Swimmer
    swim = Swimmer().build_model(BundleParameters(mu=10.0, gamma=0.5, Sp=4), 8)
    assert swim.program is not model.program
    assert swim.program.features == (True, True, True)
    assert model.program.features == (False, False, False)
    assert swim.program.compiled()[4].func is advance
    assert not np.array_equal(swim.program.pointers(), model.program.pointers())
    code = ("import numpy as np, math; from counterbend.nonlinear import _executors as E, "
            "Actuation, BundleParameters; p = BundleParameters(Sp=4); "
            "m = Actuation(amplitude=0.05).build_model(p, 8); "
            "E.integrate(m, (0, 1.0), np.zeros(8)); adv = m.program.compiled()[4].func; "
            "print(sum(adv.stats.cache_hits.values()), sum(adv.stats.cache_misses.values()))")
    for _ in range(2):       # a second run if the first filled the cache (this test alone)
        out = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True,
                             text=True, check=True).stdout.split()
        if out == ["1", "0"]:
            break
    assert out == ["1", "0"], out
    assert start.py_func.__name__ != lin_start.py_func.__name__    # another factors type


def test_digest_follows_every_callee(tmp_path):
    """numba's cache checks only the caller's file: a specialisation's name hashes the
    source of every function it reaches (across modules, through module attributes) and
    the constants they read, derived by walking them -- no hand-kept dependency list."""
    import importlib.util
    import textwrap
    base = _ndf.source_digest((_assembly.model_rhs, _assembly.factor))
    assert base == _ndf.source_digest((_assembly.model_rhs, _assembly.factor))

    def load(name, text):
        path = tmp_path / f"{name}.py"
        path.write_text(textwrap.dedent(text))
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
        return mod

    digests = []
    for k, (body, scale) in enumerate((("x + 1.0", 2.0), ("x + 2.0", 2.0),
                                       ("x + 2.0", 3.0))):
        load(f"callee{k}", f"""
            import numba
            @numba.njit
            def leaf(x):
                return {body}
            """)
        caller = load(f"caller{k}", f"""
            import numba
            import callee{k} as callee
            SCALE = {scale}
            def top(x):
                return SCALE * callee.leaf(x)
            """)
        digests.append(_ndf.source_digest((caller.top,)))
    # the callee's source (another file, through a module attribute), then a constant
    assert len(set(digests)) == 3, digests


def test_parameters_come_from_the_declarations():
    """The base angle, the base motion and the terms are read from what they declare;
    a motion that does not declare its harmonics is refused with a one-line error."""
    from counterbend.nonlinear.model import BundleModel
    from counterbend.nonlinear.scenes.base import CosineBase

    class Shake:
        def position(self, t):
            return (0.0, 0.01 * math.sin(t))

        def velocity(self, t):
            return (0.0, 0.01 * math.cos(t))

    class Liar(Shake):
        def velocity_harmonics(self):
            return (0.0, 0.0), (0.0, 0.02), (0.0, 0.0)

    from counterbend.nonlinear import _layout as L
    from counterbend.nonlinear.solvers import compiled_coverage
    shaken = BundleModel(10, 1.0, 0.0, 1.0, 0.5, CosineBase(0.1), base_motion=Shake())
    assert "declares no velocity_harmonics" in compiled_coverage(shaken)
    with pytest.raises(ValueError, match="does not match its declared harmonics"):
        BundleModel(10, 1.0, 0.0, 1.0, 0.5, CosineBase(0.1), base_motion=Liar())
    pp = BundleModel(10, 1.0, 0.0, 1.0, 0.5, CosineBase(0.1)).packed()
    assert pp[L.P_A1] == 0.1 and pp[L.P_NTERMS] == 2
    # header, h, diagonal, off-diagonal, coupling, resistance diagonal, basal sliding
    # coupling (N each, N-1), no low rank (gamma = 0), then the terms' rows (code, m,
    # flags, rank, q): bending (), sliding (mu, gamma, xi)
    assert pp.size == L.HEADER + 6 * 10 - 1 + 4 + 7


def test_simulate_imports_no_scipy_optimize_or_integrate():
    """Start-up time: a fresh process's import and first CompiledBDF beat leave out
    scipy.optimize and scipy.integrate (~0.35 s); find_periodic and the scipy methods
    import them when they run, and odesolvers (solve_ivp's classes) is not imported."""
    code = ("import sys; from counterbend.nonlinear import Actuation, BundleParameters, "
            "simulate; simulate(BundleParameters(Sp=4), Actuation(amplitude=0.05, "
            "periods=0.05), N=12, n_frames=2); "
            "print(sorted({m for m in sys.modules if m.startswith(('scipy.optimize', "
            "'scipy.integrate', 'threadpoolctl', 'counterbend.nonlinear.odesolvers'))}))")
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
