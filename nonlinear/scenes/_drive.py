"""What the periodically driven scenes (actuation, transverse drive) share outside the run:
the propulsive force of the last beat in the summary, the sweep's driven values and the
pictures' beats.  A driven scene subclasses :class:`PeriodicDrive` and supplies its linear
counterpart (:meth:`PeriodicDrive.linear_tip`, :meth:`Scene.linear_counterpart`) and its
tip lines."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar, Mapping, Optional

import numpy as np

from ..parameters import BundleParameters
from ..report import percent, plus_minus, relative_difference, where_text
from ..units import propulsive_force_dimensional, unit_string
from .base import Scene

if TYPE_CHECKING:
    from ..result import SimulationResult

__all__ = ["DRIVEN_SWEEP", "PeriodicDrive", "deviation"]

#: what a sweep of a periodic drive records over the last beat (name: description)
DRIVEN_SWEEP = {
    "upsilon_x": "propulsive force Upsilon_x over the last beat (normalised as counterbend.linear)",
    "upsilon_x_linear": "Upsilon_x of the linear theory",
    "upsilon_x_deviation": "relative deviation of Upsilon_x from the linear theory",
    "tip_amplitude": "first-harmonic amplitude of the tip segment's angle, rad",
    "tip_amplitude_linear": "the linear theory's tip amplitude (same s), rad",
    "tip_amplitude_deviation": "relative deviation of the tip amplitude from the linear theory",
    "tip_phase": "first-harmonic phase of the tip segment's angle, rad",
    "tip_phase_linear": "the linear theory's tip phase, rad",
    "tip_phase_deviation": "tip phase minus the linear theory's, wrapped to (-pi, pi], rad",
    "periodicity": "max |theta(T) - theta(T - 2 pi)| of the last beat, rad",
}


def deviation(nonlinear: float, linear: float) -> float:
    """(nonlinear - linear) / |linear| of a sweep (nan when either is not finite or linear
    is 0)."""
    if not (math.isfinite(nonlinear) and math.isfinite(linear)) or linear == 0.0:
        return math.nan
    return (nonlinear - linear) / abs(linear)


class PeriodicDrive(Scene):
    """A scene driven periodically at the base (period 2 pi, time unit 1/omega)."""

    periodic: ClassVar[bool] = True
    beats: ClassVar[bool] = True
    snapshot_caption: ClassVar[str] = "over the last period"
    sweep_table: ClassVar[Mapping[str, str]] = DRIVEN_SWEEP

    @classmethod
    def sweep_observables(cls, common: Mapping[str, str]) -> dict[str, str]:
        return {**cls.sweep_table, **common}

    def linear_tip(self, params: BundleParameters, s_tip: float) -> tuple[float, float, float]:
        """(Upsilon_x, amplitude, phase) of the tip angle's first harmonic at ``s_tip`` in
        the linear theory (nan where it has none)."""
        return math.nan, math.nan, math.nan

    # -- summary ----------------------------------------------------------------------
    def summary_lines(self, result: SimulationResult, units: Optional[str],
                      scales: Optional[dict[str, float]]) -> list[str]:
        out = result.scene_output
        if "upsilon_x" not in out:
            return []
        where = where_text(result)
        lin = self.linear_counterpart(result)
        ups = float(out["upsilon_x"])
        lines = [f"propulsive force over the last beat ({where}): Upsilon_x = {ups:.6g}"
                 f"{plus_minus(result, 'upsilon_x')}"]
        if "upsilon_x" in lin:
            ul = lin["upsilon_x"]
            lines.append(f"  linear theory, same parameters and amplitude: Upsilon_x = {ul:.6g}; "
                         f"relative difference (nonlinear - linear)/|linear| = "
                         f"{percent(relative_difference(ups, ul))}")
        d = result.params.dimensional
        if units is not None and scales and d and math.isfinite(ups):
            fn = propulsive_force_dimensional(ups, d, units)
            err = (result.estimated_error or {}).get("upsilon_x")
            pm = ("" if err is None else
                  f" +- {abs(propulsive_force_dimensional(err, d, units)):.2g}")
            txt = (f"  as a force: mean Fx of the fluid on the bundle = {fn:.4g}{pm} "
                   f"{unit_string('force', units)} (nonlinear)")
            if "upsilon_x" in lin:
                fl = propulsive_force_dimensional(lin["upsilon_x"], d, units)
                txt += f", {fl:.4g} {unit_string('force', units)} (linear)"
            lines.append(txt)
        lines.append(f"periodicity max|theta(T) - theta(T - 2 pi)| = {out['periodicity']:.2e} rad")
        return lines + self.tip_lines(result, where, lin, units, scales)

    def tip_lines(self, result: SimulationResult, where: str, linear: dict[str, float],
                  units: Optional[str], scales: Optional[dict[str, float]]) -> list[str]:
        """The summary's lines on the tip's motion (after the propulsive force)."""
        return []

    # -- sweeps -----------------------------------------------------------------------
    def sweep_values(self, params: BundleParameters, result: SimulationResult,
                     want: tuple[str, ...]) -> dict[str, float]:
        if result.upsilon_x is None:
            raise RuntimeError("less than one beat simulated: no last-beat values "
                               "(set [scene] periods >= 1)")
        s_tip = float(result.s[-1])           # the tip segment's midpoint (any grid)
        tip_a = float(np.asarray(result.harmonic_amplitude)[-1])
        tip_p = float(np.asarray(result.harmonic_phase)[-1])
        if result.error_estimate is not None and "tip_amplitude" in self.sweep_estimated:
            s_tip = 1.0                       # extrapolated to the tip s = 1
            tip_a = float(result.scene_output["tip_amplitude"])
            tip_p = float(result.scene_output["tip_phase"])
        need_lin = any(k.endswith(("_linear", "_deviation")) for k in want)
        ups_l, a_l, p_l = self.linear_tip(params, s_tip) if need_lin else (math.nan,) * 3
        dphi = (tip_p - p_l + math.pi) % (2 * math.pi) - math.pi if math.isfinite(p_l) else math.nan
        ups = float(result.upsilon_x)
        return dict(upsilon_x=ups, upsilon_x_linear=ups_l,
                    upsilon_x_deviation=deviation(ups, ups_l),
                    tip_amplitude=tip_a, tip_amplitude_linear=a_l,
                    tip_amplitude_deviation=deviation(tip_a, a_l),
                    tip_phase=tip_p, tip_phase_linear=p_l, tip_phase_deviation=dphi,
                    periodicity=float(np.asarray(result.periodicity)))
