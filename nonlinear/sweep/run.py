"""Run a sweep: the cases still missing go to a backend, results go to the store as they
finish. Backends: :class:`LocalPool` (default; threads that each drive one worker
process) and :class:`DaskBackend` (``local:N`` starts a LocalCluster, ``tcp://HOST:PORT``
joins an existing cluster). Both call :func:`worker.run_isolated`, so results are the
same wherever they are computed."""
from __future__ import annotations

import math
import os
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

from .._hdf5 import WriterLock
from .observables import batch_key
from .store import ResultStore
from .worker import CaseRunner, run_batch_isolated

__all__ = ["BATCH_SIZE", "check_workers", "run_sweep", "LocalPool", "DaskBackend", "SweepInterrupted",
           "SweepProgress", "batch_units", "request_stop", "backend_for"]


class SweepInterrupted(Exception):
    """Ctrl-C or SIGTERM during a sweep; the results so far are written."""


#: stop requests (reasons) from signal handlers; the driver checks between results
_STOP: list[str] = []
#: how often a waiting driver looks at _STOP, s
POLL = 0.2


def request_stop(reason):
    """Ask the running sweep to stop: it writes what finished and raises SweepInterrupted.
    Safe in a signal handler (it only records the request)."""
    _STOP.append(str(reason))


def _stop_handlers():
    """SIGINT/SIGTERM -> request_stop while a sweep runs in the main thread (an exception
    raised by a signal inside the HDF5 writer could leave a half-written temporary file and
    a confused library; a flag is checked between cases instead). Returns the previous
    handlers to restore."""
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        return {}
    names = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated (SIGTERM)"}
    previous = {}
    for sig, why in names.items():
        previous[sig] = signal.signal(sig, lambda signum, frame, why=why: request_stop(why))
    return previous


def check_workers(workers):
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

    def __init__(self, workers=None):
        self.workers = check_workers(workers)
        self.name = f"local pool of {self.workers} worker processes"

    def map(self, units, timeout):
        """(index, status, values) of every case of ``units`` (lists of payloads run
        together) as they finish."""
        self.ex = ThreadPoolExecutor(self.workers, thread_name_prefix="sweep")
        pending = {self.ex.submit(run_batch_isolated, u, timeout) for u in units}
        try:
            while pending and not _STOP:
                done, pending = wait(pending, timeout=POLL, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield from fut.result()
        finally:
            self.ex.shutdown(wait=False, cancel_futures=True)

    def close(self, abort=False):
        CaseRunner.close_all(kill=abort)


class DaskBackend:
    """A Dask cluster: ``local:N`` (a LocalCluster of N single-threaded workers) or the
    address of a running scheduler (``tcp://HOST:PORT``)."""

    def __init__(self, address):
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

    def map(self, units, timeout):
        from distributed import as_completed as dask_completed
        futs = {self.client.submit(run_batch_isolated, u, timeout, pure=False,
                                   key=f"counterbend-case-{u[0]['index']}-{time.time_ns()}"): u
                for u in units}
        try:
            queue = dask_completed(futs)
            while not queue.is_empty() and not _STOP:
                for fut in queue.next_batch(block=False) or ():
                    try:
                        yield from fut.result()
                    except Exception as exc:      # the task itself failed (e.g. worker lost)
                        for p in futs[fut]:
                            yield (p["index"],
                                   f"failed: dask task: {type(exc).__name__}: {exc}", None)
                if not queue.has_ready():
                    time.sleep(POLL / 4)
        finally:
            for fut in futs:
                fut.cancel()

    def close(self, abort=False):
        try:
            self.client.close()
        finally:
            if self.cluster is not None:
                self.cluster.close()


class SweepProgress:
    """One status line on a terminal: cases done of total, failures, elapsed, ETA."""

    def __init__(self, total, already, stream=None, force=False, width=28, interval=0.25):
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = force or (hasattr(self.stream, "isatty") and self.stream.isatty())
        self.total, self.already, self.width, self.interval = total, already, width, interval
        self.t0 = time.monotonic()
        self._last = -math.inf

    def line(self, done, failed):
        frac = done / self.total if self.total else 1.0
        new = done - self.already
        wall = time.monotonic() - self.t0
        eta = wall * (self.total - done) / new if new > 0 else math.nan
        eta_txt = _duration(eta) if math.isfinite(eta) else "?"
        return (f"\r[{'#' * int(round(frac * self.width)):<{self.width}}] {done}/{self.total} "
                f"cases ({failed} failed)  {_duration(wall)} elapsed, {eta_txt} remaining ")

    def update(self, done, failed, final=False):
        if not self.enabled or (not final and time.monotonic() - self._last < self.interval):
            return
        self._last = time.monotonic()
        self.stream.write(self.line(done, failed) + ("\n" if final else ""))
        self.stream.flush()


def _duration(s):
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"


def backend_for(workers=None, scheduler=None):
    if scheduler:
        return DaskBackend(scheduler)
    return LocalPool(workers)


#: most cases run together as one batch by default (--batch-size)
BATCH_SIZE = 16


def batch_units(payloads, batch_size, workers=None):
    """The payloads in units run together: cases of one batch key
    (:func:`.observables.batch_key`) in batches of at most ``batch_size`` (and small
    enough to give every worker at least two), the others alone; in case order."""
    groups, units = {}, []
    for p in payloads:
        key = batch_key(p) if batch_size > 1 else None
        if key is None:
            units.append([p])
        else:
            groups.setdefault(key, []).append(p)
    for group in groups.values():
        size = batch_size
        if workers:
            size = max(1, min(size, math.ceil(len(group) / (2 * workers))))
        units += [group[i:i + size] for i in range(0, len(group), size)]
    return sorted(units, key=lambda u: u[0]["index"])


def run_sweep(spec, output, workers=None, scheduler=None, resume=False, force=False,
              retry_failed=False, progress=False, write_interval=1.0, backend=None,
              batch_size=BATCH_SIZE):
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
    if not os.path.isdir(os.path.dirname(os.path.abspath(output))):
        raise FileNotFoundError(f"directory of {output} does not exist")
    lock = WriterLock(output).acquire()
    try:
        return _run_locked(spec, output, workers, scheduler, resume, force, retry_failed,
                           progress, write_interval, backend, batch_size)
    finally:
        lock.release()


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
    todo = store.missing(retry_failed)
    payloads = []
    for i in todo:
        p = spec.payload(i)
        if traj_dir:
            os.makedirs(traj_dir, exist_ok=True)
            rel = os.path.join(os.path.basename(traj_dir), f"case{i:0{len(str(spec.n_cases))}d}.h5")
            p["trajectory"] = os.path.join(out_dir, rel)
            p["trajectory_rel"] = rel
        payloads.append(p)
    for i in todo:                       # missing again until they finish
        store.record(i, "", None)
    store.write()
    done, failed, _ = store.counts()
    bar = SweepProgress(spec.n_cases, done + failed, force=progress == "force") if progress else None
    by_index = {p["index"]: p for p in payloads}
    own = backend is None
    if own and payloads:
        backend = backend_for(workers, scheduler)
    store.backend_name = getattr(backend, "name", "") if payloads else "nothing to run"
    t0 = time.monotonic()
    aborted = True
    _STOP.clear()
    previous = _stop_handlers()
    try:
        if payloads:
            units = batch_units(payloads, batch_size, getattr(backend, "workers", None))
            for index, status, values in backend.map(units, spec.timeout):
                rel = by_index[index].get("trajectory_rel") if status == "complete" else None
                store.record(index, status, values, rel)
                store.maybe_write()
                if bar:
                    d, f, _ = store.counts()
                    bar.update(d + f, f)
                if _STOP:
                    break
        if _STOP:
            raise SweepInterrupted(_STOP[0])
        aborted = False
    except KeyboardInterrupt:
        raise SweepInterrupted("interrupted") from None
    finally:
        import signal
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        _STOP.clear()
        store.wall_s = time.monotonic() - t0
        store.write()
        if bar:
            d, f, _ = store.counts()
            bar.update(d + f, f, final=True)
        if own and payloads:
            backend.close(abort=aborted)
    return store
