"""Continue a run stored in a trajectory file (``counterbend run --restart``)."""
from __future__ import annotations

import os
import warnings
from typing import Sequence, Union

import numpy as np

from .h5md import H5MDWriter, TrajectoryWarning, load
from .estimate import simulate
from .observers import Tracker
from .result import SimulationResult
from .xdmf import XDMFWriter

__all__ = ["restart"]


def restart(path: Union[str, os.PathLike[str]], progress: bool = False,
            trackers: Sequence[Tracker] = ()) -> SimulationResult:
    """Continue the run stored in ``path`` to the scene's end time.

    It continues from the last stored frame, or, where the scene's analysis needs the
    dense solution over a final window (the last beat of a driven scene), from the last
    frame before that window, so the scene's results are computed again; frames after
    the restart point are dropped and recomputed.  A file that holds no frame yet (the
    run died before its first) starts again from t = 0.

    Parameters
    ----------
    path : str or os.PathLike
        A trajectory file written by ``simulate(..., output=path)`` or ``counterbend run``
        whose run was interrupted or failed; it is appended to.
    progress : bool, default False
        A progress bar on stderr.
    trackers : sequence of Tracker, optional
        Observers and stop rules of the continuation.

    Returns
    -------
    SimulationResult
        The continuation's result (frames from the restart point on; ``load(path)``
        reads the whole run).

    Raises
    ------
    ValueError
        The run is already complete (or stopped), or its scene cannot be restored.

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters, Relaxation, restart, simulate
    >>> simulate(BundleParameters(mu=100, gamma=0), Relaxation(duration=0.01), N=20,
    ...          output="relax.h5").status
    'complete'
    >>> try:
    ...     restart("relax.h5")
    ... except ValueError as exc:
    ...     print(str(exc).split(":")[0])
    cannot restart relax.h5
    """
    path = os.fspath(path)
    with warnings.catch_warnings():    # a file killed inside an append is repaired below
        warnings.simplefilter("ignore", TrajectoryWarning)
        prev = load(path)
    if prev.scene is None:
        raise ValueError(f"cannot restart {path}: its scene had a Python callable field")
    if prev.status == "complete" or prev.status.startswith("stopped"):
        raise ValueError(f"cannot restart {path}: the run is already {prev.status}")
    info = prev.file_info
    if info is None:
        raise ValueError(f"cannot restart {path}: it holds no run record")
    t0, t1 = prev.scene.t_span
    # the same grid: a stored ratio r is graded:r (files before graded grids: uniform)
    grid = dict(grid="uniform") if info["grading"] == 1.0 else \
        dict(grid="graded", grading=info["grading"])
    kw = dict(N=prev.N, rtol=info["rtol"], atol=info["atol"], method=info["method"], **grid,
              observables=tuple(info["observables"]), restart_of=path, progress=progress,
              error_estimate=info.get("error_estimate", False),
              **info["frame_schedule"])
    j = -1                             # the frame to continue from (-1: start afresh)
    if prev.t.size:
        window = prev.scene.analysis_window
        eps = 1e-12 * max(1.0, abs(t1))
        j = prev.t.size - 1
        if window > 0:
            j = int(np.searchsorted(prev.t, t1 - window + eps, side="right")) - 1
        j = max(0, min(j, int(np.searchsorted(prev.t, t1 - eps, side="left")) - 1))
        if prev.t[j] <= t0:            # nothing past the initial state
            j = -1
    keep = j + 1
    if j >= 0:
        kw.update(initial=prev.scene.state_from_frame(prev, j), t_start=float(prev.t[j]))
    writers = [H5MDWriter(path, append=True, truncate_to=keep),
               XDMFWriter(path, rebuild_frames=keep)]
    return simulate(prev.params, prev.scene, trackers=[*writers, *trackers], **kw)
