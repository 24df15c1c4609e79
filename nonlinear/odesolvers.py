"""The two executors of the model assembly as scipy ``OdeSolver`` classes, for
``scipy.integrate.solve_ivp(fun, span, y0, method=CompiledBDF, model=model)``.

Each is one class: the loop solver of :mod:`._executors` (compiled or interpreted) and
an ``OdeSolver`` subclass, the documented way to hand ``solve_ivp`` a solver. This module
imports scipy.integrate; ``simulate`` never imports it (start-up time), it runs the same
loop through :class:`._executors.LoopSolver`.
"""
from __future__ import annotations

from scipy.integrate import OdeSolver

from ._executors import LoopSolver

__all__ = ["ChainBDF", "CompiledBDF"]


class CompiledBDF(LoopSolver, OdeSolver):
    """The variable-order BDF with its whole stepping loop and the model's assembly
    compiled (:func:`._executors.compiled_coverage` tells which models it covers):
    ``CompiledBDF(model, t0, y0, t_bound, rtol=..., atol=...)``, or through
    ``solve_ivp(model.rhs, span, y0, method=CompiledBDF, model=model)``."""

    compiled = True


class ChainBDF(LoopSolver, OdeSolver):
    """The same BDF, step for step, run by the Python interpreter on the same assembly
    (its glue uncompiled, its kernels compiled): every model, including terms whose
    kernels are plain Python. nlu counts factorisations, njev Jacobian updates;
    ``exact_jacobian=True`` uses the exact Jacobian in the Newton matrix."""

    compiled = False
