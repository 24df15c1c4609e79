"""One interface to the stiff integrators.

Methods:

* "CompiledBDF": the variable-order BDF (scipy's algorithm, orders 1-5) with its whole
  stepping loop and the model's assembly (right-hand side, O(N) Newton solve) compiled
  (:mod:`._ndf`, :mod:`._assembly`, :mod:`._executors`): every model whose terms' kernels
  are numba functions and whose prescribed base declares harmonics -- all shipped scenes,
  the free swimmer included.
* "ChainBDF": the same BDF and the same assembly, step for step, run by the interpreter
  (its O(N) kernels compiled): every model.
* scipy's "LSODA", "BDF", "Radau" with the dense exact Jacobian ``model.jac``
  (the assembly's columns; O(N^2) to form, O(N^3) to factorise; references).

"auto" is CompiledBDF when it covers the model (:func:`compiled_coverage`), else ChainBDF
with a one-line notice (:class:`InterpretedNotice`). (LSODA is no default: its
stiff/non-stiff switching can fall into the explicit Adams method on a stiff problem and
crawl -- measured: mu = 1000, gamma = 0.5, Sp = 1, N = 20, rtol 1e-10: ~1e6 steps of 6e-8
in 13 s for 1 % of a beat.) validation/bench_compiled.py and bench_nonlinear.py compare
them.

scipy is imported only where a scipy method (or ``solve_ivp``) runs: scipy.integrate and
scipy.optimize cost ~0.35 s of a fresh process's start, and ``simulate`` on the loop
solvers needs neither. :mod:`.odesolvers` has the two loop solvers as
``scipy.integrate.OdeSolver`` classes (``solve_ivp(..., method=CompiledBDF, model=model)``).
"""
from __future__ import annotations

import time
import warnings
from contextlib import nullcontext
from dataclasses import dataclass
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any, ContextManager, Optional

import numpy as np
from numpy.typing import ArrayLike

from counterbend.linear.checks import number_text

from . import _executors
from ._executors import LoopSolver, compiled_coverage

if TYPE_CHECKING:
    from .model import Model

__all__ = ["DEFAULT_METHOD", "InterpretedNotice", "METHODS", "SolverStats", "StiffIntegrator",
           "blas_limit", "compiled_coverage"]

METHODS = ("auto", "LSODA", "BDF", "Radau", "ChainBDF", "CompiledBDF")
DEFAULT_METHOD = "auto"
#: the loop-based solvers (Python once per call of many steps)
_LOOP = ("ChainBDF", "CompiledBDF")
_NO_LIMIT = nullcontext()


class InterpretedNotice(UserWarning):
    """"auto" runs a model on ChainBDF (the interpreted executor): the compiled one does
    not cover it (the message says why)."""


def blas_limit(compiled: bool = False) -> ContextManager[Any]:
    """BLAS pinned to one thread around an interpreted solver (its small dense solves
    fight over the cores otherwise); a no-op context for the compiled loop."""
    if compiled:
        return _NO_LIMIT
    from threadpoolctl import threadpool_limits    # here: start-up time of simulate
    return threadpool_limits(1)


def _scipy_method(name):
    """The scipy class solve_ivp runs for ``name``."""
    from scipy.integrate import BDF, LSODA, Radau
    return {"LSODA": LSODA, "BDF": BDF, "Radau": Radau}[name]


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

    def __init__(self, method: str = DEFAULT_METHOD, rtol: float = 1e-6,
                 atol: float = 1e-8) -> None:
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        for name, v in (("rtol", rtol), ("atol", atol)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be in (0, inf), got {number_text(v, 0)}")
        self.method = method
        self.rtol = float(rtol)
        self.atol = float(atol)

    def resolved_method(self, model: Model) -> str:
        """The method that runs ``model``: "auto" is CompiledBDF when it covers the model,
        else ChainBDF (with an :class:`InterpretedNotice`)."""
        if self.method == "auto":
            why = compiled_coverage(model)
            if why is None:
                return "CompiledBDF"
            warnings.warn(f"method 'auto' runs this model interpreted (ChainBDF): {why}",
                          InterpretedNotice, stacklevel=3)
            return "ChainBDF"
        return self.method

    def make_solver(self, model: Model, t0: float, y0: ArrayLike, t_bound: float) -> Any:
        """An OdeSolver-like stepper of y' = model.rhs(t, y) from t0 to t_bound.

        The caller steps it (``solver.step()``) and owns the BLAS thread limit.
        """
        name = self.resolved_method(model)
        if name in _LOOP:
            return LoopSolver(model, t0, y0, t_bound, rtol=self.rtol, atol=self.atol,
                              compiled=name == "CompiledBDF")
        cls = _scipy_method(name)
        return cls(model.rhs, t0, np.asarray(y0, float), t_bound, rtol=self.rtol,
                   atol=self.atol, jac=model.jac)

    def integrate(self, model: Model, t_span: tuple[float, float], y0: ArrayLike,
                  t_eval: Optional[ArrayLike] = None,
                  dense_output: bool = False) -> tuple[Any, SolverStats]:
        """Integrate y' = model.rhs(t, y); returns (OdeResult, SolverStats)."""
        name = self.resolved_method(model)
        if name in _LOOP:
            if dense_output:
                return self._integrate_dense(name, model, t_span, y0, t_eval)
            return self._integrate_loop(name, model, t_span, y0, t_eval)
        from scipy.integrate import solve_ivp
        cls = _scipy_method(name)
        t0 = time.perf_counter()
        with blas_limit():
            sol = solve_ivp(model.rhs, t_span, np.asarray(y0, float), method=cls,
                            rtol=self.rtol, atol=self.atol, t_eval=t_eval,
                            dense_output=dense_output, jac=model.jac)
        wall = time.perf_counter() - t0
        if not sol.success:
            raise RuntimeError(f"{name} integration failed: {sol.message}")
        steps = len(sol.sol.ts) - 1 if dense_output and sol.sol is not None else len(sol.t)
        stats = SolverStats(name, int(sol.nfev), int(sol.njev), int(sol.nlu),
                            int(steps), wall, bool(sol.success), str(sol.message))
        return sol, stats

    def _integrate_dense(self, name, model, t_span, y0, t_eval):
        """integrate() with the dense solution (an OdeSolution over the loop's steps)."""
        from scipy.integrate import OdeSolution
        t0 = time.perf_counter()
        compiled = name == "CompiledBDF"
        solver = LoopSolver(model, float(t_span[0]), y0, float(t_span[1]), rtol=self.rtol,
                            atol=self.atol, compiled=compiled)
        ts, pieces = [solver.t], []
        with blas_limit(compiled):
            while solver.status == "running":
                message = solver.step()
                if solver.status == "failed":
                    raise RuntimeError(f"{name} integration failed: {message}")
                ts.append(solver.t)
                pieces.append(solver.dense_output())
        wall = time.perf_counter() - t0
        sol = OdeSolution(ts, pieces)
        t_out = np.asarray(ts) if t_eval is None else np.asarray(t_eval, float)
        y_out = sol(t_out)
        res = SimpleNamespace(t=t_out, y=y_out, sol=sol, success=True, status=0,
                              message="The solver successfully reached the end of the "
                                      "integration interval.",
                              nfev=solver.nfev, njev=solver.njev, nlu=solver.nlu)
        stats = SolverStats(name, solver.nfev, solver.njev, solver.nlu, solver.n_steps, wall,
                            True, res.message)
        return res, stats

    def _integrate_loop(self, name, model, t_span, y0, t_eval):
        """integrate() in one call of the BDF loop (states at t_eval)."""
        t0 = time.perf_counter()
        compiled = name == "CompiledBDF"
        with blas_limit(compiled):
            r = _executors.integrate(model, t_span, y0, t_eval=t_eval, rtol=self.rtol,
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
