"""No scipy internals: the solvers use scipy's public interface only.

The scipy graft (``nonlinear/_scipy_bdf.py``, private attributes of scipy's BDF) is gone:
ChainBDF and CompiledBDF run the BDF loop of ``nonlinear/_ndf.py`` and are
``scipy.integrate.OdeSolver`` subclasses (the documented way to give ``solve_ivp`` a
solver); the dense-Jacobian methods are scipy's own classes.
"""
import ast
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import OdeSolver, solve_ivp

from counterbend.nonlinear import Actuation, BundleParameters
from counterbend.nonlinear.odesolvers import ChainBDF, CompiledBDF
from counterbend.nonlinear.solvers import StiffIntegrator

ROOT = Path(__file__).resolve().parents[1]


def _imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


def test_no_module_imports_private_scipy():
    offenders = []
    for folder in ("linear", "nonlinear"):
        for path in (ROOT / folder).rglob("*.py"):
            for name in _imports(path):
                if name.startswith("scipy") and any(p.startswith("_") for p in name.split(".")):
                    offenders.append(f"{path.relative_to(ROOT)}: {name}")
    assert not offenders, offenders
    assert not (ROOT / "nonlinear" / "_scipy_bdf.py").exists()


@pytest.mark.parametrize("cls", [ChainBDF, CompiledBDF])
def test_solvers_are_odesolvers_and_match_scipys_bdf(cls):
    """Same algorithm as scipy's BDF (the dense exact Jacobian): the states agree to the
    tolerance; the step counts are close (our Newton matrix is O(N), J ~ -R^{-1} H)."""
    assert issubclass(cls, OdeSolver)
    model = Actuation(amplitude=0.3).build_model(BundleParameters(mu=40.0, gamma=0.3, Sp=2), 9)
    y0 = np.linspace(0.0, 0.5, 9)
    ours = solve_ivp(model.rhs, (0, 1.0), y0, method=cls, model=model, rtol=1e-8, atol=1e-10)
    ref = solve_ivp(model.rhs, (0, 1.0), y0, method="BDF", jac=model.jac, rtol=1e-8,
                    atol=1e-10)
    assert ours.success
    np.testing.assert_allclose(ours.y[:, -1], ref.y[:, -1], atol=1e-7)
    assert abs(ours.nfev - ref.nfev) <= 0.2 * ref.nfev


def test_auto_and_the_dense_methods_need_no_internals():
    model = Actuation(amplitude=0.3).build_model(BundleParameters(Sp=2), 8)
    for method in ("auto", "BDF", "Radau", "LSODA", "ChainBDF"):
        sol, stats = StiffIntegrator(method, 1e-8, 1e-10).integrate(model, (0, 0.5),
                                                                    np.zeros(8))
        assert sol.success and stats.method == ("CompiledBDF" if method == "auto" else method)
