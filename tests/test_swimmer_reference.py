"""The independent free-swimmer reference (validation/swimmer_reference.py): its linear
limit against counterbend.linear.swimming, its own balances, and the simulator against it
at a nonlinear amplitude (the full table: ``python validation/swimmer_reference.py``)."""
import math

import numpy as np
import pytest

from counterbend.linear import head_drag_coefficients, swimming
from counterbend.validation import swimmer_reference as sr


@pytest.mark.parametrize("aspect", [1.0, 1.3, 2.0, 8.0])
def test_head_drags_match_chwang_wu(aspect):
    # series branch (e <= 1/2) and closed form; the linear module's own implementation
    ref = head_drag_coefficients(0.1, aspect, viscosity=0.5)
    assert np.allclose(sr.head_drags(0.1, aspect, 0.5), ref, rtol=1e-13, atol=0)
    assert sr.head_drags(0.0, aspect) == (0.0, 0.0, 0.0)


def test_linear_limit_and_quadratic_correction():
    kw = dict(head_radius=0.1, head_aspect=2.0, drag_ratio=0.5, viscosity=0.5)
    errs = []
    for A in (0.4, 0.2):               # max psi ~ 1e-3, 5e-4 at mu = 100, k = 3 pi
        st = sr.periodic_swimmer(4.0, 100.0, 1.0, A, 3 * math.pi, M=24, K=16, **kw)
        lin = swimming(4.0, 100.0, 1.0, A, 3 * math.pi, **kw)
        psi_lin = (np.asarray(lin.theta(st.s[None, :], st.t[:, None]))
                   - np.asarray(lin.head_angle(st.t))[:, None])
        assert np.abs(st.psi - psi_lin).max() < 1e-5 * np.abs(psi_lin).max()
        assert st.power == pytest.approx(lin.power, rel=1e-5)
        assert st.efficiency == pytest.approx(lin.efficiency, rel=1e-5)
        errs.append(st.swimming_speed / lin.swimming_speed - 1)
    assert abs(errs[0]) < 1e-5
    # what is left is the O(A^2) nonlinear correction, not a discretisation or sign error
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=1e-2)


def test_reference_balances_and_mirror():
    # a nonlinear beat (psi up to ~1.5 rad): the motors' power equals the dissipation, the
    # head's torque balance (not imposed) closes, no mean rotation; A -> -A swims the same
    kw = dict(head_radius=0.1, head_aspect=2.0)
    st = sr.periodic_swimmer(4.0, 100.0, 1.0, 120.0, 3 * math.pi, M=32, K=32, **kw)
    assert 1.0 < np.abs(st.psi).max() < 2.0
    assert abs(st.motor_power / st.power - 1) < 1e-9
    assert st.head_torque_residual < 1e-7
    assert abs(st.rotation_rate) < 1e-12 and abs(st.lateral_speed) < 1e-12
    assert st.swimming_speed > 0
    neg = sr.periodic_swimmer(4.0, 100.0, 1.0, -120.0, 3 * math.pi, M=32, K=32, **kw)
    assert neg.swimming_speed == pytest.approx(st.swimming_speed, rel=1e-10)
    lin = swimming(4.0, 100.0, 1.0, 120.0, 3 * math.pi, **kw)
    assert 0.6 < st.swimming_speed / lin.swimming_speed < 0.85      # well off the A^2 law


def test_simulator_matches_reference_at_large_amplitude():
    row = sr.compare("test", 100.0, 1.0, 120.0, 3 * math.pi, 0.1, 2.0, Ns=(40, 80),
                     M=(24, 32), K=(24, 32), periods=3)
    for name, tol in (("swimming_speed", 2e-4), ("efficiency", 5e-4), ("power", 2e-4)):
        v = row[name]
        assert v["ref_change"] < 1e-6 * abs(v["ref"])
        # N = 80 within its second-order error, the extrapolation much closer
        assert abs(v["sim"][-1] / v["ref"] - 1) < 1e-2
        assert abs(v["ext"] / v["ref"] - 1) < tol
    assert row["psi_err"][-1] < 5e-3 and row["psi_err"][0] / row["psi_err"][1] > 3
    assert "| test |" in sr.table([row], (40, 80))


@pytest.mark.slow     # a transient from rest against the reference (~2 s of CPU); the
# periodic swim at large amplitude is compared by default
def test_transient_path_and_heading_from_rest():
    # the start-up transient fixes the heading and the path, which the periodic state does
    # not: the simulator's head (its own state) against the time-integrated continuum
    row = sr.transient_compare("t", 100.0, 1.0, 120.0, 3 * math.pi, 0.1, 2.0, Ns=(40, 80),
                               M=(20, 24), periods=1, frames_per_beat=10)
    assert row["turn"] > 0.1 and row["distance"] > 0.02            # it does turn and swim
    assert row["ref_change"] < 1e-5
    assert row["centre_err"][1] < 2e-4 and row["phi_err"][1] < 2e-3
    assert row["centre_err"][0] / row["centre_err"][1] > 3          # second order in N
    assert row["centre_err"][2] < 2e-6 and row["phi_err"][2] < 3e-5  # extrapolated
    assert "| t |" in sr.transient_table([row], (40, 80))


def test_transient_bare_keeps_its_end_torque_free():
    T = sr.Transient(4.0, 10.0, 1.0, 20.0, 3 * math.pi, M=16)
    out = T.run(np.linspace(0, math.pi, 5), rtol=1e-9, atol=1e-11)
    assert np.abs(T.base_moment(out["t"][-1], out["psi"][-1])) < 1e-8
    assert np.abs(out["psi"][-1]).max() > 0.05
    # a straight start with a net motor force on a spring-held base (gamma < 1) carries a
    # base moment: inconsistent for a bare end, refused
    with pytest.raises(ValueError, match="base moment"):
        sr.Transient(4.0, 10.0, 0.5, 20.0, 3 * math.pi, M=16).run(np.linspace(0, 1, 3))


@pytest.mark.slow     # a second reference comparison (~1.5 s of CPU)
def test_active_moment_option():
    kw = dict(head_radius=0.1, head_aspect=2.0, M=24, K=24)
    # at gamma = 0 the active moment is the sliding drive; at gamma = 0.5 with J != 0
    # (k = 3 pi) it is not: the basal spring takes no share of it
    for gamma, same in ((0.0, True), (0.5, False)):
        a = sr.periodic_swimmer(4.0, 30.0, gamma, 60.0, 3 * math.pi, **kw)
        b = sr.periodic_swimmer(4.0, 30.0, gamma, 20.0, 3 * math.pi, active_moment=40.0, **kw)
        assert (abs(b.swimming_speed / a.swimming_speed - 1) < 1e-12) is same
        assert abs(b.motor_power / b.power - 1) < 1e-6          # K = 24: 3e-8
    row = sr.transient_compare("m", 30.0, 0.5, 20.0, 3 * math.pi, 0.1, 2.0, Ns=(40, 80),
                               M=(16, 20), periods=1, frames_per_beat=8, active_moment=40.0)
    assert row["ref_change"] < 2e-5
    assert row["centre_err"][1] < 1e-4 and row["centre_err"][2] < 2e-6
    assert row["phi_err"][1] < 1e-3 and row["phi_err"][2] < 2e-5
