"""Experimental data for the fits: CSV reading and validation.

A data file is CSV text with a header line; lines starting with ``#`` and blank lines are
ignored.  Columns are named in the header (case-insensitive, any order, extra columns
ignored):

* relaxation, beat: ``t,s,theta`` in long format (one row per time and arclength point),
  rows sorted by time, then by arclength;
* probe: ``s,theta`` (one static shape);
* instead of ``s,theta``: ``x,y``, the points ordered from base to tip, in units of L (or of
  ``length``).  Angles are those of the chords between consecutive points, placed at the
  chords' mid-arclength (second-order accurate), unwrapped along the bundle.

Every problem raises :class:`DataError` (a ValueError) with one line naming the file, the
line or column and what was expected.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import os
from typing import Optional, Union

import numpy as np
from numpy.typing import ArrayLike

from ..userfiles import NotUTF8, decode_text

__all__ = [
    'DataError',
    'Table',
    'read_table',
    'angles_from_positions',
    'ShapeData',
    'read_relaxation',
    'read_beat',
    'read_probe',
    'shape_data',
]

#: a frame needs this many arclength points (a shape with curvature and a tip)
MIN_POINTS_PER_FRAME = 4
#: arclength tolerance for s outside [0, 1] (rounding in written files)
S_TOL = 1e-9


class DataError(ValueError):
    """Bad or unusable data (one-line message)."""


@dataclass
class Table:
    """A parsed CSV: column name -> float array, and the file line of each row."""

    path: str
    columns: dict
    lines: np.ndarray

    def has(self, *names: str) -> bool:
        """Whether the table has every column of ``names``."""
        return all(n in self.columns for n in names)


def read_table(path: Union[str, os.PathLike[str]]) -> Table:
    """Parse a CSV file with a header into float columns (no semantic checks)."""
    label = str(path)
    if os.path.isdir(path):
        raise DataError(f"{label}: is a directory, not a CSV data file")
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise DataError(f"{label}: cannot read the data file: {exc.strerror or exc}") from None
    if b"\x00" in raw:
        raise DataError(f"{label}: not a text CSV file (binary content)")
    try:
        text = decode_text(raw, label, "data file", strip_bom=True)
    except NotUTF8 as exc:
        raise DataError(str(exc)) from None
    header = None
    rows, lines = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        fields = [f.strip() for f in stripped.split(",")]
        if header is None:
            header = [f.lower() for f in fields]
            if all(_is_float(f) for f in header):   # numbers: the header line is missing
                raise DataError(f"{label}: line {number}: expected a header line naming the "
                                f"columns (e.g. 't,s,theta'), got numbers {stripped!r}")
            if any(not f for f in header):
                raise DataError(f"{label}: line {number}: empty column name in the header "
                                f"{stripped!r}")
            if len(set(header)) != len(header):
                raise DataError(f"{label}: line {number}: repeated column name in the header "
                                f"{stripped!r}")
            continue
        if len(fields) != len(header):
            raise DataError(f"{label}: line {number}: {len(fields)} fields, the header has "
                            f"{len(header)} ({','.join(header)})")
        try:
            rows.append([float(f) for f in fields])
        except ValueError:
            bad = next(f for f in fields if not _is_float(f))
            raise DataError(f"{label}: line {number}: not a number: {bad!r}") from None
        lines.append(number)
    if header is None:
        raise DataError(f"{label}: empty data file (no header line)")
    if not rows:
        raise DataError(f"{label}: no data rows after the header")
    arr = np.array(rows, dtype=float)
    line_numbers = np.array(lines)
    for j, name in enumerate(header):
        bad = ~np.isfinite(arr[:, j])
        if bad.any():
            i = int(np.argmax(bad))
            raise DataError(f"{label}: line {line_numbers[i]}: column {name} must be finite, "
                            f"got {float(arr[i, j])}")
    return Table(label, {name: arr[:, j] for j, name in enumerate(header)}, line_numbers)


def _is_float(text):
    try:
        float(text)
        return True
    except ValueError:
        return False


# ---------------------------------------------------------------------------
# shapes: angles from positions, checks of one frame
# ---------------------------------------------------------------------------
def angles_from_positions(x: ArrayLike, y: ArrayLike,
                          length: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Tangent angles and arclengths of a polyline ordered base to tip.

    The chord angle atan2(dy, dx) equals the tangent angle at the chord's mid-arclength
    to second order (exactly on a circular arc); chords are unwrapped along the bundle (no
    2 pi jumps); chord lengths are corrected to arc lengths with the local turning.  Returns
    (s, theta) with s in units of ``length``.
    """
    x = np.asarray(x, float) / length
    y = np.asarray(y, float) / length
    dx, dy = np.diff(x), np.diff(y)
    ds = np.hypot(dx, dy)
    if np.any(ds <= 0):
        i = int(np.argmax(ds <= 0))
        raise ValueError(f"points {i} and {i + 1} coincide (x,y must be distinct points "
                         "ordered from base to tip)")
    theta = np.unwrap(np.arctan2(dy, dx))
    if theta.size >= 3:
        # a chord is shorter than its arc by phi^2/24 (phi: the turning over it, ~ half the
        # angle change between the neighbouring chords): correct it, or the arclength and
        # hence the angles drift by kappa^2 h^2/24 along a strongly bent bundle
        phi = np.gradient(theta)
        half = 0.5 * np.abs(phi)
        ds = ds * np.where(half > 1e-8, half / np.sin(np.minimum(half, 3.0)), 1.0)
    arc = np.concatenate([[0.0], np.cumsum(ds)])
    s = 0.5 * (arc[:-1] + arc[1:])
    return s, theta


@dataclass
class ShapeData:
    """Observations theta at (t, s) points, flat, with frames.

    t : (n,) time of each observation (0 for a probe), in the data's unit
    s : (n,) arclength in units of L
    theta : (n,) tangent angle, rad
    frames : list of index arrays, one per distinct time, in time order
    times : (F,) the distinct times
    source : "theta" or "x,y"
    """

    t: np.ndarray
    s: np.ndarray
    theta: np.ndarray
    frames: list
    times: np.ndarray
    path: str = "<data>"
    source: str = "theta"

    @property
    def n(self) -> int:
        """Number of observations."""
        return self.theta.size

    def frame(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(s, theta) of frame ``k`` (units L, rad)."""
        idx = self.frames[k]
        return self.s[idx], self.theta[idx]


def _check_s(label, s, where):
    if np.any(s < -S_TOL) or np.any(s > 1 + S_TOL):
        bad = s[(s < -S_TOL) | (s > 1 + S_TOL)][0]
        raise DataError(f"{label}: {where}: s must be in [0, 1] (units of L; use --length for "
                        f"x,y in other units), got {bad:g}")
    if np.any(np.diff(s) <= 0):
        raise DataError(f"{label}: {where}: s must increase strictly from base to tip")


def _shape_columns(table, length, need_time):
    label = table.path
    cols = table.columns
    base = ("t",) if need_time else ()
    if table.has(*base, "theta") and ("s" in cols):
        return "theta"
    if table.has(*base, "x", "y"):
        return "x,y"
    want = ",".join(base + ("s", "theta"))
    alt = ",".join(base + ("x", "y"))
    missing = [c for c in base + ("s", "theta") if c not in cols]
    raise DataError(f"{label}: missing column(s) {', '.join(missing)}: expected columns "
                    f"{want} (or {alt}); the header has {','.join(cols)}")


def _frames_from_time(table, t):
    label = table.path
    if np.any(np.diff(t) < 0):
        i = int(np.argmax(np.diff(t) < 0)) + 1
        raise DataError(f"{label}: line {table.lines[i]}: times must not decrease (rows sorted "
                        f"by t, then by s), got t = {t[i]:g} after {t[i - 1]:g}")
    starts = np.concatenate([[0], np.nonzero(np.diff(t) > 0)[0] + 1, [t.size]])
    return [np.arange(starts[k], starts[k + 1]) for k in range(starts.size - 1)]


#: largest |theta| in data (rad): 16 turns; larger angles are garbage, not a shape
THETA_MAX = 100.0


def _check_theta(label, th, where):
    if th.size and np.max(np.abs(th)) > THETA_MAX:
        k = int(np.argmax(np.abs(th)))
        raise DataError(f"{label}: {where}: theta must be in [-{THETA_MAX:g}, {THETA_MAX:g}] "
                        f"rad (a few turns at most), got {th[k]:g}")


def _build(table, length, need_time, min_times):
    label = table.path
    if not (math.isfinite(length) and length > 0):
        raise DataError(f"length must be in (0, inf), got {length!r}")
    source = _shape_columns(table, length, need_time)
    cols = table.columns
    n_rows = next(iter(cols.values())).size
    t = cols["t"] if need_time else np.zeros(n_rows)
    frames = _frames_from_time(table, t) if need_time else [np.arange(n_rows)]
    if len(frames) < min_times:
        what = "a single time" if len(frames) == 1 else f"{len(frames)} times"
        raise DataError(f"{label}: the data hold {what}; at least {min_times} distinct times "
                        "are needed")
    T, S, TH = [], [], []
    for idx in frames:
        where = f"line {table.lines[idx[0]]}" + (f" (t = {t[idx[0]]:g})" if need_time else "")
        if source == "theta":
            s, th = cols["s"][idx], cols["theta"][idx]
            _check_s(label, s, where)
            _check_theta(label, th, where)
            th = np.unwrap(th)
        else:
            try:
                s, th = angles_from_positions(cols["x"][idx], cols["y"][idx], length)
            except ValueError as exc:
                raise DataError(f"{label}: {where}: {exc}") from None
            _check_s(label, s, where)
        if s.size < MIN_POINTS_PER_FRAME:
            raise DataError(f"{label}: {where}: too few points: {s.size} arclength points in "
                            f"this {'frame' if need_time else 'shape'}, at least "
                            f"{MIN_POINTS_PER_FRAME} needed"
                            + (" (x,y give one angle per chord)" if source == "x,y" else ""))
        _check_theta(label, th, where)
        T.append(np.full(s.size, t[idx[0]]))
        S.append(s)
        TH.append(th)
    # angles continuous in time too: shift whole frames by 2 pi multiples
    for k in range(1, len(TH)):
        jump = np.round((TH[k][0] - TH[k - 1][0]) / (2 * np.pi))
        TH[k] = TH[k] - 2 * np.pi * jump
    theta_all = np.concatenate(TH)
    if need_time and np.ptp(theta_all) <= 1e-12:
        raise DataError(f"{label}: theta is {theta_all[0]:.6g} rad at every point and time: "
                        "the bundle neither bends nor moves, so the data say nothing about "
                        "its parameters")
    sizes = np.cumsum([0] + [x.size for x in S])
    fr = [np.arange(sizes[k], sizes[k + 1]) for k in range(len(S))]
    t_all = np.concatenate(T)
    return ShapeData(t_all, np.concatenate(S), np.concatenate(TH), fr,
                     np.array([t_all[i[0]] for i in fr]), label, source)


def read_relaxation(path: Union[str, os.PathLike[str]], length: float = 1.0) -> ShapeData:
    """Relaxation data (columns t,s,theta or t,x,y), at least two times."""
    return _build(read_table(path), float(length), True, 2)


def read_beat(path: Union[str, os.PathLike[str]], length: float = 1.0) -> ShapeData:
    """Beat data (columns t,s,theta or t,x,y), at least 4 times."""
    return _build(read_table(path), float(length), True, 4)


def read_probe(path: Union[str, os.PathLike[str]], length: float = 1.0) -> ShapeData:
    """Probe data: one static shape (columns s,theta or x,y)."""
    table = read_table(path)
    if "t" in table.columns and np.unique(table.columns["t"]).size > 1:
        raise DataError(f"{table.path}: probe data must be one static shape; the t column "
                        "holds several times")
    return _build(table, float(length), False, 1)


def shape_data(s: ArrayLike, theta: ArrayLike, t: Optional[ArrayLike] = None,
               path: str = "<arrays>") -> ShapeData:
    """ShapeData from arrays (Python API), checked as a file would be: rows sorted by t
    then s; ``t=None`` for a probe's single shape."""
    s = np.asarray(s, float).ravel()
    theta = np.asarray(theta, float).ravel()
    need_time = t is not None
    t = np.zeros(s.size) if t is None else np.asarray(t, float).ravel()
    if not (t.size == s.size == theta.size):
        raise DataError(f"t, s and theta must have the same length, got {t.size}, {s.size}, "
                        f"{theta.size}")
    if t.size == 0:
        raise DataError(f"{path}: no data")
    table = Table(path, {"t": t, "s": s, "theta": theta}, np.arange(1, t.size + 1))
    for name, v in table.columns.items():
        if not np.all(np.isfinite(v)):
            i = int(np.argmax(~np.isfinite(v)))
            raise DataError(f"{path}: row {i + 1}: column {name} must be finite, "
                            f"got {float(v[i])}")
    return _build(table, 1.0, need_time, 2 if need_time else 1)
