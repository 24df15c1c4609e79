"""Lock-step shooting: many periodic-orbit searches, each in its own thread, their
one-beat maps integrated together (:class:`Lockstep`; :func:`.batch.find_periodic_batch`)."""
from __future__ import annotations

import threading

import numpy as np

__all__ = ["Lockstep"]


class Lockstep:
    """Runs one thread per problem, each calling ``beat(i, x)`` for the one-beat map;
    the calling (main) thread waits until every live thread waits for a beat, evaluates
    all of them with ``evaluate({i: x}) -> {i: state or exception}`` in one go, and
    hands the results back. One thread runs at a time (``turn``: no two shootings in
    numpy/LAPACK at once), and only while the main thread waits: each shooting runs
    exactly as it would alone."""

    def __init__(self, evaluate):
        self.evaluate = evaluate
        self.turn = threading.Lock()
        self.cv = threading.Condition()
        self.requests, self.results = {}, {}
        self.live = 0
        self.abort = None

    def beat(self, i, x):
        x = np.array(x, dtype=float)
        self.turn.release()           # the next problem's shooting runs while this one waits
        try:
            with self.cv:
                if self.abort:
                    raise RuntimeError(self.abort)
                self.requests[i] = x
                self.cv.notify_all()
                while i not in self.results:
                    if self.abort:
                        raise RuntimeError(self.abort)
                    self.cv.wait()
                r = self.results.pop(i)
        finally:
            self.turn.acquire()
        if isinstance(r, BaseException):
            raise r
        return r

    def run(self, tasks):
        """tasks: {i: callable(beat)}; returns {i: value or exception}."""
        out = {}

        def work(i, task):
            self.turn.acquire()
            try:
                out[i] = task(lambda x: self.beat(i, x))
            except BaseException as exc:
                out[i] = exc
            finally:
                self.turn.release()
                with self.cv:
                    self.live -= 1
                    self.cv.notify_all()

        threads = [threading.Thread(target=work, args=(i, t), daemon=True,
                                    name=f"counterbend-shoot-{i}") for i, t in tasks.items()]
        self.live = len(threads)
        try:
            for i, th in zip(tasks, threads):
                try:
                    th.start()
                except RuntimeError as exc:        # no more threads: this task fails
                    out[i] = exc
                    with self.cv:
                        self.live -= 1
            while True:
                with self.cv:
                    while self.live > 0 and len(self.requests) < self.live:
                        self.cv.wait()
                    if self.live == 0:
                        break
                    reqs, self.requests = self.requests, {}
                res = self.evaluate(reqs)
                with self.cv:
                    self.results.update(res)
                    self.cv.notify_all()
        except BaseException:
            with self.cv:
                self.abort = "interrupted"
                self.cv.notify_all()
            for th in threads:
                if th.ident is not None:
                    th.join()
            raise
        for th in threads:
            if th.ident is not None:
                th.join()
        return out
