"""The frame fields computed in compiled code over whole blocks of frames (the registry's
``block=`` forms, nonlinear/_observables.py) are the very numbers of the per-frame forms
(the model's diagnostics, one state at a time): every field of every scene, the
interpreted solver's model, a term without a block form (its energies frame by frame)
and the drives' basal shift, compared bit for bit."""
import dataclasses

import numpy as np
import pytest

from counterbend.nonlinear import (Actuation, Beating, BundleParameters, MotorParameters,
                                   Probe, Relaxation, Swimmer, TransverseDrive, fields,
                                   simulate)
from counterbend.nonlinear.terms.body_force import BodyForce

P = BundleParameters(mu=30.0, gamma=0.4, Sp=3.0)
EVERY = ("positions", "sliding", "energies", "fluid")

CASES = {
    "actuation": (Actuation(periods=0.6), dict(N=12)),
    "relaxation": (Relaxation(duration=0.02), dict(N=10)),
    "probe": (Probe(force=(0.5, 1.0)), dict(N=10)),
    "hinged": (TransverseDrive(base="hinged", periods=0.5), dict(N=12)),
    "swimmer": (Swimmer(periods=0.5, amplitude=50.0), dict(N=16)),          # basal shift
    "chain": (Actuation(periods=0.4), dict(N=12, method="ChainBDF")),      # no compiled rows
    "beating": (Beating(MotorParameters(1000.0), duration=0.002, perturbation=0.05),
                dict(N=10)),                                            # the motors' fields
    "motor_swimmer": (Swimmer(drive="motors", motors=MotorParameters(1000.0),
                              start="perturbation", periods=0.3), dict(N=12)),
    "body_force": (Relaxation(duration=0.02).using(BodyForce, density=(0.3, -1.0)),
                   dict(N=10)),                                             # no block form
}


def _per_frame(monkeypatch):
    """The registry with every block form removed: each group frame by frame."""
    monkeypatch.setattr(fields, "_GROUPS", {name: dataclasses.replace(g, block=None)
                                            for name, g in fields._GROUPS.items()})


def _compare(params, scene, kw, monkeypatch, observables=EVERY):
    assert all(g.block is not None for g in fields.frame_groups().values())
    blocks = simulate(params, scene, n_frames=7, observables=observables, **kw)
    _per_frame(monkeypatch)
    frames = simulate(params, scene, n_frames=7, observables=observables, **kw)
    recorded = [f.name for f in fields.frame_fields()
                if getattr(frames, f.name, None) is not None]
    assert {"theta", *(f.name for f in fields.frame_fields(observables))} <= set(recorded)
    for name in recorded:
        a, b = getattr(blocks, name), getattr(frames, name)
        assert a.shape == b.shape and a.dtype == b.dtype == np.float64, name
        assert np.array_equal(a, b), (name, float(np.max(np.abs(a - b))))


@pytest.mark.parametrize("case", sorted(CASES))
def test_block_fields_are_the_per_frame_fields(case, monkeypatch):
    scene, kw = CASES[case]
    _compare(P, scene, kw, monkeypatch)


@pytest.mark.parametrize("observables", [("positions", "sliding"), ("fluid",)])
def test_block_fields_of_a_subset(observables, monkeypatch):
    """Positions without the fluid's load, and the load alone (its one-pass kernel)."""
    _compare(P, TransverseDrive(base="hinged", periods=0.5), dict(N=12), monkeypatch,
             observables)


def test_block_fields_of_viscoelastic_cross_links(monkeypatch):
    """Delta0/a a coordinate of the state: the sliding's block forms step aside."""
    if "sliding_friction" not in {f.name for f in dataclasses.fields(BundleParameters)}:
        pytest.skip("this revision has no viscoelastic cross-links")
    params = dataclasses.replace(P, sliding_friction=0.5)
    _compare(params, Relaxation(duration=0.02), dict(N=10), monkeypatch)


def test_swimmer_head_fields_and_shift_are_covered():
    res = simulate(P, Swimmer(periods=0.3, amplitude=50.0), N=16, n_frames=4)
    for name in ("head_position", "head_orientation", "net_force", "net_torque"):
        assert getattr(res, name) is not None
    assert np.all(np.abs(res.net_force) < 1e-9)      # force-free: round-off only


def test_pairwise_sum_is_numpys_sum():
    from counterbend.nonlinear._observables import pairwise_sum
    rng = np.random.default_rng(0)
    for n in (0, 1, 7, 8, 9, 127, 128, 129, 255, 256, 257, 1000, 1025, 20001):
        a = rng.normal(size=n) * 10.0 ** rng.integers(-6, 6, size=n)
        assert pairwise_sum(a) == np.sum(a), n
