"""The per-frame field registry: every array a run records per output frame, declared once.

A field is declared by what produces it, as a :class:`FrameField` (its name, its
dimensions per frame, the physical quantity it is, a one-line description, its H5MD
path) inside a :class:`FrameGroup` (an *observable*: the fields computed together from
one state, and how).  Everything else derives from the declarations:

* the frames a run records (:func:`record_block`, the block compute entry point),
* the trajectory file's datasets, paths, shapes and ``unit`` attributes (``h5md``),
  and the reader (``h5md.load``, restarts, files of older writers),
* ``SimulationResult`` (each field an attribute; None when not recorded), its physical
  units (``DimensionalResult``: ``units.py`` converts by the field's quantity),
  ``to_xarray`` (dimensions, ``units`` and ``long_name``) and the plots.

Who declares what: the model's generic fields (segment angles, joint positions, sliding,
the elastic energies, the fluid's load) are declared below; a scene's own fields by its
scene (the free swimmer's head pose and net load: ``scenes/swimmer.py``); a term's by its
term.  This module imports nothing of the package but ``units``, so any layer (terms
included) may declare fields.

A new field is one declaration, e.g. the motors' bound fractions::

    frame_group("motors", lambda model, t, y: model.motor_frame(t, y), (
        FrameField("n_plus", ("s",), "dimensionless", "bound fraction of the plus motors"),
        FrameField("n_minus", ("s",), "dimensionless", "bound fraction of the minus motors"),
        FrameField("motor_power", (), "power", "power of the motors")),
        "the dynein motors' state", selectable=False)       # recorded by the motor scenes

and a scene records it by naming the group in its ``frame_observables``.  An energy of a
new term joins the ``energies`` group with ``add_frame_field("energies",
FrameField("energy_<name>", (), "energy", ...))``: the group records each energy that
:meth:`Model.energy_terms` reports under ``<name>`` (0 for a model without that term).

Computing: :meth:`FrameGroup.compute_block` takes a block of frames, times ``t`` (M,) and
states (M, n), and returns one (M, ...) array per field.  The per-frame Python
implementation (``frame``: one state to its values, calling the model's diagnostic
methods) is the first implementation behind it; a group's ``block`` (e.g. compiled over
the whole block) replaces it when given, and must return the same arrays.
"""
from __future__ import annotations

from contextvars import ContextVar
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Callable, Iterable, Mapping, Optional, Sequence, Union

import numpy as np

from .units import QUANTITIES, simulator_unit

if TYPE_CHECKING:                      # the model is a layer above (it may declare fields)
    from .model import Model

__all__ = ["ALWAYS", "DIMENSIONS", "OBSERVABLES", "PLOTS", "BlockFunction", "FrameField",
           "FrameFunction", "FrameGroup", "add_frame_field", "frame_field", "frame_fields",
           "frame_group", "frame_groups", "record_block", "recorded_fields",
           "selectable_observables", "set_block", "shared_block_data"]

#: the per-frame dimensions (also the xarray dimension names): their size for N segments
DIMENSIONS: dict[str, Callable[[int], int]] = {
    "s": lambda N: N,              # segments (angles at the segment midpoints)
    "joint": lambda N: N + 1,      # joints r_0 .. r_N
    "xy": lambda N: 2,             # components in the plane
    "head": lambda N: 1,           # the swimmer's head (one rigid body)
}

#: the pictures' panels a field may ask for, and the per-frame dims each draws
PLOTS: dict[str, tuple[tuple[str, ...], ...]] = {
    "": (), "kymograph": (("s",), ("joint",)), "timeseries": ((), ("xy",))}

#: one frame's values: field name -> value (array-like of the field's shape)
FrameValues = Mapping[str, Union[float, np.ndarray]]
#: (model, t, state) -> the group's values at that frame
FrameFunction = Callable[["Model", float, np.ndarray], FrameValues]
#: (model, t (M,), states (M, n)) -> {field: (M, ...) array}
BlockFunction = Callable[["Model", np.ndarray, np.ndarray], dict[str, np.ndarray]]


@dataclass(frozen=True)
class FrameField:
    """One per-frame array.

    name : attribute of the result, dataset name (``observables/<name>``), xarray variable
    dims : its dimensions per frame, from :data:`DIMENSIONS` (() for a scalar per frame)
    quantity : what it is physically, a quantity of ``units.py`` ("angle", "length",
        "sliding", "energy", "force", "torque", ...): its unit in the simulator's units
        (the file's ``unit`` attribute) and its conversion to physical units
    description : one line (xarray ``long_name``; ``physical_description`` instead in
        physical units when the wording depends on them, e.g. Delta/a against Delta)
    path : H5MD group of the field (default ``observables/<name>``; the particles groups
        hold positions)
    plot : the pictures' extra panel for it (``plot_trajectory``): "kymograph" (a field
        per segment or joint: a panel of the kymograph sheet), "timeseries" (a scalar or
        (x, y) per frame: a panel of the time-series sheet), or "" (none; the fields the
        sheets draw anyway, and the round-off checks)
    group : the observable it belongs to (set by :func:`frame_group`)
    """

    name: str
    dims: tuple[str, ...]
    quantity: str
    description: str
    path: Optional[str] = None
    physical_description: Optional[str] = None
    plot: str = ""
    group: str = ""

    def __post_init__(self) -> None:
        unknown = [d for d in self.dims if d not in DIMENSIONS]
        if unknown:
            raise ValueError(f"frame field {self.name!r}: dims must be names from "
                             f"{sorted(DIMENSIONS)}, got {unknown}")
        if self.plot not in PLOTS or (self.plot and self.dims not in PLOTS[self.plot]):
            raise ValueError(f"frame field {self.name!r}: plot must be one of "
                             f"{sorted(PLOTS)} for dims in {PLOTS.get(self.plot, ())}, "
                             f"got {self.plot!r} with dims {self.dims}")
        if self.quantity not in QUANTITIES:
            raise ValueError(f"frame field {self.name!r}: quantity must be one of "
                             f"{sorted(QUANTITIES)}, got {self.quantity!r}")

    def shape(self, N: int) -> tuple[int, ...]:
        """One frame's shape for N segments."""
        return tuple(DIMENSIONS[d](int(N)) for d in self.dims)

    @property
    def h5md_path(self) -> str:
        """The H5MD group holding ``step``, ``time`` and ``value``."""
        return self.path or f"observables/{self.name}"

    def unit(self, is_driven: bool = True) -> str:
        """Its unit in the simulator's units (the file's ``unit`` attribute), for a scene
        whose time unit is 1/omega (``is_driven``) or zeta_perp L^4/E."""
        return simulator_unit(self.quantity, is_driven)

    def long_name(self, physical: bool = False) -> str:
        """The description, in the wording of simulator or physical units."""
        if physical and self.physical_description:
            return self.physical_description
        return self.description


@dataclass(frozen=True)
class FrameGroup:
    """An observable: fields computed together from one state.

    frame : (model, t, state) -> {field name: value}, the per-frame implementation
        (it may return more names than the group's fields; those are ignored)
    selectable : a generic observable every model computes, which a run may ask for
        (``observables=...``); False for one recorded always (``theta``) or only where
        its producer is (a scene's ``frame_observables``)
    block : optional (model, t (M,), states (M, n)) -> {field: (M, ...) array}, the whole
        block at once (compiled); the same arrays as the frame loop
    """

    name: str
    fields: tuple[FrameField, ...]
    frame: FrameFunction
    description: str
    selectable: bool = True
    block: Optional[BlockFunction] = None

    def compute_block(self, model: "Model", t: np.ndarray, states: np.ndarray
                      ) -> dict[str, np.ndarray]:
        """The group's fields at the frames ``t`` (M,) of ``states`` (M, n): one
        (M, *shape) float array per field."""
        if self.block is not None:
            return self.block(model, t, states)
        rows = [self.frame(model, float(tk), y) for tk, y in zip(t, states)]
        return {f.name: np.array([r[f.name] for r in rows]) for f in self.fields}


_GROUPS: dict[str, FrameGroup] = {}


def frame_group(name: str, frame: FrameFunction, fields: Sequence[FrameField],
                description: str, selectable: bool = True,
                block: Optional[BlockFunction] = None) -> FrameGroup:
    """Declare an observable and its fields (once, by their producer); returns it.

    Declaring a name again replaces that group (a module reloaded); a field name already
    declared by another group is refused."""
    fields = tuple(replace(f, group=name) for f in fields)
    for f in fields:
        other = _owner(f.name)
        if other is not None and other != name:
            raise ValueError(f"frame field {f.name!r} of {name!r} is already declared by "
                             f"the observable {other!r}")
    if len({f.name for f in fields}) != len(fields):
        raise ValueError(f"observable {name!r} declares a field twice")
    group = FrameGroup(name, fields, frame, description, selectable, block)
    _GROUPS[name] = group
    return group


def add_frame_field(group: str, new: FrameField) -> FrameField:
    """Declare one more field of an existing observable (e.g. the energy of a new term
    in ``energies``); returns it.  Declaring the same name again replaces it."""
    old = _GROUPS[group]
    other = _owner(new.name)
    if other is not None and other != group:
        raise ValueError(f"frame field {new.name!r} is already declared by the observable "
                         f"{other!r}")
    new = replace(new, group=group)
    kept = tuple(f for f in old.fields if f.name != new.name)
    at = [f.name for f in old.fields].index(new.name) if len(kept) < len(old.fields) else len(kept)
    _GROUPS[group] = replace(old, fields=kept[:at] + (new,) + kept[at:])
    return new


def set_block(group: str, block: Optional[BlockFunction]) -> FrameGroup:
    """Give the observable ``group`` its block form (the compiled whole-block computation
    of a layer above this one, e.g. the generic observables': ``_observables``); returns
    the group."""
    _GROUPS[group] = replace(_GROUPS[group], block=block)
    return _GROUPS[group]


def _owner(name: str) -> Optional[str]:
    for g in _GROUPS.values():
        if any(f.name == name for f in g.fields):
            return g.name
    return None


def frame_groups() -> dict[str, FrameGroup]:
    """Every declared observable by name, in declaration order."""
    return dict(_GROUPS)


def selectable_observables() -> tuple[str, ...]:
    """The observables a run may ask for (``observables=...``), declared so far: the
    generic ones of :data:`OBSERVABLES` and any declared later with ``selectable``."""
    return tuple(n for n, g in _GROUPS.items() if g.selectable)


def frame_fields(observables: Optional[Iterable[str]] = None) -> tuple[FrameField, ...]:
    """The fields of ``observables`` (names of groups, in that order; None: every
    declared field), each group's fields in declaration order."""
    names = list(_GROUPS) if observables is None else list(observables)
    unknown = [n for n in names if n not in _GROUPS]
    if unknown:
        raise ValueError(f"observables must be names from {sorted(_GROUPS)}, got {unknown}")
    return tuple(f for n in names for f in _GROUPS[n].fields)


def frame_field(name: str) -> FrameField:
    """The declared field ``name`` (KeyError naming the declared ones otherwise)."""
    for g in _GROUPS.values():
        for f in g.fields:
            if f.name == name:
                return f
    raise KeyError(f"no frame field {name!r}; declared: "
                   f"{', '.join(f.name for f in frame_fields())}")


def recorded_fields(observables: Iterable[str]) -> tuple[str, ...]:
    """Names of the fields a run with ``observables`` records (``theta`` first)."""
    return tuple(f.name for f in frame_fields(ALWAYS + tuple(o for o in observables
                                                             if o not in ALWAYS)))


def record_block(model: "Model", t: np.ndarray, states: np.ndarray,
                 observables: Iterable[str]) -> dict[str, np.ndarray]:
    """Every recorded field (``theta`` and those of ``observables``) at the frames ``t``
    (M,) of ``states`` (M, n): the block compute entry point of the recording."""
    t = np.asarray(t, float)
    states = np.asarray(states, float)
    out: dict[str, np.ndarray] = {}
    names = ALWAYS + tuple(o for o in observables if o not in ALWAYS)
    token = _SHARED.set({"observables": names})     # one block's, for its block= forms
    try:
        for name in names:
            out.update(_GROUPS[name].compute_block(model, t, states))
    finally:
        _SHARED.reset(token)
    return out


_SHARED: ContextVar[Optional[dict]] = ContextVar("counterbend_block_shared", default=None)


def shared_block_data() -> dict:
    """A dict the groups of the block being computed share (a fresh one per
    :func:`record_block` call, e.g. what several ``block=`` forms need, computed once;
    ``"observables"``: the names of the groups the block records); outside a record_block
    call, a new empty dict each time."""
    shared = _SHARED.get()
    return {} if shared is None else shared


# ---------------------------------------------------------------------------
# the model's generic fields (every model computes them)
# ---------------------------------------------------------------------------
def _theta(model: "Model", t: float, y: np.ndarray) -> FrameValues:
    return {"theta": np.array(model.angles(y), dtype=float)}


def _positions(model: "Model", t: float, y: np.ndarray) -> FrameValues:
    return {"positions": model.joint_positions(t, y)}


def _sliding(model: "Model", t: float, y: np.ndarray) -> FrameValues:
    d, d0 = model.sliding(t, y)
    return {"sliding": d, "basal_sliding": d0}


#: the energies group records each energy the terms report by name (energy_<name>)
ENERGY_PREFIX = "energy_"


def _energies(model: "Model", t: float, y: np.ndarray) -> FrameValues:
    e = model.energy_terms(t, y)
    return {f.name: e.get(f.name[len(ENERGY_PREFIX):], 0.0) for f in _GROUPS["energies"].fields}


def _fluid(model: "Model", t: float, y: np.ndarray) -> FrameValues:
    force, torque = model.fluid_load(t, y)
    return {"fluid_force": force, "fluid_torque": torque}


frame_group("theta", _theta, (
    FrameField("theta", ("s",), "angle", "tangent angle"),),
    "segment angles at the segment midpoints (always recorded)", selectable=False)
frame_group("positions", _positions, (
    FrameField("positions", ("joint", "xy"), "length", "joint positions",
               path="particles/bundle/position"),),
    "joint positions r_0 .. r_N")
frame_group("sliding", _sliding, (
    FrameField("sliding", ("s",), "sliding", "sliding Delta/a",
               physical_description="sliding Delta"),
    FrameField("basal_sliding", (), "sliding", "basal sliding")),
    "sliding Delta_i/a per segment and the basal sliding Delta_0/a")
frame_group("energies", _energies, (
    FrameField("energy_bending", (), "energy", "bending energy"),
    FrameField("energy_sliding", (), "energy", "cross-linker energy"),
    FrameField("energy_basal", (), "energy", "basal spring energy"),
    FrameField("energy_load", (), "energy", "load potential -F.r_p")),
    "the terms' energies (bending, cross-links, basal spring) and the external load's "
    "potential -F.r_p: energy + energy_load never increases for a fixed base")
frame_group("fluid", _fluid, (
    FrameField("fluid_force", ("xy",), "force", "fluid force on the bundle"),
    FrameField("fluid_torque", (), "torque", "fluid torque about the base")),
    "total force of the fluid on the bundle and its torque about the base joint")

#: observables recorded in every run
ALWAYS = ("theta",)
#: the optional generic observables a run may record (every model computes them)
OBSERVABLES = selectable_observables()
