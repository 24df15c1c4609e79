"""Angular actuation: the pinned base driven in angle, theta_b = A cos t (the paper's drive)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, TYPE_CHECKING

import numpy as np

from counterbend.linear import ActuationSolution, actuation

from ..analysis import periodic_analysis
from ..model import Model
from ..parameters import BundleParameters
from ..report import percent, plus_minus, relative_difference
from ._drive import PeriodicDrive
from .base import (BaseAngle, DenseSolution, AMPLITUDE_MAX, PERIODS_MAX, CosineBase, _choice, _finite, _positive,
                   segment_midpoints)

if TYPE_CHECKING:                      # results are built above the scenes
    from ..result import SimulationResult

__all__ = ["Actuation", "linear_actuation"]


def linear_actuation(Sp: float, mu: float, gamma: float, amplitude: float) -> ActuationSolution:
    """The linear periodic solution (counterbend.linear.actuation), with .theta(s, t)."""
    return actuation(Sp, mu, gamma, amplitude)


@dataclass(frozen=True)
class Actuation(PeriodicDrive):
    """The paper's drive: the pinned base turned in angle, theta(0, t) = A cos t; free tip.

    Time unit 1/omega, so zeta_perp = Sp^4 and one beat lasts 2 pi; needs ``Sp``.

    Parameters
    ----------
    amplitude : float, default 0.4362
        A, rad (the paper's value), |A| <= pi.
    periods : float, default 3
        Beats to simulate, in (0, 1e4].
    start : {"rest", "linear"}, default "rest"
        A straight bundle at t = 0, or the linear periodic solution at t = 0
        (``counterbend.linear.actuation``): the periodic state is then reached at once
        at small amplitude.

    Reports (``result.scene_output`` and attributes), over the last beat:
    ``upsilon_x`` (the propulsive force as the paper normalises it), the first harmonic
    ``harmonic_amplitude`` A(s) and ``harmonic_phase`` Phi(s) of theta, ``tip_amplitude``,
    ``tip_phase`` and ``periodicity`` (rad).

    Examples
    --------
    >>> from counterbend.nonlinear import Actuation, BundleParameters, simulate
    >>> res = simulate(BundleParameters(mu=100, gamma=0, Sp=4),
    ...                Actuation(amplitude=1.0, periods=3, start="linear"), N=40)
    >>> res.upsilon_x < 0          # reversed propulsion at this (mu, Sp)
    True
    """

    amplitude: float = 0.4362
    periods: float = 3.0
    start: str = "rest"
    kind = "actuation"
    periodic = True
    output_quantities = {"mean_fluid_force": "force"}
    #: the tip harmonic of theta at the last segment midpoint, which tends to the tip
    #: s = 1 at O(h^2) since theta_s(1) = 0
    error_estimated = ("upsilon_x", "tip_amplitude", "tip_phase")
    sweep_estimated = ("upsilon_x", "tip_amplitude", "tip_phase")
    needs = ("mu", "gamma", "Sp", "drag_ratio")
    #: the run never stops early
    stop_tolerance = None
    #: the scene analysis needs the dense solution over the last beat
    analysis_window = 2.0 * math.pi

    def __post_init__(self):
        object.__setattr__(self, "amplitude", _finite("amplitude", self.amplitude, AMPLITUDE_MAX))
        object.__setattr__(self, "periods", _positive("periods", self.periods, PERIODS_MAX))
        _choice("start", self.start, ("rest", "linear"))

    def zeta_perp(self, params: BundleParameters) -> float:
        return params.Sp ** 4

    def base_angle(self) -> BaseAngle:
        """theta_b(t) = A cos t."""
        return CosineBase(self.amplitude)

    def build_model(self, params: BundleParameters, N: int,
                    lengths: Optional[np.ndarray] = None) -> Model:
        return self.pinned_model(params, N, self.base_angle(), lengths)

    def analyse(self, params: BundleParameters, model: Model,
                sample: DenseSolution) -> dict[str, Any]:
        """Period averages over the last beat (needs at least one simulated beat)."""
        if sample.t_end - sample.t_start < 2.0 * math.pi * (1 - 1e-12):
            return {}
        return periodic_analysis(params, model, sample)

    @property
    def t_span(self) -> tuple[float, float]:
        """(0, 2 pi periods), time in 1/omega."""
        return (0.0, 2.0 * math.pi * self.periods)

    def initial_state(self, params: BundleParameters, N: int,
                      lengths: Optional[np.ndarray] = None) -> np.ndarray:
        s = segment_midpoints(N, lengths)
        if self.start == "rest":
            return np.full(N, self.amplitude)
        lin = actuation(params.Sp, params.mu, params.gamma, self.amplitude)
        return np.asarray(lin.theta(s, 0.0), dtype=float).reshape(N)

    # -- outside the run -------------------------------------------------------------
    def amplitude_text(self) -> str:
        return f"A = {self.amplitude:g} rad"

    def plot_title(self) -> str:
        return f"θ(0,t) = {self.amplitude:g} cos t"

    def linear_counterpart(self, result: SimulationResult) -> dict[str, float]:
        """Upsilon_x and the first harmonic A, Phi of theta at the last segment midpoint
        s_N (at s = 1 for an extrapolated tip harmonic: errorbars)."""
        p = result.params
        s_tip = 1.0 if result.error_estimate is not None else float(result.s[-1])
        sol = actuation(p.Sp, p.mu, p.gamma, self.amplitude)
        return {"upsilon_x": float(sol.propulsive_force()),
                "tip_amplitude": float(sol.amplitude_profile(s_tip)),
                "tip_phase": float(sol.phase(s_tip))}

    def linear_tip(self, params: BundleParameters, s_tip: float) -> tuple[float, float, float]:
        lin = actuation(params.Sp, params.mu, params.gamma, self.amplitude)
        s = np.array([s_tip])
        return (float(lin.propulsive_force()), float(np.asarray(lin.amplitude_profile(s))[0]),
                float(np.asarray(lin.phase(s))[0]))

    def tip_lines(self, result: SimulationResult, where: str, linear: dict[str, float],
                  units: Optional[str], scales: Optional[dict[str, float]]) -> list[str]:
        out = result.scene_output
        a = float(np.asarray(out["harmonic_amplitude"])[-1])
        ph = float(np.asarray(out["harmonic_phase"])[-1])
        s_tip = float(result.s[-1])
        if result.error_estimate is not None:
            a, ph, s_tip = float(out["tip_amplitude"]), float(out["tip_phase"]), 1.0
        lines = [f"tip first harmonic of theta at s = {s_tip:.4g} ({where}): "
                 f"A = {a:.6g}{plus_minus(result, 'tip_amplitude')} rad, "
                 f"Phi = {ph:.6g}{plus_minus(result, 'tip_phase')} rad"]
        if "tip_amplitude" in linear:
            lines.append(f"  linear theory: A = {linear['tip_amplitude']:.6g} rad, "
                         f"Phi = {linear['tip_phase']:.6g} rad; relative difference of A = "
                         f"{percent(relative_difference(a, linear['tip_amplitude']))}")
        return lines

    def error_observables(self, result: SimulationResult) -> dict[str, float]:
        out = result.scene_output
        if "upsilon_x" not in out:
            return {}
        return {"upsilon_x": float(out["upsilon_x"]),
                "tip_amplitude": float(np.asarray(out["harmonic_amplitude"])[-1]),
                "tip_phase": float(np.asarray(out["harmonic_phase"])[-1])}
