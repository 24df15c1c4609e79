"""Transverse base drive: the base joint oscillates across the bundle.

Base point r(0, t) = (0, A sin t), free tip, base angle either clamped
(theta(0, t) = clamp_angle, base="clamped") or free (base="hinged": no base
torque). Units: L = 1, E = 1, amplitude A in units of L, time 1/omega, so
zeta_perp = Sp^4 and one period lasts 2 pi.

Discrete model (counterbend.nonlinear.model.BundleModel with base_motion and
hinged): the base joint moves at the prescribed u_0 = (0, A cos t); the chain
recursion starts its base-to-tip sweep from u_0, so every segment's drag sees
v_i = u_0 + sum_{j<i} h thetadot_j n_j + (h/2) thetadot_i n_i, and the virtual
work (delta r_0 = 0) gives R thetadot = -grad U - B u_0.

Hinged base: theta(0) is a free end value. The discrete model keeps the
clamped energy (half-segment spring (theta_1 - theta_b)^2 / h, sliding
Delta_i/a = Delta0/a + theta_i - theta_b) and slaves theta_b to the segments
by dU/dtheta_b = 0 (kernels.hinged_base_angle):

    theta_b = (2 theta_1/h + mu (1 - gamma) mean(theta)) / (2/h + mu (1 - gamma)),

which is the discrete zero base moment, 2 (theta_1 - theta_b)/h
+ mu sum_i h Delta_i/a = 0 (continuum: m(0) = theta_s(0) + mu int_0^1 Delta/a = 0).
theta_b is a second-order estimate of theta(0) (not theta_1, which is off by
(h/2) theta_s(0) != 0 when mu > 0) and it is the reference of the sliding.
For mu = 0, theta_b = theta_1 and the spring carries no energy (it is the
plain "drop the clamp spring" model). The reduced Hessian is the Schur
complement H - c c^T / H_bb (model.elastic_hessian(hinged=True)).

The linear periodic solution (small A) is
:class:`counterbend.linear.TransverseSolution` (alias :data:`LinearTransverse`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, TYPE_CHECKING

import numpy as np

from counterbend.linear import TransverseSolution

from ..analysis import first_harmonic, last_period, periodic_analysis
from ..model import BundleModel, Model
from ..parameters import BundleParameters
from ..report import percent, plus_minus, quantity_text, relative_difference
from ._drive import PeriodicDrive
from .base import (DenseSolution, ANGLE_MAX, PERIODS_MAX, ConstantBase, _choice, _finite, _positive,
                   segment_midpoints)

if TYPE_CHECKING:                      # results are built above the scenes
    from ..result import SimulationResult

__all__ = ["BASES", "LinearTransverse", "STARTS", "TransverseBase", "TransverseDrive", "transverse_analysis"]

BASES = TransverseSolution.BASES
STARTS = ("rest", "linear")
#: largest base displacement amplitude, in L: the base sweeps at most one bundle length
#: each way (measured, N = 40, mu = 100, Sp = 4: A = 1 takes 350 steps per period,
#: A = 10 3900 and A = 100 did not finish in minutes: the bundle is dragged as a whole)
AMPLITUDE_MAX = 1.0


class TransverseBase:
    """Base joint r_0 = (0, A sin t), u_0 = (0, A cos t) (picklable)."""

    def __init__(self, amplitude: float) -> None:
        self.amplitude = float(amplitude)

    def position(self, t: float) -> tuple[float, float]:
        """The base point (0, A sin t), units L."""
        return (0.0, self.amplitude * math.sin(t))

    def velocity(self, t: float) -> tuple[float, float]:
        """Its velocity (0, A cos t) (time in 1/omega)."""
        return (0.0, self.amplitude * math.cos(t))

    def velocity_harmonics(self) -> tuple[tuple[float, float], ...]:
        """u_0 = a0 + a1 cos t + b1 sin t as ((a0x, a0y), (a1x, a1y), (b1x, b1y)) (read by
        the compiled integrator)."""
        return (0.0, 0.0), (0.0, self.amplitude), (0.0, 0.0)


#: the linear solution lives with the linear theory
LinearTransverse = TransverseSolution


@dataclass(frozen=True)
class TransverseDrive(PeriodicDrive):
    """The base point driven across the bundle, y(0, t) = A sin t; free tip.

    Time unit 1/omega (needs ``Sp``).

    Parameters
    ----------
    amplitude : float, default 0.05
        A, units of L, |A| <= 1.
    base : {"clamped", "hinged"}, default "clamped"
        theta(0) = clamp_angle, or no torque at the base (its angle slaved by zero base
        moment).
    periods : float, default 3
        Periods to simulate, in (0, 1e4].
    start : {"rest", "linear"}, default "rest"
        Straight along clamp_angle at t = 0, or the linear periodic state at t = 0
        (:class:`LinearTransverse`; needs clamp_angle = 0). A hinged bundle at mu = 0
        has a neutral rigid rotation: from rest it keeps the mean angle the start-up
        gives it, so compare with the linear theory from start="linear" or
        find_periodic.
    clamp_angle : float, default 0
        rad, |alpha| <= 2 pi: the clamp direction (clamped) or the initial direction of
        the straight bundle (hinged).

    Reports as :class:`Actuation` does, plus the tip displacement's first harmonic.

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters, TransverseDrive, find_periodic
    >>> beat, info = find_periodic(BundleParameters(mu=100, gamma=0, Sp=4),
    ...                            TransverseDrive(amplitude=0.05, base="hinged", start="linear"), N=40)
    >>> info.converged
    True
    """

    amplitude: float = 0.05
    base: str = "clamped"
    periods: float = 3.0
    start: str = "rest"
    clamp_angle: float = 0.0
    kind = "transverse"
    periodic = True
    output_quantities = {"mean_fluid_force": "force", "tip_amplitude": "length"}
    #: Upsilon_x and the tip displacement's first harmonic
    error_estimated = ("upsilon_x", "tip_amplitude", "tip_phase")
    #: a sweep records the tip *angle*'s harmonic under tip_amplitude/tip_phase, not the
    #: displacement's that the error estimate extrapolates: only Upsilon_x is
    sweep_estimated = ("upsilon_x",)
    moving_base = True
    needs = ("mu", "gamma", "Sp", "drag_ratio")
    stop_tolerance = None
    analysis_window = 2.0 * math.pi

    def __post_init__(self):
        object.__setattr__(self, "amplitude", _finite("amplitude", self.amplitude, AMPLITUDE_MAX))
        _choice("base", self.base, BASES)
        object.__setattr__(self, "periods", _positive("periods", self.periods, PERIODS_MAX))
        _choice("start", self.start, STARTS)
        object.__setattr__(self, "clamp_angle", _finite("clamp_angle", self.clamp_angle, ANGLE_MAX))
        if self.start == "linear" and self.clamp_angle != 0.0:
            raise ValueError("start 'linear' needs clamp_angle = 0 (the linear theory drives "
                             f"across the x axis), got clamp_angle {self.clamp_angle!r}")

    def zeta_perp(self, params: BundleParameters) -> float:
        return params.Sp ** 4

    @property
    def t_span(self) -> tuple[float, float]:
        """(0, 2 pi periods), time in 1/omega."""
        return (0.0, 2.0 * math.pi * self.periods)

    def linear(self, params: BundleParameters) -> TransverseSolution:
        """The small-amplitude theory at these parameters
        (:class:`counterbend.linear.TransverseSolution`)."""
        return LinearTransverse(params.Sp, params.mu, params.gamma, self.amplitude, self.base)

    def initial_state(self, params: BundleParameters, N: int,
                      lengths: Optional[np.ndarray] = None) -> np.ndarray:
        N = int(N)
        if self.start == "rest":
            return np.full(N, self.clamp_angle)
        return np.asarray(self.linear(params).theta(segment_midpoints(N, lengths), 0.0),
                          float).reshape(N)

    def build_model(self, params: BundleParameters, N: int,
                    lengths: Optional[np.ndarray] = None) -> Model:
        return BundleModel(N, params.mu, params.gamma, self.zeta_perp(params), params.drag_ratio,
                           ConstantBase(self.clamp_angle), hinged=self.base == "hinged",
                           base_motion=TransverseBase(self.amplitude), lengths=lengths,
                           sliding_friction=params.sliding_friction)

    def analyse(self, params: BundleParameters, model: Model,
                sample: DenseSolution) -> dict[str, Any]:
        return transverse_analysis(params, model, sample)

    # -- outside the run -------------------------------------------------------------
    def dimensional_inputs(self) -> dict[str, tuple[Any, str]]:
        return {"base_amplitude": (float(self.amplitude), "length")}

    def amplitude_text(self) -> str:
        return f"A = {self.amplitude:g} L, {self.base} base"

    def plot_title(self) -> str:
        return f"y(0,t) = {self.amplitude:g} sin t, {self.base} base"

    def base_path(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        return np.stack([np.zeros_like(t), self.amplitude * np.sin(t)], axis=-1)

    def linear_counterpart(self, result: SimulationResult) -> dict[str, float]:
        """Upsilon_x and the tip displacement's first-harmonic amplitude."""
        lin = self.linear(result.params)
        return {"upsilon_x": float(lin.upsilon_x()), "tip_displacement": float(lin.tip_amplitude)}

    def linear_tip(self, params: BundleParameters, s_tip: float) -> tuple[float, float, float]:
        if self.clamp_angle != 0.0:          # the linear solution is about angle 0
            return math.nan, math.nan, math.nan
        lin = LinearTransverse(params.Sp, params.mu, params.gamma, self.amplitude, self.base)
        s = np.array([s_tip])
        return (float(lin.upsilon_x()), float(lin.theta_amplitude(s)[0]),
                float(lin.theta_phase(s)[0]))

    def tip_lines(self, result: SimulationResult, where: str, linear: dict[str, float],
                  units: Optional[str], scales: Optional[dict[str, float]]) -> list[str]:
        out = result.scene_output
        if "tip_amplitude" not in out:
            return []
        a = float(out["tip_amplitude"])
        phys = f" = {quantity_text(a, 'length', units, scales)}" if scales else ""
        lines = [f"tip displacement first harmonic ({where}): "
                 f"{a:.6g}{plus_minus(result, 'tip_amplitude')} L{phys}, "
                 f"phase {float(out['tip_phase']):.6g}{plus_minus(result, 'tip_phase')} rad"]
        if "tip_displacement" in linear:
            lines.append(f"  linear theory: {linear['tip_displacement']:.6g} L; relative "
                         f"difference = {percent(relative_difference(a, linear['tip_displacement']))}")
        return lines

    def error_observables(self, result: SimulationResult) -> dict[str, float]:
        out = result.scene_output
        if "upsilon_x" not in out:
            return {}
        return {k: float(out[k]) for k in ("upsilon_x", "tip_amplitude", "tip_phase")}


def transverse_analysis(params: BundleParameters, model: Model,
                        sample: DenseSolution) -> dict[str, Any]:
    """Last-period results: the actuation keys (upsilon_x, mean_fluid_force,
    harmonic_amplitude, harmonic_phase, periodicity; from
    simulation.periodic_analysis, whose drag includes the base velocity) plus tip_amplitude/tip_phase of y(1, t) = a cos(t - phi) + c
    and base_angle_amplitude/base_angle_phase of theta(0, t) (hinged: slaved)."""
    out = dict(periodic_analysis(params, model, sample))
    tp, yp = last_period(sample)
    tip = np.array([model.joint_positions(t, y)[-1, 1] for t, y in zip(tp[:-1], yp[:-1])])
    a, ph = first_harmonic(tp[:-1], tip[:, None])
    out["tip_amplitude"], out["tip_phase"] = float(a[0]), float(ph[0])
    tb = np.array([model.base_tangent(t, y) for t, y in zip(tp[:-1], yp[:-1])])
    a, ph = first_harmonic(tp[:-1], tb[:, None])
    out["base_angle_amplitude"], out["base_angle_phase"] = float(a[0]), float(ph[0])
    return out
