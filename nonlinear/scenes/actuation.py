"""Angular actuation: the pinned base driven in angle, theta_b = A cos t (the paper's drive)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from counterbend.linear import actuation

from ..analysis import periodic_analysis
from .base import (AMPLITUDE_MAX, PERIODS_MAX, CosineBase, Scene, _choice, _finite, _positive,
                   segment_midpoints)

__all__ = ["Actuation", "linear_actuation"]


def linear_actuation(Sp, mu, gamma, amplitude):
    """The linear periodic solution (counterbend.linear.actuation), with .theta(s, t)."""
    return actuation(Sp, mu, gamma, amplitude)


@dataclass(frozen=True)
class Actuation(Scene):
    """Pinned base driven in angle, theta_b = A cos t, free tip.

    Time unit 1/omega, so zeta_perp = Sp^4 and one beat lasts 2 pi.

    amplitude : A in rad (paper: 0.4362), |A| <= pi
    periods : number of beats to simulate, in (0, 1e4]
    start : "rest" (straight bundle along the clamp at t = 0) or "linear"
        (the linear periodic solution at t = 0, from counterbend.linear)
    """

    amplitude: float = 0.4362
    periods: float = 3.0
    start: str = "rest"
    kind = "actuation"
    periodic = True
    output_quantities = {"mean_fluid_force": "force"}
    needs = ("mu", "gamma", "Sp", "drag_ratio")
    #: the run never stops early
    stop_tolerance = None
    #: the scene analysis needs the dense solution over the last beat
    analysis_window = 2.0 * math.pi

    def __post_init__(self):
        object.__setattr__(self, "amplitude", _finite("amplitude", self.amplitude, AMPLITUDE_MAX))
        object.__setattr__(self, "periods", _positive("periods", self.periods, PERIODS_MAX))
        _choice("start", self.start, ("rest", "linear"))

    def zeta_perp(self, params):
        return params.Sp ** 4

    def base_angle(self):
        return CosineBase(self.amplitude)

    def build_model(self, params, N, lengths=None):
        return self.pinned_model(params, N, self.base_angle(), lengths)

    def analyse(self, params, model, sample):
        """Period averages over the last beat (needs at least one simulated beat)."""
        if sample.t_end - sample.t_start < 2.0 * math.pi * (1 - 1e-12):
            return {}
        return periodic_analysis(params, model, sample)

    @property
    def t_span(self):
        return (0.0, 2.0 * math.pi * self.periods)

    def initial_state(self, params, N, lengths=None):
        s = segment_midpoints(N, lengths)
        if self.start == "rest":
            return np.full(N, self.amplitude)
        lin = actuation(params.Sp, params.mu, params.gamma, self.amplitude)
        return np.asarray(lin.theta(s, 0.0), dtype=float).reshape(N)
