"""One API: simulate, find_periodic and the batch functions take the same option groups,
names and defaults (nonlinear/options.py), options by name only, typed results."""
import inspect
import warnings

import numpy as np
import pytest

from counterbend.nonlinear import (Actuation, BundleParameters, Numerics, PeriodicInfo,
                                   Recording, Shooting, Start, find_periodic,
                                   find_periodic_batch, simulate, simulate_batch)
from counterbend.nonlinear.options import FIELDS, PERIODIC_TOLERANCES, SIMULATE_TOLERANCES
from counterbend.nonlinear.simulation import InputError
from counterbend.nonlinear.units import ParameterWarning

P = BundleParameters(mu=100.0, gamma=0.0, Sp=4.0)
BEAT = Actuation(amplitude=0.1, periods=1, start="linear")
FUNCTIONS = (simulate, find_periodic, simulate_batch, find_periodic_batch)


def _defaults(fn):
    return {k: v.default for k, v in inspect.signature(fn).parameters.items()
            if v.kind is inspect.Parameter.KEYWORD_ONLY}


def test_every_function_takes_its_groups_fields_by_name_with_the_groups_defaults():
    groups = {simulate: (Numerics, Recording, Start),
              simulate_batch: (Numerics,),
              find_periodic: (Numerics, Shooting),
              find_periodic_batch: (Numerics, Shooting)}
    for fn, own in groups.items():
        kw = _defaults(fn)
        assert {"numerics", "recording", "start", "trackers"} <= kw.keys(), fn.__name__
        for cls in own:
            for name in FIELDS[cls]:
                assert name in kw, f"{fn.__name__} lacks {name}"
                want = getattr(cls(), name)
                if name in ("rtol", "atol"):
                    tol = SIMULATE_TOLERANCES if "simulate" in fn.__name__ else PERIODIC_TOLERANCES
                    want = tol[name == "atol"]
                assert repr(kw[name]) == repr(want), f"{fn.__name__}({name}=) default"
        # the recording options the batches take have simulate's defaults too
        for name in ("n_frames", "frame_interval", "observables"):
            assert repr(kw[name]) == repr(getattr(Recording(), name)), fn.__name__
    assert "stops" not in _defaults(simulate_batch)     # one name for stop rules


def test_an_option_by_position_is_a_one_line_type_error_spelling_the_call():
    with pytest.raises(TypeError, match=r"^simulate\(\) takes params and scene by position "
                                        r"and its options by name: simulate\(params, scene, "
                                        r"N=40, rtol=1e-06\)$"):
        simulate(P, BEAT, 40, 1e-6)
    with pytest.raises(TypeError, match=r"find_periodic_batch\(bundles, scenes, N=40"):
        find_periodic_batch([P], BEAT, 40)


def test_a_keyword_overrides_its_group_and_a_group_is_reusable():
    num = Numerics(N=16, rtol=1e-7, atol=1e-9)
    a = simulate(P, BEAT, numerics=num, recording=Recording(n_frames=3, observables=()))
    b = simulate(P, BEAT, N=16, rtol=1e-7, atol=1e-9, n_frames=3, observables=())
    np.testing.assert_array_equal(a.theta, b.theta)
    c = simulate(P, BEAT, numerics=num, N=20, n_frames=4, observables=())
    assert c.theta.shape == (4, 20)
    with pytest.raises(TypeError, match=r"^numerics must be a counterbend\.nonlinear\.Numerics"):
        simulate(P, BEAT, numerics=Recording())
    # a group's own tolerances win over the function's default ones
    beat, info = find_periodic(P, BEAT, numerics=Numerics(N=16, rtol=1e-8, atol=1e-10),
                               shooting=Shooting(tol=1e-6), n_frames=2)
    assert info.converged and info.residual < 1e-6 and beat.theta.shape == (2, 16)


def test_find_periodic_returns_a_typed_info_and_the_dict_spelling_warns():
    beat, info = find_periodic(P, BEAT, N=16, n_frames=2)
    assert isinstance(info, PeriodicInfo) and info.solver == "anderson"
    assert info.map_evaluations >= 1 and info.wall_s > 0 and info.error_estimate is None
    with pytest.warns(DeprecationWarning, match=r"info\['residual'\] is deprecated; use "
                                                r"info\.residual"):
        assert info["residual"] == info.residual
    with pytest.raises(KeyError), warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        info["nothing"]
    out = find_periodic_batch([P], BEAT, N=16, n_frames=2)
    assert isinstance(out.info[0], PeriodicInfo)
    assert out.info[0].map_evaluations == info.map_evaluations


def test_batches_refuse_what_they_do_not_do_naming_the_option(tmp_path):
    with pytest.raises(InputError, match="simulate_batch writes no files") as exc:
        simulate_batch([P], BEAT, N=16, recording=Recording(output=str(tmp_path / "x.h5")))
    assert exc.value.key == "output"
    with pytest.raises(InputError, match="t_start"):
        find_periodic_batch([P], BEAT, N=16, start=Start(t_start=1.0))
    with pytest.raises(InputError, match="find_periodic records one beat from t = 0"):
        find_periodic(P, BEAT, N=16, start=Start(t_start=1.0))


def test_parameter_warnings_point_at_the_callers_line():
    """However many package frames lie between (options, batch, driver)."""
    for call in (lambda: simulate(P, BEAT, N=6, n_frames=2, observables=()),
                 lambda: simulate_batch([P], BEAT, N=6, n_frames=2, observables=())):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ParameterWarning)
            call()
        found = [w for w in caught if issubclass(w.category, ParameterWarning)]
        assert found and all(w.filename == __file__ for w in found), \
            [(w.filename, w.lineno) for w in found]
