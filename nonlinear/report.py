"""Text summaries of a run that say what each number is: nonlinear or linear, at which
amplitude and N, in which units; where the linear theory has the same number, both with
their relative difference.

    summary_lines(result, "run.h5", units="um-s-pN")   # -> list of lines (counterbend run)

The lines common to every run are written here; a scene's own (its headline numbers and
their linear counterparts) by the scene (:meth:`Scene.summary_lines`), with the helpers
below.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Optional

import numpy as np

from .analysis import ENERGY_FLOOR, decay_rate
from .units import check_units, input_units, scales, unit_string

if TYPE_CHECKING:                      # results hold scenes, which use these helpers
    from .errorbars import ErrorEstimate
    from .result import SimulationResult

__all__ = ["ENERGY_FLOOR", "decay_rate", "error_lines", "late_decay_rate", "linear_counterpart",
           "n_text", "percent", "plus_minus", "quantity_text", "relative_difference",
           "summary_lines", "where_text"]


def relative_difference(nonlinear: float, linear: float) -> float:
    """(nonlinear - linear) / |linear| (nan when the linear value is 0 or not finite)."""
    if not (math.isfinite(linear) and linear != 0.0 and math.isfinite(nonlinear)):
        return math.nan
    return (nonlinear - linear) / abs(linear)


def percent(x: float) -> str:
    """A relative difference as "+1.23 %" ("n/a" when not finite)."""
    return "n/a" if not math.isfinite(x) else f"{100 * x:+.2f} %"


def linear_counterpart(res: SimulationResult) -> dict[str, float]:
    """Linear-theory values of the scene's headline numbers at the same parameters, or {}
    (:meth:`Scene.linear_counterpart`: actuation's Upsilon_x and the tip harmonic of
    theta, the transverse drive's Upsilon_x and tip displacement)."""
    return {} if res.scene is None else res.scene.linear_counterpart(res)


def late_decay_rate(res: SimulationResult) -> Optional[float]:
    """-d ln E / dt / 2 fitted over the second half of a relaxation (E the total elastic
    energy, so the rate of the shape's decay, lambda_1^4 for the first linear mode), or None
    without energies or with fewer than 5 frames there."""
    if res.energy_bending is None:
        return None
    return decay_rate(res.t, res.energy)


def quantity_text(value: float, quantity: str, units: Optional[str],
                  sc: Optional[dict[str, float]]) -> str:
    """``value`` (simulator units) in physical units, as text."""
    if units is None or sc is None:
        raise ValueError("quantity_text needs a unit system and its scales")
    return f"{value * sc[quantity]:.4g} {unit_string(quantity, units)}"


def plus_minus(res: SimulationResult, name: str) -> str:
    """' +- error' of an extrapolated result ('' without an estimate)."""
    err = (res.estimated_error or {}).get(name)
    return "" if err is None else f" +- {err:.2g}"


def n_text(res: SimulationResult) -> str:
    """The resolution of the numbers: "N = 80" or "Richardson-extrapolated from N = ..."."""
    est = res.error_estimate
    return (f"Richardson-extrapolated from N = {_levels(est)}" if est is not None
            else f"N = {res.N}")


def where_text(res: SimulationResult) -> str:
    """"nonlinear, <the drive's amplitude>, <resolution>" (what a number is)."""
    amp = res.scene.amplitude_text() if res.scene is not None else ""
    return f"nonlinear, {amp}, {n_text(res)}"


def summary_lines(res: SimulationResult, path: str, units: Optional[str] = None,
                  compile_s: float = 0.0) -> list[str]:
    """The lines `counterbend run` prints at the end of a run.

    units : None (simulator units only) or a unit system ("SI", "um-s-pN"): then every
    dimensioned number is also given in it (needs the bundle's dimensional inputs).
    compile_s : seconds the run spent compiling numba kernels (the first run after
    install), printed beside the solver's own time (which leaves them out).
    """
    st = res.stats
    is_driven = res.is_driven
    tu = "1/omega" if is_driven else "zeta_perp L^4/E"
    sc = None
    if units is not None:
        check_units(units)
        sc = scales(res.params.dimensional, is_driven, units)
    t_end = float(res.t[-1]) if res.t.size else math.nan
    phys_t = f" = {quantity_text(t_end, 'time', units, sc)}" if sc else ""
    lines = [f"{res.status}: {res.t.size} frames to t = {t_end:.6g} (units of {tu}){phys_t} "
             f"written to {path}",
             f"solver {st.method}: {st.steps} steps, {st.nfev} RHS and {st.njev} Jacobian "
             f"evaluations, {st.nlu} factorisations, {st.wall_s:.2f} s"
             + (f" (+ {compile_s:.1f} s compiling kernels, once)" if compile_s >= 0.05 else "")]
    p = res.params
    groups = f"mu = {p.mu:.6g}, gamma = {p.gamma:.6g}"
    if is_driven:
        groups += f", Sp = {p.Sp:.6g}"
    groups += f", drag_ratio = {p.drag_ratio:.4g}"
    if p.sliding_friction:
        groups += f", sliding_friction = {p.sliding_friction:.6g}"
    if p.dimensional:
        groups += f" (from the dimensional inputs, {input_units(p.dimensional)})"
    lines.append(f"bundle: {groups}")
    if res.segment_lengths is not None:
        h = np.asarray(res.segment_lengths, float)
        lines.append(f"graded grid: segments {h.min():.3g} (base, tip) to {h.max():.3g} "
                     f"(middle) long, ratio {h.max() / h.min():.3g}")
    if sc:
        lines.append(f"units: L = {quantity_text(1.0, 'length', units, sc)}, time unit {tu} = "
                     f"{quantity_text(1.0, 'time', units, sc)}, force unit E/L^2 = "
                     f"{quantity_text(1.0, 'force', units, sc)}, "
                     f"energy unit E/L = {quantity_text(1.0, 'energy', units, sc)}")
    if res.scene is not None:
        lines += res.scene.summary_lines(res, units, sc)
    if res.error_estimate is not None:
        lines += error_lines(res.error_estimate)
    return lines


def _levels(est: ErrorEstimate) -> str:
    return ", ".join(str(n) for n in est.levels)


def error_lines(est: ErrorEstimate) -> list[str]:
    """The error-bar block of the summary: how the estimate was made and, per observable,
    the extrapolated value, its estimated absolute error, the observed order, the regime."""
    tight = (f"; time-integration check at N = {est.tight_N}, rtol = {est.tight_rtol:g}"
             if est.tight_N else "")
    cost = f"; {est.wall_s:.2f} s" if math.isfinite(est.wall_s) else ""
    out = [f"error bars (Richardson extrapolation in N from N = {_levels(est)}{tight}{cost}): "
           f"{est.status}"]
    for name, e in est.estimates.items():
        order = f"observed order {e.order:.2f}" if math.isfinite(e.order) else "order n/a"
        out.append(f"  {name} = {e.value:.8g} +- {e.error:.2g} ({order}; {e.regime}; "
                   f"at N = {est.levels[-1]}: {e.values[-1]:.8g})")
    return out
