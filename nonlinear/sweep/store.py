"""Sweep results: one netCDF-4 file (HDF5 through h5netcdf) that ``xarray.open_dataset`` opens.

Layout: one dimension per factor of the sweep, named after the axis key's last part
(``mu``, ``Sp``, ``amplitude``) with its values as the coordinate variable, or after a
zip/sample group (coordinate variables of each key along it); one float64 variable per
recorded observable (NaN where a case is missing or failed; with ``error_estimate`` the
extrapolated values, a ``<name>_error`` variable each and a string ``<name>_regime``), ``status`` per case
("complete", "failed: <reason>", "" not yet run) and, with trajectories, ``trajectory``
(the case's H5MD file, relative to the results file). Global attributes: the sweep file
and base scene texts, the sweep's fingerprint (``--resume`` refuses another sweep's
file), counts of complete/failed/missing cases, versions and times.

Crash safety: the file is rewritten whole into a temporary file, flushed to disk and
renamed over the old one (atomic on POSIX), at most every ``interval`` seconds (and five
times as long as a write takes) while cases finish, and at the end. A sweep killed at any moment leaves the previous complete file.
"""
from __future__ import annotations

import datetime
import json
import os
import time
from typing import Any, Optional, TYPE_CHECKING, Union

import numpy as np
from numpy.typing import ArrayLike

from ..observers import package_version
from .observables import describe, is_text

if TYPE_CHECKING:          # the store is below the sweep file's reader
    from .spec import SweepSpec

__all__ = ["ResultStore", "SweepResults", "read_results", "NotASweepFile", "FORMAT"]

FORMAT = "counterbend sweep 1"


class NotASweepFile(ValueError):
    """The file is not (or no longer) a readable counterbend sweep results file."""


def _now():
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _version():
    return package_version()


class ResultStore:
    """Results of a sweep in memory, written atomically to ``path``."""

    def __init__(self, spec: SweepSpec, path: Union[str, os.PathLike[str]], interval: float = 1.0,
                 trajectory_dir: Optional[str] = None):
        self.spec, self.path, self.interval = spec, os.fspath(path), interval
        shape = spec.shape
        self.values = {k: np.full(shape, "", dtype=object) if is_text(k) else
                       np.full(shape, np.nan) for k in spec.observables}
        self.status = np.full(shape, "", dtype=object)
        self.trajectory = np.full(shape, "", dtype=object) if spec.trajectories else None
        self.trajectory_dir = trajectory_dir
        self._count = {"complete": 0, "failed": 0}
        self._cost = 0.0
        self.created = _now()
        self._last = -np.inf
        self.dirty = False
        self._fingerprint: Optional[str] = None
        #: set by the run: the backend that ran it and its wall time, s
        self.backend_name = ""
        self.wall_s = 0.0

    @property
    def fingerprint(self) -> str:
        """The sweep's fingerprint, computed once (a million axis values take a second)."""
        if self._fingerprint is None:
            self._fingerprint = self.spec.fingerprint()
        return self._fingerprint

    # -- cases ---------------------------------------------------------------
    def index(self, flat: int) -> tuple[Any, ...]:
        """The array index of case ``flat`` (C order over the dimensions)."""
        return np.unravel_index(flat, self.spec.shape) if self.spec.factors else ()

    def missing(self, retry_failed: bool = False) -> np.ndarray:
        """Flat indices of the cases still to run (an int64 array, in order)."""
        st = self.status.reshape(-1)
        todo = st == ""
        if retry_failed:
            todo |= _failed(st)
        return np.flatnonzero(todo)

    def reset(self, flat: np.ndarray) -> None:
        """Mark the cases ``flat`` (indices) as not run yet: no status, no values."""
        for arr in (self.status, self.trajectory):
            if arr is not None:
                arr.reshape(-1)[flat] = ""
        for k, arr in self.values.items():
            arr.reshape(-1)[flat] = "" if is_text(k) else np.nan
        self._recount()
        self.dirty = True

    def record(self, flat: int, status: str, values: Optional[dict[str, Any]],
               trajectory: Optional[str] = None) -> None:
        """Store case ``flat``'s status and values (a failed case keeps none)."""
        idx = self.index(flat)
        if status != "complete":          # a failed case has no values
            values, trajectory = None, None
        self._tally(self.status[idx], -1)
        self._tally(status, +1)
        self.status[idx] = status
        for k in self.values:
            blank = "" if is_text(k) else np.nan
            self.values[k][idx] = values.get(k, blank) if values else blank
        if self.trajectory is not None:
            self.trajectory[idx] = trajectory or ""
        self.dirty = True

    def _tally(self, status, sign):
        key = "complete" if status == "complete" else "failed" if status.startswith("failed") else None
        if key:
            self._count[key] += sign

    def _recount(self):
        st = self.status.reshape(-1)
        self._count = {"complete": int(np.count_nonzero(st == "complete")),
                       "failed": int(np.count_nonzero(_failed(st)))}

    def counts(self) -> tuple[int, int, int]:
        """(complete, failed, missing) cases (kept up to date by record: O(1))."""
        done, failed = self._count["complete"], self._count["failed"]
        return done, failed, self.status.size - done - failed

    # -- file ----------------------------------------------------------------
    def maybe_write(self) -> None:
        """Write if ``interval`` has passed, and at least 5 times as long as the last write
        took (a sweep of millions of cases is not spent rewriting its file); interval 0:
        after every case, as asked."""
        wait = max(self.interval, 5.0 * self._cost) if self.interval > 0 else 0.0
        if self.dirty and time.monotonic() - self._last >= wait:
            self.write()

    def write(self) -> None:
        """Write the results file now."""
        import h5netcdf
        t0 = time.monotonic()
        tmp = f"{self.path}.tmp{os.getpid()}"
        spec = self.spec
        done, failed, missing = self.counts()
        try:
            with h5netcdf.File(tmp, "w", libver=("v110", "v110")) as f:
                f.attrs.update(dict(
                    title=f"counterbend sweep of {spec.base_name}", format=FORMAT,
                    source=f"counterbend {_version()}", created=self.created, updated=_now(),
                    sweep_file=spec.path, sweep_text=spec.text, base_scene=spec.base_name,
                    base_scene_text=spec.base_text, fingerprint=self.fingerprint,
                    scene_kind=spec.kind, route=spec.route, cases_total=spec.n_cases,
                    error_estimate=int(spec.error_estimate),
                    cases_complete=done, cases_failed=failed, cases_missing=missing,
                    base_data=json.dumps(spec.base_data, sort_keys=True, default=repr)))
                f.dimensions = {fac.dim: fac.size for fac in spec.factors}
                coords = []
                for fac in spec.factors:
                    if fac.kind == "grid":
                        (key, vals), = fac.values.items()
                        v = _variable(f, fac.dim, (fac.dim,), vals)
                        v.attrs.update(sweep_key=key, spacing=fac.spacing[key], axis_kind="grid")
                    else:
                        v = f.create_variable(fac.dim, (fac.dim,), data=np.arange(fac.size))
                        v.attrs.update(axis_kind=fac.kind, long_name=f"{fac.kind} index")
                        for key, vals in fac.values.items():
                            name = key.split(".")[-1]
                            c = _variable(f, name, (fac.dim,), vals)
                            c.attrs.update(sweep_key=key, spacing=fac.spacing[key], axis_kind=fac.kind)
                            coords.append(name)
                dims = spec.dims
                extra = {"coordinates": " ".join(coords)} if coords else {}
                for k, arr in self.values.items():
                    v = _strings(f, k, dims, arr) if is_text(k) else \
                        f.create_variable(k, dims, data=arr, dtype="f8", **_packed(arr))
                    v.attrs.update(long_name=describe(k), **extra)
                s = _strings(f, "status", dims, self.status)
                s.attrs.update(long_name='"complete", "failed: <reason>" or "" (not run yet)', **extra)
                if self.trajectory is not None:
                    t = _strings(f, "trajectory", dims, self.trajectory)
                    t.attrs.update(long_name="H5MD trajectory of the case, relative to this file",
                                   **extra)
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, self.path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        self._last = time.monotonic()
        self._cost = self._last - t0
        self.dirty = False

    def load_previous(self) -> None:
        """Take over the cases of an existing results file of the same sweep (``--resume``)."""
        old = read_results(self.path)
        was = bool(old.attrs.get("error_estimate", 0))
        if was != self.spec.error_estimate and old.attrs.get("fingerprint") != \
                self.fingerprint:
            raise NotASweepFile(f"{self.path} holds the sweep {'with' if was else 'without'} "
                                "error bars; resume it "
                                f"{'with' if was else 'without'} --error-estimate "
                                "([numerics] error_estimate), or write to a new file")
        if old.attrs.get("fingerprint") != self.fingerprint:
            raise NotASweepFile(f"{self.path} holds a different sweep (the sweep file, the base "
                                "scene or what is recorded changed); write to a new file or use --force")
        if tuple(old.status.shape) != self.spec.shape:
            raise NotASweepFile(f"{self.path}: status has shape {old.status.shape}, "
                                f"the sweep {self.spec.shape}")
        self.status[...] = old.status
        for k in self.values:
            self.values[k][...] = old.variables[k]
        if self.trajectory is not None and "trajectory" in old.variables:
            self.trajectory[...] = old.variables["trajectory"]
        self.created = old.attrs.get("created", self.created)
        self._recount()


#: elementwise "failed..." of an object array of status strings
_failed_one = np.frompyfunc(lambda s: s.startswith("failed"), 1, 1)


def _failed(status):
    return _failed_one(status).astype(bool)


#: per-case variables of at least this many cases are chunked and compressed: a sweep of
#: a million cases starts with a file of NaN and "" (a few MB, not 180 MB to write first)
PACK_CASES = 1 << 16


def _packed(arr):
    """Chunking and compression options for a per-case variable (none when small)."""
    arr = np.asarray(arr)
    if arr.size < PACK_CASES:
        return {}
    return dict(compression="gzip", compression_opts=1, shuffle=arr.dtype != object)


def _strings(f, name, dims, arr):
    import h5py
    arr = np.asarray(arr, dtype=object)
    return f.create_variable(name, dims, data=arr, dtype=h5py.string_dtype(), **_packed(arr))


def _variable(f, name, dims, vals):
    if isinstance(vals[0], str):
        return _strings(f, name, dims, vals)
    return f.create_variable(name, dims, data=np.asarray(vals))


class SweepResults:
    """What :func:`read_results` returns: plain numpy arrays, no xarray needed."""

    def __init__(self, attrs: dict[str, Any], dims: dict[str, int], coords: dict[str, tuple[tuple[str, ...], np.ndarray, dict[str, Any]]],
                 variables: dict[str, np.ndarray], status: np.ndarray):
        self.attrs, self.dims, self.coords = attrs, dims, coords
        self.variables, self.status = variables, status

    @property
    def observables(self) -> list[str]:
        """Names of the result variables (not status or trajectory)."""
        return [k for k in self.variables if k not in ("status", "trajectory")]


def read_results(path: Union[str, os.PathLike[str]]) -> SweepResults:
    """Read a sweep results file (h5netcdf): attrs, dims {name: size}, coords
    {name: (dims, values, attrs)}, variables {name: array}, status array."""
    import h5netcdf
    path = os.fspath(path)
    if os.path.isdir(path):
        raise NotASweepFile(f"{path}: is a directory, not a results file")
    try:
        f = h5netcdf.File(path, "r")
    except FileNotFoundError:
        raise NotASweepFile(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:           # HDF5's messages run over several lines
        why = " ".join(str(exc).split())
        raise NotASweepFile(f"{path}: not a readable netCDF-4/HDF5 file ({why[:200]})") from None
    with f:
        attrs = {k: _plain(v) for k, v in f.attrs.items()}
        if attrs.get("format") != FORMAT or "status" not in f.variables:
            raise NotASweepFile(f"{path}: not a counterbend sweep results file")
        dims = {k: len(v) for k, v in f.dimensions.items()}
        status_dims = f.variables["status"].dimensions
        dims = {k: dims[k] for k in status_dims}
        coords, variables = {}, {}
        for name, v in f.variables.items():
            data = v[...]
            if data.dtype == object or data.dtype.kind in "SU":
                data = np.vectorize(_plain, otypes=[object])(data) if data.size else data.astype(object)
            va = {k: _plain(x) for k, x in v.attrs.items()}
            if "sweep_key" in va or "axis_kind" in va:
                coords[name] = (v.dimensions, np.asarray(data), va)
            elif name != "status":
                variables[name] = np.asarray(data)
        status = np.asarray(f.variables["status"][...], dtype=object)
        status = np.vectorize(_plain, otypes=[object])(status) if status.size else status
    return SweepResults(attrs, dims, coords, variables, status)


def _plain(x):
    if isinstance(x, bytes):
        return x.decode()
    if isinstance(x, np.generic):
        return x.item()
    return x
