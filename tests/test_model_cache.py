"""The build cache of scenes.base (scene_model, scene_initial_state): the same inputs by
exact value give the same model, anything else a new one; bounded; copies handed out."""
import numpy as np

from counterbend.nonlinear import Actuation, BundleParameters, Relaxation
from counterbend.nonlinear.scenes import base
from counterbend.nonlinear.scenes.base import scene_initial_state, scene_model


def test_equal_values_share_one_model_and_other_values_do_not():
    scene = Actuation(periods=1, start="linear")
    m1 = scene_model(scene, BundleParameters(mu=100, gamma=0.0, Sp=4), 12)
    assert scene_model(Actuation(periods=1, start="linear"),
                       BundleParameters(mu=100, gamma=0.0, Sp=4), 12) is m1
    # exact values: -0.0 is not 0.0, one bit of mu counts, so do N and the lengths
    assert scene_model(scene, BundleParameters(mu=100, gamma=-0.0, Sp=4), 12) is not m1
    assert scene_model(scene, BundleParameters(mu=np.nextafter(100.0, 0.0), gamma=0.0,
                                               Sp=4), 12) is not m1
    assert scene_model(scene, BundleParameters(mu=100, gamma=0.0, Sp=4), 13) is not m1
    lengths = np.full(12, 1 / 12)
    assert scene_model(scene, BundleParameters(mu=100, gamma=0.0, Sp=4), 12,
                       lengths) is not m1
    assert scene_model(Actuation(periods=1, start="linear", amplitude=0.3),
                       BundleParameters(mu=100, gamma=0.0, Sp=4), 12) is not m1


def test_the_cache_is_bounded():
    for k in range(base.MODEL_CACHE_SIZE + 5):
        scene_model(Actuation(amplitude=0.1 + 0.01 * k), BundleParameters(mu=10, Sp=4), 8)
    assert len(base._BUILDS) <= base.MODEL_CACHE_SIZE


def test_initial_states_are_copies_and_callables_are_not_keyed():
    scene, params = Actuation(periods=1, start="linear"), BundleParameters(mu=100, Sp=4)
    y = scene_initial_state(scene, params, 10)
    y0 = y.copy()
    y[:] = 99.0                      # the caller's array: the next call is not affected
    np.testing.assert_array_equal(scene_initial_state(scene, params, 10), y0)
    calls = []

    def shape(s):
        calls.append(1)
        return 0.1 * s
    relax = Relaxation(initial=shape)
    scene_initial_state(relax, params, 10)
    scene_initial_state(relax, params, 10)
    assert len(calls) == 2           # a callable may change: it is evaluated each time
    assert scene_model(relax, params, 10) is not scene_model(relax, params, 10)
