"""Sweep files: a base scene, the axes to vary, overrides, what to record.

::

    base = "actuation"                 # a shipped scene name or a scene file path
                                       # (or scene = "actuation", also beside a [scene] table)
    [axes]                             # the cartesian product of all axes (and groups below)
    "bundle.mu" = [0.0, 100.0]
    "bundle.Sp" = { log = [1, 16, 9] } # 9 log-spaced values from 1 to 16; also { lin = [a, b, n] }
    [[zip]]                            # zipped lists: one dimension, values taken together
    name = "pair"                      #   dimension name (default "zip1", "zip2", ...)
    "bundle.gamma" = [0.0, 1.0]
    "scene.amplitude" = [0.1, 0.2]
    # a scene's own table is an axis too: "motors.activity" = { lin = [1000, 1400, 9] }
    [sample]                           # random or Latin-hypercube samples: one dimension
    method = "lhs"                     #   "lhs" or "random"
    n = 50
    seed = 1
    "bundle.Sp" = { log = [1, 16] }    #   ranges [lo, hi] (uniform) or { log = [lo, hi] }
    [bundle] / [scene] / [numerics]    # overrides applied to every case (scene-file keys);
                                       # [numerics] error_estimate = true: every case with
                                       # error bars (extrapolated values, <name>_error,
                                       # <name>_regime; also `counterbend sweep --error-estimate`)
    [record]
    observables = ["upsilon_x"]        # per-case values to keep (default: all of the scene)
    trajectories = false               # true: each case's H5MD trajectory beside the results
    [run]
    timeout = 600                      # seconds per case
    memory = 4000                      # optional: MB of address space per worker process
    route = "periodic"                 # driven scenes: periodic orbit by shooting from the
                                       # linear solution (default) or "simulate" the scene as given;
                                       # autonomous scenes (beating): "simulate" (default) or
                                       # "limit_cycle" (find_limit_cycle: period, amplitude,
                                       # Floquet stability, unstable cycles too)
    tol = 1e-7                         # periodic-orbit residual max|theta(T) - theta(0)| (rad)
    maxiter = 50

Every case is checked before anything runs (by the scene-file parser, so the limits are
the scene files'; in a sweep of more than :data:`CHECK_CASES` cases, or an axis of more
than :data:`CHECK_VALUES` values, that many spread evenly with both ends, and every case
again when it runs); errors are one line naming the file, the table and key, and the
nearest valid key (:class:`SweepFileError`, a ``ValueError``).
"""
from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np

from counterbend.linear.checks import number_text

from ..scenefile import (bundle_keys, DIMENSIONAL_KEYS, NUMERICS, SceneFileError, KeyReader,
                         examples, parse_scene, read_input_text)
from ..scenes import scene_class, scene_classes
from ..simulation import MAX_BEATS
from .observables import observables_for

TOP_KEYS = ("base", "scene", "axes", "zip", "sample", "bundle", "numerics", "record", "run")
RECORD_KEYS = ("observables", "trajectories")
RUN_KEYS = ("timeout", "memory", "route", "tol", "maxiter")
SAMPLE_KEYS = ("method", "n", "seed", "name")
ROUTES = ("periodic", "simulate", "limit_cycle")
#: integer-valued keys (never sampled from a range)
INTEGER_KEYS = ("numerics.N",)
MAX_CASES = 10_000_000
#: distinct values of one key, and cases, parsed one by one before anything runs; a larger
#: sweep has this many of each checked, spread evenly with both ends included, so that it
#: starts at once (about 0.1 ms a parse), and every case is checked again by the worker
#: that runs it (a bad one is recorded as failed, with the reason)
CHECK_VALUES = 200
CHECK_CASES = 1000

__all__ = ["SweepSpec", "Factor", "SweepFileError", "load_sweep_file", "load_sweep_text"]


class SweepFileError(SceneFileError):
    """A sweep file is invalid; the message names the file and the key."""


class _SweepReader(KeyReader):
    def fail(self, where, msg):
        raise SweepFileError(f"{self.path}: {where}: {msg}")


@dataclass
class Factor:
    """One dimension of the sweep: a grid axis (one key) or a zip/sample group (several keys
    taken together). ``values[key]`` has ``size`` entries."""

    dim: str
    kind: str                      # "grid" | "zip" | "sample"
    values: dict                   # key -> list of values
    spacing: dict = field(default_factory=dict)   # key -> "lin" | "log" | "list"

    @property
    def size(self) -> int:
        """Number of values along this dimension."""
        return len(next(iter(self.values.values())))


@dataclass
class SweepSpec:
    """A parsed sweep: factors (dimensions), the base scene data and settings."""

    path: str
    text: str
    base_name: str
    base_text: str
    base_data: dict
    kind: str
    factors: list
    observables: tuple
    trajectories: bool
    timeout: float
    memory: float | None
    route: str
    tol: float | None
    maxiter: int
    numerics: dict
    error_estimate: bool = False
    base_path: str | None = None       # the base scene's file (None: a shipped scene)

    def inputs(self) -> dict[str, str]:
        """{path: what it is} of the files the sweep reads (none for a sweep from text)."""
        out = {}
        if os.path.isfile(self.path):
            out[self.path] = "the sweep file"
        if self.base_path is not None:
            out[self.base_path] = "its base scene"
        return out

    @property
    def shape(self) -> tuple[int, ...]:
        """Size of each dimension (the results arrays' shape)."""
        return tuple(f.size for f in self.factors)

    @property
    def dims(self) -> tuple[str, ...]:
        """Name of each dimension."""
        return tuple(f.dim for f in self.factors)

    @property
    def n_cases(self) -> int:
        """Number of cases (the product of the shape)."""
        return math.prod(self.shape)          # Python integers: no overflow

    def case_values(self, flat: int) -> dict[str, Any]:
        """{key: value} of case ``flat`` (C order over the factors)."""
        idx = np.unravel_index(flat, self.shape) if self.factors else ()
        out = {}
        for f, i in zip(self.factors, idx):
            for key, vals in f.values.items():
                out[key] = vals[int(i)]
        return out

    def case_data(self, flat: int) -> dict[str, Any]:
        """Scene-file data of case ``flat`` (base + overrides + the case's values)."""
        return _with_values(self.base_data, self.case_values(flat))

    def payload(self, flat: int) -> dict[str, Any]:
        """Everything a worker needs to run case ``flat`` (plain data, picklable)."""
        return dict(index=int(flat), data=self.case_data(flat), name=f"{self.path} case {flat}",
                    kind=self.kind, route=self.route, tol=self.tol, maxiter=self.maxiter,
                    observables=list(self.observables), trajectory=None,
                    memory_mb=self.memory)

    def fingerprint(self) -> str:
        """Hash of everything that determines the results (not the run settings)."""
        doc = dict(base=self.base_data, factors=[(f.dim, f.kind, f.values) for f in self.factors],
                   observables=list(self.observables), route=self.route, tol=self.tol,
                   maxiter=self.maxiter, trajectories=self.trajectories)
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=repr).encode()).hexdigest()


def _with_values(base, values):
    data = copy.deepcopy(base)
    for key, value in values.items():
        *tables, name = key.split(".")
        d = data
        for t in tables:
            d = d.setdefault(t, {})
        d[name] = value
    return data


def _flatten(table, prefix=""):
    """TOML ``bundle.mu = ...`` (dotted, nested) and ``"bundle.mu" = ...`` (quoted) alike.
    Value tables ({lin = ...}, {log = ...}) are kept."""
    out = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and not (set(v) & {"lin", "log"}):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


# ---------------------------------------------------------------------------
def load_sweep_file(path: Union[str, os.PathLike[str]], error_estimate: bool = False) -> SweepSpec:
    """Parse and validate a sweep file (nothing runs); ``error_estimate``: as ``[numerics]
    error_estimate = true`` in it."""
    return load_sweep_text(read_input_text(path, "sweep file", SweepFileError), os.fspath(path),
                           error_estimate)


def load_sweep_text(text: str, name: str, error_estimate: bool = False) -> SweepSpec:
    """Parse and validate sweep-file text; ``name`` (a path: relative scene files are looked
    up beside it) prefixes every error; ``error_estimate``: every case with error bars (as
    ``[numerics] error_estimate = true``)."""
    r = _SweepReader(name)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        data = _scene_and_table(text)
        if data is None:
            raise SweepFileError(f"{r.path}: not valid TOML: {exc}") from None
    r.check_keys("file", data, TOP_KEYS)
    for t in ("axes", "sample", "bundle", "numerics", "record", "run"):
        if t in data and not isinstance(data[t], dict):
            r.fail(f"[{t}]", f"expected a table, got {type(data[t]).__name__}")
    # -- the base scene ------------------------------------------------------
    if "base" in data and isinstance(data.get("scene"), str):
        r.fail("scene", "give the base scene once: base = \"...\" (or scene = \"...\")")
    base = data.get("base", data.get("scene") if isinstance(data.get("scene"), str) else None)
    if base is None:
        r.fail("base", "missing key: the base scene, a shipped scene name "
                       f"({', '.join(examples())}) or a scene file path")
    base_name = r.string("base", base)
    base_text, base_path, base_file = _base_scene_text(r, base_name)
    try:
        base_data = tomllib.loads(base_text)
    except tomllib.TOMLDecodeError as exc:
        r.fail("base", f"{base_path}: not valid TOML: {exc}")
    base_data.pop("output", None)        # the sweep decides what is written
    scene_over: dict[str, Any] = data["scene"] if isinstance(data.get("scene"), dict) else {}
    for t, over in (("scene", scene_over), ("bundle", data.get("bundle", {})),
                    ("numerics", data.get("numerics", {}))):
        if t == "scene" and "kind" in over:
            r.fail("[scene] kind", "the kind comes from the base scene; sweep another base instead")
        base_data.setdefault(t, {})
        if not isinstance(base_data[t], dict):
            r.fail("base", f"{base_path}: [{t}] is not a table")
        for k, v in _flatten(over).items():
            *tabs, leaf = k.split(".")
            d = base_data[t]
            for tt in tabs:
                d = d.setdefault(tt, {})
            d[leaf] = v
    if error_estimate:                   # the command line's --error-estimate
        base_data["numerics"]["error_estimate"] = True
    try:
        base_spec = parse_scene(copy.deepcopy(base_data), _SweepReader(r.path))
    except SceneFileError as exc:
        raise SweepFileError(str(exc)) from None
    kind = base_spec.scene.kind
    allowed = _axis_keys(base_data, kind)
    # -- axes, zips, samples --------------------------------------------------
    factors = []
    axes = _flatten(data.get("axes", {}))
    _check_axis_keys(r, "axes", axes, allowed)
    for key, v in axes.items():
        vals, spacing = _axis_values(r, f"[axes] {key}", key, v)
        factors.append(Factor(key.split(".")[-1], "grid", {key: vals}, {key: spacing}))
    zips = data.get("zip", [])
    if isinstance(zips, dict):
        zips = [zips]
    if not isinstance(zips, list) or not all(isinstance(z, dict) for z in zips):
        r.fail("[[zip]]", "expected tables ([[zip]] with keys of equal-length lists)")
    for i, z in enumerate(zips, 1):
        z = dict(z)
        dim = _dim_name(r, f"[[zip]] {i} name", z.pop("name")) if "name" in z else f"zip{i}"
        z = _flatten(z)
        if not z:
            r.fail(f"[[zip]] {dim}", "no keys: give two or more lists of equal length")
        _check_axis_keys(r, f"zip {dim}", z, allowed)
        vals, sp = {}, {}
        for key, v in z.items():
            vals[key], sp[key] = _axis_values(r, f"[zip {dim}] {key}", key, v, unique=False)
        lengths = {k: len(v) for k, v in vals.items()}
        if len(set(lengths.values())) > 1:
            r.fail(f"[zip {dim}]", "zipped lists must have equal lengths, got "
                   + ", ".join(f"{k}: {n}" for k, n in lengths.items()))
        rows = list(zip(*vals.values()))
        dup = _first_repeat(rows)
        if dup is not None:
            r.fail(f"[zip {dim}]", f"repeated row {dict(zip(vals, dup[0]))} (each case once)")
        factors.append(Factor(dim, "zip", vals, sp))
    if "sample" in data:
        factors.append(_sample_factor(r, data["sample"], allowed))
    names = [f.dim for f in factors]
    keys = [k for f in factors for k in f.values]
    for k in keys:
        if keys.count(k) > 1:
            r.fail(f"[axes] {k}", "varied twice (a key may appear in one axis, zip or sample only)")
    coord_names = names + [k.split(".")[-1] for f in factors if f.kind != "grid" for k in f.values]
    for n in coord_names:
        if coord_names.count(n) > 1:
            r.fail(f"[axes] {n}", f"two axes would be named {n!r} (dimensions and coordinates are "
                                  "named after the key's last part); name the zip or sample group")
    # -- record, run ----------------------------------------------------------
    rec = data.get("record", {})
    r.check_keys("record", rec, RECORD_KEYS)
    driven = scene_class(kind).periodic          # a periodic orbit to shoot for
    route_default = "periodic" if driven else "simulate"
    run = data.get("run", {})
    r.check_keys("run", run, RUN_KEYS)
    route = r.string("[run] route", run.get("route", route_default), ROUTES)
    if route == "periodic" and not driven:
        periodic = ", ".join(k for k, c in scene_classes().items() if c.periodic)
        r.fail("[run] route", f"'periodic' needs a periodically driven scene ({periodic}), "
                              f"the base scene is a {kind} scene; use route = \"simulate\"")
    if route == "limit_cycle" and driven:
        r.fail("[run] route", f"'limit_cycle' needs an autonomous scene (beating, or one "
                              f"with motors); the base scene is a driven {kind} scene: use "
                              f"route = \"periodic\"")
    catalogue = observables_for(kind, route, base_spec.error_estimate)
    obs = rec.get("observables", list(catalogue))
    if not isinstance(obs, list) or not obs:
        r.fail("[record] observables", f"expected a non-empty array of names, got {obs!r}")
    obs = tuple(r.string(f"[record] observables[{i}]", o, tuple(catalogue)) for i, o in enumerate(obs))
    if len(set(obs)) != len(obs):
        r.fail("[record] observables", f"a name is repeated: {list(obs)}")
    clash = set(obs) & set(coord_names)
    if clash:
        r.fail("[record] observables", f"{sorted(clash)[0]!r} is also an axis name")
    traj = rec.get("trajectories", False)
    if not isinstance(traj, bool):
        r.fail("[record] trajectories", f"expected true or false, got {traj!r}")
    if traj and route == "limit_cycle":
        r.fail("[record] trajectories", "the limit_cycle route writes no trajectories (its "
                                        "cases' values are the cycle's); use false")
    timeout = r.number("[run] timeout", run.get("timeout", 600.0))
    if not (math.isfinite(timeout) and timeout > 0):
        r.fail("[run] timeout", f"must be in (0, inf) seconds, got {number_text(timeout, 0)}")
    memory = run.get("memory")
    if memory is not None:
        memory = r.number("[run] memory", memory)
        if not (math.isfinite(memory) and memory >= 256):
            r.fail("[run] memory", f"must be at least 256 (MB of address space per worker), got {number_text(memory, 256)}")
    tol = run.get("tol")
    if tol is not None:
        tol = r.number("[run] tol", tol)
        # the shooting's and the limit cycle's residual (rad), as find_periodic's
        if not (math.isfinite(tol) and 0 < tol <= 1):
            r.fail("[run] tol", f"must be in (0, 1] rad, got {number_text(tol, 0, 1)}")
    maxiter = r.number("[run] maxiter", run.get("maxiter", 50), integer=True)
    if not 1 <= maxiter <= MAX_BEATS:
        r.fail("[run] maxiter", f"must be an integer in [1, {MAX_BEATS}], got {maxiter}")
    spec = SweepSpec(path=r.path, text=text, base_name=base_name, base_text=base_text,
                     base_data=base_data, kind=kind, factors=factors, observables=obs,
                     trajectories=traj, timeout=float(timeout),
                     memory=None if memory is None else float(memory), route=route,
                     tol=None if tol is None else float(tol), maxiter=int(maxiter),
                     numerics=dict(N=base_spec.N, rtol=base_spec.rtol, atol=base_spec.atol,
                                   method=base_spec.method),
                     error_estimate=bool(base_spec.error_estimate), base_path=base_file)
    if spec.n_cases > MAX_CASES:
        r.fail("[axes]", f"{spec.n_cases} cases; at most {MAX_CASES} allowed")
    _check_values(r, spec)
    return spec


_TOP_SCENE = re.compile(r"""^(\s*)scene(\s*=\s*("[^"\n]*"|'[^'\n]*'))""", re.MULTILINE)


def _scene_and_table(text):
    """The form ``scene = "actuation"`` plus a ``[scene]`` table of overrides (strictly not
    TOML: one key cannot be a string and a table) read as ``base = "actuation"``; None if
    the text is not that form."""
    head = re.split(r"^\s*\[", text, maxsplit=1, flags=re.MULTILINE)[0]
    if not _TOP_SCENE.search(head):
        return None
    fixed = _TOP_SCENE.sub(r"\1base\2", head, count=1) + text[len(head):]
    try:
        data = tomllib.loads(fixed)
    except tomllib.TOMLDecodeError:
        return None
    return data if "base" in data and not isinstance(data.get("scene", {}), str) else None


def _base_scene_text(r, name):
    shipped = examples()
    if name in shipped:
        return shipped[name][1], f"(shipped scene '{name}')", None
    here = os.path.dirname(os.path.abspath(r.path)) if os.path.exists(r.path) else os.getcwd()
    for cand in (os.path.join(here, name), name):
        if os.path.isfile(cand):
            try:
                return read_input_text(cand, "base scene", SceneFileError), cand, cand
            except SceneFileError as exc:
                r.fail("base", str(exc))
    import difflib
    close = difflib.get_close_matches(name, list(shipped), n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    r.fail("base", f"no shipped scene and no file {name!r}{hint} (shipped: {', '.join(shipped)})")


def _axis_keys(base_data, kind):
    cls = scene_class(kind)
    import dataclasses
    fields = [f.name for f in dataclasses.fields(cls) if f.init]
    needs = cls.needs
    if "dimensional" in base_data.get("bundle", {}):
        bundle = [f"bundle.dimensional.{k}" for k in DIMENSIONAL_KEYS if k != "omega" or "Sp" in needs]
    else:
        bundle = [f"bundle.{k}" for k in bundle_keys(needs)]
    # a scene's own tables (the beating scene's [motors]) by their dataclass's fields
    tables = [f"{t}.{f.name}" for t, tc in getattr(cls, "tables", {}).items()
              for f in dataclasses.fields(tc) if f.init]
    # error_estimate is the sweep's, not a case's: it decides what is recorded
    return tuple(bundle + [f"scene.{k}" for k in fields if k not in getattr(cls, "tables", {})]
                 + tables
                 + [f"numerics.{k}" for k in NUMERICS if k != "error_estimate"])


def _check_axis_keys(r, table, data, allowed):
    """As the scene files' check, and a key without (or with the wrong) table prefix is
    pointed at the dotted key with the same last part ("mu" -> "bundle.mu")."""
    for key in data:
        same = [a for a in allowed if a.split(".")[-1] == key.split(".")[-1]]
        if key not in allowed and same:
            r.fail(f"[{table}] {key}", f"unknown key; did you mean {same[0]!r}? "
                                       f"(allowed: {', '.join(allowed)})")
    r.check_keys(table, data, allowed)


def _value(r, where, v):
    if isinstance(v, str):
        return v
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        r.fail(where, f"expected a number or a string, got {type(v).__name__} {v!r}")
    if isinstance(v, float) and not math.isfinite(v):
        r.fail(where, f"expected a finite number, got {v!r}")
    return v


def _dim_name(r, where, value):
    """A zip or sample group's dimension name: a netCDF name (no '/', not empty)."""
    name = r.string(where, value)
    if not name.strip() or "/" in name or name != name.strip() or name == "status":
        r.fail(where, f"expected a non-empty name without '/' or surrounding spaces "
                      f"(and not 'status'), got {name!r}")
    return name


def _axis_values(r, where, key, v, unique=True):
    """Values of one axis: a list, {lin = [a, b, n]} or {log = [a, b, n]}."""
    if isinstance(v, dict):
        if len(v) != 1 or next(iter(v)) not in ("lin", "log"):
            r.fail(where, f"expected a list, {{lin = [a, b, n]}} or {{log = [a, b, n]}}, got keys {sorted(v)}")
        how, args = next(iter(v.items()))
        if not isinstance(args, list) or len(args) != 3:
            r.fail(where, f"{{{how} = [a, b, n]}}: expected 3 entries, got {args!r}")
        a = r.number(f"{where} {how}[0]", _value(r, f"{where} {how}[0]", args[0]))
        b = r.number(f"{where} {how}[1]", _value(r, f"{where} {how}[1]", args[1]))
        n = r.number(f"{where} {how}[2]", args[2], integer=True)
        if n < 1:
            r.fail(f"{where} {how}[2]", f"the number of values must be >= 1, got {n}")
        if n > MAX_CASES:
            r.fail(f"{where} {how}[2]", f"the number of values must be <= {MAX_CASES}, got {n}")
        if how == "log":
            if a <= 0 or b <= 0:
                r.fail(where, f"{{log = [a, b, n]}} needs a > 0 and b > 0, got a = {a!r}, b = {b!r}")
            vals = np.geomspace(a, b, n) if n > 1 else np.array([float(a)])
        else:
            vals = np.linspace(a, b, n)
        vals = (np.rint(vals).astype(np.int64) if key in INTEGER_KEYS else vals).tolist()
        spacing = how
    elif isinstance(v, list):
        if not v:
            r.fail(where, "empty axis: give at least one value")
        vals = [_value(r, f"{where}[{i}]", x) for i, x in enumerate(v)]
        if len({type(x) is str for x in vals}) > 1:
            r.fail(where, f"mixes strings and numbers: {v!r}")
        spacing = "list"
        if len(vals) > 2 and all(not isinstance(x, str) and x > 0 for x in vals):
            ratios = np.diff(np.log(np.asarray(vals, float)))
            if np.allclose(ratios, ratios[0], rtol=1e-6) and abs(ratios[0]) > 0 and \
                    not np.allclose(np.diff(vals), np.diff(vals)[0], rtol=1e-6):
                spacing = "log"
    else:
        r.fail(where, f"expected a list, {{lin = [a, b, n]}} or {{log = [a, b, n]}}, "
                      f"got {type(v).__name__} {v!r}")
    dup = _first_repeat(vals) if unique else None
    if dup is not None:
        r.fail(where, f"repeated value {dup[0]!r}")
    return vals, spacing


def _first_repeat(seq):
    """(the first item that occurs twice,) or None (a million values: well under a
    second)."""
    try:
        numbers = np.asarray(seq, dtype=float)
    except (TypeError, ValueError):
        numbers = None
    if numbers is not None and numbers.ndim == 1:
        if np.unique(numbers).size == numbers.size:
            return None
    elif len(set(seq)) == len(seq):
        return None
    seen = set()
    for x in seq:
        if x in seen:
            return (x,)
        seen.add(x)
    return None


def _spread(n, k):
    """Indices into n items: all of them if n <= k, else k spread evenly, both ends in."""
    if n <= k:
        return range(n)
    return sorted(set(np.linspace(0, n - 1, k).round().astype(np.int64).tolist()))


def _sample_factor(r, table, allowed):
    if not isinstance(table, dict):
        r.fail("[sample]", "expected a table")
    t = dict(table)
    method = r.string("[sample] method", t.pop("method", "lhs"), ("lhs", "random"))
    if "n" not in t:
        r.fail("[sample] n", "missing key: the number of samples")
    n = r.number("[sample] n", t.pop("n"), integer=True)
    if not 1 <= n <= MAX_CASES:
        r.fail("[sample] n", f"must be an integer in [1, {MAX_CASES}], got {n}")
    if "seed" not in t:
        r.fail("[sample] seed", "missing key: the random seed (an integer), so that the sweep "
                                "can be resumed and repeated")
    seed = r.number("[sample] seed", t.pop("seed"), integer=True)
    if seed < 0:
        r.fail("[sample] seed", f"must be an integer >= 0, got {seed}")
    dim = _dim_name(r, "[sample] name", t.pop("name")) if "name" in t else "sample"
    ranges = _flatten(t)
    if not ranges:
        r.fail("[sample]", "no keys to sample: give ranges such as \"bundle.Sp\" = [1, 16]")
    _check_axis_keys(r, "sample", ranges, tuple(k for k in allowed if k not in INTEGER_KEYS))
    bounds, spacing = [], {}
    for key, v in ranges.items():
        where = f"[sample] {key}"
        how = "lin"
        if isinstance(v, dict) and len(v) == 1 and next(iter(v)) in ("lin", "log"):
            how, v = next(iter(v.items()))
        if not isinstance(v, list) or len(v) != 2:
            r.fail(where, f"expected a range [lo, hi] or {{log = [lo, hi]}}, got {v!r}")
        lo, hi = (r.number(f"{where}[{i}]", _value(r, f"{where}[{i}]", x)) for i, x in enumerate(v))
        if not lo < hi:
            r.fail(where, f"expected lo < hi, got [{number_text(lo, hi)}, {number_text(hi, lo)}]")
        if how == "log" and lo <= 0:
            r.fail(where, f"a log range needs lo > 0, got {number_text(lo, 0)}")
        bounds.append((float(lo), float(hi), how))
        spacing[key] = how
    rng = np.random.default_rng(seed)
    d = len(bounds)
    if method == "lhs":         # one sample in each of n strata per key, strata shuffled
        u = np.empty((n, d))
        for j in range(d):
            u[:, j] = (rng.permutation(n) + rng.random(n)) / n
    else:
        u = rng.random((n, d))
    values = {}
    for j, (key, (lo, hi, how)) in enumerate(zip(ranges, bounds)):
        if how == "log":
            x = np.exp(np.log(lo) + u[:, j] * (np.log(hi) - np.log(lo)))
        else:
            x = lo + u[:, j] * (hi - lo)
        values[key] = np.asarray(x, float).tolist()
    return Factor(dim, "sample", values, spacing)


def _check_values(r, spec):
    """Every value through the scene-file parser: first each axis value alone (the error
    names the axis key and value), then every case."""
    def parse(data):
        parse_scene(data, _SweepReader("x"))

    def reason(exc):
        msg = str(exc)
        return msg.split(": ", 1)[1] if msg.startswith("x: ") else msg

    for f in spec.factors:
        for key, vals in f.values.items():
            table = f"[axes] {key}" if f.kind == "grid" else f"[{f.kind} {f.dim}] {key}"
            picked = (dict.fromkeys(vals) if len(vals) <= CHECK_VALUES else
                      dict.fromkeys(vals[j] for j in _spread(len(vals), CHECK_VALUES)))
            for v in picked:
                try:
                    parse(_with_values(spec.base_data, {key: v}))
                except SceneFileError as exc:
                    r.fail(f"{table} = {v!r}", reason(exc))
    for i in _spread(spec.n_cases, CHECK_CASES):
        try:
            parse(spec.case_data(i))
        except SceneFileError as exc:
            vals = ", ".join(f"{k} = {v!r}" for k, v in spec.case_values(i).items())
            r.fail(f"case {i} ({vals})", reason(exc))
