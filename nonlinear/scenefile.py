"""Scene files: one TOML file describes one run, checked completely before anything runs.

Tables (``[scene] kind`` is the only key every file must have)::

    [bundle]                 # dimensionless groups ...
    mu = 100.0               #   sliding resistance a^2 L^2 k / E   (required)
    gamma = 0.0              #   basal compliance kL/(kL + kappa_e) (required)
    Sp = 4.0                 #   sperm number (required by actuated scenes only)
    drag_ratio = 0.5         #   zeta_par / zeta_perp (optional, default 0.5)
    sliding_friction = 0.0   #   xi of Kelvin-Voigt cross-links (optional, default 0: elastic)
    # ... or, instead of the above, the dimensional quantities (any consistent units):
    # [bundle.dimensional]   E, a, k, kappa_e ("inf" = no basal sliding), zeta_perp, zeta_par, L, omega,
    #                        units = "SI" (default) or "um-s-pN" (the system the values are in)

    [scene]
    kind = "actuation"       # actuation | relaxation | probe | transverse
    ...                      # the fields of that scene (see ``counterbend scenes``)

    [motors]                 # scenes with dynein motors (beating; swimmer with drive = "motors"):
    activity = 1500.0        #   mu_a (required); duty_ratio, force_ratio, binding_time,
                             #   sliding_time (optional: MotorParameters' defaults)
    # ... or, with [bundle.dimensional], the motors' dimensional values (the same units):
    # [motors.dimensional]   density, stall_force, detachment_force, speed, binding_rate,
    #                        unbinding_rate (MotorParameters.from_dimensional)

    [numerics]               # optional: N = 80, rtol = 1e-6, atol = 1e-8, method = "auto",
                             # error_estimate = false (true: Richardson error bars)
                             # grid = "auto" | "uniform" | "graded", grading = 12 (graded only)
    [output]                 # optional: frames = 101 or interval = 0.1 (simulated time),
                             # observables = ["positions", "sliding", "energies", "fluid"],
                             # file = "run.h5"

Errors name the file, the table and key, what was expected, and for a misspelt key the
nearest valid one (:class:`SceneFileError`, a ``ValueError``).
"""
from __future__ import annotations

import dataclasses
import difflib
import inspect
import math
import os
import tomllib
from importlib.resources.abc import Traversable
from typing import Any, Callable, Iterable, Mapping, NoReturn, Optional, Sequence, Union
from dataclasses import dataclass

import numpy as np

from counterbend.linear.checks import number_text

from .observers import OBSERVABLES
from .parameters import BundleParameters
from .scenes import Scene, scene_class, scene_classes
from .grid import GRIDS
from .simulation import (MAX_FRAMES, InputError, Numerics, check_error_estimate, check_inputs,
                         check_numerics)
from .solvers import METHODS
from .units import UNIT_SYSTEMS
from .userfiles import NotUTF8, decode_text

__all__ = ["DEFAULT_SCENE", "KeyReader", "SceneFileError", "SceneSpec", "bundle_keys",
           "example_dir", "examples", "load_scene_file", "load_scene_text", "parse_scene",
           "read_input_text"]

BUNDLE_KEYS = ("mu", "gamma", "Sp", "drag_ratio", "sliding_friction")
#: the groups with a default (the others a scene needs are required)
OPTIONAL_BUNDLE_KEYS = ("drag_ratio", "sliding_friction")
#: the groups every scene takes (a scene whose model ignores it refuses it: scene_model)
EVERY_SCENE_KEYS = ("sliding_friction",)


def bundle_keys(needs: Iterable[str]) -> tuple[str, ...]:
    """The [bundle] keys of a scene that needs ``needs``."""
    needs = set(needs)
    return tuple(k for k in BUNDLE_KEYS if k in needs or k in EVERY_SCENE_KEYS)


DIMENSIONAL_KEYS = ("E", "a", "k", "kappa_e", "zeta_perp", "zeta_par", "L", "omega")
NUMERICS = {"N": 80, "rtol": 1e-6, "atol": 1e-8, "method": "auto", "grid": "auto",
            "grading": None, "error_estimate": False}
OUTPUT_KEYS = ("frames", "interval", "observables", "file")
TABLES = ("bundle", "scene", "numerics", "output")


class SceneFileError(ValueError):
    """A scene file is invalid; the message names the file and the key."""


@dataclass
class SceneSpec:
    """Everything a scene file says: inputs of :func:`counterbend.nonlinear.simulate`."""

    params: BundleParameters
    scene: Scene
    N: int
    rtol: float
    atol: float
    method: str
    n_frames: int | None
    frame_interval: float | None
    observables: tuple
    output: str | None
    text: str
    path: str
    grid: str = "auto"
    grading: float | None = None
    error_estimate: bool = False

    def simulate_kwargs(self) -> dict[str, Any]:
        """The file's options as keyword arguments of :func:`counterbend.nonlinear.simulate`."""
        return dict(N=self.N, rtol=self.rtol, atol=self.atol, method=self.method,
                    grid=self.grid, grading=self.grading,
                    error_estimate=self.error_estimate,
                    n_frames=self.n_frames if self.n_frames is not None else 101,
                    frame_interval=self.frame_interval, observables=self.observables)


class KeyReader:
    """Reads the tables of a TOML input file, turning every problem into a one-line
    SceneFileError that names the file, the table and the key (shared by sweep files)."""

    def __init__(self, path: str):
        self.path = os.fspath(path)

    def fail(self, where: str, msg: str) -> NoReturn:
        """Raise the one-line SceneFileError ``"<file>: <where>: <msg>"``."""
        msg = " ".join(str(msg).split())              # always one line
        raise SceneFileError(f"{self.path}: {where}: {msg}")

    def check_keys(self, table: str, data: Mapping[str, Any], allowed: Iterable[str],
                   why: Optional[Callable[[str], Optional[str]]] = None) -> None:
        """Refuse keys of ``table`` outside ``allowed`` (naming the closest allowed one)."""
        for key in data:
            if key not in allowed:
                close = difflib.get_close_matches(key, list(allowed), n=1, cutoff=0.6)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                allowed_txt = ", ".join(allowed) if allowed else "none"
                extra = f" ({why(key)})" if why and why(key) else ""
                self.fail(f"[{table}] {key}", f"unknown key{extra}{hint} (allowed: {allowed_txt})")

    def number(self, where: str, value: object, integer: bool = False) -> float:
        """``value`` as a number (an integer with ``integer``), else a one-line error at
        ``where``."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            kind = "an integer" if integer else "a number"
            self.fail(where, f"expected {kind}, got {type(value).__name__} {value!r}")
        if integer and not isinstance(value, int):
            self.fail(where, f"expected an integer, got {value!r}")
        if isinstance(value, int) and not -2**63 <= value < 2**63:
            self.fail(where, f"expected a 64-bit integer (TOML), got {len(str(value))} digits")
        if not math.isfinite(value):
            self.fail(where, f"expected a finite number, got {value!r}")
        return value

    def string(self, where: str, value: object, choices: Optional[Sequence[str]] = None) -> str:
        """``value`` as a string (one of ``choices`` if given), else a one-line error at
        ``where``."""
        if not isinstance(value, str):
            self.fail(where, f"expected a string, got {type(value).__name__} {value!r}")
        if choices is not None and value not in choices:
            close = difflib.get_close_matches(value, list(choices), n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            self.fail(where, f"expected one of {', '.join(map(repr, choices))}, got {value!r}{hint}")
        return value


def _scene_value(reader, where, field, value):
    """Convert one TOML value to the scene field's Python value."""
    default = field.default if field.default is not dataclasses.MISSING else None
    if field.name == "initial":           # Relaxation: {mode, amplitude} | {arc} | [angles]
        if isinstance(value, dict):
            if set(value) == {"mode", "amplitude"}:
                return ("mode", reader.number(where + ".mode", value["mode"], integer=True),
                        reader.number(where + ".amplitude", value["amplitude"]))
            if set(value) == {"arc"}:
                return ("arc", reader.number(where + ".arc", value["arc"]))
            reader.fail(where, "expected {mode = n, amplitude = A}, {arc = curvature} or an "
                               f"array of segment angles, got keys {sorted(value)}")
        if isinstance(value, list):
            return np.array([reader.number(f"{where}[{i}]", v) for i, v in enumerate(value)], float)
        reader.fail(where, f"expected a table or an array, got {type(value).__name__} {value!r}")
    if isinstance(default, str):
        return reader.string(where, value)
    if isinstance(default, tuple) or isinstance(value, list):
        if not isinstance(value, list):
            reader.fail(where, f"expected an array of numbers, got {type(value).__name__} {value!r}")
        return tuple(reader.number(f"{where}[{i}]", v) for i, v in enumerate(value))
    if isinstance(default, bool):
        if not isinstance(value, bool):
            reader.fail(where, f"expected true or false, got {value!r}")
        return value
    if isinstance(default, (int, float)) or default is None:
        return reader.number(where, value)
    return value


def _table_value(reader, table, data, table_class, params):
    """A scene's own table (``Scene.tables``) as its dataclass: numbers key by key, its
    own checks' errors naming the key; or, as ``[<table>.dimensional]``, from dimensional
    values with the bundle's (``table_class.from_dimensional(..., bundle=params)``)."""
    if "dimensional" in data:
        return _dimensional_table(reader, table, data, table_class, params)
    known = [f.name for f in dataclasses.fields(table_class) if f.init]
    reader.check_keys(table, data, known)
    for f in dataclasses.fields(table_class):
        if f.init and f.default is dataclasses.MISSING and f.name not in data:
            reader.fail(f"[{table}] {f.name}", "missing key")
    vals = {k: reader.number(f"[{table}] {k}", v) for k, v in data.items()}
    try:
        return table_class(**vals)
    except (ValueError, TypeError) as exc:
        key = next((k for k in vals if str(exc).split()[0].rstrip(":") == k), None)
        _wrap(reader, f"[{table}] {key}" if key else f"[{table}]", exc)


def _dimensional_table(reader, table, data, table_class, params):
    where = f"[{table}.dimensional]"
    other = [k for k in data if k != "dimensional"]
    if other:
        reader.fail(f"[{table}] {other[0]}", f"give either the groups in [{table}] or the "
                                             f"dimensional values in {where}, not both")
    dim = data["dimensional"]
    if not isinstance(dim, dict):
        reader.fail(where, "expected a table")
    make = getattr(table_class, "from_dimensional", None)
    if make is None:
        reader.fail(where, f"[{table}] takes no dimensional values")
    if not params.dimensional:
        reader.fail(where, "needs the bundle's dimensional inputs ([bundle.dimensional])")
    known = [k for k in inspect.signature(make).parameters if k != "bundle"]
    reader.check_keys(f"{table}.dimensional", dim, known)
    for k in known:
        if k not in dim:
            reader.fail(f"{where} {k}", "missing key")
    vals = {k: reader.number(f"{where} {k}", v) for k, v in dim.items()}
    try:
        return make(**vals, bundle=params)
    except (ValueError, TypeError) as exc:
        key = next((k for k in vals if str(exc).split()[0].rstrip(":") == k), None)
        name = str(exc).split()[0] if key is None and str(exc) else None
        _wrap(reader, f"{where} {key}" if key else f"[{table}] {name}" if name in
              [f.name for f in dataclasses.fields(table_class)] else where, exc)


def _wrap(reader, where, exc):
    msg = str(exc)
    key = where.rsplit(" ", 1)[-1]
    for head in (key + ": ", key + " "):  # "[bundle] mu: mu must be ..." names mu once
        if msg.startswith(head) and not msg.startswith(key + " = "):
            msg = msg[len(head):]
            break
    reader.fail(where, msg)


def read_input_text(path: Union[str, os.PathLike[str]], what: str,
                    error: Optional[type[Exception]] = None) -> str:
    """The text of an input file, which must be UTF-8 (TOML requires it); an unreadable
    or undecodable file raises ``error`` (default SceneFileError) naming it, ``what`` it
    is and, if not UTF-8, the offset of the first bad byte (:func:`.userfiles.decode_text`)."""
    error = error or SceneFileError
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise error(f"{os.fspath(path)}: cannot read the {what} ({exc.strerror})") from None
    try:
        return decode_text(raw, os.fspath(path), what)
    except NotUTF8 as exc:
        raise error(str(exc)) from None


def load_scene_file(path: Union[str, os.PathLike[str]]) -> SceneSpec:
    """Parse and validate a scene file (TOML; nothing runs).

    Parameters
    ----------
    path : str or os.PathLike
        The scene file: tables ``[bundle]`` (the dimensionless groups, or dimensional
        inputs with ``units``), ``[scene]`` (``kind`` and the scene's fields),
        ``[numerics]`` and ``[output]``; ``counterbend scenes`` lists the shipped ones.

    Returns
    -------
    SceneSpec
        The bundle, the scene and the options: ``simulate(spec.params, spec.scene,
        **spec.simulate_kwargs())`` runs it (``counterbend run FILE`` does, and writes
        its trajectory file).

    Raises
    ------
    SceneFileError
        A ValueError of one line naming the file, the table and key, and the allowed
        values (an unknown key: the closest known one).

    Examples
    --------
    >>> from counterbend.nonlinear import load_scene_file, simulate
    >>> from counterbend.nonlinear.scenefile import example_dir
    >>> spec = load_scene_file(example_dir() / "relaxation.toml")
    >>> spec.scene.kind, spec.N, spec.params.mu
    ('relaxation', 80, 100.0)
    >>> kw = dict(spec.simulate_kwargs(), N=20, n_frames=3)          # a coarse look
    >>> simulate(spec.params, spec.scene, **kw).status
    'complete'
    """
    return load_scene_text(read_input_text(path, "scene file"), os.fspath(path))


def load_scene_text(text: str, name: str) -> SceneSpec:
    """Parse and validate scene-file text (as :func:`load_scene_file`, from a string).

    Parameters
    ----------
    text : str
        The TOML text of a scene file.
    name : str
        A path or label that prefixes every error message.

    Returns
    -------
    SceneSpec
        As :func:`load_scene_file`'s.

    Examples
    --------
    >>> from counterbend.nonlinear.scenefile import load_scene_text
    >>> spec = load_scene_text('''
    ... [bundle]
    ... mu = 100.0
    ... gamma = 0.5
    ... [scene]
    ... kind = "relaxation"
    ... initial = { mode = 1, amplitude = 0.5 }
    ... duration = 0.01
    ... ''', "relax.toml")
    >>> spec.scene.duration, spec.params.gamma
    (0.01, 0.5)
    """
    reader = KeyReader(name)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneFileError(f"{reader.path}: not valid TOML: {exc}") from None
    return parse_scene(data, reader, text)


def parse_scene(data, reader, text=""):   # untyped: TOML values are checked key by key
    """A :class:`SceneSpec` from parsed scene-file ``data`` (TOML tables), checked key by key
    (errors through ``reader``)."""
    scene_tables = {t for c in scene_classes().values() for t in c.tables}
    reader.check_keys("file", data, TABLES + tuple(sorted(scene_tables - set(TABLES))))
    for t in (*TABLES, *sorted(scene_tables)):
        if t in data and not isinstance(data[t], dict):
            reader.fail(f"[{t}]", f"expected a table, got {type(data[t]).__name__}")
    # -- scene -------------------------------------------------------------
    sc = dict(data.get("scene", {}))
    if "kind" not in sc:
        reader.fail("[scene] kind", f"missing key (one of {', '.join(_known_kinds())})")
    try:
        kinds = _known_kinds()
        cls = scene_class(reader.string("[scene] kind", sc.pop("kind"), kinds))
    except ValueError as exc:
        if isinstance(exc, SceneFileError):
            raise
        reader.fail("[scene] kind", str(exc))
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    for t in sorted(scene_tables):
        if t in data and t not in cls.tables:
            takers = ", ".join(sorted(k for k, c in scene_classes().items() if t in c.tables))
            reader.fail(f"[{t}]", f"the {cls.kind} scene takes no [{t}] table (scenes that "
                                  f"do: {takers})")
    reader.check_keys("scene", {k: v for k, v in sc.items() if k not in cls.tables},
                      tuple(f for f in fields if f not in cls.tables))
    for t in cls.tables:
        if t in sc:
            reader.fail(f"[scene] {t}", f"give the {t} as the table [{t}]")
    for name, f in fields.items():
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING \
                and name not in sc and name not in cls.tables:
            reader.fail(f"[scene] {name}", f"missing key (required by a {cls.kind} scene)")
    kwargs = {k: _scene_value(reader, f"[scene] {k}", fields[k], v) for k, v in sc.items()}
    for t in cls.tables:
        if t not in data and fields[t].default is dataclasses.MISSING and \
                fields[t].default_factory is dataclasses.MISSING:
            reader.fail(f"[{t}]", f"missing table (required by a {cls.kind} scene)")
    # -- bundle (before the scene is made: a scene's table may be dimensional) ----------
    needs = tuple(cls.needs)
    b = dict(data.get("bundle", {}))
    dim = b.pop("dimensional", None)
    allowed_b = bundle_keys(needs)

    def why_not(key):
        if key in BUNDLE_KEYS:
            return f"a {cls.kind} scene does not use {key}"
        return None

    if dim is not None:
        if not isinstance(dim, dict):
            reader.fail("[bundle.dimensional]", "expected a table")
        if b:
            reader.fail(f"[bundle] {next(iter(b))}", "give either the dimensionless groups in "
                        "[bundle] or the dimensional quantities in [bundle.dimensional], not both")
        allowed_d = tuple(k for k in DIMENSIONAL_KEYS if k != "omega" or "Sp" in needs)
        reader.check_keys("bundle.dimensional", dim, allowed_d + ("units",),
                          lambda k: "an unactuated scene has no frequency" if k == "omega" else None)
        vals = {}
        if "units" in dim:
            vals["units"] = reader.string("[bundle.dimensional] units", dim.pop("units"),
                                          tuple(UNIT_SYSTEMS))
        for k in allowed_d:
            if k not in dim:
                reader.fail(f"[bundle.dimensional] {k}", "missing key")
            v = dim[k]
            if k == "kappa_e" and (v == "inf" or (isinstance(v, float) and v == math.inf)):
                vals[k] = math.inf
            else:
                vals[k] = reader.number(f"[bundle.dimensional] {k}", v)
        try:
            params = BundleParameters.from_dimensional(**vals)
        except ValueError as exc:
            key = next((k for k in vals if str(exc).split()[0].rstrip(":") == k), None)
            _wrap(reader, f"[bundle.dimensional] {key}" if key else "[bundle.dimensional]", exc)
    else:
        reader.check_keys("bundle", b, allowed_b, why_not)
        for k in allowed_b:
            if k not in OPTIONAL_BUNDLE_KEYS and k not in b:
                reader.fail(f"[bundle] {k}", f"missing key (required by a {cls.kind} scene)")
        vals = {k: reader.number(f"[bundle] {k}", v) for k, v in b.items()}
        try:
            params = BundleParameters(**vals)
        except ValueError as exc:
            key = next((k for k in vals if str(exc).split()[0].rstrip(":") == k), None)
            _wrap(reader, f"[bundle] {key}" if key else "[bundle]", exc)
    # -- the scene's own tables, then the scene ----------------------------
    for t, table_class in cls.tables.items():
        if t in data:
            kwargs[t] = _table_value(reader, t, data[t], table_class, params)
    try:
        scene = cls(**kwargs)
    except (ValueError, TypeError) as exc:
        key = next((k for k in kwargs if str(exc).split()[0] == k), None)
        _wrap(reader, f"[scene] {key}" if key else "[scene]", exc)
    # -- numerics ----------------------------------------------------------
    num = dict(NUMERICS)
    given = data.get("numerics", {})
    reader.check_keys("numerics", given, tuple(NUMERICS))
    for k, v in given.items():
        if k == "method":
            num[k] = reader.string("[numerics] method", v, METHODS)
        elif k == "grid":
            num[k] = reader.string("[numerics] grid", v, GRIDS)
        elif k == "error_estimate":
            if not isinstance(v, bool):
                reader.fail("[numerics] error_estimate", f"expected true or false, got {v!r}")
            num[k] = v
        else:
            num[k] = reader.number(f"[numerics] {k}", v, integer=(k == "N"))
    try:
        check_numerics(num["N"], num["rtol"], num["atol"], num["method"], num["grid"],
                       num["grading"])
    except InputError as exc:
        _wrap(reader, f"[numerics] {exc.key}", exc)
    # -- output ------------------------------------------------------------
    out = data.get("output", {})
    reader.check_keys("output", out, OUTPUT_KEYS)
    if "frames" in out and "interval" in out:
        reader.fail("[output] interval", "give either frames or interval, not both")
    n_frames = reader.number("[output] frames", out["frames"], integer=True) if "frames" in out else None
    if n_frames is not None and n_frames < 2:
        reader.fail("[output] frames", f"must be an integer >= 2, got {n_frames}")
    interval = reader.number("[output] interval", out["interval"]) if "interval" in out else None
    if interval is not None and not (math.isfinite(interval) and interval > 0):
        reader.fail("[output] interval", f"must be in (0, inf), got {number_text(interval, 0)}")
    obs = out.get("observables", list(OBSERVABLES))
    if not isinstance(obs, list):
        reader.fail("[output] observables", f"expected an array of strings, got {obs!r}")
    obs = tuple(reader.string(f"[output] observables[{i}]", o, OBSERVABLES) for i, o in enumerate(obs))
    if len(set(obs)) != len(obs):
        reader.fail("[output] observables", f"a name is repeated: {list(obs)}")
    initial = getattr(scene, "initial", None)
    if isinstance(initial, np.ndarray) and initial.size != num["N"]:
        reader.fail("[scene] initial", f"an array of segment angles needs N = {num['N']} "
                                       f"values ([numerics] N), got {initial.size}")
    span = scene.t_span[1] - scene.t_span[0]
    count = n_frames if interval is None else span / interval
    if count is not None and count > MAX_FRAMES:
        key = "[output] frames" if interval is None else "[output] interval"
        reader.fail(key, f"asks for {count:.3g} frames; at most {MAX_FRAMES:g} allowed")
    file = reader.string("[output] file", out["file"]) if "file" in out else None
    if file is not None:
        if not file.strip():
            reader.fail("[output] file", "must name a file, got an empty string")
        if os.path.exists(reader.path) and os.path.realpath(file) == os.path.realpath(reader.path):
            reader.fail("[output] file", f"is the scene file itself ({file!r}); name another file")
    # cross-checks of simulate() (Sp against N, frames kept in memory), named by key
    try:
        check_inputs(params, scene, num["N"], n_frames if interval is None else None,
                      num["rtol"], num["atol"], num["method"], interval, num["grid"],
                      num["grading"])
    except InputError as exc:
        where = {"Sp": "[bundle.dimensional] omega" if dim is not None else "[bundle] Sp",
                 "n_frames": "[output] frames", "frame_interval": "[output] interval"}
        if "." in exc.key:                # a scene table's field: "motors.activity: ..."
            table, key = exc.key.split(".", 1)
            msg = str(exc)[len(exc.key) + 2:]
            given = data.get(table)
            if isinstance(given, dict) and isinstance(given.get("dimensional"), dict):
                # the groups came from [table.dimensional]: name the input the user gave
                cls = getattr(scene, "tables", {}).get(table)
                source = getattr(cls, "dimensional_sources", {}).get(key)
                if source:
                    _wrap(reader, f"[{table}.dimensional] {source[0]}",
                          f"gives {key} = {source[1]}: {msg}")
            _wrap(reader, f"[{table}] {key}", msg)
        _wrap(reader, where.get(exc.key, f"[numerics] {exc.key}"), exc)
    if num["error_estimate"]:
        try:
            check_error_estimate(params, scene, Numerics(N=num["N"], rtol=num["rtol"],
                                                         atol=num["atol"], method=num["method"],
                                                         grid=num["grid"],
                                                         grading=num["grading"],
                                                         error_estimate=True))
        except InputError as exc:
            _wrap(reader, "[numerics] error_estimate", exc)
    return SceneSpec(params=params, scene=scene, N=num["N"], rtol=float(num["rtol"]),
                     atol=float(num["atol"]), method=num["method"],
                     error_estimate=bool(num["error_estimate"]),
                     n_frames=n_frames if interval is None else None, frame_interval=interval,
                     observables=obs, output=file, text=text, path=reader.path,
                     grid=num["grid"], grading=num["grading"])


def _known_kinds():
    first = ("actuation", "relaxation", "probe", "transverse")
    kinds = scene_classes()
    return tuple(k for k in first if k in kinds) + tuple(k for k in kinds if k not in first)


# ---------------------------------------------------------------------------
# shipped example scenes
# ---------------------------------------------------------------------------
def example_dir() -> Traversable:
    """The folder of the shipped scene files (``counterbend scenes NAME --copy .``)."""
    from importlib.resources import files
    return files("counterbend.nonlinear") / "examples"


def examples() -> dict[str, tuple[str, str]]:
    """``{name: (description, text)}`` of the shipped scenes (first comment line = description)."""
    out = {}
    for entry in sorted(example_dir().iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            text = entry.read_text()
            first = text.splitlines()[0].lstrip("# ").strip() if text else ""
            out[entry.name[:-5]] = (first, text)
    return out


DEFAULT_SCENE = "actuation"
