"""Dynein motors on the internal-state seam (nonlinear/terms/motors.py, issue 21): the
bound fractions n+, n- per segment as states, the motor force with its friction part,
load-dependent detachment. Held to counterbend.linear.hopf (the onset of the full
linearised system) and to the rates' finite differences."""
import numpy as np
import pytest

from counterbend.linear import hopf
from counterbend.nonlinear.model import BundleModel
from counterbend.nonlinear.scenes.base import ConstantBase
from counterbend.nonlinear.terms import MotorParameters, Motors


def held(N, mu, gamma, activity):
    """The held bundle (clamped, base pinned) with motors, at its quiescent state."""
    model = BundleModel(N, mu, gamma, 1.0, 0.5, ConstantBase(0.0)).with_terms(
        [Motors(N, MotorParameters(activity))])
    return model, model.complete_state(np.zeros(N))


@pytest.mark.parametrize("mu, gamma", [(100.0, 0.0), (100.0, 0.5)])
def test_the_quiescent_state_decays_below_the_hopf_onset_and_grows_above(mu, gamma):
    """The simulator's linearisation at rest (its exact Jacobian, N = 20) brackets
    counterbend.linear.hopf's onset: every mode decays at 0.98 mu_a*, one pair grows at
    1.02 mu_a*, oscillating at omega* (within the discretisation error, 2 %)."""
    onset = hopf(mu, gamma)
    growth = {}
    for f in (0.98, 1.02):
        model, y = held(20, mu, gamma, f * onset.activity)
        ev = np.linalg.eigvals(model.jac(0.0, y))
        growth[f] = ev[np.argmax(ev.real)]
    assert growth[0.98].real < 0.0 < growth[1.02].real
    assert abs(abs(growth[1.02].imag) / onset.frequency - 1.0) < 0.02


def test_the_jacobian_and_newton_operator_carry_the_states_coupling():
    """Away from rest the exact Jacobian equals the rates' finite differences (the states'
    rows and the mechanics' columns of the states included); at rest (no geometry) the
    O(N) Newton operator inverts I - c J exactly: the states are eliminated in it, not
    left to the iteration."""
    model, y = held(10, 100.0, 0.5, 900.0)
    assert model.sliding_coordinate and model.state_size == 10 + 1 + 20
    rng = np.random.default_rng(4)
    yy = y + 1e-3 * rng.standard_normal(y.size)
    jfd = np.empty((y.size, y.size))
    for j in range(y.size):
        e = np.zeros(y.size)
        e[j] = 1e-7
        jfd[:, j] = (model.rhs(0.0, yy + e) - model.rhs(0.0, yy - e)) / 2e-7
    np.testing.assert_allclose(model.jac(0.0, yy), jfd, atol=1e-7 * np.abs(jfd).max())
    c = 1e-3
    b = rng.standard_normal(y.size)
    want = np.linalg.solve(np.eye(y.size) - c * model.jac(0.0, y), b)
    np.testing.assert_allclose(model.newton_operator(0.0, y, c).solve(b), want, rtol=1e-9,
                               atol=1e-9 * np.abs(want).max())


def test_compiled_and_interpreted_executors_run_the_same_motors():
    """A short run of a relaxing bundle with motors (Scene.using): CompiledBDF and
    ChainBDF take the same steps."""
    from counterbend.nonlinear import BundleParameters, Relaxation, simulate
    scene = Relaxation(duration=2e-3).using(Motors, motors=MotorParameters(500.0))
    P = BundleParameters(mu=100.0, gamma=0.5)
    runs = [simulate(P, scene, N=10, method=m, n_frames=3) for m in ("CompiledBDF", "ChainBDF")]
    assert runs[0].stats.method == "CompiledBDF"
    assert runs[0].stats.nfev == runs[1].stats.nfev
    np.testing.assert_allclose(runs[0].theta, runs[1].theta, rtol=0, atol=1e-12)


@pytest.mark.parametrize("field, value", [("duty_ratio", 1.0), ("binding_time", -1e-3),
                                          ("force_ratio", 800.0), ("activity", np.nan)])
def test_bad_motor_parameters_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field) as exc:
        MotorParameters(**{"activity": 100.0, field: value})
    assert "\n" not in str(exc.value)


def test_motor_parameters_from_dimensional_values_and_their_power_in_watts():
    """The groups from rho, f0, fc, v0, pi0, eps0 and the bundle's E, a, L, zeta_perp
    (physics.md: T = zeta_perp L^4/E), and a beating run's motor power in physical units
    (W = the energy scale E/L over T); n+- stay dimensionless."""
    from counterbend.nonlinear import Beating, BundleParameters, simulate
    E, a, L, zp = 4e-22, 2e-7, 5e-5, 3e-3
    bundle = BundleParameters.from_dimensional(E=E, a=a, k=1e3, kappa_e=0.05, zeta_perp=zp,
                                               zeta_par=zp / 2, L=L)
    T = zp * L ** 4 / E
    m = MotorParameters.from_dimensional(density=1e9, stall_force=1e-12,
                                         detachment_force=4e-13, speed=5e-6,
                                         binding_rate=10.0, unbinding_rate=40.0, bundle=bundle)
    want = MotorParameters(a * L * L * 1e9 * 1e-12 / E, 0.2, 2.5, 1.0 / (50.0 * T),
                           a / (5e-6 * T))
    for name in want.__dataclass_fields__:
        assert getattr(m, name) == pytest.approx(getattr(want, name), rel=1e-14), name
    res = simulate(bundle, Beating(m, duration=1e-3), N=8, n_frames=3)
    phys = res.to_dimensional("SI")
    np.testing.assert_allclose(phys.motor_power, res.motor_power * E / (L * T), rtol=1e-12)
    np.testing.assert_array_equal(phys.n_plus, res.n_plus)
    assert res.to_xarray(units="SI")["motor_power"].attrs["units"] == "N m s-1"


@pytest.mark.parametrize("field, value", [("speed", 0.0), ("density", -1.0),
                                          ("unbinding_rate", np.inf)])
def test_bad_dimensional_motor_values_are_refused_naming_the_field(field, value):
    from counterbend.nonlinear import BundleParameters
    bundle = BundleParameters.from_dimensional(E=4e-22, a=2e-7, k=1e3, kappa_e=0.05,
                                               zeta_perp=3e-3, zeta_par=1.5e-3, L=5e-5)
    kw = dict(density=1e9, stall_force=1e-12, detachment_force=4e-13, speed=5e-6,
              binding_rate=10.0, unbinding_rate=40.0, bundle=bundle)
    with pytest.raises(ValueError, match=field) as exc:
        MotorParameters.from_dimensional(**{**kw, field: value})
    assert "\n" not in str(exc.value)


def test_the_term_api_gradient_finds_the_states_as_packing_does():
    """Motors.gradient called directly (the Term API) reads n+- last in the state it is
    given, as the model's packing places them: the same forces as the model's assembly
    (-mu_a h_i (n+ - n-) on theta_i; Delta0/a has no index in a bare BaseState)."""
    from counterbend.nonlinear.terms import BaseState
    model, y = held(8, 100.0, 0.5, 900.0)
    rng = np.random.default_rng(1)
    y = y + 1e-2 * rng.standard_normal(y.size)
    term = model.term(Motors)
    base = BaseState(0.0, 0.0, np.zeros(2), np.zeros(2), float(y[8]))
    g = term.gradient(y, base)
    npl, nmi = y[9:17], y[17:25]
    want = -900.0 * term.h * (npl - nmi)
    np.testing.assert_allclose(g[:8], want, rtol=1e-14)
    assert g[8] == 0.0                     # the slaved index: b[6] is -1 without a model
    with pytest.raises(ValueError, match="internal states"):
        term.gradient(y[:8], base)


def test_a_scene_file_gives_the_motors_by_their_dimensional_values():
    """[motors.dimensional] with [bundle.dimensional]: the groups of from_dimensional;
    errors name the key, and the table needs the bundle's dimensional inputs."""
    from counterbend.nonlinear import BundleParameters
    from counterbend.nonlinear.scenefile import SceneFileError, load_scene_text
    bundle = dict(E=4e-22, a=2e-7, k=1e3, kappa_e=0.05, zeta_perp=3e-3, zeta_par=1.5e-3,
                  L=5e-5)
    motors = dict(density=1e9, stall_force=1e-12, detachment_force=5e-13, speed=5e-6,
                  binding_rate=10.0, unbinding_rate=90.0)
    text = ("[bundle.dimensional]\n" + "".join(f"{k} = {v!r}\n" for k, v in bundle.items())
            + "[motors.dimensional]\n" + "".join(f"{k} = {v!r}\n" for k, v in motors.items())
            + '[scene]\nkind = "beating"\nduration = 0.002\n')
    spec = load_scene_text(text, "d.toml")
    assert spec.scene.motors == MotorParameters.from_dimensional(
        **motors, bundle=BundleParameters.from_dimensional(**bundle))
    with pytest.raises(SceneFileError, match=r"\[motors.dimensional\] speed: must be"):
        load_scene_text(text.replace("speed = 5e-06", "speed = -1.0"), "d.toml")
    groups = text.split("[motors.dimensional]")[1]
    with pytest.raises(SceneFileError, match=r"\[motors.dimensional\]: needs the bundle's"):
        load_scene_text("[bundle]\nmu = 100.0\ngamma = 0.5\n[motors.dimensional]" + groups,
                        "d.toml")
