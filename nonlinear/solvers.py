"""One interface to the stiff integrators.

Methods:

* "CompiledBDF": the variable-order BDF (scipy's algorithm, orders 1-5) with its whole
  stepping loop, the bundle's right-hand side and its O(N) Newton solve compiled
  (:mod:`._ndf`, :mod:`._chain_ndf`); covers every model whose terms, base angle and base
  motion declare a compiled form, and the free swimmer (:class:`~.model.SwimmerModel`:
  head state, active drive, the bordered Newton operator) -- all shipped scenes.
* "ChainBDF": the same BDF, step for step, run by the interpreter on the model's own
  ``rhs`` and O(N) ``newton_operator``: any :class:`~.model.ModelInterface`.
* scipy's "LSODA", "BDF", "Radau" with the dense analytic Jacobian ``model.jac``
  (O(N^2) to form, O(N^3) to factorise; references).

"auto" is CompiledBDF when the model is covered (:func:`._chain_ndf.compiled_parameters`),
else ChainBDF. (LSODA is no default: its stiff/non-stiff switching can fall into the
explicit Adams method on a stiff problem and crawl -- measured: mu = 1000, gamma = 0.5,
Sp = 1, N = 20, rtol 1e-10: ~1e6 steps of 6e-8 in 13 s for 1 % of a beat.)
validation/bench_compiled.py and bench_nonlinear.py compare them.

An integrator sees only the model's :class:`~.model.ModelInterface`
(``N``, ``rhs``, ``jac``, ``newton_operator``) and knows no physics.

scipy is imported only where a scipy method (or ``solve_ivp``) runs: scipy.integrate and
scipy.optimize cost ~0.35 s of a fresh process's start, and ``simulate`` on the loop
solvers needs neither. ``ChainBDF`` and ``CompiledBDF`` of this module are the loop
solvers as ``scipy.integrate.OdeSolver`` subclasses (``solve_ivp(..., method=CompiledBDF,
model=model)``), built on first access.
"""
from __future__ import annotations

import functools
import time
from contextlib import nullcontext
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from . import _chain_ndf

__all__ = ["ChainBDF", "CompiledBDF", "DEFAULT_METHOD", "METHODS", "SolverStats",
           "StiffIntegrator", "blas_limit", "compiled_coverage"]

METHODS = ("auto", "LSODA", "BDF", "Radau", "ChainBDF", "CompiledBDF")
DEFAULT_METHOD = "auto"
#: the loop-based solvers (Python once per call of many steps)
_LOOP = {"ChainBDF": _chain_ndf.ChainBDF, "CompiledBDF": _chain_ndf.CompiledBDF}
_NO_LIMIT = nullcontext()


def blas_limit(compiled=False):
    """BLAS pinned to one thread around an interpreted solver (its small dense solves
    fight over the cores otherwise); a no-op context for the compiled loop."""
    if compiled:
        return _NO_LIMIT
    from threadpoolctl import threadpool_limits    # here: start-up time of simulate
    return threadpool_limits(1)


def __getattr__(name):
    if name in _LOOP:
        return _ode_solver(name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@functools.cache
def _ode_solver(name):
    """The loop solver ``name`` as a scipy.integrate.OdeSolver subclass (its own step(),
    dense_output() and __init__; the base makes ``solve_ivp`` accept it)."""
    from scipy.integrate import OdeSolver
    loop = _LOOP[name]
    return type(name, (loop, OdeSolver), {"__module__": __name__, "__doc__": loop.__doc__})


def _scipy_method(name):
    """The class solve_ivp runs for ``name``."""
    if name in _LOOP:
        return _ode_solver(name)
    from scipy.integrate import BDF, LSODA, Radau
    return {"LSODA": LSODA, "BDF": BDF, "Radau": Radau}[name]


def compiled_coverage(model):
    """None when CompiledBDF covers ``model``, else the reason (one line): every shipped
    scene's model is covered (held bases and the free swimmer); a model with a term, base
    angle or base motion that declares no compiled form, or a subclass overriding the
    model's rhs/Newton operator, is not (``"auto"`` then runs it on ChainBDF)."""
    try:
        _chain_ndf.compiled_parameters(model)
    except ValueError as exc:
        return str(exc)
    return None


@dataclass
class SolverStats:
    """Work counters of one integration."""

    method: str
    nfev: int
    njev: int
    nlu: int
    steps: int
    wall_s: float
    success: bool
    message: str


class StiffIntegrator:
    """solve_ivp on a model with its analytic Jacobian, BLAS pinned to one thread.

    method : "auto" (default), "LSODA", "BDF", "Radau", "ChainBDF" or "CompiledBDF"
    rtol, atol : the accuracy knob, passed to the scipy solver
    """

    def __init__(self, method=DEFAULT_METHOD, rtol=1e-6, atol=1e-8):
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        for name, v in (("rtol", rtol), ("atol", atol)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be in (0, inf), got {v!r}")
        self.method = method
        self.rtol = float(rtol)
        self.atol = float(atol)

    def resolved_method(self, model) -> str:
        """The method that runs ``model``: "auto" is CompiledBDF when it covers the model,
        else ChainBDF."""
        if self.method == "auto":
            return "CompiledBDF" if compiled_coverage(model) is None else "ChainBDF"
        return self.method

    def make_solver(self, model, t0, y0, t_bound):
        """An OdeSolver stepping y' = model.rhs(t, y) from t0 to t_bound.

        The caller steps it (``solver.step()``) and owns the BLAS thread limit.
        """
        name = self.resolved_method(model)
        if name in _LOOP:
            return _LOOP[name](model, t0, y0, t_bound, rtol=self.rtol, atol=self.atol)
        cls = _scipy_method(name)
        return cls(model.rhs, t0, np.asarray(y0, float), t_bound, rtol=self.rtol,
                   atol=self.atol, jac=model.jac)

    def integrate(self, model, t_span, y0, t_eval=None, dense_output=False):
        """Integrate y' = model.rhs(t, y); returns (OdeResult, SolverStats)."""
        name = self.resolved_method(model)
        if name in _LOOP and not dense_output:
            return self._integrate_loop(name, model, t_span, y0, t_eval)
        from scipy.integrate import solve_ivp
        cls = _scipy_method(name)
        kw = dict(model=model) if name in _LOOP else dict(jac=model.jac)
        t0 = time.perf_counter()
        with blas_limit():
            sol = solve_ivp(model.rhs, t_span, np.asarray(y0, float), method=cls,
                            rtol=self.rtol, atol=self.atol, t_eval=t_eval,
                            dense_output=dense_output, **kw)
        wall = time.perf_counter() - t0
        if not sol.success:
            raise RuntimeError(f"{name} integration failed: {sol.message}")
        steps = len(sol.sol.ts) - 1 if dense_output and sol.sol is not None else len(sol.t)
        stats = SolverStats(name, int(sol.nfev), int(sol.njev), int(sol.nlu),
                            int(steps), wall, bool(sol.success), str(sol.message))
        return sol, stats

    def _integrate_loop(self, name, model, t_span, y0, t_eval):
        """integrate() in one call of the BDF loop (states at t_eval)."""
        t0 = time.perf_counter()
        compiled = name == "CompiledBDF"
        with blas_limit(compiled):
            r = _chain_ndf.integrate(model, t_span, y0, t_eval=t_eval, rtol=self.rtol,
                                     atol=self.atol, compiled=compiled)
        wall = time.perf_counter() - t0
        if not r["success"]:
            raise RuntimeError(f"{name} integration failed: {r['message']}")
        # the attributes of solve_ivp's OdeResult
        sol = SimpleNamespace(t=r["t"], y=r["y"], sol=None, success=True, message=r["message"],
                              status=0, nfev=r["nfev"], njev=r["njev"], nlu=r["nlu"])
        stats = SolverStats(name, r["nfev"], r["njev"], r["nlu"], r["steps"], wall,
                            True, r["message"])
        return sol, stats
