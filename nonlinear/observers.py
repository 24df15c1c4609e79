"""Observers of a run (py-pde's *trackers*): the simulation loop knows nothing of files.

The loop calls, on every tracker,

* ``start(run)`` once, with the :class:`RunInfo` (parameters, scene, solver settings),
* ``progress(t, wall_s)`` after integrator steps (throttled by the tracker itself),
* ``frames(block)`` with a :class:`FrameBlock` of up to ``block_size`` output frames,
* ``check(step)`` after every integrator step: a :class:`~.stops.Stop` ends the run
  (stop rules, :mod:`.stops`), None lets it go on,
* ``finish(status, result)`` once, with ``"complete"``, ``"stopped: <why>"`` or
  ``"failed: <reason>"`` and the :class:`SimulationResult` (``None`` if failed).

Trackers: :class:`FrameRecorder` (keeps frames in memory for the result object),
:class:`ProgressBar`, and ``counterbend.nonlinear.h5md.H5MDWriter`` (trajectory files).
"""
from __future__ import annotations

import datetime
import functools
import math
import os
import shutil
import sys
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import IO, TYPE_CHECKING, Optional

import numpy as np

from .fields import OBSERVABLES, frame_groups
from .parameters import BundleParameters
from .scenes import Scene

if TYPE_CHECKING:                      # the result and the stop rules are built above
    from .result import SimulationResult
    from .stops import Stop, Step

__all__ = ["FRAME_FIELDS", "OBSERVABLES", "FrameBlock", "FrameRecorder", "ProgressBar",
           "RunInfo", "Tracker", "package_version"]


class _FieldNames(Mapping[str, tuple[str, ...]]):
    """{observable: names of its frame fields}, read from the field registry
    (:mod:`.fields`) at each lookup, so fields declared later (a scene's, a term's) are in."""

    def __getitem__(self, name: str) -> tuple[str, ...]:
        return tuple(f.name for f in frame_groups()[name].fields)

    def __iter__(self) -> Iterator[str]:
        return iter(frame_groups())

    def __len__(self) -> int:
        return len(frame_groups())


#: frame datasets belonging to each observable (a view of the field registry)
FRAME_FIELDS: Mapping[str, tuple[str, ...]] = _FieldNames()


class OutputError(OSError):
    """A tracker could not write its output (full disk, lost permission, ...).

    The message names the file and the cause.  The run stops: the frames written before
    the fault stay readable, and ``counterbend run --restart`` continues once the cause
    is gone.
    """


@functools.lru_cache(maxsize=1)
def package_version() -> str:
    # cached: reading the installed metadata costs ~8 ms, every run records it
    """counterbend's installed version ("unknown" when not installed)."""
    try:
        from importlib.metadata import version
        return version("counterbend")
    except Exception:                      # running from a source tree without metadata
        return "unknown"


@dataclass
class RunInfo:
    """What a run is: inputs, settings, schedule; handed to every tracker at start."""

    params: BundleParameters
    scene: Scene
    N: int
    method: str
    rtol: float
    atol: float
    t_span: tuple[float, float]
    frame_times: np.ndarray
    observables: tuple[str, ...]
    t_start: float
    first_frame: int = 0          # index of this run's first frame in the full schedule
    frame_interval: float | None = None
    restart_of: str | None = None
    grid: str = "auto"                    # the segment grid choice and its density ratio
    grading: float = 1.0
    segment_lengths: np.ndarray | None = None     # (N,); None: uniform
    error_estimate: bool = False   # the run's scalar results get error bars (errorbars)
    started: str = field(default_factory=lambda: datetime.datetime.now(datetime.timezone.utc)
                         .isoformat(timespec="seconds"))
    version: str = field(default_factory=package_version)


@dataclass
class FrameBlock:
    """Consecutive output frames: ``t`` (F,) and the requested per-frame arrays."""

    t: np.ndarray
    data: dict[str, np.ndarray]

    def __len__(self) -> int:
        return self.t.size


class Tracker:
    """Base class: every hook is optional."""

    def start(self, run: RunInfo) -> None:
        """Called once before the first step, with what the run is (scene, N, frame times)."""
        pass

    def progress(self, t: float, wall_s: float) -> None:
        """Called now and then during the run: simulated time ``t`` (scene unit) and wall time,
        s."""
        pass

    def frames(self, block: FrameBlock) -> None:
        """Called with each block of recorded frames (times and per-frame fields), in order."""
        pass

    def check(self, step: Step) -> Optional[Stop]:
        """A Stop to end the run after this step, or None (stop rules override it)."""
        return None

    def finish(self, status: str, result: Optional[SimulationResult]) -> None:
        """Called once at the end, also after a failure: the status (``"complete"`` or
        ``"failed: <reason>"``) and the result (None when there is none)."""
        pass


class FrameRecorder(Tracker):
    """Keeps every frame in memory: each block is copied into arrays sized for the run's
    frame schedule (grown when more come, e.g. a stopped run's last frame), so the blocks'
    own arrays are freed as they come and nothing is copied again at the end (at large N
    fresh memory costs its page faults as much as the arithmetic that fills it)."""

    def __init__(self, keep_blocks: bool = False) -> None:
        #: keep a first block that holds the whole run as it is, not copied (only when no
        #: other observer sees the blocks, which could change them after this one)
        self.keep_blocks = keep_blocks
        self.count = 0
        self._capacity = 0
        self._t = np.empty(0)
        self._data: dict[str, np.ndarray] = {}

    def start(self, run: RunInfo) -> None:
        self._capacity = max(1, int(np.size(run.frame_times)))

    def frames(self, block: FrameBlock) -> None:
        m = block.t.size
        if (self.keep_blocks and not self._data and not self.count and m == self._capacity
                and _own(block)):
            self._t, self._data, self.count = block.t, dict(block.data), m   # whole run
            return
        if not self._data and not self.count:
            cap = max(self._capacity, m)
            self._t = np.empty(cap)
            self._data = {k: np.empty((cap,) + v.shape[1:], dtype=v.dtype)
                          for k, v in block.data.items()}
        elif self.count + m > self._t.size:
            cap = max(2 * self._t.size, self.count + m)
            self._t = self._grown(self._t, cap)
            self._data = {k: self._grown(v, cap) for k, v in self._data.items()}
        a, b = self.count, self.count + m
        self._t[a:b] = block.t
        for k, v in block.data.items():
            self._data[k][a:b] = v
        self.count = b

    def _grown(self, a: np.ndarray, cap: int) -> np.ndarray:
        out = np.empty((cap,) + a.shape[1:], dtype=a.dtype)
        out[:self.count] = a[:self.count]
        return out

    def arrays(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(t, {field: array}) of every frame so far (views of the recorder's arrays, or
        copies when the run recorded under half of them)."""
        n = self.count
        if n == 0:
            return np.empty(0), {}
        keep = (lambda a: a[:n]) if 2 * n >= self._t.size else (lambda a: a[:n].copy())
        return keep(self._t), {k: keep(v) for k, v in self._data.items()}


def _own(block: FrameBlock) -> bool:
    """Whether the block's arrays can be kept as they are: each its own memory (not a
    view of another array, none overlapping another), as the fields' block forms make
    them (numba's arrays have their allocation, not an array, as base)."""
    owners = set()
    for a in (block.t, *block.data.values()):
        if (type(a) is not np.ndarray or isinstance(a.base, np.ndarray)
                or not (a.flags.c_contiguous and a.flags.writeable)):
            return False
        owner = id(a) if a.base is None else id(a.base)     # one allocation, one array
        if owner in owners:
            return False
        owners.add(owner)
    return True


class ProgressBar(Tracker):
    """One status line redrawn in place: a bar, simulated time, wall time, estimated
    remaining.

    Quiet unless ``stream`` is a terminal (or ``force=True``), so logs and pipes stay clean.
    Each redraw is ``\r`` + the line + clear-to-end-of-line (no stale characters).  The
    line never reaches the terminal's width, which is asked for at every redraw (a resized
    window is followed; ``columns`` fixes it): a line that wrapped would make the next
    ``\r`` redraw on a new line.  As the width shrinks the fields shorten, least useful
    first (the label of the remaining time, then the end time, then the wall time and
    simulated time), and the bar keeps at least :attr:`MIN_BAR` cells (60 columns hold
    every field but the remaining time's label); below that the bar goes, then the fields.
    """

    #: clear from the cursor to the end of the line (ANSI / VT100 "EL")
    CLEAR_EOL = "\x1b[K"
    #: narrowest bar worth drawing
    MIN_BAR = 5

    def __init__(self, stream: Optional[IO[str]] = None, interval: float = 0.25,
                 force: bool = False, width: int = 28, columns: Optional[int] = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = force or (hasattr(self.stream, "isatty") and self.stream.isatty())
        self.interval = interval
        self.width = width
        self.columns = columns
        self._last = -math.inf

    def start(self, run: RunInfo) -> None:
        self.t0, self.t1 = float(run.t_start), float(run.t_span[1])
        self._t = self.t0
        self.wall0 = time.perf_counter()

    def _columns(self) -> int:
        """The terminal's width now: ``COLUMNS`` or the terminal of stdout
        (shutil.get_terminal_size), else the terminal of our stream (stdout redirected
        to a file while stderr shows the bar), else 80."""
        if self.columns is not None:
            return int(self.columns)
        cols = shutil.get_terminal_size((0, 0)).columns
        if cols <= 0:
            try:
                cols = os.get_terminal_size(self.stream.fileno()).columns
            except (AttributeError, OSError, ValueError):
                cols = 0
        return cols if cols > 0 else 80

    def _layouts(self, t, wall, frac):
        """Field lists, richest first."""
        eta = wall * (1 - frac) / frac if frac > 0 else math.nan
        pct = f"{100 * frac:5.1f} %"
        left = f"{eta:.1f} s" if math.isfinite(eta) else "?"
        tt, t_now = f"t = {t:.4g} / {self.t1:.4g}", f"t = {t:.4g}"
        wl = f"wall {wall:.1f} s"
        return [[pct, tt, wl, f"remaining {left}"], [pct, tt, wl, f"{left} left"],
                [pct, t_now, wl, f"{left} left"], [pct, t_now, f"{left} left"],
                [pct, f"{left} left"], [pct]]

    def render(self, t: float, wall: float, status: Optional[str] = None,
               columns: Optional[int] = None) -> str:
        """The line (without ``\r`` and clear-to-EOL), at most ``columns - 1`` characters."""
        cols = int(columns) if columns is not None else self._columns()
        avail = max(cols - 1, 1)                     # the last column would wrap on some terminals
        frac = 0.0 if self.t1 <= self.t0 else min(max((t - self.t0) / (self.t1 - self.t0), 0.0), 1.0)
        tail = [status] if status else []
        texts = ["  ".join(fields + tail) for fields in self._layouts(t, wall, frac)]
        for text in texts:                           # with a bar: "[" + bar + "] " + text
            room = avail - len(text) - 3
            if room >= self.MIN_BAR:
                w = min(self.width, room)
                return f"[{'#' * int(round(frac * w)):<{w}}] " + text
        for text in texts:                           # too narrow for a bar
            if len(text) <= avail:
                return text
        return (status or texts[-1].strip())[:avail]     # too narrow for both: the status wins

    def _draw(self, line: str, end: str = "") -> None:
        self.stream.write("\r" + line + self.CLEAR_EOL + end)
        self.stream.flush()

    def progress(self, t: float, wall_s: float) -> None:
        self._t = t
        if not self.enabled or wall_s - self._last < self.interval:
            return
        self._last = wall_s
        self._draw(self.render(t, wall_s))

    def finish(self, status: str, result: Optional[SimulationResult]) -> None:
        if self.enabled:
            wall = time.perf_counter() - self.wall0
            self._draw(self.render(self._t, wall, status=status), end="\n")
