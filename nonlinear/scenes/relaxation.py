"""Relaxation: a clamped bundle relaxing from an initial shape (the paper's L^2-L^3 regimes)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Optional, TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from counterbend.linear import relaxation_eigenvalues, relaxation_mode

from ..analysis import decay_rate
from ..model import Model
from ..parameters import BundleParameters, brief
from ..report import late_decay_rate, n_text, percent, plus_minus, relative_difference

from .base import (BaseAngle, ANGLE_MAX, DURATION_MAX, MODE_MAX, SHAPE_ANGLE_MAX, ConstantBase, Scene,
                   _finite, _positive, segment_midpoints)

if TYPE_CHECKING:                      # results are built above the scenes
    from ..result import SimulationResult

__all__ = ["Relaxation", "linear_relaxation_shape"]


def linear_relaxation_shape(mu: float, gamma: float, n: int) -> Callable[[ArrayLike], np.ndarray]:
    """Callable S_n(s) of linear relaxation mode n, max |S| = 1."""
    return relaxation_mode(mu, gamma, n).shape


@dataclass(frozen=True)
class Relaxation(Scene):
    """A clamped bundle (theta(0) = clamp_angle, free tip) relaxing from a shape.

    Time unit zeta_perp L^4 / E (``Sp`` is not used).

    Parameters
    ----------
    initial : tuple, array or callable, default ("arc", 1.0)
        The initial shape theta - clamp_angle (rad), one of: ``("mode", n, amplitude)``,
        the linear relaxation mode n (``counterbend.linear.relaxation_mode``) normalised
        to max |S| = 1, times amplitude; ``("arc", curvature)``, theta = curvature s; an
        array of N segment angles (at the midpoints); a callable theta(s). Curvatures,
        amplitudes and angles at most 4 pi; n in [1, 50].
    duration : float, default 0.1
        Simulated time, in (0, 1e4].
    clamp_angle : float, default 0
        alpha, rad, |alpha| <= 2 pi.

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters, Relaxation, simulate
    >>> res = simulate(BundleParameters(mu=100, gamma=0),
    ...                Relaxation(initial=("mode", 1, 0.01), duration=0.01), N=40)
    >>> bool(res.energy[-1] < res.energy[0])
    True
    """

    initial: object = ("arc", 1.0)
    duration: float = 0.1
    clamp_angle: float = 0.0
    kind = "relaxation"
    needs = ("mu", "gamma", "drag_ratio")
    stop_tolerance = None
    analysis_window = 0.0
    #: the late decay rate of the shape (-d ln E / dt / 2 over the second half of the
    #: run) and theta at the tip at the end
    error_estimated = ("decay_rate", "tip_angle")
    #: the decay rate is measured on the frames' energies
    error_frame_observables = ("energies",)
    sweep_estimated = ("tip_angle",)
    decays = True
    base_marker = "s"
    snapshot_caption = "log-spaced in time"

    def __post_init__(self):
        object.__setattr__(self, "duration", _positive("duration", self.duration, DURATION_MAX))
        object.__setattr__(self, "clamp_angle", _finite("clamp_angle", self.clamp_angle, ANGLE_MAX))
        ini = self.initial
        if isinstance(ini, tuple) and ini and isinstance(ini[0], str):
            kind = ini[0]
            if kind == "mode":
                if len(ini) != 3:
                    raise ValueError("initial ('mode', n, amplitude) needs 3 entries, "
                                     f"got {brief(ini)}")
                n = ini[1]
                if (isinstance(n, bool) or not isinstance(n, (int, np.integer, float))
                        or (isinstance(n, float) and not math.isfinite(n))
                        or int(n) != n or not 1 <= n <= MODE_MAX):
                    raise ValueError(f"initial mode number must be an integer in [1, {MODE_MAX}], "
                                     f"got {brief(n)}")
                _finite("initial mode amplitude", ini[2], SHAPE_ANGLE_MAX)
            elif kind == "arc":
                if len(ini) != 2:
                    raise ValueError(f"initial ('arc', curvature) needs 2 entries, got {brief(ini)}")
                _finite("initial arc curvature", ini[1], SHAPE_ANGLE_MAX)
            else:
                raise ValueError(f"initial kind must be 'mode' or 'arc', got {brief(kind)}")
        elif callable(ini):
            pass
        else:
            try:
                arr = np.asarray(ini, dtype=float)
            except (TypeError, ValueError):
                raise ValueError("initial must be ('mode', n, amplitude), ('arc', curvature), "
                                 "an array of N angles or a callable theta(s), got "
                                 f"{type(ini).__name__}") from None
            if arr.ndim != 1 or arr.size == 0:
                raise ValueError(f"initial must be a 1-D array of segment angles, got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError("initial must contain only finite values")
            if np.max(np.abs(arr)) > SHAPE_ANGLE_MAX:
                raise ValueError(f"initial angles must be in [-4 pi, 4 pi] (relative to the "
                                 f"clamp), got {float(np.max(np.abs(arr))):g}")
            object.__setattr__(self, "initial", arr)

    def zeta_perp(self, params: BundleParameters) -> float:
        return 1.0

    def base_angle(self) -> BaseAngle:
        """theta_b = clamp_angle (constant)."""
        return ConstantBase(self.clamp_angle)

    def build_model(self, params: BundleParameters, N: int,
                    lengths: Optional[np.ndarray] = None) -> Model:
        return self.pinned_model(params, N, self.base_angle(), lengths)

    @property
    def t_span(self) -> tuple[float, float]:
        """(0, duration), time in zeta_perp L^4/E."""
        return (0.0, self.duration)

    def initial_state(self, params: BundleParameters, N: int,
                      lengths: Optional[np.ndarray] = None) -> np.ndarray:
        s = segment_midpoints(N, lengths)
        ini = self.initial
        if isinstance(ini, tuple) and isinstance(ini[0], str):
            if ini[0] == "arc":
                shape = float(ini[1]) * s
            else:
                mode_shape = linear_relaxation_shape(params.mu, params.gamma, int(ini[1]))
                shape = float(ini[2]) * np.asarray(mode_shape(s), dtype=float)
        elif callable(ini):
            shape = np.asarray(ini(s), dtype=float)
            if shape.shape != (N,) or not np.all(np.isfinite(shape)):
                raise ValueError(f"initial callable must return {N} finite values at the midpoints")
        else:
            shape = np.asarray(ini, dtype=float)
            if shape.size != N:
                raise ValueError(f"initial array length must equal N = {N}, got {shape.size}")
        return self.clamp_angle + shape

    # -- outside the run -------------------------------------------------------------
    def plot_title(self) -> str:
        ini = self.initial
        if isinstance(ini, tuple) and ini and ini[0] == "mode":
            return f"from mode {int(ini[1])} × {float(ini[2]):g}"
        if isinstance(ini, tuple) and ini and ini[0] == "arc":
            return f"from arc κ = {float(ini[1]):g}"
        return "from a given shape"

    def summary_lines(self, result: SimulationResult, units: Optional[str],
                      scales: Optional[dict[str, float]]) -> list[str]:
        est = result.error_estimate
        found = late_decay_rate(result) if est is None else result.scene_output.get("decay_rate")
        rate = None if found is None else float(np.asarray(found))
        if rate is not None and math.isfinite(rate):
            lam4 = float(relaxation_eigenvalues(result.params.mu, result.params.gamma, 1)[0]) ** 4
            phys = (f" = {rate / scales['time']:.4g} s-1" if scales else "")
            return [f"late decay rate of the shape (nonlinear, {n_text(result)}, from the elastic "
                    f"energy E(t) over the second half of the run): -d ln E/dt / 2 = {rate:.6g}"
                    f"{plus_minus(result, 'decay_rate')} (units of E/(zeta_perp L^4)){phys}",
                    f"  linear theory, first clamped mode: lambda_1^4 = {lam4:.6g}; relative "
                    f"difference = {percent(relative_difference(rate, lam4))}"]
        if rate is None and result.energy_bending is not None:
            return ["late decay rate of the shape: not measured (fewer than 5 frames in the "
                    "second half of the run with an elastic energy above 1e-12 of its "
                    "largest: the shape had relaxed to the integrator's noise; shorten "
                    "[scene] duration)"]
        return []

    def error_observables(self, result: SimulationResult) -> dict[str, float]:
        if result.theta is None or not len(result.theta):
            return {}
        if result.energy_bending is not None:
            energy = result.energy
        else:                                  # not recorded: the energies of the frames
            model = self.build_model(result.params, result.N)
            energy = np.array([sum(model.energies(t, th)) for t, th in zip(result.t, result.theta)])
        rate = decay_rate(result.t, energy)
        return {"decay_rate": math.nan if rate is None else rate,
                "tip_angle": float(result.theta[-1, -1])}
