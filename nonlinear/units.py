"""Physical units: the scales that turn the simulator's dimensionless numbers into metres,
seconds and newtons (or micrometres and piconewtons), and warnings for parameters that
land on a boundary of what the model or the discretisation resolves.

The simulator works in units of the length L, the bending stiffness E and a time unit
that depends on the scene (1/omega for driven scenes, zeta_perp L^4 / E otherwise), so

    length        L                 (positions, arclength, base displacement)
    time          1/omega  or  zeta_perp L^4 / E
    force         E / L^2           (fluid force, probe force)
    energy        E / L             (elastic energies, load potential)
    torque        E / L             (fluid torque about the base)
    sliding       a                 (Delta/a -> Delta)
    curvature     1 / L

and the period-averaged propulsive force of the paper (Coy & Gadelha 2017, Eq. for
F_x bar; README "Sign of Upsilon_x")

    Fx_mean(fluid on bundle) = -(zeta_perp - zeta_par) (omega / 2 pi) sqrt(E / (omega zeta_perp)) Upsilon_x.

Dimensional inputs (``BundleParameters.from_dimensional``, ``[bundle.dimensional]``) are in
one of the unit systems of :data:`UNIT_SYSTEMS`; SI unless they say otherwise
(``units="um-s-pN"``).  Unit strings follow H5MD: space-separated factors with integer
exponents ("N m2", "pN s um-2").
"""
from __future__ import annotations

import math
import os
import sys
import warnings
from types import FrameType
from typing import Any, Mapping, Optional, Sequence, Union

__all__ = ["QUANTITIES", "ParameterWarning", "check_units", "driven", "factor", "input_units",
           "inputs_in", "outside_stacklevel", "parameter_warnings", "physical_unit", "propulsive_force_dimensional",
           "scale_of", "scales", "simulator_unit", "simulator_units", "unit_string",
           "warn_parameters", "write_unit_attributes"]

#: unit systems: per base dimension (length, time, force) the unit's name and the number
#: of such units in one SI unit (m, s, N)
UNIT_SYSTEMS = {
    "SI": {"length": ("m", 1.0), "time": ("s", 1.0), "force": ("N", 1.0)},
    "um-s-pN": {"length": ("um", 1e6), "time": ("s", 1.0), "force": ("pN", 1e12)},
}

#: dimensions of the quantities, as exponents of (force, length, time)
DIMENSIONS = {
    "length": (0, 1, 0),
    "time": (0, 0, 1),
    "frequency": (0, 0, -1),
    "force": (1, 0, 0),
    "energy": (1, 1, 0),
    "torque": (1, 1, 0),
    "curvature": (0, -1, 0),
    "bending_stiffness": (1, 2, 0),       # E, N m^2
    "crosslink_stiffness": (1, -2, 0),    # k, force per length per sliding, N m^-2
    "spring": (1, -1, 0),                 # kappa_e, N m^-1
    "drag": (1, -2, 1),                   # zeta_perp, zeta_par, N s m^-2
    "velocity": (0, 1, -1),               # the swimmer's speed
    "power": (1, 1, -1),                  # the swimmer's mean power
}

#: dimension of each dimensional input
INPUT_DIMENSIONS = {"E": "bending_stiffness", "a": "length", "k": "crosslink_stiffness",
                    "kappa_e": "spring", "zeta_perp": "drag", "zeta_par": "drag",
                    "L": "length", "omega": "frequency"}

#: SI names of the energy and torque units (both N m)
_SI_SPECIAL = {"energy": "J"}

#: the simulator's unit of each quantity a result carries ("{T}": the scene's time unit,
#: 1/omega or zeta_perp L^4/E); "angle" and "dimensionless" stay as they are in every
#: unit system
_SIMULATOR = {"angle": "rad", "dimensionless": "1", "length": "L", "time": "{T}",
              "force": "E/L^2", "energy": "E/L", "torque": "E/L", "curvature": "1/L",
              "sliding": "a", "velocity": "L/{T}", "frequency": "1/{T}", "power": "E/(L {T})"}
#: in the driven scenes' time unit 1/omega (as the trajectory files and results name them)
_DRIVEN = {"time": "1/omega", "velocity": "L omega", "frequency": "omega",
           "power": "E omega/L"}
#: every quantity a result or a frame field may be (:func:`scales` has all but the
#: unchanged "angle" and "dimensionless")
QUANTITIES = tuple(_SIMULATOR)


def simulator_unit(quantity: str, is_driven: bool = True) -> str:
    """The simulator's unit of ``quantity`` (H5MD unit string of the trajectory files),
    for a scene with time unit 1/omega (``is_driven``) or zeta_perp L^4/E."""
    if quantity not in _SIMULATOR:
        raise ValueError(f"quantity must be one of {', '.join(QUANTITIES)}, got {quantity!r}")
    if is_driven and quantity in _DRIVEN:
        return _DRIVEN[quantity]
    return _SIMULATOR[quantity].replace("{T}", "(zeta_perp L^4/E)" if quantity != "time"
                                        else "zeta_perp L^4/E")


def simulator_units(is_driven: bool = True) -> dict[str, str]:
    """{quantity: simulator unit} of every quantity (:func:`simulator_unit`)."""
    return {q: simulator_unit(q, is_driven) for q in QUANTITIES}


def physical_unit(quantity: str, units: str) -> str:
    """The unit of ``quantity`` in the unit system ``units``: the sliding Delta is a
    length; angles stay in rad, dimensionless numbers in 1."""
    if quantity == "angle":
        return "rad"
    if quantity == "dimensionless":
        return "1"
    return unit_string("length" if quantity == "sliding" else quantity, units)


def scale_of(quantity: str, scale_table: Mapping[str, float]) -> float:
    """The factor that converts ``quantity`` with the :func:`scales` table (1 for angles
    and dimensionless numbers, which every unit system shares)."""
    if quantity in ("angle", "dimensionless"):
        return 1.0
    return float(scale_table[quantity])


def check_units(units: Any, name: str = "units") -> str:
    """The unit system's name, or a ValueError naming the allowed ones."""
    if units not in UNIT_SYSTEMS:
        raise ValueError(f"{name} must be one of {', '.join(UNIT_SYSTEMS)}, got {units!r}")
    return units


def unit_string(quantity: str, units: str) -> str:
    """H5MD unit string of a quantity ("length", "force", ...) in a unit system."""
    check_units(units)
    if units == "SI" and quantity in _SI_SPECIAL:
        return _SI_SPECIAL[quantity]
    sys_ = UNIT_SYSTEMS[units]
    parts = []
    for base, e in zip(("force", "length", "time"), DIMENSIONS[quantity]):
        if e:
            parts.append(sys_[base][0] + ("" if e == 1 else str(e)))
    return " ".join(parts) or "1"


def factor(quantity: str, src: str, dst: str) -> float:
    """Multiply a value of ``quantity`` in unit system ``src`` by this to get it in ``dst``."""
    f = 1.0
    for base, e in zip(("force", "length", "time"), DIMENSIONS[quantity]):
        f *= (UNIT_SYSTEMS[dst][base][1] / UNIT_SYSTEMS[src][base][1]) ** e
    return f


def input_units(dimensional: Optional[Mapping[str, Any]]) -> str:
    """Unit system of a dict of dimensional inputs (SI when it does not say)."""
    return check_units((dimensional or {}).get("units") or "SI", "dimensional units")


def inputs_in(dimensional: Mapping[str, Any], units: str) -> dict[str, Optional[float]]:
    """The dimensional inputs (E, a, ..., omega) converted to ``units``."""
    src = input_units(dimensional)
    out = {}
    for key, q in INPUT_DIMENSIONS.items():
        v = dimensional.get(key)
        out[key] = None if v is None else float(v) * factor(q, src, units)
    return out


def _given(d: Mapping[str, Optional[float]], key: str) -> float:
    """The dimensional input ``key`` of ``d`` (ValueError naming it when absent)."""
    v = d.get(key)
    if v is None:
        raise ValueError(f"the dimensional inputs lack {key}")
    return float(v)


def driven(scene_or_needs: Union[Any, Sequence[str]]) -> bool:
    """True for scenes whose time unit is 1/omega (they need Sp)."""
    needs = getattr(scene_or_needs, "needs", scene_or_needs)
    return "Sp" in tuple(needs or ())


def scales(dimensional: Optional[Mapping[str, Any]], is_driven: bool,
           units: str = "SI") -> dict[str, float]:
    """Dimensional value of one simulator unit of each quantity, in ``units``.

    dimensional : the inputs dict of ``BundleParameters.dimensional``
    is_driven : time unit 1/omega (True) or zeta_perp L^4 / E (False)
    Returns {quantity: value} for length, time, force, energy, torque, curvature,
    "sliding" (the filament spacing a, which turns Delta/a into Delta), velocity,
    frequency (a rate) and power.
    """
    if not dimensional:
        raise ValueError("no dimensional inputs: give the bundle with "
                         "BundleParameters.from_dimensional(...) or [bundle.dimensional]")
    check_units(units)
    d = inputs_in(dimensional, units)
    E, L = _given(d, "E"), _given(d, "L")
    if is_driven:
        if d["omega"] is None:
            raise ValueError("a driven scene needs omega among the dimensional inputs")
        time = 1.0 / d["omega"]
    else:
        time = _given(d, "zeta_perp") * L ** 4 / E
    return {"length": L, "time": time, "force": E / L ** 2, "energy": E / L, "torque": E / L,
            "curvature": 1.0 / L, "sliding": _given(d, "a"), "velocity": L / time,
            "frequency": 1.0 / time, "power": E / L / time}


def propulsive_force_dimensional(upsilon_x: float, dimensional: Mapping[str, Any],
                                 units: str = "SI") -> float:
    """Period-averaged x-force of the fluid on the bundle from Upsilon_x, in ``units``:
    -(zeta_perp - zeta_par) (omega / 2 pi) sqrt(E / (omega zeta_perp)) Upsilon_x."""
    d = inputs_in(dimensional, units)
    om = d["omega"]
    if om is None:
        raise ValueError("the propulsive force needs omega among the dimensional inputs")
    zp = _given(d, "zeta_perp")
    return -(zp - _given(d, "zeta_par")) * om / (2 * math.pi) * math.sqrt(
        _given(d, "E") / (om * zp)) * float(upsilon_x)


# --------------------------------------------------------------------------- warnings
class ParameterWarning(UserWarning):
    """A parameter lands on a boundary of what the model or the discretisation resolves."""


#: gamma within this of 0 or 1 (but not on it) is warned about
GAMMA_EDGE = 1e-3
#: mu outside [MU_LOW, MU_HIGH] (mu = 0 excepted) is warned about
MU_LOW, MU_HIGH = 1e-3, 1e6
#: the penetration length L/Sp must span at least this many segments
SEGMENTS_PER_PENETRATION = 4.0


def _dim(params, *keys):
    d = params.dimensional or {}
    u = input_units(d) if d else "SI"
    parts = []
    for k in keys:
        v = d.get(k)
        if v is not None:
            parts.append(f"{k} = {float(v):.4g} {unit_string(INPUT_DIMENSIONS[k], u)}")
    return ", ".join(parts)


def parameter_warnings(params: Any, scene: Any = None, N: Optional[int] = None) -> list[str]:
    """One-line messages for parameters on a boundary, each naming the input that caused it.

    * gamma within 1e-3 of 0 or 1 (exactly 0 or 1 is a deliberate choice and not warned):
      with dimensional inputs, which of kappa_e and k L dominates;
    * mu in (0, 1e-3) (cross-links negligible: Euler-Bernoulli) or above 1e6;
    * Sp (driven scenes) with fewer than 4 segments per penetration length L/Sp at this N.
    """
    out = []
    dimensional = params.dimensional
    g = params.gamma
    if 0.0 < g < GAMMA_EDGE or 1.0 - GAMMA_EDGE < g < 1.0:
        if dimensional:
            d = inputs_in(dimensional, "SI")
            kl = _given(d, "k") * _given(d, "L")
            big = "kappa_e >> k L" if g < 0.5 else "kappa_e << k L"
            out.append(f"gamma = kL/(kL + kappa_e) = {g:.6g} is within {GAMMA_EDGE:g} of "
                       f"{0 if g < 0.5 else 1} because {big} ({_dim(params, 'kappa_e')} against "
                       f"k L = {kl * factor('spring', 'SI', input_units(dimensional)):.4g} "
                       f"{unit_string('spring', input_units(dimensional))}); "
                       f"{'basal sliding is almost prevented' if g < 0.5 else 'the basal spring is almost free'}")
        else:
            out.append(f"gamma = {g:.6g} is within {GAMMA_EDGE:g} of {0 if g < 0.5 else 1}")
    mu = params.mu
    if 0.0 < mu < MU_LOW or mu > MU_HIGH:
        why = (f" from {_dim(params, 'a', 'L', 'k', 'E')}" if dimensional else "")
        what = ("the cross-links are negligible (Euler-Bernoulli limit)" if mu < MU_LOW else
                f"sliding boundary layers of width L/sqrt(mu) = {1 / math.sqrt(mu):.2g} L")
        out.append(f"mu = a^2 L^2 k / E = {mu:.6g} is {'below' if mu < MU_LOW else 'above'} "
                   f"{MU_LOW if mu < MU_LOW else MU_HIGH:g}{why}: {what}")
    if scene is not None and N is not None and driven(scene):
        sp = params.Sp
        per = N / sp
        if per < SEGMENTS_PER_PENETRATION:
            why = (f" from {_dim(params, 'L', 'zeta_perp', 'omega', 'E')}" if dimensional else "")
            out.append(f"Sp = {sp:.6g}{why} is not resolved at N = {N}: the penetration length "
                       f"L/Sp spans {per:.3g} segments (fewer than {SEGMENTS_PER_PENETRATION:g}); "
                       f"use N >= {math.ceil(SEGMENTS_PER_PENETRATION * sp)}")
    return out


#: the package's folder, and the gallery inside it (scripts: a user's code)
_PACKAGE = os.path.dirname(os.path.abspath(__file__)) + os.sep
_GALLERY = os.path.join(_PACKAGE, "examples") + os.sep


def outside_stacklevel() -> int:
    """``warnings.warn``'s stacklevel, for a warning its caller issues, that names the
    first frame outside counterbend.nonlinear: the user's call, however many package
    frames (option merging, batch, driver) lie between."""
    level, frame = 1, sys._getframe(1)        # type: int, Optional[FrameType]
    while frame is not None:
        name = os.path.abspath(frame.f_code.co_filename)
        if not name.startswith(_PACKAGE) or name.startswith(_GALLERY):
            break
        frame, level = frame.f_back, level + 1
    return level


def warn_parameters(params: Any, scene: Any = None, N: Optional[int] = None,
                    stacklevel: Optional[int] = None) -> list[str]:
    """Issue a :class:`ParameterWarning` for each message of :func:`parameter_warnings`;
    it points at ``stacklevel`` (None: the first caller outside the package)."""
    msgs = parameter_warnings(params, scene, N)
    level = outside_stacklevel() if stacklevel is None and msgs else stacklevel or 1
    for m in msgs:
        warnings.warn(m, ParameterWarning, stacklevel=level)
    return msgs


# --------------------------------------------------------------------------- files
#: group (under /parameters) holding the scales in every unit system
SCALES_GROUP = "physical_units"


def write_unit_attributes(parameters_group: Any, params: Any, scene: Any) -> Any:
    """Under ``parameters_group`` (the trajectory file's /parameters), when the bundle has
    dimensional inputs: ``physical_units/<system>/<name>`` scalar datasets, one per
    dimensional input (E, a, k, kappa_e, zeta_perp, zeta_par, L, omega) and per simulator
    unit (length, time, force, energy, torque: the value of one simulator unit), each with
    an H5MD ``unit`` attribute, for every system of :data:`UNIT_SYSTEMS`.  A reader turns
    a dataset in simulator units into physical units by multiplying with the scale named
    by its own ``unit`` attribute (L -> length, E/L^2 -> force, ...)."""
    d = params.dimensional
    if not d:
        return None
    is_driven = driven(scene)
    top = parameters_group.require_group(SCALES_GROUP)
    top.attrs["input_units"] = input_units(d)
    top.attrs["time_unit"] = "1/omega" if is_driven else "zeta_perp L^4/E"
    for system in UNIT_SYSTEMS:
        g = top.require_group(system)
        for key, value in inputs_in(d, system).items():
            if value is None:
                continue
            ds = g.create_dataset(key, data=float(value))
            ds.attrs["unit"] = unit_string(INPUT_DIMENSIONS[key], system)
        for q, value in scales(d, is_driven, system).items():
            if q in ("sliding", "curvature"):
                continue                          # = a and 1/L, already there
            ds = g.create_dataset(f"{q}_scale", data=float(value))
            ds.attrs["unit"] = unit_string(q, system)
    return top
