"""What the default run compiles.

A fresh clone's default run pays numba's compile of every program it reaches (a term
set x a feature set, nonlinear/_assembly.py, "What compiles"; the batch's group loop per
program on top): more than the tests themselves take.  So the default run keeps to the
programs the guides' own examples need (tests/test_docs.py runs them: the held bundle
with and without cross-links, Bending [+ Sliding]; the probe's point load; the
cross-linked swimmer, Bending + Sliding + the active terms on a free base; the motors,
held and swimming; the group loops of the held bundles) and one for each feature beyond
them: the Kelvin-Voigt bundle (Bending + Sliding with friction), the body force (the
route of a user's term) and a user's own term (tests/test_user_term.py).  A case whose
only extra is another program of a feature the default run covers (a swimmer, probe or
body force without cross-links, mu = 0; a free base with friction; an undriven swimmer;
the swimmers' or the motors' group loop) carries the ``slow`` marker with the reason
beside it, and runs in ``.ci/run``'s second step.
"""
import os
import sys

import pytest

# reference implementations used by the tests live beside them
sys.path.insert(0, os.path.dirname(__file__))


@pytest.hookimpl(tryfirst=True)           # before -m deselects by marker
def pytest_collection_modifyitems(config, items):
    """Combinatorial corpora run whole only in the ``slow`` step.

    A test module may declare ``CORPUS = {test function name: classes}``, where
    ``classes(id, params)`` names the error class of one parametrized case (from the
    case's id and its parameters): a hashable key, or a list of keys for a case that
    belongs to several classes (a command x a kind of bad file).  A case that is the first of any
    of its classes runs in the default run (one representative per error class); every
    other case gets the ``slow`` marker, which ``.ci/run``'s second step runs."""
    seen = set()
    for item in items:
        table = getattr(getattr(item, "module", None), "CORPUS", None)
        spec = getattr(item, "callspec", None)
        if not table or spec is None or item.originalname not in table:
            continue
        keys = table[item.originalname](spec.id, spec.params)
        keys = keys if isinstance(keys, list) else [keys]
        new = {(item.module.__name__, item.originalname, k) for k in keys} - seen
        if new:
            seen |= new
        else:
            item.add_marker(pytest.mark.slow)
