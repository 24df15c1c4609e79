"""Run statuses and the stop rules: trackers that can end a run.

A run ends ``complete`` (the scene's end time reached), ``stopped: <why>`` (a stop
rule's early, successful end, e.g. a static equilibrium) or ``failed: <reason>``;
a trajectory file says ``running`` until then. :class:`RunStatus` names them; files and results store the readable string
``"<status>: <reason>"`` (``"complete"`` alone).

A stop rule is a :class:`~.observers.Tracker` whose ``check(step)`` returns a
:class:`Stop` to end the run after the current step (None: go on). The driver adds
:class:`StaticStop` for scenes with a ``stop_tolerance`` and :class:`MaxSteps`
always; :class:`SignalStop` (SIGTERM -> ``failed: terminated (SIGTERM)``) is added
by the command line, or by a caller that wants it. No module-global state.
"""
from __future__ import annotations

import enum
import signal
import threading
from dataclasses import dataclass
from types import FrameType
from typing import TYPE_CHECKING, Any, Callable, Optional, Union

import numpy as np

from .observers import RunInfo, Tracker

if TYPE_CHECKING:
    from .model import Model
    from .result import SimulationResult

__all__ = ["MaxSteps", "RunStatus", "SignalStop", "StaticStop", "Step", "Stop", "TERMINATED"]

#: reason of a run ended by SIGTERM
TERMINATED = "terminated (SIGTERM)"


class RunStatus(str, enum.Enum):
    """How a run ended; the value is the word stored in files."""

    COMPLETE = "complete"
    STOPPED = "stopped"
    FAILED = "failed"
    #: a file's status while its run goes on (or after the process was killed)
    RUNNING = "running"

    def text(self, reason: str = "") -> str:
        """The readable status string: ``"complete"`` or ``"<status>: <reason>"``."""
        return self.value if not reason else f"{self.value}: {reason}"

    @classmethod
    def of(cls, text: str) -> "RunStatus":
        """The status of a stored string (``"failed: ..."`` -> FAILED)."""
        return cls(str(text).split(":", 1)[0].strip())


@dataclass(frozen=True)
class Stop:
    """A stop rule's verdict: end the run with this status and reason."""

    status: RunStatus
    reason: str

    @property
    def text(self) -> str:
        """The status string this stop gives the run (``"<status>: <reason>"``)."""
        return self.status.text(self.reason)


@dataclass(frozen=True)
class Step:
    """What a stop rule sees after each integrator step."""

    t: float
    y: np.ndarray
    count: int           # integrator steps so far in this run
    running: bool        # the integrator has not reached its end time
    method: str
    model: Model


class StaticStop(Tracker):
    """Stop (successfully) once max |dtheta/dt| < ``tolerance``: a static state.

    The compiled loop (CompiledBDF, ChainBDF; simulate and the batch) checks it itself
    after every step, with the same steps as a check after each one-step call."""

    def __init__(self, tolerance: float):
        self.tolerance = float(tolerance)

    def check(self, step: Step) -> Optional[Stop]:
        if step.running and np.max(np.abs(step.model.rhs(step.t, step.y))) < self.tolerance:
            return self.stop_at(step.t)
        return None

    def stop_at(self, t: float) -> Stop:
        """The verdict of a static state found at time t."""
        return Stop(RunStatus.STOPPED, f"static, max |dtheta/dt| < {self.tolerance:g} "
                                       f"at t = {t:.6g}")


class MaxSteps(Tracker):
    """Fail after ``limit`` integrator steps rather than crawl forever."""

    def __init__(self, limit: int):
        self.limit = int(limit)

    def check(self, step: Step) -> Optional[Stop]:
        if step.count > self.limit and step.running:
            return Stop(RunStatus.FAILED, f"{step.method} took more than {self.limit} steps "
                                          f"(stalled at t = {step.t:.6g}; try "
                                          "method='auto' or a looser rtol)")
        return None


class SignalStop(Tracker):
    """SIGTERM (kill, batch-scheduler time limits) ends the run after its current step
    with ``failed: terminated (SIGTERM)``; every observer is finished first, so the
    trajectory file stays readable. The handler is installed for the run only (and
    only from the main thread)."""

    def __init__(self, signum: int = signal.SIGTERM, reason: str = TERMINATED):
        self.signum, self.reason = signum, reason
        self.requested = False
        self._previous: Union[Callable[[int, Optional[FrameType]], Any], int, None] = None
        self._installed = False
        self._by_start = False

    def _handle(self, signum, frame):
        self.requested = True            # only record: the loop acts after its step

    def install(self) -> None:
        """Catch the signal from now on (e.g. for a whole command, before its run starts;
        a signal that arrives before the run then ends it at its first step)."""
        if not self._installed and threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(self.signum, self._handle)
            self._installed = True

    def uninstall(self) -> None:
        """Restore the previous handler."""
        if self._installed:
            signal.signal(self.signum, self._previous)
            self._installed = False

    def start(self, run: RunInfo) -> None:
        """Install the signal handler for the run (unless installed already)."""
        if not self._installed:
            self.requested = False
            self.install()
            self._by_start = self._installed

    def check(self, step: Step) -> Optional[Stop]:
        return Stop(RunStatus.FAILED, self.reason) if self.requested else None

    def finish(self, status: str, result: Optional[SimulationResult]) -> None:
        """Restore the previous handler, if :meth:`start` installed it."""
        if self._by_start:
            self.uninstall()
            self._by_start = False
