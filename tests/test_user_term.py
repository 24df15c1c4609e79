"""A physical ingredient from the user's own script runs compiled (issue 20):
nonlinear/examples/user_term.py, copied to an empty folder and run there."""
import pathlib
import re
import shutil
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "nonlinear" / "examples" / "user_term.py"


def test_user_term_script_runs_compiled_from_an_empty_folder(tmp_path):
    script = tmp_path / "user_term.py"
    shutil.copy(EXAMPLE, script)
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                         text=True, timeout=900)
    assert out.returncode == 0, out.stdout + out.stderr
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 1, out.stdout
    m = re.fullmatch(r"method (\w+): agrees with ChainBDF \(interpreted\) to (\S+), with the "
                     r"static minimum of the energy \(scipy\.optimize\) to (\S+) rad: OK",
                     lines[0])
    assert m, lines[0]
    assert m.group(1) == "CompiledBDF"
    assert float(m.group(2)) <= 1e-8 and float(m.group(3)) <= 1e-6


def test_no_package_file_names_the_user_term():
    """The package knows nothing of the tether: the term table is derived from the
    registered classes, not kept by hand."""
    for path in list((ROOT / "nonlinear").rglob("*.py")) + list((ROOT / "linear").rglob("*.py")):
        if path == EXAMPLE:
            continue
        assert "Tether" not in path.read_text() and "tether" not in path.read_text(), path


def test_using_is_declarative_picklable_and_kept_by_replace(tmp_path):
    """Scene.using: a scene like the plain one (fields, kind), with the term in its
    model; dataclasses.replace and pickle keep the term; a trajectory file records the
    scene as one it cannot restore (the term is the user's code), so restart refuses."""
    import dataclasses
    import pickle

    import numpy as np
    import pytest

    from counterbend.nonlinear import Actuation, BundleParameters, Relaxation, restart, simulate
    from counterbend.nonlinear.h5md import load
    from counterbend.nonlinear.simulation import SimulationFailed
    from counterbend.nonlinear.terms import BodyForce

    plain = Relaxation(duration=0.05, initial=("arc", 0.0))
    heavy = plain.using(BodyForce, density=(0.0, -2.0))
    assert heavy.kind == plain.kind and isinstance(heavy, Relaxation) and heavy != plain
    p = BundleParameters(mu=10.0, gamma=0.5)
    model = heavy.build_model(p, 12)
    assert [type(t).__name__ for t in model.terms][-1] == "BodyForce"
    again = pickle.loads(pickle.dumps(heavy))
    assert again == heavy and type(again.build_model(p, 12).terms[-1]) is BodyForce
    longer = dataclasses.replace(heavy, duration=0.1)
    assert longer.extra_terms == heavy.extra_terms and longer.duration == 0.1
    twice = heavy.using(BodyForce, density=(0.5, 0.0))
    assert len(twice.build_model(p, 12).terms) == len(model.terms) + 1
    with pytest.raises(ValueError, match="must be a Term subclass"):
        plain.using(dict)
    with pytest.raises(ValueError, match="density"):
        plain.using(BodyForce, density=(np.nan, 0.0))
    r = simulate(p, heavy, N=12, n_frames=3)
    assert r.stats.method == "CompiledBDF" and r.theta[-1, -1] < -1e-3     # it sags
    path = tmp_path / "heavy.h5"
    drive = Actuation(periods=0.5).using(BodyForce, density=(0.0, -1.0))
    with pytest.raises(SimulationFailed, match="took more than 20 steps"):   # not complete
        simulate(BundleParameters(mu=10.0, Sp=4.0), drive, N=16, n_frames=3,
                 output=str(path), max_steps=20)
    assert load(str(path)).scene is None
    with pytest.raises(ValueError, match="cannot restart"):
        restart(str(path))
