"""Container for the output of one simulation; its per-frame arrays are the field
registry's (:mod:`.fields`)."""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Optional, Union

import numpy as np

from .errorbars import ErrorEstimate
from .fields import frame_field, frame_fields
from .parameters import BundleParameters
from .scenes import Scene
from .solvers import SolverStats
from .units import (check_units, driven, input_units, inputs_in, physical_unit,
                    propulsive_force_dimensional, scale_of, scales, simulator_units)

__all__ = ["DimensionalResult", "PeriodicInfo", "SceneOutput", "SimulationResult"]

#: a scene's results by name: numbers, flags and arrays
SceneOutput = dict[str, Union[float, bool, np.ndarray]]
#: scene outputs promoted to attributes of the result
_PROMOTED = ("mean_fluid_force", "upsilon_x", "harmonic_amplitude", "harmonic_phase",
             "periodicity")


def _declared(name: str) -> bool:
    try:
        frame_field(name)
    except KeyError:
        return False
    return True


class _FrameAttributes:
    """Per-frame fields as attributes: a declared field the run did not record is None."""

    frames: dict[str, np.ndarray]

    def __getattr__(self, name: str) -> Optional[np.ndarray]:
        if name.startswith("_") or name == "frames":      # copy/pickle probes, early init
            raise AttributeError(name)
        if hasattr(type(self), name):        # a property that raised AttributeError itself
            return object.__getattribute__(self, name)
        frames = self.__dict__.get("frames") or {}
        if name in frames:
            return frames[name]
        if _declared(name):
            return None
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


@dataclass(init=False)
class SimulationResult(_FrameAttributes):
    """Frames of a simulation and its derived quantities (dimensionless).

    t : (F,) frame times
    theta : (F, N) segment angles (at the segment midpoints ``s``; uniform grid:
        s_i = (i - 1/2)/N; ``segment_lengths`` holds the h_i of a graded grid)
    Every other per-frame field of the registry (:mod:`.fields`) is an attribute, None
    when the run did not record it; the generic ones:
    positions : (F, N+1, 2) joints r_0..r_N
    sliding : (F, N) Delta_i / a;  basal_sliding : (F,) Delta0 / a
    energy_bending, energy_sliding, energy_basal : (F,)
    energy_load : (F,) potential of an external load, -F . r_p (probe; 0 otherwise):
        energy + energy_load never increases for a fixed base
    fluid_force : (F, 2) total force of the fluid on the bundle
    fluid_torque : (F,) torque of the fluid about the base point
    and a scene's own (the swimmer: head_position (F, 1, 2), its head's centre (its path:
    :attr:`path`); head_orientation (F, 1) its angle phi = theta(0); net_force (F, 2),
    net_torque (F,): fluid force and torque (about the base joint) on the whole swimmer,
    round-off).  ``frames`` holds them all by name (theta excepted).
    stats : SolverStats; params, scene: the inputs (scene None when a file's scene had a
        Python callable field); status: "complete", "stopped: <why>" (e.g. static
        equilibrium reached) or "failed: <reason>"
    scene_output : every scene-specific result by name (e.g. the probe's equilibrium)
    Periodic drives only (None otherwise, or when fewer than one period is run):
    mean_fluid_force : (2,) period average over the last period of the
        total fluid force on the bundle
    upsilon_x : the propulsive-force function of the paper from it,
        -2 pi Fx_mean / ((1 - drag_ratio) Sp^2) (nan if drag_ratio == 1)
    harmonic_amplitude, harmonic_phase : (N,) theta ~ A(s) cos(t - Phi(s))
        over the last period (Phi unwrapped along s)
    periodicity : max |theta(t_end) - theta(t_end - 2 pi)|
    With ``error_estimate=True`` (None otherwise): the scalar results (``upsilon_x``, the
    tip harmonic ``tip_amplitude``/``tip_phase``, the probe's ``tip_angle``, the
    relaxation's ``decay_rate``, ...) are Richardson-extrapolated in N (arrays and frames
    stay those of the run at N);
    estimated_error : {name: estimated absolute error of that extrapolated value}
    error_estimate : how (counterbend.nonlinear.errorbars.ErrorEstimate: levels, observed
        orders, per-level values, regime, status)
    file_info : what a trajectory file read by ``h5md.load`` says of its run (path,
        times, tolerances, schedule, ...); None for a result not read from a file
    """

    t: np.ndarray
    theta: np.ndarray
    stats: SolverStats
    params: BundleParameters
    scene: Optional[Scene]
    N: int
    status: str = "complete"
    frames: dict[str, np.ndarray] = field(default_factory=dict)
    mean_fluid_force: Optional[np.ndarray] = None
    upsilon_x: Optional[float] = None
    harmonic_amplitude: Optional[np.ndarray] = None
    harmonic_phase: Optional[np.ndarray] = None
    periodicity: Optional[float] = None
    scene_output: SceneOutput = field(default_factory=dict)
    #: segment lengths h_i (N,) of the grid the run used (None: uniform 1/N)
    segment_lengths: Optional[np.ndarray] = None
    estimated_error: Optional[dict[str, float]] = None
    error_estimate: Optional[ErrorEstimate] = None
    file_info: Optional[dict[str, Any]] = None

    def __init__(self, t: np.ndarray, theta: np.ndarray, stats: SolverStats,
                 params: BundleParameters, scene: Optional[Scene], N: int,
                 status: str = "complete", *, frames: Optional[dict[str, np.ndarray]] = None,
                 mean_fluid_force: Optional[np.ndarray] = None,
                 upsilon_x: Optional[float] = None,
                 harmonic_amplitude: Optional[np.ndarray] = None,
                 harmonic_phase: Optional[np.ndarray] = None,
                 periodicity: Optional[float] = None,
                 scene_output: Optional[SceneOutput] = None,
                 segment_lengths: Optional[np.ndarray] = None,
                 estimated_error: Optional[dict[str, float]] = None,
                 error_estimate: Optional[ErrorEstimate] = None,
                 file_info: Optional[dict[str, Any]] = None,
                 **fields: Optional[np.ndarray]) -> None:
        """Frame fields come in ``frames`` or as keywords (None: not recorded)."""
        unknown = sorted(k for k in fields if not _declared(k) or k == "theta")
        if unknown:
            raise TypeError(f"SimulationResult() got unexpected keyword arguments {unknown} "
                            "(not declared frame fields: counterbend.nonlinear.fields)")
        self.t, self.theta, self.stats, self.params = t, theta, stats, params
        self.scene, self.N, self.status = scene, N, status
        merged = dict(frames or {})
        merged.update((k, v) for k, v in fields.items() if v is not None)
        self.frames = {k: v for k, v in merged.items() if v is not None}
        self.mean_fluid_force, self.upsilon_x = mean_fluid_force, upsilon_x
        self.harmonic_amplitude, self.harmonic_phase = harmonic_amplitude, harmonic_phase
        self.periodicity = periodicity
        self.scene_output = {} if scene_output is None else scene_output
        self.segment_lengths = segment_lengths
        self.estimated_error, self.error_estimate = estimated_error, error_estimate
        self.file_info = file_info

    def set_scene_output(self, key: str, value: Union[float, bool, np.ndarray]) -> None:
        """Record a scene-specific result; known ones also become attributes."""
        self.scene_output[key] = value
        if key in _PROMOTED:
            setattr(self, key, value)

    @property
    def h(self) -> np.ndarray:
        """Segment lengths (N,)."""
        if self.segment_lengths is None:
            return np.full(self.N, 1.0 / self.N)
        return np.asarray(self.segment_lengths, float)

    @property
    def s(self) -> np.ndarray:
        """Segment midpoints (where theta_i lives)."""
        if self.segment_lengths is None:
            return (np.arange(self.N) + 0.5) / self.N
        return np.cumsum(self.h) - 0.5 * self.h

    @property
    def s_joints(self) -> np.ndarray:
        """Joint arclengths s_0 = 0 .. s_N = 1."""
        if self.segment_lengths is None:
            return np.arange(self.N + 1) / self.N
        return np.concatenate([[0.0], np.cumsum(self.h)])

    @property
    def energy(self) -> np.ndarray:
        """Total elastic energy per frame (needs the "energies" observable)."""
        if self.energy_bending is None:
            raise AttributeError("energy needs the 'energies' observable")
        return self.energy_bending + self.energy_sliding + self.energy_basal

    @property
    def path(self) -> Optional[np.ndarray]:
        """(F, 2) the swimmer's head centre per frame (None for other scenes)."""
        return None if self.head_position is None else self.head_position[:, 0]

    @property
    def tip_angle(self) -> np.ndarray:
        """theta at the tip segment per frame, (F,), rad."""
        return self.theta[:, -1]

    # ------------------------------------------------------------------ presentation
    def __repr__(self) -> str:
        kind = getattr(self.scene, "kind", None) or "trajectory"
        p = self.params
        parts = [f"{kind}", f"mu={p.mu:g}", f"gamma={p.gamma:g}"]
        if self.scene is None or driven(self.scene):
            parts.append(f"Sp={p.Sp:g}")
        parts.append(f"N={self.N}")
        t = np.asarray(self.t)
        span = f"t={t[0]:.4g}..{t[-1]:.4g}" if t.size else "t=()"
        parts += [f"{t.size} frames", span, f"status={self.status!r}"]
        if self.upsilon_x is not None:
            err = (self.estimated_error or {}).get("upsilon_x")
            parts.append(f"upsilon_x={self.upsilon_x:.6g}" + ("" if err is None else
                                                              f" +- {err:.2g}"))
        if "swimming_speed" in self.scene_output:
            parts.append(f"swimming_speed={self.scene_output['swimming_speed']:.6g}")
        if "counterbend" in self.scene_output:
            parts.append(f"counterbend={self.scene_output['counterbend']}")
        if self.params.dimensional:
            parts.append(f"dimensional inputs in {input_units(self.params.dimensional)}")
        return f"SimulationResult({', '.join(parts)})"

    def _repr_pretty_(self, printer: Any, cycle: bool) -> None:          # IPython / Jupyter
        printer.text(repr(self))

    # ------------------------------------------------------------------ physical units
    @property
    def is_driven(self) -> bool:
        """Time unit 1/omega (driven scenes) rather than zeta_perp L^4 / E."""
        if self.scene is not None:
            return driven(self.scene)
        unit = (self.file_info or {}).get("time_unit")
        if unit:
            return str(unit).startswith("1/")
        return (self.params.dimensional or {}).get("omega") is not None

    def to_dimensional(self, units: str = "SI") -> DimensionalResult:
        """The result in physical units: a :class:`DimensionalResult`.

        units : "SI" (m, s, N, J) or "um-s-pN" (um, s, pN, pN um).  Needs the bundle's
        dimensional inputs (``BundleParameters.from_dimensional`` or
        ``[bundle.dimensional]``), whose own unit system may differ.
        Every frame field by its quantity (lengths such as positions, arclength and the
        sliding Delta = a (Delta/a) in the length unit, fluid forces in the force unit,
        energies and torques in force x length; angles stay in rad), times in s, the
        period-averaged propulsive force (from Upsilon_x: -(zeta_perp - zeta_par)
        (omega/2 pi) sqrt(E/(omega zeta_perp)) Upsilon_x) in the force unit.
        """
        return DimensionalResult.from_result(self, units)

    def to_xarray(self, units: Optional[str] = None) -> Any:
        """The frames as an ``xarray.Dataset`` (dims ``t``, ``s``, ``joint``, ``xy``, ...),
        each frame field a variable with ``units`` and ``long_name`` attributes; scalar
        results as dataset attributes.

        units : None (simulator units L, E, 1/omega or zeta_perp L^4/E), "SI" or
        "um-s-pN" (see :meth:`to_dimensional`).  Needs the optional package xarray
        (``pip install "counterbend[xarray]"``).
        """
        try:
            import xarray as xr
        except ImportError:
            raise ImportError("to_xarray needs the optional package xarray: "
                              'pip install "counterbend[xarray]" (or pip install xarray)') from None
        v = DimensionalResult.from_result(self, units)
        u = v.unit
        coords = {"t": ("t", v.t, {"units": u["time"], "long_name": "time"}),
                  "s": ("s", v.s, {"units": u["length"], "long_name": "arclength of segment midpoints"}),
                  "joint": ("joint", v.s_joints, {"units": u["length"], "long_name": "arclength of joints"}),
                  "xy": ("xy", ["x", "y"])}
        data = {}
        for f in frame_fields():
            val = v.theta if f.name == "theta" else v.frames.get(f.name)
            if val is not None:
                data[f.name] = (("t",) + f.dims, val,
                                {"units": u[f.quantity], "long_name": f.long_name(units is not None)})
        attrs: dict[str, Any] = {
            "mu": self.params.mu, "gamma": self.params.gamma, "Sp": self.params.Sp,
            "drag_ratio": self.params.drag_ratio, "N": self.N, "status": self.status,
            "scene_kind": getattr(self.scene, "kind", "") or "",
            "unit_system": units or "simulator (L, E, scene time unit)"}
        for k, out in v.scene_output.items():
            if np.ndim(out) == 0 and not isinstance(out, (str, bytes)):
                attrs[k] = float(out) if not isinstance(out, (bool, np.bool_)) else int(bool(out))
                if k in v.output_units:
                    attrs[k + "_units"] = v.output_units[k]
        for k, err in v.estimated_error.items():              # error_estimate=True
            attrs[k + "_estimated_error"] = float(err)
        return xr.Dataset(data, coords=coords, attrs=attrs)


#: quantities of a result converted to physical units (the frame fields' own included)
_CONVERTED = ("length", "time", "force", "energy", "torque", "curvature", "velocity",
              "frequency", "power")


@dataclass(init=False)
class DimensionalResult(_FrameAttributes):
    """A :class:`SimulationResult` in physical units (:meth:`SimulationResult.to_dimensional`).

    units : the unit system; unit : {quantity: unit string} (H5MD style: "m", "pN um");
    scales : {quantity: value of one simulator unit in these units};
    inputs : the dimensional inputs in these units.
    t, s (segment midpoints), s_joints, theta (rad) and every frame field the run
    recorded (``frames``, also as attributes: positions, sliding (Delta, a length),
    basal_sliding, energies, fluid_force, fluid_torque, the swimmer's head_position,
    head_orientation, net_force and net_torque, ...), each converted by its quantity;
    mean_fluid_force; propulsive_force (period-averaged x-force of the fluid on the
    bundle, from Upsilon_x); scene_output with every dimensioned entry converted
    (``output_units`` names their units).
    """

    units: Optional[str]
    unit: dict[str, str]
    scales: dict[str, float]
    inputs: dict[str, Optional[float]]
    t: np.ndarray
    s: np.ndarray
    s_joints: np.ndarray
    theta: np.ndarray
    frames: dict[str, np.ndarray] = field(default_factory=dict)
    mean_fluid_force: Optional[np.ndarray] = None
    propulsive_force: Optional[float] = None
    harmonic_amplitude: Optional[np.ndarray] = None
    harmonic_phase: Optional[np.ndarray] = None
    scene_output: SceneOutput = field(default_factory=dict)
    #: segment lengths h_i (N,) of the grid the run used (None: uniform 1/N)
    segment_lengths: Optional[np.ndarray] = None
    output_units: dict[str, str] = field(default_factory=dict)
    estimated_error: dict[str, float] = field(default_factory=dict)

    def __init__(self, units: Optional[str], unit: dict[str, str], scales: dict[str, float],
                 inputs: dict[str, Optional[float]], t: np.ndarray, s: np.ndarray,
                 s_joints: np.ndarray, theta: np.ndarray, *,
                 frames: Optional[dict[str, np.ndarray]] = None,
                 mean_fluid_force: Optional[np.ndarray] = None,
                 propulsive_force: Optional[float] = None,
                 harmonic_amplitude: Optional[np.ndarray] = None,
                 harmonic_phase: Optional[np.ndarray] = None,
                 scene_output: Optional[SceneOutput] = None,
                 segment_lengths: Optional[np.ndarray] = None,
                 output_units: Optional[dict[str, str]] = None,
                 estimated_error: Optional[dict[str, float]] = None) -> None:
        self.units, self.unit, self.scales, self.inputs = units, unit, scales, inputs
        self.t, self.s, self.s_joints, self.theta = t, s, s_joints, theta
        self.frames = dict(frames or {})
        self.mean_fluid_force, self.propulsive_force = mean_fluid_force, propulsive_force
        self.harmonic_amplitude, self.harmonic_phase = harmonic_amplitude, harmonic_phase
        self.scene_output = {} if scene_output is None else scene_output
        self.segment_lengths = segment_lengths
        self.output_units = {} if output_units is None else output_units
        self.estimated_error = {} if estimated_error is None else estimated_error

    @classmethod
    def from_result(cls, res: SimulationResult, units: Optional[str]) -> DimensionalResult:
        """Convert ``res``; ``units=None`` keeps the simulator units (scales 1)."""
        is_driven = res.is_driven
        if units is None:
            sc = {q: 1.0 for q in _CONVERTED + ("sliding",)}
            unit = simulator_units(is_driven)
            inputs: dict[str, Optional[float]] = {}
        else:
            check_units(units)
            sc = scales(res.params.dimensional, is_driven, units)
            unit = {q: physical_unit(q, units) for q in ("angle", "dimensionless", "sliding")
                    + _CONVERTED}
            inputs = inputs_in(res.params.dimensional or {}, units)
        scene = res.scene
        quantities = dict(scene.output_quantities) if scene is not None else {}
        quantities["propulsive_force"] = "force"

        def conv(x: Any, q: str) -> Optional[np.ndarray]:
            return None if x is None else np.asarray(x, float) * scale_of(q, sc)

        out: SceneOutput = {}
        for k, val in res.scene_output.items():
            q = quantities.get(k)
            if q is None or isinstance(val, (bool, np.bool_)):
                out[k] = val
            else:
                c = np.asarray(conv(val, q))
                out[k] = float(c) if np.ndim(c) == 0 else c
        prop = None
        if res.upsilon_x is not None and np.isfinite(res.upsilon_x):
            if units is None:
                prop = float(res.upsilon_x)
            else:
                prop = propulsive_force_dimensional(res.upsilon_x, res.params.dimensional or {},
                                                    units)
            out["propulsive_force"] = prop
        errors = {k: float(e) * (scale_of(quantities[k], sc) if k in quantities else 1.0)
                  for k, e in (res.estimated_error or {}).items()}
        if "upsilon_x" in errors and prop is not None:     # F is proportional to Upsilon_x
            errors["propulsive_force"] = abs(prop / res.upsilon_x) * errors["upsilon_x"] \
                if res.upsilon_x else math.nan
        ounits = {k: unit[quantities[k]] for k in out if k in quantities
                  and quantities[k] in unit}
        if units is None and "propulsive_force" in out:
            ounits["propulsive_force"] = "Upsilon_x (dimensionless)"
        if scene is not None:          # the scene's own dimensioned inputs (a probe's force)
            for k, (value, q) in scene.dimensional_inputs().items():
                c = np.asarray(conv(value, q))
                out[k] = float(c) if np.ndim(c) == 0 else c
                ounits[k] = unit[q]
        frames = {f.name: np.asarray(conv(res.frames[f.name], f.quantity))
                  for f in frame_fields() if f.name in res.frames}
        return cls(units=units, unit=unit, scales=sc, inputs=inputs,
                   t=np.asarray(res.t, float) * sc["time"],
                   s=res.s * sc["length"], s_joints=res.s_joints * sc["length"],
                   theta=np.asarray(res.theta, float), frames=frames,
                   mean_fluid_force=conv(res.mean_fluid_force, "force"),
                   propulsive_force=prop, harmonic_amplitude=res.harmonic_amplitude,
                   harmonic_phase=res.harmonic_phase, scene_output=out, output_units=ounits,
                   estimated_error=errors)

    def __repr__(self) -> str:
        u = self.unit
        parts = [f"units={self.units or 'simulator'}", f"{self.t.size} frames",
                 f"t={self.t[0]:.4g}..{self.t[-1]:.4g} {u['time']}" if self.t.size else "t=()",
                 f"L={self.s_joints[-1]:.4g} {u['length']}"]
        if self.propulsive_force is not None and self.units is not None:
            parts.append(f"propulsive_force={self.propulsive_force:.4g} {u['force']}")
        return f"DimensionalResult({', '.join(parts)})"


@dataclass
class PeriodicInfo:
    """How :func:`~counterbend.nonlinear.find_periodic` found a periodic orbit (the
    second item it returns; ``BatchResult.info[i]`` of find_periodic_batch).

    Attributes
    ----------
    residual : float
        The returned beat's periodicity max |theta(2 pi) - theta(0)|, rad.
    converged : bool
        The shooting reached ``tol`` (with ``error_estimate``: the coarse levels' did too).
    map_evaluations : int
        One-beat maps integrated by the shooting (the warm-up beats included).
    wall_s : float
        Wall time of the shooting, s (with ``error_estimate``: and of the coarse levels;
        a batch's: its shooting time per problem).
    solver : str
        The nonlinear solver, "anderson" or "newton_krylov".
    error_estimate : ErrorEstimate or None
        With ``error_estimate=True``: the estimate (also ``result.error_estimate``).

    Examples
    --------
    >>> from counterbend.nonlinear import Actuation, BundleParameters, find_periodic
    >>> beat, info = find_periodic(BundleParameters(mu=100, gamma=0, Sp=4),
    ...                            Actuation(amplitude=0.4362, start="linear"), N=40)
    >>> info.converged, info.residual < 1e-7
    (True, True)
    """

    residual: float
    converged: bool
    map_evaluations: int
    wall_s: float
    solver: str
    error_estimate: Optional[ErrorEstimate] = None

    def __getitem__(self, key: str) -> Any:
        """The former dict spelling ``info["converged"]`` (deprecated: ``info.converged``)."""
        warnings.warn(f"info[{key!r}] is deprecated; use info.{key} (find_periodic returns a "
                      "PeriodicInfo)", DeprecationWarning, stacklevel=2)
        try:
            return getattr(self, key)
        except AttributeError:
            raise KeyError(key) from None
