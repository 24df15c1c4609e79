"""Trajectory files: H5MD layout, streamed in blocks, readable while running and after a kill.

Layout (H5MD 1.1, https://www.nongnu.org/h5md/)::

    /h5md                         version = [1, 1]; author/, creator/ (counterbend, version)
    /particles/bundle/box         dimension = 2, boundary = [none, none]
    /particles/bundle/position/   step (F,), time (F,), value (F, N+1, 2)   joints r_0..r_N
    /observables/<name>/          step, time (hard links to the above), value (F, ...)
        theta (F, N) rad           segment angles at the segment midpoints (uniform: (i - 1/2)/N)
        sliding (F, N), basal_sliding (F,)          Delta/a, Delta0/a
        energy_bending, energy_sliding, energy_basal (F,)   units E/L
        energy_load (F,)                 potential of an external load, -F.r_p (0 if none)
        fluid_force (F, 2) E/L^2, fluid_torque (F,) E/L    fluid on bundle, about the base
        net_force (F, 2), net_torque (F,)  swimmer: fluid on bundle + head (zero: round-off)
    /particles/head/position/     swimmer: value (F, 1, 2) head centre; orientation/ value
                                  (F, 1) head angle phi = theta(0), rad; box as the bundle's
    /parameters/                  attributes: mu, gamma, Sp, drag_ratio, N, method, rtol, atol,
                                  grid ("auto", "uniform", "graded"), grading (density ratio,
                                  1 = uniform); scene (JSON), dimensional (JSON), scene_file
                                  (TOML text); dataset segment_lengths (N,) when not uniform
                                  (theta lives at the segment midpoints, joints s_j = sum h)
    /counterbend/                 attributes: status ("running", "complete", "stopped: ...",
                                  "failed: <reason>"), started, ended, version, time_unit,
                                  restarts; solver/ (statistics); results/ (scene output:
                                  upsilon_x, harmonic_amplitude, ..., probe equilibrium)

The per-frame datasets (their paths, shapes and ``unit`` attributes) are the field
registry's (:mod:`.fields`): a field declared there is written, read and restarted here
without a line of this module changing.

Files are written in the HDF5 1.10 format (:data:`._hdf5.LIBVER`), which every HDF5
>= 1.10 reads.  Every value dataset is chunked (one block of frames per chunk) and
gzip-compressed.  The writer opens the file only to append (in SWMR mode, whose ordered
metadata writes keep the file consistent if the process dies mid-append), at most once a
second (:data:`APPEND_INTERVAL`; blocks arriving sooner wait in memory), with its chunks
compressed before the file is opened (:func:`._hdf5.compress_chunk`, written with
``write_direct_chunk``), and closes it again: the file is marked open in its superblock
for a few milliseconds a second, so between appends (about 99 % of the time: a SIGKILL
then leaves a file every HDF5 reader opens, ``validation/kill_stress.py``) any reader
opens it; a run killed at any moment leaves every appended frame.  A file whose writer was killed inside an append is
still read by :func:`load` (SWMR read); :func:`repair` makes it a plain file again.
One process writes a file at a time (:class:`._hdf5.WriterLock`); disk space for every
write is claimed before HDF5 writes (:func:`._hdf5.reserve_space`), so a full disk
stops the run cleanly with every earlier frame intact.
"""
from __future__ import annotations

import contextlib
import dataclasses
import datetime
import json
import math
import os
import time
from typing import Any, Optional, Union

import numpy as np

from ._hdf5 import (KILLED_WRITER_HINT, LIBVER, HDF5FileError, WriterLock, check_free_space,
                    clear_status_flags, compress_chunk, deferred_interrupt, direct_chunk_layout,
                    live_writer_phrase, open_for_reading, open_swmr_writer, reserve_space,
                    writer_alive, writer_pid)
from .errorbars import ErrorEstimate
from .fields import frame_field, frame_fields, recorded_fields
from .observers import FrameBlock, OutputError, RunInfo, Tracker
from .parameters import BundleParameters
from .result import SimulationResult
from .scenes import Scene, scene_class
from .solvers import SolverStats
from .units import driven, write_unit_attributes

__all__ = ["DEAD_WRITER_STATUS", "H5MDWriter", "abandon_files", "NotATrajectory", "TrajectoryWarning",
           "killed_writer", "load", "repair", "scene_from_json", "scene_to_json", "time_unit"]


def _path(name):
    """H5MD group of the frame field ``name`` (the field registry's, :mod:`.fields`)."""
    return frame_field(name).h5md_path


#: scalar results also written as attributes of /counterbend/results (besides the dataset)
ATTRIBUTE_RESULTS = ("swimming_speed", "rotation_rate", "efficiency", "lateral_speed", "power")

#: seconds the writer waits for a reader to release the file before giving up at finish
LOCK_WAIT = 60.0
#: bytes claimed on the disk before creating a file, and for its final attributes
HEADER_RESERVE = 1 << 18
#: frames per chunk of every per-frame dataset
CHUNK_FRAMES = 64
#: seconds between appends at least (blocks arriving sooner wait in memory): the file is
#: marked open in its superblock only while an append is in flight, a few ms, so a kill
#: lands inside one (and leaves a file plain HDF5 readers refuse until `repair`) in about
#: 1 % of kills however fast the frames come
APPEND_INTERVAL = 1.0


def _particle_groups(fields):
    """The particles groups of ``fields`` besides the bundle's (each gets its H5MD box)."""
    groups = [_path(k).rsplit("/", 1)[0] for k in fields if _path(k).startswith("particles/")]
    return [g for g in dict.fromkeys(groups) if g != "particles/bundle"]


def _time_axis(has_positions):
    """Group holding the shared step/time datasets (the positions', else theta's)."""
    return _path("positions") if has_positions else _path("theta")


class NotATrajectory(HDF5FileError):
    """The file is not a counterbend trajectory (or is unreadable); the message names it."""


def _now():
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if dataclasses.is_dataclass(x) and not isinstance(x, type):    # e.g. MotorParameters
        return {f.name: _jsonable(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if callable(x):
        return {"callable": repr(x)}
    if isinstance(x, float) and not math.isfinite(x):
        return repr(x)
    return x


def scene_to_json(scene: Scene) -> str:
    """The scene as JSON (kind and fields), as a trajectory file stores it."""
    d = {f.name: _jsonable(getattr(scene, f.name)) for f in dataclasses.fields(scene)}
    return json.dumps({"kind": scene.kind, "fields": d})


def scene_from_json(text: str) -> Scene:
    """The scene a trajectory file stored (:func:`scene_to_json`)."""
    data = json.loads(text)
    cls = scene_class(data["kind"])
    fields = dict(data["fields"])
    for k, v in fields.items():
        if isinstance(v, list):
            fields[k] = tuple(v) if v and isinstance(v[0], str) else np.asarray(v, float)
        if isinstance(v, dict) and "callable" in v:
            raise NotATrajectory(f"scene field {k!r} was a Python callable ({v['callable']}); "
                                 "it cannot be restored from the file")
    return cls(**fields)


def time_unit(scene: Scene) -> str:
    """The name of the scene's time unit: "1/omega" (driven) or "zeta_perp L^4/E"."""
    return "1/omega" if "Sp" in scene.needs else "zeta_perp L^4/E"


class H5MDWriter(Tracker):
    """Streams a run into an H5MD file (see the module docstring for the layout).

    ``append=True`` continues an existing file (restart): its frames are kept, up to
    ``truncate_to``, and new frames appended after them.  ``scene_file``: the text of the
    scene file, stored.  ``overwrite``: replace an existing file (never one that a live
    run is writing).  Write failures raise :class:`.observers.OutputError` naming the file.
    """

    def __init__(self, path: Union[str, os.PathLike[str]], append: bool = False,
                 scene_file: Optional[str] = None, compression: Optional[int] = 4,
                 overwrite: bool = False, truncate_to: Optional[int] = None):
        self.path = os.fspath(path)
        if not self.path:
            raise ValueError("output file: the name is empty")
        if self.path.endswith(".xdmf") or self.path.endswith(".lock"):
            raise ValueError(f"output file {self.path}: the trajectory must not end in .xdmf "
                             "or .lock (names of the files written beside it)")
        if os.path.isdir(self.path):
            raise ValueError(f"output file {self.path}: is a directory")
        folder = os.path.dirname(os.path.abspath(self.path))
        if not os.path.isdir(folder):
            raise ValueError(f"output file {self.path}: directory {folder} does not exist")
        if not append and not overwrite and os.path.exists(self.path):
            raise ValueError(f"output file {self.path} exists; choose another name, allow "
                             "overwriting, or restart it")
        self.append = append
        self.truncate_to = truncate_to
        self.scene_file = scene_file
        self.compression = compression
        self.overwrite = overwrite
        self.pending: list[FrameBlock] = []   # blocks not yet written (file locked by a reader)
        self.lock = WriterLock(self.path)
        self.n = 0
        # per value dataset: (frames per chunk, deflate level) when its chunks are built
        # before the file is opened (None: written through HDF5's filters), and the frames
        # already in its last, partial chunk (rewritten whole by the next append)
        self.direct: dict[str, Optional[tuple[int, int]]] = {}
        self.tail: dict[str, Any] = {}
        self.appended = -math.inf      # time.monotonic() of the last append
        self.busy = False              # inside a write (abandon_files leaves the file alone)

    # -- helpers ---------------------------------------------------------------
    def _open(self, swmr=False, wait=0.0):
        """Open for writing (directly in SWMR mode for appends); a reader holding the file
        (HDF5 file lock) is waited for up to ``wait`` seconds, then BlockingIOError
        propagates."""
        import h5py
        deadline = time.monotonic() + wait
        delay = 0.01
        while True:
            try:
                if swmr:
                    return open_swmr_writer(self.path)
                return h5py.File(self.path, "r+", libver=LIBVER)
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    raise
                time.sleep(delay)
                delay = min(2 * delay, 0.5)

    def _failed(self, exc, doing):
        cause = getattr(exc, "strerror", None) or str(exc)
        return OutputError(f"cannot write {self.path} ({doing}): {cause}")

    def _time_group(self, f):
        return f[_time_axis("positions" in self.fields)]

    def start(self, run: RunInfo) -> None:
        """Create (or reopen, to append) the file and write what the run is."""
        self.fields = list(recorded_fields(run.observables))
        self.lock.acquire()            # WriterBusy (a ValueError) if a live run has it
        made = False
        try:
            # Ctrl-C waits until the file is made (or reopened) and known to abandon_files:
            # a second press then marks it instead of leaving it `running`, open for writing
            with deferred_interrupt():
                with self._writing():
                    if self.append:
                        self._start_append()
                    else:
                        if not self.overwrite and os.path.exists(self.path):
                            raise ValueError(f"output file {self.path} exists; choose another "
                                             "name, allow overwriting, or restart it")
                        self._start_new(run)
                made = True
                _LIVE.add(self)
        except BaseException:
            if made:                   # the Ctrl-C held back while the file was made
                self.abandon("failed: interrupted")
            _LIVE.discard(self)
            self.lock.release()
            raise

    @contextlib.contextmanager
    def _writing(self):
        self.busy = True
        try:
            yield
        finally:
            self.busy = False

    def abandon(self, status: str) -> None:
        """Mark the file with ``status`` at once, without its pending frames, and release
        the lock (a process that must end now: see :func:`abandon_files`); nothing is done
        while a write is in flight (``busy``): the file is then left as it is."""
        if self.busy or self.lock.fd is None:
            return
        try:
            self._write_status(status, None, wait=0.0)
        except (OutputError, OSError):
            pass
        finally:
            _LIVE.discard(self)
            self.lock.release()

    def _start_append(self):
        if not os.path.exists(self.path):
            raise ValueError(f"cannot restart: {self.path} does not exist")
        if killed_writer(self.path):
            repair(self.path, locked=True)   # killed inside an append: rewrite it clean
        try:
            reserve_space(self.path, HEADER_RESERVE)
            f = self._open(wait=2.0)
        except BlockingIOError:
            raise ValueError(f"cannot restart {self.path}: another process has it open") from None
        except OSError as exc:
            raise self._failed(exc, "restart") from None
        with f:
            have = [g.name for g in frame_fields() if g.h5md_path + "/value" in f]
            if sorted(have) != sorted(self.fields):
                raise ValueError(f"cannot restart {self.path}: it holds {sorted(have)}, "
                                 f"this run writes {sorted(self.fields)}")
            cb = f["counterbend"]
            cb.attrs["status"] = "running"
            cb.attrs["restarts"] = int(cb.attrs.get("restarts", 0)) + 1
            cb.attrs["restarted"] = _now()
            g = self._time_group(f)
            self.n = min([g["time"].shape[0]] + [f[_path(k) + "/value"].shape[0] for k in self.fields])
            if self.truncate_to is not None:
                self.n = min(self.n, int(self.truncate_to))
            for ds in [g["time"], g["step"]] + [f[_path(k) + "/value"] for k in self.fields]:
                ds.resize((self.n,) + ds.shape[1:])   # drop frames to be recomputed
            self._layout(f)
            if "solver" in cb:
                cb.move("solver", f"solver_before_restart_{int(cb.attrs['restarts'])}")

    def _start_new(self, run):
        N = run.N
        shapes = {k: frame_field(k).shape(N) for k in self.fields}
        # one frame's bytes, uncompressed: the disk claimed per append is twice a block's
        self.frame_bytes = 8 * sum(int(np.prod(shapes[k])) for k in self.fields) + 16
        tmp = self.path + ".part"
        try:
            check_free_space(self.path, HEADER_RESERVE)
            self._create(tmp, run, shapes)
            os.replace(tmp, self.path)     # never leave a half-initialised file under the name
        except OSError as exc:
            raise self._failed(exc, "creating it") from None
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        self.n = 0

    def _create(self, tmp, run, shapes):
        import h5py
        N = run.N
        with h5py.File(tmp, "w", libver=LIBVER) as f:
            h5 = f.create_group("h5md")
            h5.attrs["version"] = np.array([1, 1], dtype=np.int32)
            h5.create_group("author").attrs["name"] = os.environ.get("USER", "counterbend user")
            cr = h5.create_group("creator")
            cr.attrs["name"] = "counterbend"
            cr.attrs["version"] = run.version
            bundle = f.create_group("particles/bundle")
            box = bundle.create_group("box")
            box.attrs["dimension"] = np.int32(2)
            box.attrs["boundary"] = np.array([b"none", b"none"])
            for group in _particle_groups(self.fields):      # e.g. the swimmer's head
                hbox = f.create_group(group + "/box")
                hbox.attrs["dimension"] = np.int32(2)
                hbox.attrs["boundary"] = np.array([b"none", b"none"])
            g = f.create_group(_time_axis("positions" in self.fields))
            chunk = CHUNK_FRAMES
            step = g.create_dataset("step", shape=(0,), maxshape=(None,), dtype="i8", chunks=(chunk,))
            tds = g.create_dataset("time", shape=(0,), maxshape=(None,), dtype="f8", chunks=(chunk,))
            tds.attrs["unit"] = time_unit(run.scene)
            for name in self.fields:
                grp = f.require_group(_path(name))
                if "step" not in grp:
                    grp["step"] = step          # hard links: one time axis for all
                    grp["time"] = tds
                shp = shapes[name]
                v = grp.create_dataset("value", shape=(0,) + shp, maxshape=(None,) + shp,
                                       dtype="f8", chunks=(chunk,) + shp, shuffle=True,
                                       compression="gzip", compression_opts=self.compression)
                v.attrs["unit"] = frame_field(name).unit(driven(run.scene))
            par = f.create_group("parameters")
            p = run.params
            for k in ("mu", "gamma", "Sp", "drag_ratio"):     # Sp NaN: not given
                par.attrs[k] = float(getattr(p, k))
            if p.sliding_friction:        # (elastic runs: the files as before)
                par.attrs["sliding_friction"] = float(p.sliding_friction)
            par.attrs["needs"] = json.dumps(list(run.scene.needs))
            par.attrs["dimensional"] = json.dumps(_jsonable(p.dimensional) if p.dimensional else None)
            par.attrs["scene"] = scene_to_json(run.scene)
            par.attrs["scene_kind"] = run.scene.kind
            par.attrs["N"] = np.int64(N)
            par.attrs["grid"] = run.grid
            par.attrs["grading"] = float(run.grading)
            if run.segment_lengths is not None:
                par.create_dataset("segment_lengths", data=np.asarray(run.segment_lengths, float))
            par.attrs["method"] = run.method
            par.attrs["rtol"] = run.rtol
            par.attrs["atol"] = run.atol
            par.attrs["observables"] = json.dumps(list(run.observables))
            par.attrs["frame_times_planned"] = int(run.frame_times.size)
            if run.frame_interval is not None:
                par.attrs["frame_interval"] = float(run.frame_interval)
            if run.error_estimate:
                par.attrs["error_estimate"] = True
            par.attrs["t_span"] = np.array(run.t_span, float)
            if self.scene_file is not None:
                par.attrs["scene_file"] = self.scene_file
            write_unit_attributes(par, p, run.scene)
            cb = f.create_group("counterbend")
            cb.attrs["status"] = "running"
            cb.attrs["started"] = run.started
            cb.attrs["version"] = run.version
            cb.attrs["time_unit"] = time_unit(run.scene)
            cb.attrs["restarts"] = 0
            self._layout(f)

    def _layout(self, f):
        """The direct-chunk layout of each value dataset and the frames of its last
        partial chunk (see __init__)."""
        for name in self.fields:
            ds = f[_path(name) + "/value"]
            self.direct[name] = direct_chunk_layout(ds)
            if self.direct[name] is not None:
                first = self.n - self.n % self.direct[name][0]
                self.tail[name] = ds[first:self.n]

    def frames(self, block: FrameBlock) -> None:
        """Append a block of frames (kept pending while a reader holds the file)."""
        self.pending.append(block)
        if time.monotonic() - self.appended < APPEND_INTERVAL:
            return                     # kept for the next append (or finish)
        try:
            self._write_pending(wait=0.0)
        except BlockingIOError:        # a reader holds the file: keep the frames, try later
            return

    def _write_pending(self, wait):
        if not self.pending:
            return
        t = np.concatenate([b.t for b in self.pending])
        data = {k: np.concatenate([b.data[k] for b in self.pending]) for k in self.fields}
        F = t.size
        frame_bytes = getattr(self, "frame_bytes", None) or (
            8 * sum(int(np.prod(data[k].shape[1:])) for k in self.fields) + 16)
        # Ctrl-C waits for the append to complete (and then finds the writer idle)
        with deferred_interrupt(), self._writing():
            self._append(t, data, F, frame_bytes, wait)

    def _chunks(self, data):
        """{name: [(chunk offset, bytes), ...]}: the compressed chunks that receive the
        frames of ``data`` after the first ``self.n`` (a partial last chunk is rebuilt with
        the frames it already holds); None for a dataset written through HDF5's filters."""
        out = {}
        for name in self.fields:
            if self.direct.get(name) is None:
                out[name] = None
                continue
            per, level = self.direct[name]
            frames = np.concatenate([self.tail[name], data[name]])
            first = self.n - self.tail[name].shape[0]
            zeros = (0,) * (frames.ndim - 1)
            out[name] = [((first + k,) + zeros, compress_chunk(frames[k:k + per], per, level))
                         for k in range(0, frames.shape[0], per)]
        return out

    def _append(self, t, data, F, frame_bytes, wait):
        # compressed now, while the file is closed: it is then open (and marked open in its
        # superblock, which plain HDF5 readers refuse after a kill) only to store the bytes
        chunks = self._chunks(data)
        try:
            reserve_space(self.path, 2 * F * frame_bytes + HEADER_RESERVE // 4)
            f = self._open(swmr=True, wait=wait)
        except BlockingIOError:
            raise
        except OSError as exc:
            raise self._failed(exc, f"appending frames {self.n}-{self.n + F - 1}") from None
        try:
            with f:
                # values first, the time axis last: its length is the number of complete frames
                for name in self.fields:
                    ds = f[_path(name) + "/value"]
                    ds.resize((self.n + F,) + ds.shape[1:])
                    if chunks[name] is None:
                        ds[self.n:self.n + F] = data[name]
                    else:
                        for offset, raw in chunks[name]:
                            ds.id.write_direct_chunk(offset, raw)
                f.flush()
                g = self._time_group(f)
                for name, values in (("step", np.arange(self.n, self.n + F)), ("time", t)):
                    ds = g[name]
                    ds.resize((self.n + F,))
                    ds[self.n:self.n + F] = values
                f.flush()
        except (OSError, RuntimeError) as exc:
            raise self._failed(exc, f"appending frames {self.n}-{self.n + F - 1}") from None
        self.n += F
        self.pending = []
        self.appended = time.monotonic()
        for name in self.fields:
            if self.direct.get(name) is not None:
                frames = np.concatenate([self.tail[name], data[name]])
                self.tail[name] = frames[frames.shape[0] - self.n % self.direct[name][0]:]

    def finish(self, status: str, result: Optional[SimulationResult]) -> None:
        """Write the frames still pending, the status and the scene's results; the writer
        lock is released whatever happens."""
        try:
            self._finish(status, result)
        finally:
            _LIVE.discard(self)
            self.lock.release()

    def _finish(self, status, result):
        try:
            self._write_pending(wait=LOCK_WAIT)
        except BlockingIOError:
            raise OutputError(f"could not finish {self.path}: another process kept it open "
                              f"for {LOCK_WAIT:g} s ({len(self.pending)} blocks of frames "
                              "not written)") from None
        except OutputError as exc:     # still try to mark the status of what is there
            self.pending = []
            try:
                self._write_status(f"failed: {exc}", None)
            except OutputError:
                pass
            raise
        self._write_status(status, result)

    def _write_status(self, status, result, wait=LOCK_WAIT):
        with deferred_interrupt(), self._writing():     # never torn by Ctrl-C
            self._write_status_now(status, result, wait)

    def _write_status_now(self, status, result, wait):
        try:
            reserve_space(self.path, HEADER_RESERVE // 4)
            f = self._open(wait=wait)
        except BlockingIOError:
            raise OutputError(f"could not finish {self.path}: another process kept it open "
                              f"for {LOCK_WAIT:g} s") from None
        except OSError as exc:
            raise self._failed(exc, "writing its status") from None
        try:
            with f:
                cb = f["counterbend"]
                cb.attrs["status"] = status
                cb.attrs["ended"] = _now()
                if result is not None:
                    st = cb.require_group("solver")
                    for k, v in dataclasses.asdict(result.stats).items():
                        st.attrs[k] = v
                    res = cb.require_group("results")
                    undefined = getattr(result.scene, "undefined_results", lambda out: {})(
                        result.scene_output)
                    for k, v in result.scene_output.items():
                        if k in res:
                            del res[k]
                        if isinstance(v, (bool, np.bool_)):
                            res.attrs[k] = bool(v)
                        else:
                            res.create_dataset(k, data=np.asarray(v, dtype=float))
                            if k in ATTRIBUTE_RESULTS:
                                res.attrs[k] = float(v)
                            if k in undefined:          # NaN on purpose: say why
                                res[k].attrs["undefined"] = undefined[k]
                    _write_error_estimate(cb, res, result)
        except (OSError, RuntimeError) as exc:
            raise self._failed(exc, "writing its status") from None


#: the writers of this process between their start and finish
_LIVE: set = set()


def abandon_files(status: str) -> None:
    """Mark every trajectory this process is writing with ``status`` and release its lock,
    unless a write to it is in flight: the last act of a process that must end at once (a
    second Ctrl-C), so the file's status attribute does not go on saying ``running``."""
    for writer in list(_LIVE):
        writer.abandon(status)


def _write_error_estimate(cb, res, result):
    """Error bars of ``error_estimate=True``: each extrapolated result's dataset carries
    an ``estimated_error`` attribute; ``/counterbend/error_estimate`` holds the levels,
    the status and the whole estimate as JSON."""
    if "error_estimate" in cb:
        del cb["error_estimate"]
    est = getattr(result, "error_estimate", None)
    if est is None:
        return
    for k, e in est.estimated_error.items():
        if k in res:
            res[k].attrs["estimated_error"] = float(e)
    g = cb.create_group("error_estimate")
    g.attrs["status"] = est.status
    g.attrs["levels"] = np.array(est.levels, dtype=np.int64)
    g.attrs["json"] = json.dumps(est.as_dict())


# ---------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------
class TrajectoryWarning(UserWarning):
    """A trajectory file is readable but needs attention (e.g. ``counterbend repair``)."""


def _open_read(path):
    """(h5py.File, killed_writer); every failure is a NotATrajectory naming the file."""
    try:
        return open_for_reading(path)
    except HDF5FileError as exc:
        raise NotATrajectory(str(exc)) from None


def killed_writer(path: Union[str, os.PathLike[str]]) -> bool:
    """True if ``path`` was left marked open by a writer killed inside an append."""
    f, killed = _open_read(path)
    f.close()
    return killed


def repair(path: Union[str, os.PathLike[str]], locked: bool = False) -> bool:
    """Make a file whose writer was killed while writing it readable by every HDF5 tool.

    HDF5 marks a file open for writing in its superblock; after a kill only counterbend's
    readers (:func:`load`) open it.  Like ``h5clear -s --increment``, this clears the mark
    and raises the recorded end of file to the file's size, in one write of the
    superblock; no frame is touched.  Returns False (and changes nothing) if the file did
    not need it.  ``locked``: the caller already holds the file's writer lock.
    """
    import h5py
    path = os.fspath(path)
    lock = None if locked else WriterLock(path).acquire()
    try:
        f, killed = _open_read(path)
        f.close()
        if not killed:
            return False
        try:
            clear_status_flags(path)
            with h5py.File(path, "r"):
                pass
        except OSError as exc:
            raise OutputError(f"cannot repair {path}: {getattr(exc, 'strerror', None) or exc}") from None
        return True
    finally:
        if lock is not None:
            lock.release()


#: status reported for a file marked running whose writer is gone
DEAD_WRITER_STATUS = "failed: interrupted (the writing process ended without finishing the file)"


def load(path: Union[str, os.PathLike[str]]) -> SimulationResult:
    """Read a trajectory file back into the SimulationResult its run returned.

    Parameters
    ----------
    path : str or os.PathLike
        An ``.h5`` file written by ``counterbend run`` or ``simulate(..., output=path)``.

    Returns
    -------
    SimulationResult
        The frames, the parameters, the scene, the solver statistics and the scene's
        results (with their error estimates, if the run made them). Complete, failed,
        killed and still-running files all read; ``result.status`` says which
        (``running: being written by process N`` while its writer holds the file's lock;
        a file still marked ``running`` whose writer is gone reads as failed).

    Raises
    ------
    NotATrajectory
        Naming the file, for anything else: missing, a directory, not HDF5, truncated,
        another program's HDF5 file, damaged.

    Examples
    --------
    >>> import os, tempfile
    >>> from counterbend.nonlinear import Actuation, BundleParameters, load, simulate
    >>> path = os.path.join(tempfile.mkdtemp(), "run.h5")
    >>> _ = simulate(BundleParameters(mu=100, gamma=0, Sp=4), Actuation(periods=1), N=20,
    ...              output=path)
    >>> res = load(path)
    >>> res.status, res.theta.shape
    ('complete', (101, 20))
    """
    path = os.fspath(path)
    f, killed = _open_read(path)
    try:
        with f:
            if "h5md" not in f or "counterbend" not in f or "parameters" not in f:
                raise NotATrajectory(f"{path}: not a counterbend trajectory "
                                     "(no h5md/, parameters/ and counterbend/ groups)")
            res = _read(f, path, BundleParameters, SimulationResult, SolverStats)
    except NotATrajectory:
        raise
    except (KeyError, ValueError, TypeError, OSError, RuntimeError, IndexError) as exc:
        raise NotATrajectory(f"{path}: damaged or incomplete counterbend trajectory "
                             f"({type(exc).__name__}: {exc})") from None
    _true_state(res, path, killed)
    return res


def _true_state(res, path, marked_open):
    """What the file's state really is, whatever its status attribute says: a file whose
    writer holds its lock is being written (``running: being written by process N``); one
    marked running (or left marked open in its superblock) whose writer is gone was
    interrupted, killed or crashed.  Warns (TrajectoryWarning) about a file read while
    another process writes it, and about one left marked open by a killed writer."""
    import warnings

    pid = writer_pid(path)
    alive = writer_alive(path) is True
    res.file_info["killed_writer"] = marked_open and not alive
    res.file_info["writer_pid"] = pid if alive else None
    if alive:
        if res.status == "running":
            res.status = f"running: {live_writer_phrase(path)}"
        if pid != os.getpid():                 # not our own run reading its file back
            warnings.warn(f"{path}: {live_writer_phrase(path)}; read as far as its last "
                          f"complete append ({res.t.size} frames)", TrajectoryWarning,
                          stacklevel=3)
        return
    if marked_open:
        warnings.warn(f"{path}: {KILLED_WRITER_HINT.format(path=path)}", TrajectoryWarning,
                      stacklevel=3)
    if res.status == "running":
        res.status = DEAD_WRITER_STATUS


def _read(f, path, BundleParameters, SimulationResult, SolverStats):
    par = f["parameters"].attrs
    dim = json.loads(par["dimensional"])
    params = BundleParameters(mu=par["mu"], gamma=par["gamma"], Sp=float(par["Sp"]),
                              drag_ratio=par["drag_ratio"], dimensional=dim,
                              sliding_friction=float(par.get("sliding_friction", 0.0)))
    try:
        scene = scene_from_json(par["scene"])
    except NotATrajectory:
        scene = None
    N = int(par["N"])
    first = _time_axis(_path("positions") + "/value" in f)
    present = [g.h5md_path for g in frame_fields() if g.h5md_path + "/value" in f]
    # an append torn by a kill may leave values longer than the time axis (or, in
    # files of older writers, shorter): only frames complete in every dataset count
    n = min([f[first + "/time"].shape[0]] + [f[p + "/value"].shape[0] for p in present])
    t = f[first + "/time"][:n]
    data = {}
    for g in frame_fields():
        if g.h5md_path + "/value" in f:
            data[g.name] = f[g.h5md_path + "/value"][:n]
    cb = f["counterbend"]
    status = str(cb.attrs["status"])
    if "solver" in cb:
        st = dict(cb["solver"].attrs)
        stats = SolverStats(**{k: (v.item() if hasattr(v, "item") else v) for k, v in st.items()})
    else:
        stats = SolverStats(str(par["method"]), 0, 0, 0, 0, math.nan, False, status)
    lengths = (np.asarray(f["parameters/segment_lengths"][()], float)
               if "parameters/segment_lengths" in f else None)
    if lengths is not None and lengths.shape != (N,):
        raise NotATrajectory(f"{path}: parameters/segment_lengths has shape {lengths.shape}, "
                             f"expected ({N},)")
    res = SimulationResult(t=t, theta=data.pop("theta"), stats=stats, params=params,
                           scene=scene, N=N, status=status, segment_lengths=lengths, frames=data)
    if "results" in cb:
        for k, v in cb["results"].items():
            val = v[()]
            res.set_scene_output(k, float(val) if np.ndim(val) == 0 else np.asarray(val))
        for k, v in cb["results"].attrs.items():
            if k not in cb["results"]:          # scalars also stored as attributes
                res.set_scene_output(k, bool(v))
    if "error_estimate" in cb and "json" in cb["error_estimate"].attrs:
        res.error_estimate = ErrorEstimate.from_dict(json.loads(cb["error_estimate"].attrs["json"]))
        res.estimated_error = res.error_estimate.estimated_error
    res.file_info = {"path": path, "started": str(cb.attrs.get("started", "")),
                     "ended": str(cb.attrs.get("ended", "")), "version": str(cb.attrs.get("version", "")),
                     "restarts": int(cb.attrs.get("restarts", 0)),
                     "observables": json.loads(par["observables"]),
                     "scene_file": str(par["scene_file"]) if "scene_file" in par else None,
                     "rtol": float(par["rtol"]), "atol": float(par["atol"]),
                     "method": str(par["method"]), "t_span": tuple(par["t_span"]),
                     "error_estimate": bool(par.get("error_estimate", False)),
                     "grid": str(par["grid"]) if "grid" in par else "uniform",
                     "grading": float(par["grading"]) if "grading" in par else 1.0,
                     "frame_schedule": _frame_schedule(par)}
    return res


def _frame_schedule(par):
    """The frame schedule of the stored run (n_frames or frame_interval)."""
    if "frame_interval" in par:
        return {"frame_interval": float(par["frame_interval"]), "n_frames": None}
    return {"n_frames": int(par["frame_times_planned"])}
