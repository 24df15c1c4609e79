"""Run a sweep: the cases still missing go to a backend, results go to the store as they
finish. Backends: :class:`LocalPool` (default; threads that each drive one worker
process) and :class:`DaskBackend` (``local:N`` starts a LocalCluster, ``tcp://HOST:PORT``
joins an existing cluster). Both call :func:`worker.run_isolated`, so results are the
same wherever they are computed."""
from __future__ import annotations

import math
import os
import sys
import threading
import time
import itertools
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from collections.abc import Iterable, Iterator
from typing import Any, Optional, TextIO, Union

from .._hdf5 import WriterLock
from ..userfiles import check_outputs
from .stopping import POLL, request_stop, stop_on_signals, stop_requested
from .observables import batch_key
from .spec import SweepSpec
from .store import ResultStore
from .worker import CaseRunner, run_batch_isolated

__all__ = ["BATCH_SIZE", "check_workers", "run_sweep", "LocalPool", "DaskBackend", "SweepInterrupted",
           "SweepProgress", "batch_units", "iter_units", "request_stop", "backend_for",
           "stop_on_signals", "stop_requested", "check_sweep_output"]


class SweepInterrupted(Exception):
    """Ctrl-C or SIGTERM during a sweep; the results so far are written (``written``:
    False when the stop came before the results file was first written)."""

    def __init__(self, reason: str, written: bool = True):
        super().__init__(reason)
        self.written = written


def check_workers(workers: Optional[int]) -> int:
    """The local pool's size: ``workers``, or one per usable core when None.

    Each worker is a process with its own numba runtime (~150 MB): more than a few per
    core only thrashes, and a cluster is the Dask backend's job (--scheduler)."""
    cores = max(1, len(os.sched_getaffinity(0)))
    most = max(4, 4 * cores)
    if workers is None:
        return cores
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= most:
        raise ValueError(f"workers must be an integer in [1, {most}] (4 per core of the "
                         f"{cores} this process may use; more: --scheduler), got {workers!r}")
    return workers


class LocalPool:
    """``workers`` worker processes on this machine (each driven by one thread)."""

    def __init__(self, workers: Optional[int] = None):
        self.workers = check_workers(workers)
        self.name = f"local pool of {self.workers} worker processes"

    def map(self, units: Iterable[list[dict[str, Any]]],
            timeout: float) -> Iterator[tuple[int, str, Optional[dict[str, Any]]]]:
        """(index, status, values) of every case of ``units`` (an iterable of lists of
        payloads run together) as they finish; units are taken from it as workers free
        up (two per worker in flight), so a sweep of millions starts at once."""
        CaseRunner.accept()
        self.ex = ThreadPoolExecutor(self.workers, thread_name_prefix="sweep")
        units = iter(units)
        pending: set[Any] = set()
        try:
            while not stop_requested():
                for u in itertools.islice(units, max(0, 2 * self.workers - len(pending))):
                    pending.add(self.ex.submit(run_batch_isolated, u, timeout))
                if not pending:
                    break
                done, pending = wait(pending, timeout=POLL, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield from fut.result()
        finally:
            self.ex.shutdown(wait=False, cancel_futures=True)

    def close(self, abort: bool = False) -> None:
        """End the worker processes (``abort``: at once, the cases running are lost)."""
        CaseRunner.close_all(kill=abort)


class DaskBackend:
    """A Dask cluster: ``local:N`` (a LocalCluster of N single-threaded workers) or the
    address of a running scheduler (``tcp://HOST:PORT``)."""

    def __init__(self, address: str):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ValueError("--scheduler needs Dask: pip install \"counterbend[dask]\"") from None
        self.cluster = None
        if address.startswith("local:"):
            n = address[len("local:"):]
            if not n.isdigit() or int(n) < 1:
                raise ValueError(f"--scheduler local:N needs a worker count N >= 1, got {address!r}")
            import logging
            self.cluster = LocalCluster(n_workers=int(n), threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
            self.name = f"Dask LocalCluster of {n} workers"
        else:
            try:
                self.client = Client(address, timeout=30)
            except (OSError, TimeoutError, ValueError) as exc:
                raise ValueError(f"--scheduler {address}: cannot connect to the Dask scheduler "
                                 f"({type(exc).__name__}: {exc})") from None
            self.name = f"Dask cluster at {address}"

    def map(self, units: Iterable[list[dict[str, Any]]],
            timeout: float) -> Iterator[tuple[int, str, Optional[dict[str, Any]]]]:
        """As :meth:`LocalPool.map`: units are submitted as the cluster's workers free up
        (four per worker in flight, at least 64)."""
        from distributed import as_completed as dask_completed
        units = iter(units)
        futs = {}
        window = max(64, 4 * len(self.client.scheduler_info().get("workers", {})))

        def submit(n):
            for u in itertools.islice(units, n):
                fut = self.client.submit(run_batch_isolated, u, timeout, pure=False,
                                         key=f"counterbend-case-{u[0]['index']}-{time.time_ns()}")
                futs[fut] = u
                queue.add(fut)

        queue = dask_completed([])
        try:
            submit(window)
            while not queue.is_empty() and not stop_requested():
                for fut in queue.next_batch(block=False) or ():
                    u = futs.pop(fut)
                    try:
                        yield from fut.result()
                    except Exception as exc:      # the task itself failed (e.g. worker lost)
                        for p in u:
                            yield (p["index"],
                                   f"failed: dask task: {type(exc).__name__}: {exc}", None)
                submit(window - len(futs))
                if not queue.has_ready():
                    time.sleep(POLL / 4)
        finally:
            for fut in futs:
                fut.cancel()

    def close(self, abort: bool = False) -> None:
        """Release the cluster (``abort``: cancel what is still running)."""
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


class SweepProgress:
    """One status line on a terminal: cases done of total, failures, elapsed, ETA.

    Between cases the line is redrawn every ``tick`` seconds by a thread (:meth:`start`),
    so a sweep whose first case takes minutes (a limit cycle) shows its clock running."""

    def __init__(self, total: int, already: int, stream: Optional[TextIO] = None,
                 force: bool = False, width: int = 28, interval: float = 0.25,
                 tick: float = 1.0):
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = force or (hasattr(self.stream, "isatty") and self.stream.isatty())
        self.total, self.already, self.width, self.interval = total, already, width, interval
        self.t0 = time.monotonic()
        self._last = -math.inf
        self.tick = tick
        self._counts = (already, 0)
        self._lock = threading.Lock()
        self._ended = threading.Event()
        self._thread: Optional[threading.Thread] = None

    def start(self) -> None:
        """Redraw the line every ``tick`` seconds until the final update."""
        if self.enabled and self._thread is None:
            self._thread = threading.Thread(target=self._ticking, name="sweep-progress",
                                            daemon=True)
            self._thread.start()

    def _ticking(self) -> None:
        while not self._ended.wait(self.tick):
            with self._lock:
                if not self._ended.is_set():
                    self._draw(*self._counts, final=False)

    def line(self, done: int, failed: int) -> str:
        """The progress line: a bar, cases done and failed, the rate and what is left."""
        frac = done / self.total if self.total else 1.0
        new = done - self.already
        wall = time.monotonic() - self.t0
        eta = wall * (self.total - done) / new if new > 0 else math.nan
        eta_txt = _duration(eta) if math.isfinite(eta) else "?"
        return (f"\r[{'#' * int(round(frac * self.width)):<{self.width}}] {done}/{self.total} "
                f"cases ({failed} failed)  {_duration(wall)} elapsed, {eta_txt} remaining ")

    def update(self, done: int, failed: int, final: bool = False) -> None:
        """Redraw the line if ``interval`` has passed (``final``: always, and end it)."""
        with self._lock:
            self._counts = (done, failed)
            if final:
                self._ended.set()
            if not self.enabled or (not final and time.monotonic() - self._last < self.interval):
                return
            self._draw(done, failed, final)

    def _draw(self, done: int, failed: int, final: bool) -> None:
        self._last = time.monotonic()
        self.stream.write(self.line(done, failed) + ("\n" if final else ""))
        self.stream.flush()


def _duration(s):
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


def backend_for(workers: Optional[int] = None,
                scheduler: Optional[str] = None) -> Union[LocalPool, DaskBackend]:
    """The backend of a sweep: a Dask cluster for ``scheduler``, else a local pool of
    ``workers``."""
    if scheduler:
        return DaskBackend(scheduler)
    return LocalPool(workers)


#: most cases run together as one batch by default (--batch-size)
BATCH_SIZE = 16


def batch_units(payloads: list[dict[str, Any]], batch_size: int,
                workers: Optional[int] = None) -> list[list[dict[str, Any]]]:
    """The payloads (a list) in units run together (:func:`iter_units`), in case order."""
    return sorted(iter_units(payloads, batch_size, workers, len(payloads)),
                  key=lambda u: u[0]["index"])


def iter_units(payloads: Iterable[dict[str, Any]], batch_size: int, workers: Optional[int] = None,
               total: Optional[int] = None) -> Iterator[list[dict[str, Any]]]:
    """Units run together, from an iterable of payloads in case order: cases of one batch
    key (:func:`.observables.batch_key`) in batches of at most ``batch_size`` (and, of
    ``total`` cases, small enough to give every worker at least two), the others alone.
    A unit is yielded as soon as it is full, so a sweep of millions of cases is batched
    as it runs, not before."""
    size = batch_size
    if workers and total:
        size = max(1, min(size, math.ceil(total / (2 * workers))))
    open_batches: dict[Any, list[dict[str, Any]]] = {}
    for p in payloads:
        key = batch_key(p) if size > 1 else None
        if key is None:
            yield [p]
            continue
        group = open_batches.setdefault(key, [])
        group.append(p)
        if len(group) >= size:
            yield open_batches.pop(key)
    yield from open_batches.values()


def run_sweep(spec: SweepSpec, output: Union[str, os.PathLike[str]], workers: Optional[int] = None,
              scheduler: Optional[str] = None, resume: bool = False, force: bool = False,
              retry_failed: bool = False, progress: bool = False, write_interval: float = 1.0,
              backend: Any = None, batch_size: int = BATCH_SIZE) -> ResultStore:
    """Run every missing case of ``spec`` into the results file ``output``.

    batch_size : cases of the same structure run together as one batch of at most this
        many in a worker (:mod:`counterbend.nonlinear.batch`; the same numbers as alone);
        1: every case alone.

    resume : continue an existing results file of the same sweep (only missing cases run;
        with ``retry_failed`` also the failed ones); otherwise an existing file is an error
        unless ``force``. Returns the :class:`ResultStore`. Raises SweepInterrupted on
        Ctrl-C/SIGTERM after writing what finished.  One sweep writes a results file at a
        time: a second one on the same file is refused (WriterBusy, a ValueError), as
        ``counterbend run`` refuses a second writer of a trajectory."""
    output = os.fspath(output)
    check_sweep_output(spec, output)
    if not os.path.isdir(os.path.dirname(os.path.abspath(output))):
        raise FileNotFoundError(f"directory of {output} does not exist")
    with stop_on_signals():
        lock = WriterLock(output).acquire()
        try:
            return _run_locked(spec, output, workers, scheduler, resume, force, retry_failed,
                               progress, write_interval, backend, batch_size)
        finally:
            lock.release()


def check_sweep_output(spec: SweepSpec, output: Union[str, os.PathLike[str]]) -> None:
    """Refuse a results file that is one of the files the sweep reads (its sweep file, its
    base scene), with or without --force (:func:`.userfiles.check_outputs`)."""
    output = os.fspath(output)
    check_outputs([output, output + ".lock", f"{output}.tmp{os.getpid()}"], spec.inputs(),
                  "sweep")


def _payloads(spec, todo, traj_dir, out_dir):
    """The payload of each case of ``todo``, made as the cases are handed out."""
    for i in todo:
        p = spec.payload(int(i))
        if traj_dir:
            p["trajectory_rel"] = _payload_rel(spec, i, traj_dir)
            p["trajectory"] = os.path.join(out_dir, p["trajectory_rel"])
        yield p


def _check_stop(written=True):
    if stop_requested():
        raise SweepInterrupted(stop_requested(), written)


def _run_locked(spec, output, workers, scheduler, resume, force, retry_failed, progress,
                write_interval, backend, batch_size):
    traj_dir = None
    if spec.trajectories:
        traj_dir = os.path.splitext(output)[0] + "_cases"
    store = ResultStore(spec, output, interval=write_interval, trajectory_dir=traj_dir)
    if os.path.exists(output):
        if resume:
            store.load_previous()
        elif not force:
            raise FileExistsError(f"results file {output} exists; use --resume to complete it "
                                  "or --force to overwrite it")
    elif resume:
        raise FileNotFoundError(f"--resume: no results file {output}")
    out_dir = os.path.dirname(os.path.abspath(output))
    if not os.path.isdir(out_dir):
        raise FileNotFoundError(f"directory of {output} does not exist")
    _check_stop(written=False)
    todo = store.missing(retry_failed)
    store.reset(todo)                    # missing again until they finish
    done, failed, _ = store.counts()
    bar = SweepProgress(spec.n_cases, done + failed, force=progress == "force") if progress else None
    if bar:                              # at once, before the first write
        bar.update(done + failed, failed)
        bar.start()                      # the clock runs while the file is first written
    try:
        if traj_dir and todo.size:
            os.makedirs(traj_dir, exist_ok=True)
        store.write()
    except BaseException:
        if bar:
            bar.update(done + failed, failed, final=True)
        raise
    own = backend is None
    t0 = time.monotonic()
    aborted = True
    try:
        _check_stop()                    # from here on the file is there to --resume
        if own and todo.size:
            backend = backend_for(workers, scheduler)
        store.backend_name = getattr(backend, "name", "") if todo.size else "nothing to run"
        _check_stop()
        if todo.size:
            units = iter_units(_payloads(spec, todo, traj_dir, out_dir), batch_size,
                               getattr(backend, "workers", None), int(todo.size))
            for index, status, values in backend.map(units, spec.timeout):
                rel = (_payload_rel(spec, index, traj_dir)
                       if status == "complete" and traj_dir else None)
                store.record(index, status, values, rel)
                store.maybe_write()
                if bar:
                    d, f, _ = store.counts()
                    bar.update(d + f, f)
                if stop_requested():
                    break
        _check_stop()
        aborted = False
    except KeyboardInterrupt:            # outside the main thread's handlers
        raise SweepInterrupted("interrupted") from None
    finally:
        store.wall_s = time.monotonic() - t0
        store.write()
        if bar:
            d, f, _ = store.counts()
            bar.update(d + f, f, final=True)
        if own and backend is not None and todo.size:
            backend.close(abort=aborted)
    return store


def _payload_rel(spec, index, traj_dir):
    """The trajectory path of case ``index`` relative to the results file."""
    return os.path.join(os.path.basename(traj_dir),
                        f"case{int(index):0{len(str(spec.n_cases))}d}.h5")
