"""Case workers: each case runs in a separate, persistent worker process with a time limit.

A :class:`CaseRunner` owns one worker process (``python -m
counterbend.nonlinear.sweep.worker``) that loads the numba kernels once and then runs
cases sent over a pipe. A case that overruns its time limit gets its worker killed
(SIGKILL) and recorded as ``failed: time limit ...``; a worker that dies (segfault, out of
memory, killed) is recorded as ``failed: worker process died ...``; in both cases the next
case gets a fresh worker. Nothing that happens in a case can reach the sweep.

:func:`run_batch_isolated` is the one function every backend calls (the local pool from
its threads, Dask from its tasks), with one case or a batch of cases that run together
(:func:`.observables.run_cases`): each calling thread keeps its own worker.
"""
from __future__ import annotations

import atexit
import os
import pickle
import select
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from typing import Any, Optional

from ..batch import simulate_batch
from ..parameters import BundleParameters
from ..scenes import Actuation
from ..estimate import simulate
from ..scenes.transverse import TransverseDrive
from .observables import run_case, run_cases

__all__ = ["CaseRunner", "run_batch_isolated", "run_isolated", "worker_main", "START_TIMEOUT"]

#: seconds a new worker may take to start (the first run compiles the numba kernels)
START_TIMEOUT = 600.0
_HEADER = struct.Struct("<Q")


def _send(fd, obj):
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    data = _HEADER.pack(len(data)) + data
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _read_exact(fd, n, deadline):
    chunks, got = [], 0
    while got < n:
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fd], [], [], left)[0]:
                raise TimeoutError
        b = os.read(fd, min(n - got, 1 << 20))
        if not b:
            raise EOFError
        chunks.append(b)
        got += len(b)
    return b"".join(chunks)


def _recv(fd, deadline=None):
    (n,) = _HEADER.unpack(_read_exact(fd, _HEADER.size, deadline))
    return pickle.loads(_read_exact(fd, n, deadline))


def _reason(exc):
    return f"{type(exc).__name__}: {exc}".splitlines()[0] if str(exc) else type(exc).__name__


def _error(exc):
    return "MemoryError: out of memory" if isinstance(exc, MemoryError) else _reason(exc)


def _warm():
    """Load (or compile) the kernels before the first case, so its wall time is honest."""
    for scene in (Actuation(amplitude=0.05, periods=0.05), TransverseDrive(periods=0.05),
                  TransverseDrive(periods=0.05, base="hinged")):
        simulate(BundleParameters(mu=10.0, Sp=4.0), scene, N=8, n_frames=2, observables=())
    # the compiled loop over a batch (batched cases)
    simulate_batch(BundleParameters(mu=10.0, Sp=4.0), Actuation(amplitude=0.05, periods=0.05),
                   N=8, n_frames=2)


def worker_main() -> None:
    """The worker process: read (payload) from stdin, answer ("ok", values) or ("error", reason)."""
    import warnings
    out = os.dup(1)
    os.dup2(2, 1)                   # stray prints go to stderr, never into the protocol
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the sweep (parent) handles Ctrl-C
    inp = sys.stdin.buffer.fileno()
    warnings.simplefilter("ignore")
    try:
        _warm()
    except Exception as exc:          # a broken install: every case reports it
        _send(out, ("broken", _reason(exc)))
        return
    memory = os.environ.get("COUNTERBEND_SWEEP_MEMORY_MB")
    if memory:                        # after the imports: the limit is for the cases
        import resource
        limit = int(float(memory) * 2 ** 20)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    _send(out, ("ready", os.getpid()))
    while True:
        try:
            payload = _recv(inp)
        except EOFError:
            return
        try:
            if "batch" in payload:      # cases of one batch key: per case ("ok"|"error", ...)
                _send(out, ("ok", [("error", _error(v)) if isinstance(v, BaseException)
                                   else ("ok", v) for v in run_cases(payload["batch"])]))
            else:
                _send(out, ("ok", run_case(payload)))
        except MemoryError:
            _send(out, ("error", "MemoryError: out of memory"))
        except Exception as exc:
            _send(out, ("error", _reason(exc)))
        except BaseException as exc:   # never leave the parent without an answer
            _send(out, ("error", _reason(exc) + "\n" + traceback.format_exc(limit=2)))
            raise


class CaseRunner:
    """One persistent worker process; :meth:`run` one case with a time limit."""

    _all: list[CaseRunner] = []
    _lock = threading.Lock()
    #: set by close_all(kill=True): no runner starts a worker until :meth:`accept` (a
    #: sweep that is stopping must not get fresh processes from its pool's threads)
    _stopping = False

    def __init__(self):
        self.proc = None
        self.broken = None
        self.memory_mb = None
        with CaseRunner._lock:
            CaseRunner._all.append(self)

    def _start(self):
        with CaseRunner._lock:
            if CaseRunner._stopping:
                return "worker process was stopped (the sweep is ending)"
            if self not in CaseRunner._all:
                CaseRunner._all.append(self)
        env = dict(os.environ)
        # the worker is ours: one BLAS/OpenMP thread each, the pool supplies the parallelism
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            env[var] = "1"
        env.pop("COUNTERBEND_SWEEP_MEMORY_MB", None)
        if self.memory_mb:
            env["COUNTERBEND_SWEEP_MEMORY_MB"] = repr(float(self.memory_mb))
        self.log = tempfile.TemporaryFile()
        proc = self.proc = subprocess.Popen(
            [sys.executable, "-m", "counterbend.nonlinear.sweep.worker"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.log, env=env,
            start_new_session=True)
        try:
            msg = _recv(proc.stdout.fileno(), time.monotonic() + START_TIMEOUT)
        except (EOFError, TimeoutError, OSError, ValueError):
            reason = self._died(proc, "did not start")
            self.kill()
            return reason
        if msg[0] != "ready":
            self.kill()
            self.broken = f"worker process cannot run cases: {msg[1]}"
            return self.broken
        return None

    def _died(self, proc, what):
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            pass
        code = proc.returncode
        how = (f"killed by signal {signal.Signals(-code).name}" if code is not None and code < 0
               else f"exit code {code}")
        tail = ""
        try:
            self.log.seek(0)
            lines = [ln for ln in self.log.read().decode(errors="replace").splitlines() if ln.strip()]
            if lines:
                tail = f"; last message: {lines[-1].strip()[:200]}"
        except (OSError, ValueError):
            pass
        return f"worker process {what} ({how}){tail}"

    def run(self, payload: dict[str, Any], timeout: float) -> tuple[str, Any]:
        """("complete", values) or ("failed: <reason>", None)."""
        if self.broken:
            return f"failed: {self.broken}", None
        memory = payload.get("memory_mb")
        if memory != self.memory_mb:       # a worker of another sweep (e.g. on Dask)
            self.kill()
            self.memory_mb = memory
        if CaseRunner._stopping:
            return "failed: worker process was stopped (the sweep is ending)", None
        if self.proc is None or self.proc.poll() is not None:
            err = self._start()
            if err:
                return f"failed: {err}", None
        proc = self.proc                   # kill() (another thread: a stop) may clear it
        if proc is None:
            return "failed: worker process was stopped (the sweep is ending)", None
        try:
            _send(proc.stdin.fileno(), payload)
            status, value = _recv(proc.stdout.fileno(), time.monotonic() + timeout)
        except TimeoutError:
            self.kill()
            return f"failed: time limit of {timeout:g} s exceeded", None
        except (EOFError, OSError, ValueError):     # ValueError: its pipe closed by kill()
            reason = self._died(proc, "died")
            self.kill()
            return f"failed: {reason}", None
        if status == "ok":
            return "complete", value
        return f"failed: {value.splitlines()[0]}", None

    def kill(self) -> None:
        """Kill the worker (safe from any thread, and twice: a stopping sweep and the
        thread waiting for the worker may both call it)."""
        proc, self.proc = self.proc, None
        if proc is None:
            return
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            pass
        for fh in (proc.stdin, proc.stdout, getattr(self, "log", None)):
            try:
                fh.close()  # type: ignore[union-attr]  # None: AttributeError below
            except (OSError, AttributeError):
                pass

    def close(self) -> None:
        """End the worker: EOF on its input lets it exit; kill it if it does not."""
        proc = self.proc
        if proc is None:
            return
        try:
            proc.stdin.close()
            proc.wait(5)
        except (OSError, ValueError, subprocess.TimeoutExpired):
            pass
        self.kill()

    @classmethod
    def accept(cls) -> None:
        """Let runners start workers again (a new sweep after a stopped one)."""
        cls._stopping = False

    @classmethod
    def close_all(cls, kill: bool = False) -> None:
        """End every worker of this process (``kill``: at once, e.g. on Ctrl-C)."""
        with cls._lock:
            runners, cls._all = list(cls._all), []
            cls._stopping = cls._stopping or kill
        for r in runners:
            r.kill() if kill else r.close()


_local = threading.local()


def run_isolated(payload: dict[str, Any],
                 timeout: float) -> tuple[int, str, Optional[dict[str, Any]]]:
    """Run one case in this thread's worker process: (index, status, values)."""
    runner = getattr(_local, "runner", None)
    if runner is None:
        runner = _local.runner = CaseRunner()
    try:
        status, values = runner.run(payload, timeout)
    except Exception as exc:          # the runner itself (e.g. cannot start a process)
        status, values = f"failed: {_reason(exc)}", None
    return payload["index"], status, values


def run_batch_isolated(payloads: list[dict[str, Any]],
                       timeout: float) -> list[tuple[int, str, Optional[dict[str, Any]]]]:
    """Run cases of one batch key (:func:`.observables.batch_key`) as one batch in this
    thread's worker process: [(index, status, values)], with a time limit of ``timeout``
    per case.  If the batch fails as a whole (time limit, crash, kill), every case of it
    runs again alone, so the one at fault is recorded as it would be alone."""
    if len(payloads) == 1:
        return [run_isolated(payloads[0], timeout)]
    runner = getattr(_local, "runner", None)
    if runner is None:
        runner = _local.runner = CaseRunner()
    batch = dict(batch=payloads, memory_mb=payloads[0].get("memory_mb"))
    try:
        status, values = runner.run(batch, timeout * len(payloads))
    except Exception as exc:
        status, values = f"failed: {_reason(exc)}", None
    if status != "complete":
        return [run_isolated(p, timeout) for p in payloads]
    answers: list[tuple[str, Any]] = values or []      # per case ("ok", values) or ("error", why)
    return [(p["index"], "complete", v) if kind == "ok" else
            (p["index"], f"failed: {v.splitlines()[0]}", None)
            for p, (kind, v) in zip(payloads, answers)]


def forget_thread_runner() -> None:
    """Drop this thread's worker runner (the next case starts a new worker)."""
    _local.runner = None


atexit.register(CaseRunner.close_all)

if __name__ == "__main__":
    worker_main()
