"""Dynein motors: the linearised system about the quiescent state and its Hopf onset (PHYSICS.md §12).

Two methods of our own: ``counterbend.linear.hopf`` (a collocation scan, then Newton on the
exact exponential-mode determinant of the reduced problem with complex ``mu_eff``) and the
independent Chebyshev tau discretisation of the FULL system ``(theta, dn+, dn-, Delta0)``
in ``tests/motor_reference.py``, which shares no code with the package.
"""
import json

import numpy as np
import pytest

import motor_reference as ref
from counterbend.linear import (MotorMode, NoOnsetError, hopf, motor_spectrum, motor_stiffness,
                                quiescent_fraction)
from counterbend.linear import _motors
from counterbend.nonlinear.cli import main

REAL = dict(duty_ratio=0.1, force_ratio=2.0, binding_time=1e-3, sliding_time=1e-3)


def _constants(eta=0.1, f=2.0, tau=1e-3, c=1e-3):
    b = eta + (1 - eta) * np.exp(f)
    return b, eta / b, (1 - eta) * np.exp(f) * f


# -- the linearisation ---------------------------------------------------------------
def test_quiescent_fraction_is_the_steady_state():
    for eta, f in [(0.1, 2.0), (0.5, 0.0), (0.9, 7.0)]:
        n0 = quiescent_fraction(eta, f)
        assert eta * (1 - n0) - (1 - eta) * n0 * np.exp(f) == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("lam", [3e3j, -200.0 + 5e3j, 40.0])
def test_motor_stiffness_is_the_linearised_model(lam):
    """Put theta ~ Delta^ = eps e^{lambda t} into the motor model as stated (physics.md) and
    read off F = mu Delta^ - f_a to first order: f_a = chi(lambda) Delta^ with the printed chi."""
    eta, f, tau, c, mu_a = 0.1, 2.0, 1e-3, 1e-3, 1000.0
    b, n0, K = _constants(eta, f, tau, c)
    eps = 1e-7
    v = eps * lam                                           # dDelta^/dt of Delta^ = eps
    # tau lam dn+- = eta (1 - n+-) - (1 - eta) n+- exp(f* (1 -+ c v)) about n0, solved exactly for
    # the linear response (the right-hand side is affine in dn at fixed v)
    rates = {}
    for sign in (+1, -1):
        g = lambda dn: eta * (1 - n0 - dn) - (1 - eta) * (n0 + dn) * np.exp(f * (1 - sign * c * v))
        slope = (g(1e-6) - g(-1e-6)) / 2e-6
        rates[sign] = g(0.0) / (tau * lam - slope)          # tau lam dn = g(0) + slope dn
    n_p, n_m = n0 + rates[1], n0 + rates[-1]
    fa = mu_a * ((n_p - n_m) - c * (n_p + n_m) * v)
    chi = motor_stiffness(lam, mu_a, eta, f, tau, c)
    assert fa / eps == pytest.approx(chi, rel=1e-6)
    assert chi == pytest.approx(2 * mu_a * n0 * c * lam * (K / (tau * lam + b) - 1), rel=1e-14)


# -- the onset: two methods ------------------------------------------------------------
SLOW = pytest.mark.slow
CASES = [  # (mu, gamma, motor parameters): gamma = 0, 1 (below), mu = 0, large mu, realistic values
    # one case in the default run; the other regimes in the slow step
    (10.0, 0.9, REAL),
    pytest.param(100.0, 0.0, REAL, marks=SLOW), pytest.param(0.0, 0.5, REAL, marks=SLOW),
    pytest.param(1e4, 0.3, REAL, marks=SLOW),
    pytest.param(50.0, 0.7, dict(duty_ratio=0.3, force_ratio=3.0, binding_time=1e-2,
                                 sliding_time=1e-3), marks=SLOW),
    pytest.param(100.0, 0.5, REAL, marks=SLOW), pytest.param(0.0, 0.0, REAL, marks=SLOW),
    pytest.param(300.0, 0.2, dict(duty_ratio=0.05, force_ratio=1.5, binding_time=1e-4, sliding_time=1e-4),
                 marks=SLOW),
    pytest.param(1e6, 0.0, REAL, marks=SLOW),
    pytest.param(20.0, 0.4, dict(duty_ratio=0.01, force_ratio=10.0, binding_time=1e-3, sliding_time=1e-3),
                 marks=SLOW),
]


@pytest.mark.parametrize("mu,gamma,motors", CASES)
def test_onset_agrees_with_the_full_system_tau_reference(mu, gamma, motors):
    on = hopf(mu, gamma, **motors)
    assert on.bending and on.direction in (-1, 1)
    m = motors
    N = 48 if on.frequency < 1e6 else 96           # bending wavenumber ~ omega^(1/4)
    a, w = ref.onset(mu, gamma, (on.activity * (1 - 1e-4), on.activity * (1 + 1e-4)), m["duty_ratio"],
                     m["force_ratio"], m["binding_time"], m["sliding_time"], N=N)
    assert on.activity == pytest.approx(a, rel=1e-10)
    assert on.frequency == pytest.approx(w, rel=1e-10)
    # the critical mode, both normalised theta~(1) = 1
    lam, theta, D0 = ref.mode(N, mu, gamma, a, 1j * w, m["duty_ratio"], m["force_ratio"],
                              m["binding_time"], m["sliding_time"])
    s = np.linspace(0, 1, 41)
    assert np.max(np.abs(on.mode(s) - theta(s))) < 1e-9
    assert on.mode.basal_sliding == pytest.approx(D0, rel=1e-9, abs=1e-9)
    # bounds (PHYSICS.md 12c): above the strict lower bound, below the fastest neutral mode
    b, n0, K = _constants(m["duty_ratio"], m["force_ratio"], m["binding_time"], m["sliding_time"])
    assert on.frequency < np.sqrt(b * (K - b)) / m["binding_time"]
    assert on.activity > m["binding_time"] * mu / (2 * n0 * m["sliding_time"] * (K - b))
    assert on.activity > on.lower_bound


def test_realistic_onset_values():
    """eta = 0.1, f* = 2, tau = c = 1e-3: onsets near mu_a ~ 1e3, omega ~ 1e3-1e4 per T."""
    on = hopf(100.0, 0.0)
    assert 500 < on.activity < 3000 and 1e3 < on.frequency < 1e4
    assert on.stable_below and on.direction == -1


def test_onset_scales_with_the_sliding_time():
    """chi depends on mu_a c only: mu_a* c and omega* do not depend on c."""
    a = hopf(100.0, 0.4, sliding_time=1e-3)
    b = hopf(100.0, 0.4, sliding_time=0.25)
    assert a.activity * 1e-3 == pytest.approx(b.activity * 0.25, rel=1e-10)
    assert a.frequency == pytest.approx(b.frequency, rel=1e-10)


def test_without_basal_spring_the_first_onset_is_uniform_sliding():
    """gamma = 1: theta = 0, Delta^ = Delta^0 and F = mu_eff Delta^0 = 0; the Hopf of
    mu_eff(lambda) = 0 is at mu_a = mu tau/(2 n0 c (K - b)), omega = sqrt(b (K - b))/tau,
    the lowest possible onset of any mode; the full system has it."""
    mu = 100.0
    b, n0, K = _constants()
    on = hopf(mu, 1.0)
    assert not on.bending and on.direction == 0
    assert on.activity == pytest.approx(mu * 1e-3 / (2 * n0 * 1e-3 * (K - b)), rel=1e-14)
    assert on.frequency == pytest.approx(np.sqrt(b * (K - b)) / 1e-3, rel=1e-14)
    assert np.all(on.mode(np.linspace(0, 1, 5)) == 0) and on.mode.basal_sliding == 1
    w, V = ref.spectrum(40, mu, 1.0, on.activity, full=True, vectors=True)
    i = np.argmin(np.abs(w - 1j * on.frequency))
    assert abs(w[i] - 1j * on.frequency) < 1e-9 * on.frequency
    assert ref.theta_norm(40, V[:, i]) < 1e-10 * np.max(np.abs(V[:, i]))      # no bending
    bend = hopf(mu, 1.0, bending_only=True)
    assert bend.bending and bend.activity > on.activity and not bend.stable_below
    a, w = ref.onset(mu, 1.0, (bend.activity * (1 - 1e-4), bend.activity * (1 + 1e-4)), N=48,
                     bending_only=True)
    assert bend.activity == pytest.approx(a, rel=1e-10) and bend.frequency == pytest.approx(w, rel=1e-10)


def test_modes_the_reduction_cannot_see():
    """The full system (theta, dn+, dn-, Delta0) has, besides the bending modes of the reduced
    mu_eff/gamma_eff problem: (i) the symmetric motor relaxation dn+ = dn-, theta = 0,
    Delta0 = 0 at -b/tau, for any profile (infinite multiplicity); (ii) at gamma = 1 the uniform
    sliding modes (roots of mu_eff(lambda) = 0, theta = 0), which are not zeros of the bending
    determinant.  Every other eigenvalue of the full system is one of the reduced system."""
    b, n0, K = _constants()
    rate = -b / 1e-3
    N = 40
    P = ref._ops(N)["P"]
    nth = ref._ops(N)["nth"]
    rng = np.random.default_rng(3)
    for gamma in (0.0, 1.0):
        A, B = ref.pencil(N, 100.0, gamma, 1000.0, full=True)
        # (i) any symmetric profile, nothing else, is an exact eigenvector at -b/tau
        z = np.zeros(A.shape[0])
        d = rng.standard_normal(P)
        z[nth:nth + P] = d
        z[nth + P:nth + 2 * P] = d
        assert np.max(np.abs(A @ z - rate * (B @ z))) < 1e-12 * np.max(np.abs(A @ z))
        wf = ref.spectrum(N, 100.0, gamma, 1000.0, full=True)
        wr = ref.spectrum(N, 100.0, gamma, 1000.0, full=False)
        at = np.abs(wf - rate) < 1e-9 * abs(rate)
        assert at.sum() >= P
        lead = wf[~at][np.abs(wf[~at]) < 2e4][:12]
        assert all(np.min(np.abs(wr - x)) < 1e-9 * abs(x) for x in lead)
    # (ii) gamma = 1: the uniform modes are exact roots of mu_eff = 0, eigenvalues of the full
    # system, and not zeros of the bending determinant
    motors = _motors._motors(0.1, 2.0, 1e-3, 1e-3)
    for lam in _motors._uniform_roots(100.0, motors, 1000.0):
        assert abs(100.0 - motors.stiffness(lam, 1000.0)) < 1e-10 * 100
        assert np.min(np.abs(wr - lam)) < 1e-9 * abs(lam)
        det = _motors._Determinant(100.0, 1.0, motors, 1000.0, lam)
        assert abs(det(1000.0, lam)) > 0.1 * abs(det(1000.0, lam * (1 + 1e-3)))       # no zero there
    spec = motor_spectrum(100.0, 1.0, 1000.0, n_modes=3)
    assert not spec.modes[0].bending and spec.symmetric_rate == pytest.approx(rate, rel=1e-15)
    assert spec.eigenvalues[0] == pytest.approx(max(_motors._uniform_roots(100.0, motors, 1000.0),
                                                    key=lambda x: x.real), rel=1e-14)


def test_spectrum_agrees_with_the_reference_and_modes_obey_the_energy_identity():
    """lambda int |y|^2 = -int |theta'|^2 - mu_eff int |Delta|^2 - kappa |Delta0|^2 for every
    mode (kappa = (1 - gamma) mu / gamma the basal spring): the identity behind the bounds."""
    mu, gamma, act = 60.0, 0.4, 700.0
    spec = motor_spectrum(mu, gamma, act, n_modes=8)
    other = ref.converged(48, mu, gamma, act)
    kappa = (1 - gamma) * mu / gamma
    x, wq = np.polynomial.legendre.leggauss(200)
    x, wq = (x + 1) / 2, wq / 2
    assert np.all(np.diff(spec.eigenvalues.real) <= 0) and np.all(spec.eigenvalues.imag >= 0)
    for m in spec.modes:
        lam = m.eigenvalue
        assert m.exact and np.min(np.abs(other - lam)) < 1e-10 * abs(lam)
        y, th1, dl = m.y_tilde(x), m.derivative(x, 1), m.sliding_tilde(x)
        lhs = lam * np.sum(wq * np.abs(y) ** 2)
        rhs = -np.sum(wq * np.abs(th1) ** 2) - m.effective_mu * np.sum(wq * np.abs(dl) ** 2) \
            - kappa * abs(m.basal_sliding) ** 2
        assert abs(lhs - rhs) < 1e-9 * np.sum(wq * np.abs(th1) ** 2)


def test_critical_mode_solves_the_reduced_boundary_value_problem():
    on = hopf(100.0, 0.5)
    m, lam = on.mode, 1j * on.frequency
    me = m.effective_mu
    assert me == pytest.approx(100.0 - motor_stiffness(lam, on.activity), rel=1e-14)
    s = np.linspace(0, 1, 201)
    d = [m.derivative(s, k) for k in range(4)]
    a, b = np.array([0.1, 0.33, 0.6]), np.array([0.2, 0.71, 0.95])
    # integrated ODE: theta'''(b) - theta'''(a) = mu_eff (theta'(b) - theta'(a)) - lam int_a^b theta
    res = (m.derivative(b, 3) - m.derivative(a, 3) - me * (m.derivative(b, 1) - m.derivative(a, 1))
           + lam * (m.y_tilde(b) - m.y_tilde(a)))
    scale = np.max(np.abs(d[3])) + abs(me) * np.max(np.abs(d[1]))
    assert np.max(np.abs(res)) < 1e-9 * scale
    z, o = np.array([0.0]), np.array([1.0])
    assert abs(m(z)[0]) < 1e-14 and m(o)[0] == pytest.approx(1.0, abs=1e-14)
    assert abs(-m.derivative(z, 3)[0] + me * m.derivative(z, 1)[0]) < 1e-9 * scale
    assert abs(m.derivative(o, 1)[0]) < 1e-9 * np.max(np.abs(d[1]))
    D0 = m.basal_sliding
    assert abs(-m.derivative(o, 2)[0] + me * (m(o)[0] + D0)) < 1e-9 * scale
    assert abs(50.0 * D0 + 0.5 * me * (D0 + m.y_tilde(o)[0])) < 1e-9 * abs(me)


# -- direction ----------------------------------------------------------------------
def _synthetic(k, omega=1.0):
    """A MotorMode carrying theta~ = e^{-i k s} s (a travelling wave in theta = Re{theta~ e^{i omega t}})."""
    def fields(s, order):
        e = np.exp(-1j * k * s)
        return {0: s * e, 1: e - 1j * k * s * e}[order]
    return MotorMode(1j * omega, 1.0, True, 0j, True, 1.0 + 0j, 0.0, 1.0, 1.0, fields)


def test_direction_follows_the_crests():
    """theta = s cos(omega t - k s) travels base to tip for k > 0: direction +1."""
    assert _synthetic(5.0).direction == 1
    assert _synthetic(-5.0).direction == -1
    # the critical mode: the zero crossings of theta(s, t) move as the direction says
    on = hopf(100.0, 0.0)
    s = np.linspace(0.05, 1, 4000)
    dt = 0.01 / on.frequency
    z = [s[1:][np.diff(np.sign(on.mode.theta(s, t))) != 0][0] for t in (0.0, dt)]
    assert np.sign(z[1] - z[0]) == on.direction == -1


# -- no onset, bad input, CLI -------------------------------------------------------------
def test_no_onset_is_said_in_one_line():
    with pytest.raises(NoOnsetError, match="sliding_time = 0"):
        hopf(100.0, 0.0, sliding_time=0.0)
    with pytest.raises(NoOnsetError, match="force_ratio too small"):
        hopf(100.0, 0.0, force_ratio=1.0)                 # (1-eta) e (f-1) = 0 <= eta


@pytest.mark.parametrize("kwargs,field", [
    (dict(duty_ratio=1.0), r"duty_ratio must be in \(0, 1\)"),
    (dict(duty_ratio=0.0), r"duty_ratio must be in \(0, 1\)"),
    (dict(force_ratio=-1.0), r"force_ratio must be in \[0, 100\]"),
    (dict(force_ratio=800.0), r"force_ratio must be in \[0, 100\]"),
    (dict(binding_time=-1e-3), r"binding_time must be in \(0, 1e\+06\]"),
    (dict(binding_time=1e-12), r"binding_time must be in \[6.75015e-08, 135.003\] \(units T\) for"),
    (dict(binding_time=1e3), r"motor rate \(duty_ratio \+ \(1 - duty_ratio\) e\^force_ratio\) / binding_time in \[0.05, 1e\+08\] per T"),
    (dict(sliding_time=-1.0), r"sliding_time must be in \[0, 1e\+06\]"),
    (dict(mu=-1.0), r"mu \(sliding resistance\) must be in \[0, 1e\+06\]"),
    (dict(gamma=1.5), r"gamma \(basal compliance\) must be in \[0, 1\]"),
    (dict(mu=float("nan")), r"mu \(sliding resistance\) must be finite"),
])
def test_bad_motor_parameters(kwargs, field):
    args = dict(mu=100.0, gamma=0.0, **REAL)
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        hopf(**args)


def test_motor_spectrum_bad_activity():
    with pytest.raises(ValueError, match=r"activity must be in"):
        motor_spectrum(100.0, 0.0, -1.0)


def test_cli_hopf(capsys):
    assert main(["linear", "hopf", "--mu", "100", "--gamma", "0", "--points", "5"]) == 0
    out = capsys.readouterr().out
    on = hopf(100.0, 0.0)
    assert f"{on.activity:.12g}" in out and "tip to base" in out
    assert main(["linear", "--json", "hopf", "--gamma", "1", "--bending-only"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["bending"] and rep["activity"] == hopf(100.0, 1.0, bending_only=True).activity
    assert main(["linear", "hopf", "--force-ratio", "0.5"]) == 1
    assert "no Hopf onset" in capsys.readouterr().err
    for argv, name in [(["--duty-ratio", "1"], "duty_ratio"), (["--binding-time", "0"], "binding_time"),
                       (["--modes", "0"], "--modes")]:
        assert main(["linear", "hopf", *argv]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and name in err


@pytest.mark.slow
@pytest.mark.parametrize("mu,gamma", [(100.0, 0.0), (10.0, 0.9), (0.0, 0.5), (1e3, 0.0), (1e5, 0.5)])
def test_no_earlier_onset_in_the_reference(mu, gamma):
    """Independent scan of the full system from a tenth of the onset up to 1e-7 below it: no
    complex eigenvalue crosses before mu_a* (at large mu many modes cross within 1e-4 of
    each other)."""
    on = hopf(mu, gamma, bending_only=True)
    b, n0, K = _constants()
    wmax = np.sqrt(b * (K - b)) / 1e-3
    for a in on.activity * np.concatenate([np.linspace(0.1, 0.99, 30), 1 - np.logspace(-2, -7, 30)]):
        w = ref.converged(40, mu, gamma, a)
        w = w[(w.imag > 1e-6) & (w.imag < 1.5 * wmax)]
        assert w.size == 0 or np.max(w.real) < 0
