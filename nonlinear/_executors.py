"""The executors of the model assembly: the BDF loop of :mod:`._ndf` over a model.

**CompiledBDF** runs the assembly (:mod:`._assembly`) and the loop compiled
(:meth:`._assembly.Program.compiled`: one specialisation for every model with the same
term classes and features, :func:`._assembly.program`); **ChainBDF** runs the very same assembly and loop interpreted
by Python (the glue uncompiled, every O(N) kernel compiled), so it takes the same steps
and also covers what has no compiled form (a term whose kernels are plain Python, a
prescribed base given as an arbitrary callable). A model the assembly cannot run at all
(another drag law, a model class overriding its assembled methods) is refused in one
line, by both.

Both follow scipy's ``OdeSolver`` protocol (``step()``, ``t``, ``y``, ``t_old``,
``status``, ``dense_output()``) in one class, :class:`LoopSolver`: one ``step()`` is one
call of the loop, up to ``chunk_steps`` integrator steps. It does not subclass
OdeSolver, so that ``simulate`` never imports scipy.integrate (~0.2 s of a fresh
process's start); :mod:`.odesolvers` defines the two named executors, ``CompiledBDF``
and ``ChainBDF``, as ``scipy.integrate.OdeSolver`` subclasses of it for
``solve_ivp(method=...)``.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from . import _ndf
from .model import Model

__all__ = ["HISTORY_FLOATS", "HistoryDense", "LoopSolver", "METHOD", "chunk_steps_for",
           "compiled_coverage", "integrate"]

METHOD = "CompiledBDF"
#: floats kept per call in the dense history: about 16 MB
HISTORY_FLOATS = 2_000_000


def chunk_steps_for(n: int) -> int:
    """Steps per call of the loop for n unknowns (``CompiledBDF.step``; each call
    refactorises on entry): about HISTORY_FLOATS / (6 n), in [16, 512]."""
    return int(max(16, min(512, HISTORY_FLOATS // (6 * n))))


class _State:
    """The integrator state arrays of one run."""

    def __init__(self, start, p, t0, y0, t_bound, rtol, atol, max_step=np.inf, first_step=0.0,
                 refresh=True):
        y0 = np.ascontiguousarray(y0, dtype=float)
        if not t_bound > t0:
            raise ValueError(f"t_bound must exceed t0, got {t0!r}, {t_bound!r}")
        self.p = p
        self.st = np.zeros(_ndf.ST_SIZE)
        self.cnt = np.zeros(_ndf.CNT_SIZE, dtype=np.int64)
        self.D = np.zeros((_ndf.MAX_ORDER + 3, y0.size))
        self.yj = np.zeros(y0.size)
        start(p, float(t0), y0, float(t_bound), float(rtol), float(atol), float(max_step),
              float(first_step), self.st, self.cnt, self.D, self.yj)
        self.st[_ndf.ST_REFRESH] = 1.0 if refresh else 0.0

    @property
    def status(self):
        return int(self.cnt[_ndf.CNT_STATUS])

    @property
    def message(self):
        return _ndf.MESSAGES[self.status]


_NO_TIMES = np.zeros(0)
_NO_STATES = np.zeros((0, 1))


def compiled_coverage(model) -> Optional[str]:
    """None when CompiledBDF runs ``model``, else the reason (one line): a term whose
    kernels are not numba functions, a base angle or motion without declared harmonics
    (ChainBDF, the interpreted executor, runs them)."""
    _check_model(model)
    return model.layout.not_compiled or model.program.not_compiled


def _check_model(model):
    """ValueError when the model's class overrides what the executors compute from its
    assembly (they would integrate other dynamics than its Python methods state)."""
    if not isinstance(model, Model):
        raise ValueError(f"the executors integrate a Model (counterbend.nonlinear.model), "
                         f"got {type(model).__name__}")
    for name in _ASSEMBLED:
        if getattr(type(model), name) is not getattr(Model, name):
            raise ValueError(f"{type(model).__name__} overrides Model.{name}, which the "
                             f"executors compute from the model's terms: add the change as "
                             f"a term (counterbend.nonlinear.terms.Term) instead")


#: the model methods the executors take from the assembly
_ASSEMBLED = ("rhs", "newton_operator", "jac", "gradient", "packed")


def _problem(model, exact_jacobian, compiled):
    """(start, advance, p) of the compiled or the interpreted executor."""
    _check_model(model)
    p = model.packed(exact_jacobian)
    if compiled:
        why = compiled_coverage(model)
        if why is not None:
            raise ValueError(f"method {METHOD!r} cannot run this model: {why}; use method "
                             f"'ChainBDF' (or 'auto')")
        return (*model.program.compiled()[3:], p)
    glue = model.glue
    return glue["start"], glue["advance"], p


def integrate(model, t_span, y0, t_eval=None, rtol=1e-6, atol=1e-8, max_steps=10_000_000,
              exact_jacobian=False, first_step=0.0, compiled=True):
    """States of model at t_eval (default: t_span[1]) in one call of the loop (compiled,
    or interpreted on the model's own interface: ``compiled=False``).

    Returns a dict with t, y (n, m), success, status, message, nfev, njev, nlu, steps,
    rejected (a solve_ivp-like record)."""
    t0, t1 = (float(v) for v in t_span)
    start, advance, p = _problem(model, exact_jacobian, compiled)
    st = _State(start, p, t0, y0, t1, rtol, atol, first_step=first_step)
    times = np.array([t1] if t_eval is None else t_eval, dtype=float).ravel()
    if times.size and (times.min() < t0 or times.max() > t1 or np.any(np.diff(times) < 0)):
        raise ValueError("t_eval must be sorted and within t_span")
    y_eval = np.full((times.size, st.D.shape[1]), np.nan)
    k0 = int(np.searchsorted(times, t0, side="right"))
    y_eval[:k0] = np.asarray(y0, float)
    st.cnt[_ndf.CNT_KEVAL] = k0
    hist = np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros((0, 1, 1))
    if st.status == _ndf.RUNNING:
        advance(st.p, st.st, st.cnt, st.D, st.yj, t1, int(max_steps), times, y_eval, *hist)
    c = st.cnt
    return dict(t=times, y=y_eval.T, success=st.status == _ndf.FINISHED, status=st.status,
                message=st.message, nfev=int(c[_ndf.CNT_NFEV]), njev=int(c[_ndf.CNT_NJEV]),
                nlu=int(c[_ndf.CNT_NLU]), steps=int(c[_ndf.CNT_STEPS]),
                rejected=int(c[_ndf.CNT_REJECT]))


class HistoryDense:
    """Dense output over the steps of one call: y(t) for t in [t_old, t], (n,) for a
    scalar t, (n, m) for m times (scipy's DenseOutput interface)."""

    def __init__(self, t_old, hist_t, hist_h, hist_order, hist_D):
        self.t_old, self.t = t_old, hist_t[-1]
        self.t_min, self.t_max = t_old, hist_t[-1]
        self.hist = hist_t, hist_h, hist_order, hist_D

    def __call__(self, t):
        t = np.asarray(t)
        if t.ndim > 1:
            raise ValueError("`t` must be a float or a 1-D array.")
        out = _ndf.history_eval(self.t_min, *self.hist, np.atleast_1d(t).ravel())
        return out[0] if t.ndim == 0 else out.T


class _ConstantDense:
    """y(t) = y over a step of zero length (scipy's ConstantDenseOutput)."""

    def __init__(self, t_old, t, y):
        self.t_old, self.t, self.t_min, self.t_max = t_old, t, min(t, t_old), max(t, t_old)
        self.value = np.array(y, float)

    def __call__(self, t):
        t = np.asarray(t)
        if t.ndim > 1:
            raise ValueError("`t` must be a float or a 1-D array.")
        return self.value.copy() if t.ndim == 0 else np.repeat(self.value[:, None], t.size, 1)


class LoopSolver:
    """scipy's OdeSolver protocol over the loop of :mod:`._ndf` on a model's assembly,
    compiled (``compiled``: CompiledBDF) or interpreted (ChainBDF). One ``step()`` is one
    call of the loop: up to ``chunk_steps`` integrator steps (default: about
    HISTORY_FLOATS / (6 N), at most 512); ``steps_taken`` is the number of the last call,
    ``dense_output()`` covers them all; ``max_steps`` fails the run after that many steps
    in all. (:mod:`.odesolvers` names the two executors as OdeSolver subclasses.)"""

    compiled = True

    def __init__(self, fun, t0, y0, t_bound, model=None, rtol=1e-3, atol=1e-6,
                 exact_jacobian=False, chunk_steps=None, max_step=np.inf, first_step=None,
                 vectorized=False, jac=None, compiled=None, **extraneous):
        if not callable(fun):               # Solver(model, t0, y0, t_bound, ...)
            model, fun = fun, getattr(fun, "rhs", None)
        if model is None:
            raise ValueError(f"{type(self).__name__} needs model= (the bundle model)")
        if extraneous:
            raise TypeError(f"unexpected options {sorted(extraneous)}")
        y = np.asarray(y0)
        if np.iscomplexobj(y):
            raise ValueError("`y0` is complex, but the chosen solver does not support "
                             "integration in a complex domain.")
        y = y.astype(float)
        if y.ndim != 1:
            raise ValueError("`y0` must be 1-dimensional.")
        if not np.isfinite(y).all():
            raise ValueError("All components of the initial state `y0` must be finite.")
        if not t_bound > t0:
            raise ValueError(f"t_bound must exceed t0, got {t0!r}, {t_bound!r}")
        # the OdeSolver attributes solve_ivp reads
        self.fun, self.t_old, self.t, self.y, self.t_bound = fun, None, t0, y, t_bound
        self.vectorized, self.direction, self.n = vectorized, 1.0, y.size
        self.status = "running"
        self.nfev = self.njev = self.nlu = 0
        if compiled is not None:
            self.compiled = bool(compiled)
        #: the executor's name (SolverStats.method)
        self.method = METHOD if self.compiled else "ChainBDF"
        start, self._advance, p = _problem(model, exact_jacobian, self.compiled)
        self._st = _State(start, p, t0, self.y, t_bound, rtol, atol, max_step,
                          0.0 if first_step is None else first_step)
        n = self.n
        if chunk_steps is None:
            chunk_steps = chunk_steps_for(n)
        self.chunk_steps = int(chunk_steps)
        self.steps_taken = 0
        #: fail after this many steps (simulate sets its own max_steps here)
        self.max_steps = 2**62
        #: refactorise every so many steps (None: every chunk_steps, as calls of chunk_steps
        #: steps did; :meth:`stop_when_static` sets 1)
        self.refactor_every = None
        self._hist = None                   # the history buffers, reused by every call
        self._m = 0                         # steps of the last call in the history
        self._dense = None
        self._t_eval, self._y_eval = _NO_TIMES, _NO_STATES
        self._sync()
        if self._st.status not in (_ndf.RUNNING, _ndf.FINISHED):
            self.status = "failed"
        self._t_start_of_call = t0

    @property
    def step_size(self):
        return None if self.t_old is None else abs(self.t - self.t_old)

    @property
    def message(self) -> str:
        """The loop's status in words (why it failed or could not start, if it did)."""
        return self._st.message

    def step(self):
        """One call of the loop; the message on failure, else None (OdeSolver.step)."""
        if self.status != "running":
            raise RuntimeError("Attempt to step on a failed or finished solver.")
        if self.n == 0 or self.t == self.t_bound:
            self.t_old, self.t, self.status = self.t, self.t_bound, "finished"
            return None
        t = self.t
        success, message = self._step_impl()
        if not success:
            self.status = "failed"
        else:
            self.t_old = t
            if self.t >= self.t_bound or self.stopped:     # a static stop ends it too
                self.status = "finished"
        return message

    def record_at(self, times, out):
        """From now on, write the states at ``times`` into the rows of ``out``
        (C-contiguous, (len(times), n)) in the compiled loop, as its steps pass them: after
        each ``step()``, ``recorded`` of them are written. The times are sorted, up to
        t_bound, after the start of the last step (those it passed are written by the next
        call, from its interpolant). A call ends once it has written them all (its steps do
        not depend on it)."""
        times = np.ascontiguousarray(times, dtype=float)
        if out.shape != (times.size, self.n) or not out.flags.c_contiguous:
            raise ValueError(f"record_at needs a C-contiguous ({times.size}, {self.n}) array")
        t_from = self._st.st[_ndf.ST_TOLD] if self.t_old is not None else self.t
        if times.size and (times[0] <= t_from or times[-1] > self.t_bound
                           or np.any(times[1:] < times[:-1])):
            raise ValueError("record_at needs sorted times after the start of the last step, "
                             "up to t_bound")
        self._t_eval, self._y_eval = times, out
        self._st.cnt[_ndf.CNT_KEVAL] = 0

    @property
    def recorded(self) -> int:
        """How many of the :meth:`record_at` times are written so far."""
        return int(self._st.cnt[_ndf.CNT_KEVAL])

    def stop_when_static(self, tolerance: float, refactor_every: int = 1):
        """Stop (status "stopped") after the first step with max |y'| < ``tolerance``, checked
        in the loop after every step. ``refactor_every``: refactorise every so many steps, as
        calls of that many steps do (1: the steps of a stop rule checked by Python after
        each one-step call; 0: only on each call's entry)."""
        self._st.st[_ndf.ST_STATIC] = float(tolerance)
        self.refactor_every = int(refactor_every)

    @property
    def stopped(self) -> bool:
        """The loop found a static state (:meth:`stop_when_static`)."""
        return self._st.status == _ndf.STOPPED

    def dense_output(self):
        """The interpolant over the steps of the last ``step()`` (OdeSolver.dense_output)."""
        if self.t_old is None:
            raise RuntimeError("Dense output is available after a successful step was made.")
        if self.n == 0 or self.t == self.t_old:
            return _ConstantDense(self.t_old, self.t, self.y)
        return self._dense_output_impl()

    def _sync(self):
        c = self._st.cnt
        self.nfev = int(c[_ndf.CNT_NFEV])
        self.njev = int(c[_ndf.CNT_NJEV])
        self.nlu = int(c[_ndf.CNT_NLU])

    @property
    def n_steps(self):
        return int(self._st.cnt[_ndf.CNT_STEPS])

    def _buffers(self):
        k = self.chunk_steps
        if self._hist is None or self._hist[0].shape[0] != k:
            self._hist = (np.empty(k), np.empty(k), np.empty(k, dtype=np.int64),
                          np.empty((k, _ndf.MAX_ORDER + 1, self.n)))
        return self._hist

    def _step_impl(self):
        st = self._st
        hist = self._buffers()
        t_old = self.t
        before = self.n_steps
        st.st[_ndf.ST_CHUNK] = (self.chunk_steps if self.refactor_every is None
                                else self.refactor_every)
        # a frame window not yet filled ends the call at its last frame (the steps do not
        # depend on it: _ndf's ST_CHUNK); then, or without one, at the end
        t_stop = (self._t_eval[-1] if self.recorded < self._t_eval.size else self.t_bound)
        self._m = self._advance(st.p, st.st, st.cnt, st.D, st.yj, t_stop,
                                int(self.max_steps), self._t_eval, self._y_eval, *hist)
        self.steps_taken = self.n_steps - before
        self._sync()
        self._t_start_of_call = t_old
        self._dense = None
        self.t = float(st.st[_ndf.ST_T])
        self.y = st.D[0].copy()
        if st.status == _ndf.MAX_STEPS:
            return False, f"took more than {self.max_steps} steps (stalled at t = {self.t:.6g})"
        if st.status not in (_ndf.RUNNING, _ndf.FINISHED, _ndf.STOPPED):
            return False, st.message
        return True, None

    def _dense_output_impl(self):
        m = self._m
        if not m:
            raise RuntimeError("dense output is available after a successful step")
        if self._dense is None:
            # copies: a kept dense output must not pin the buffers the next call reuses;
            # after the last call (finished, stopped or failed) views do
            last = self.status != "running"
            hist_t, hist_h, hist_order, hist_D = (a[:m] if last else a[:m].copy()
                                                  for a in self._hist)
            self._dense = HistoryDense(self._t_start_of_call, hist_t, hist_h, hist_order,
                                       hist_D)
        return self._dense
