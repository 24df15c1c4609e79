"""Stop requests of a running sweep: Ctrl-C and SIGTERM only record a request, which the
driver acts on between results (an exception raised by a signal inside the HDF5 writer
could leave a half-written temporary file and a confused library).  A module of its own,
importing nothing heavy, so the command line can catch signals before its imports.
"""
from __future__ import annotations

import contextlib
from typing import Iterator, Optional

__all__ = ["POLL", "request_stop", "stop_on_signals", "stop_requested"]

#: stop requests (reasons) from signal handlers; the driver checks between results
_STOP: list[str] = []
#: how often a waiting driver looks at _STOP, s
POLL = 0.2


def request_stop(reason: str) -> None:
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


_DEPTH: list[object] = []                            # open stop_on_signals blocks


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Ctrl-C and SIGTERM only request a stop (:func:`request_stop`) inside this block; the
    outermost block starts with no request and restores the handlers it found.  The
    command line opens it before its imports, so a signal at any moment of the start-up
    (imports, the sweep file, the first write, workers starting) ends the sweep like any
    other interrupt; :func:`run_sweep` opens it too (nested: the same requests)."""
    import signal
    outer = not _DEPTH
    if outer:
        _STOP.clear()
    previous = _stop_handlers() if outer else {}
    _DEPTH.append(1)
    try:
        yield
    finally:
        _DEPTH.pop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if outer:
            _STOP.clear()


def stop_requested() -> Optional[str]:
    """The reason of the first stop request since the outermost :func:`stop_on_signals`."""
    return _STOP[0] if _STOP else None
