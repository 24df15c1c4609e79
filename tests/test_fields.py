"""The per-frame field registry (nonlinear/fields.py): a new field is one declaration, and
the recording, the file (writer, reader, restart), the result, its physical units,
xarray and the pictures all take it from there."""
import json
import math

import h5py
import numpy as np
import pytest

from counterbend.nonlinear import Actuation, BundleParameters, Relaxation, load, simulate
from counterbend.nonlinear import fields
from counterbend.nonlinear.fields import FrameField, add_frame_field, frame_group
from counterbend.nonlinear.observers import FRAME_FIELDS
from counterbend.nonlinear.restarting import restart
from counterbend.nonlinear.scenes.base import scene_model
from counterbend.nonlinear.simulation import SimulationFailed

#: mu = 21, gamma = 0.5, Sp = 3.1 (L = 50 um)
P = BundleParameters.from_dimensional(E=4e-22, a=1.85e-7, k=100.0, kappa_e=5e-3,
                                      zeta_perp=3e-3, zeta_par=1.5e-3, L=5e-5, omega=2.0)
N = 14


def _tip(model, t, y):
    r = model.joint_positions(t, y)
    theta = model.angles(y)
    return {"tip": r[-1], "turning": theta - theta[0], "unused": 1.0}


@pytest.fixture
def declared(monkeypatch):
    """A registry with one new observable (a copy: the package's stays as it was)."""
    monkeypatch.setattr(fields, "_GROUPS", dict(fields._GROUPS))
    frame_group("tip_test", _tip, (
        FrameField("tip", ("xy",), "length", "tip position", plot="timeseries"),
        FrameField("turning", ("s",), "angle", "angle from the first segment",
                   plot="kymograph")),
        "the tip and the turning of the bundle")
    add_frame_field("energies", FrameField("energy_extra", (), "energy", "an extra energy"))


def test_a_new_field_is_one_declaration(declared, tmp_path):
    path = tmp_path / "run.h5"
    res = simulate(P, Actuation(periods=0.5), N=N, n_frames=5, output=path,
                   observables=("positions", "energies", "tip_test"))
    assert np.array_equal(res.tip, res.positions[:, -1])
    assert res.turning.shape == (5, N) and np.all(res.turning[:, 0] == 0.0)
    assert np.all(res.energy_extra == 0.0)            # no term reports an "extra" energy
    assert res.fluid_force is None                   # declared, not recorded
    with h5py.File(path, "r") as f:                  # plain h5py, not the package's reader
        v = f["observables/tip/value"]
        assert v.shape == (5, 2) and v.attrs["unit"] == "L" and v.chunks == (64, 2)
        assert v.compression == "gzip" and v.dtype == np.float64
        assert f["observables/turning/value"].attrs["unit"] == "rad"
        assert f["observables/tip/time"] == f["particles/bundle/position/time"]   # hard link
        assert "observables/energy_extra/value" in f
        assert json.loads(f["parameters"].attrs["observables"]) == ["positions", "energies",
                                                                    "tip_test"]
    back = load(path)
    assert np.array_equal(back.tip, res.tip) and np.array_equal(back.turning, res.turning)
    d = res.to_dimensional("um-s-pN")
    np.testing.assert_allclose(d.tip, res.tip * 50.0, rtol=1e-14)       # L = 50 um
    assert np.array_equal(d.turning, res.turning)                        # angles stay rad
    pytest.importorskip("xarray")
    ds = res.to_xarray("SI")
    assert ds["tip"].dims == ("t", "xy") and ds["tip"].attrs["units"] == "m"
    assert ds["turning"].dims == ("t", "s") and ds["turning"].attrs["long_name"] == \
        "angle from the first segment"


def test_a_declared_field_is_drawn_where_it_asks(declared, tmp_path):
    from counterbend.nonlinear.plotting import plot_trajectory
    res = simulate(P, Actuation(periods=0.5), N=N, n_frames=9,
                   observables=("positions", "tip_test"))
    paths = plot_trajectory(res, tmp_path)
    kymo = next(p for p in paths if p.name.endswith("_kymographs.txt")).read_text()
    series = next(p for p in paths if p.name.endswith("_timeseries.txt")).read_text()
    assert "(c) turning: angle from the first segment, rad." in kymo
    assert "tip: tip position, L." in series and "turning" not in series


def test_a_declared_field_survives_a_restart(declared, tmp_path):
    scene = Actuation(periods=1.5)
    obs = ("tip_test",)
    whole = simulate(P, scene, N=N, n_frames=11, observables=obs)
    path = tmp_path / "cut.h5"
    with pytest.raises(SimulationFailed):
        simulate(P, scene, N=N, n_frames=11, observables=obs, output=path, max_steps=40)
    restart(path)
    back = load(path)
    assert back.status == "complete" and back.tip.shape == whole.tip.shape
    np.testing.assert_allclose(back.tip, whole.tip, rtol=1e-5, atol=1e-6)


def test_the_frame_loop_is_the_block_computation():
    """compute_block over a block of states is the per-frame functions stacked, and the
    registry's FRAME_FIELDS view lists what record_block returns."""
    scene = Relaxation(duration=0.01)
    res = simulate(P, scene, N=10, n_frames=4)
    model = scene_model(scene, P, 10, res.segment_lengths)      # the run's grid
    block = fields.record_block(model, res.t, res.theta, fields.OBSERVABLES)
    assert list(block) == [k for g in ("theta",) + fields.OBSERVABLES for k in FRAME_FIELDS[g]]
    for name in ("positions", "energy_bending", "fluid_force"):
        assert np.array_equal(block[name], getattr(res, name)), name
        one = [fields.frame_groups()[fields.frame_field(name).group].frame(model, t, y)[name]
               for t, y in zip(res.t, res.theta)]
        assert np.array_equal(block[name], np.array(one)), name


def test_a_compiled_block_replaces_the_frame_loop(monkeypatch):
    monkeypatch.setattr(fields, "_GROUPS", dict(fields._GROUPS))
    calls = []

    def block(model, t, states):
        calls.append(states.shape)
        return {"ones": np.ones((t.size, 2))}

    g = frame_group("block_test", lambda model, t, y: {"ones": np.zeros(2)},
                    (FrameField("ones", ("xy",), "force", "ones"),), "a block", block=block)
    out = g.compute_block(None, np.arange(3.0), np.zeros((3, 5)))
    assert calls == [(3, 5)] and np.array_equal(out["ones"], np.ones((3, 2)))


def test_bad_declarations_name_the_field(monkeypatch):
    monkeypatch.setattr(fields, "_GROUPS", dict(fields._GROUPS))
    with pytest.raises(ValueError, match="frame field 'x': dims must be names from"):
        FrameField("x", ("segments",), "length", "x")
    with pytest.raises(ValueError, match="frame field 'x': quantity must be one of"):
        FrameField("x", (), "furlong", "x")
    with pytest.raises(ValueError, match="frame field 'x': plot must be one of"):
        FrameField("x", (), "length", "x", plot="kymograph")
    with pytest.raises(ValueError, match="'positions' of 'again' is already declared by the "
                                         "observable 'positions'"):
        frame_group("again", _tip, (FrameField("positions", (), "length", "p"),), "again")
    with pytest.raises(ValueError, match="observables must be a subset of"):
        simulate(P, Actuation(periods=0.1), N=N, n_frames=2, observables=("tip_test",))


def test_every_declared_field_has_a_unit_and_a_shape():
    for f in fields.frame_fields():
        assert f.unit(True) and f.unit(False) and f.description, f.name
        assert all(n > 0 for n in f.shape(7)), f.name
        assert f.h5md_path.startswith(("observables/", "particles/")), f.name
    assert fields.frame_field("positions").shape(7) == (8, 2)
    assert fields.frame_field("head_orientation").unit() == "rad"
    assert math.isfinite(len(FRAME_FIELDS)) and FRAME_FIELDS["head"][0] == "head_position"
