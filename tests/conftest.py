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
