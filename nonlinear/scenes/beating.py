"""Beating: a held bundle (clamped base, base point fixed) driven by its own dynein motors.

The motors (:class:`~counterbend.nonlinear.terms.Motors`, physics.md "Dynein motors") are
the only drive: above the Hopf onset of the quiescent state
(:func:`counterbend.linear.hopf`) a small perturbation grows into a beat that saturates
on a limit cycle; below it decays.  Time unit T = zeta_perp L^4/E (zeta_perp = 1, as the
relaxation's).  The run starts from the quiescent state (theta = 0, n+- = n0) with a small
seeded perturbation of the shape, or from the linear critical mode at the onset (its
theta~(s), the motors' dn~(s) and the basal sliding, scaled to the perturbation).

Results over the analysed window (the last ``window`` of the run): the tip angle's
``tip_amplitude`` (half its peak-to-peak over the last whole period) and ``beat_frequency``
(angular, 1/T, from its upward mean crossings), ``beat_period``, the ``growth_rate`` of the
tip amplitude per T (0 on a limit cycle, < 0 below onset; without two whole beats, of
|theta|), the wave ``direction`` (+1 base to tip, -1 tip to base, as
:attr:`counterbend.linear.MotorMode.direction`) and the linear onset at these parameters
(``linear_activity`` mu_a*, ``linear_frequency`` omega*); the ``basal_sliding_amplitude``
(the beat of a bundle without basal spring may be the uniform sliding mode, which does
not bend: then it is the one measured).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Mapping, Optional

import numpy as np

from counterbend.linear import HopfOnset, NoOnsetError, hopf

from ..model import Model
from ..parameters import BundleParameters, brief, scalar
from ..report import n_text, percent, relative_difference
from ..terms import MotorParameters, Motors
from .base import (DURATION_MAX, ConstantBase, DenseSolution, Scene, _choice, _positive,
                   segment_midpoints)

if TYPE_CHECKING:                      # results are built above the scenes
    from ..result import SimulationResult

__all__ = ["BEATING_SWEEP", "Beating", "beat_analysis", "check_motor_friction", "check_seed",
           "linear_onset", "motor_parameters", "motor_state_from_frame", "seeded_shape",
           "travelling_index", "upward_crossings", "wave_direction"]

STARTS = ("perturbation", "critical_mode")
#: largest initial perturbation (rad): a perturbation, not a shape
PERTURBATION_MAX = 1.0
#: samples of the analysed window per period of the linear onset (the beat's own period
#: is within tens of % of it), and their bounds (a batch keeps every sample of every case)
SAMPLES_PER_PERIOD = 100
WINDOW_SAMPLES = (512, 8192)
#: a beat bends when max |theta| exceeds this fraction of the basal sliding's max |Delta0/a|
#: (below it theta is round-off: the uniform sliding mode of a bundle without basal spring)
BENDING_FLOOR = 1e-9
#: smooth modes of the seeded perturbation: theta(s) = sum_k c_k sin((k - 1/2) pi s)
PERTURBATION_MODES = 4
#: why a beat's frequency is NaN (stored beside it in the trajectory file)
FEW_PERIODS = ("fewer than two whole periods in the analysis window: a longer duration or "
               "window measures them")

#: what a sweep of beating bundles records over the analysed window (name: description)
BEATING_SWEEP = {
    "tip_amplitude": "half peak-to-peak of the tip segment's angle over the last period, rad",
    "beat_frequency": "angular frequency of the beat (tip angle's mean crossings), 1/T",
    "growth_rate": ("growth rate of the tip amplitude over the window, 1/T (0: a limit cycle; "
                    "no beat: of |theta|)"),
    "direction": "wave direction: +1 base to tip, -1 tip to base, 0 none",
    "travelling": ("travelling index of the wave in [0, 1]: 1 a pure travelling wave, 0 a "
                   "standing one (the direction's weight)"),
    "basal_sliding_amplitude": "half peak-to-peak of the basal sliding Delta0/a over the last "
                               "period",
    "linear_activity": "the linear Hopf onset mu_a* at these parameters (counterbend.linear.hopf)",
    "linear_frequency": "the linear onset frequency omega*, 1/T",
    "activity_ratio": "mu_a / mu_a*",
}


def motor_parameters(value: object, name: str = "motors") -> MotorParameters:
    """``value`` as :class:`MotorParameters`: one already, or a mapping of its fields
    (a scene file's ``[motors]`` table, a trajectory file's JSON); a one-line error naming
    the field otherwise."""
    if isinstance(value, MotorParameters):
        return value
    if isinstance(value, Mapping):
        known = MotorParameters.__dataclass_fields__
        extra = [k for k in value if k not in known]
        if extra:
            raise ValueError(f"{name}: unknown field {extra[0]!r} (allowed: "
                             f"{', '.join(known)})")
        if "activity" not in value:
            raise ValueError(f"{name}: activity is required (the motor activity mu_a >= 0)")
        return MotorParameters(**dict(value))
    raise ValueError(f"{name} must be MotorParameters or a table of its fields, got "
                     f"{brief(value)}")


def check_seed(value: object) -> int:
    """A perturbation's seed: an integer in [0, 2^63) (a float with an integer value
    accepted), else a one-line error naming it."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0 \
            or value >= 2 ** 63:
        raise ValueError(f"seed must be an integer in [0, 2^63), got {brief(value)}")
    return int(value)


def motor_state_from_frame(model: Model, result: SimulationResult, j: int,
                           mechanical: np.ndarray) -> np.ndarray:
    """The whole state of frame j of a stored run with motors (restart): its ``mechanical``
    part, the basal sliding when the model has it as a coordinate (the frames'
    ``basal_sliding``), then n+ and n- (the ``motors`` frame fields)."""
    parts = [np.asarray(mechanical, float)]
    if model.sliding_coordinate:
        if result.basal_sliding is None:
            raise ValueError("restart of a run with motors and basal sliding needs its "
                             "frames' basal_sliding: record the 'sliding' observable")
        parts.append(np.array([float(np.asarray(result.basal_sliding)[j])]))
    if result.n_plus is None or result.n_minus is None:
        raise ValueError("restart of a run with motors needs its frames' n_plus and n_minus")
    return np.concatenate(parts + [np.asarray(result.n_plus[j], float),
                                   np.asarray(result.n_minus[j], float)])


def wave_direction(hat: np.ndarray) -> int:
    """The direction of the travelling wave whose first harmonic (e^{i omega t}, omega > 0)
    is ``hat`` at the segments, base to tip: +1 base to tip, -1 tip to base, 0 none -- the
    sign of -int Im(conj(hat) hat') ds (midpoint rule between the segments; its sign only),
    as :attr:`counterbend.linear.MotorMode.direction`."""
    flux = _phase_flux(hat)
    return 0 if flux == 0.0 else (1 if flux < 0 else -1)


def _phase_flux(hat: np.ndarray) -> float:
    """int Im(conj(hat) hat') ds by the midpoint rule between the segments (< 0: the phase
    runs base to tip), shared by :func:`wave_direction` and :func:`travelling_index`."""
    return float(np.sum((np.conj(0.5 * (hat[:-1] + hat[1:])) * np.diff(hat)).imag))


def travelling_index(hat: np.ndarray) -> float:
    """How travelling the wave of first harmonic ``hat`` (segments, base to tip) is, in
    [0, 1]: |int Im(conj(hat) hat') ds| / int |hat| |hat'| ds (the midpoint rule of
    :func:`wave_direction`).  1: a pure travelling wave hat = a e^{-iks} (constant
    modulus, the phase changing at one rate); 0: a standing wave (one phase everywhere);
    in between a wave whose phase changes only in part or in both senses along s, where
    :func:`wave_direction` is the sign of a nearly cancelling integral: report the two
    together.  0 without a wave (hat = 0)."""
    norm = float(np.sum(np.abs(0.5 * (hat[:-1] + hat[1:])) * np.abs(np.diff(hat))))
    return abs(_phase_flux(hat)) / norm if norm > 0.0 else 0.0


#: largest relaxation rate max(mu, 1) / xi0 (per T) of a basal sliding held only by the
#: motors' friction at rest xi0 = 2 mu_a c n0: measured at mu = 100, a rate of 1e22 runs
#: and 1e27 fails (the Newton matrix loses the other rates' digits; a friction that
#: underflows divides by zero), so 1e20 with a margin
BASAL_RATE_MAX = 1e20


def check_motor_friction(params: BundleParameters, motors: MotorParameters) -> None:
    """The motors' states need the basal sliding a coordinate (some friction) or pinned
    (gamma = 0): with a compliant base and no sliding_friction, the motors' friction at
    rest xi0 = 2 activity sliding_time n0 is the basal sliding's only friction, and its
    relaxation rate max(mu, 1) / xi0 must stay <= BASAL_RATE_MAX per T; a one-line error
    naming the fields otherwise."""
    if params.gamma > 0.0 and params.sliding_friction == 0.0:
        xi0 = 2.0 * motors.activity * motors.sliding_time * motors.quiescent_fraction
        floor = max(float(params.mu), 1.0) / BASAL_RATE_MAX
        if not xi0 >= floor:
            raise ValueError(
                f"motors.activity: with a compliant base (gamma = {params.gamma:g} > 0) and "
                f"no sliding_friction the motors' friction at rest 2 activity sliding_time n0 "
                f"(the basal sliding's only friction) must be >= max(mu, 1) / "
                f"{BASAL_RATE_MAX:g} = {floor:.3g}, got {xi0:.3g} (activity "
                f"{motors.activity:g}, sliding_time {motors.sliding_time:g}, n0 "
                f"{motors.quiescent_fraction:.3g}); or set sliding_friction > 0")


@functools.lru_cache(maxsize=64)
def _onset(mu: float, gamma: float, duty_ratio: float, force_ratio: float,
           binding_time: float, sliding_time: float) -> Optional[HopfOnset]:
    try:
        return hopf(mu, gamma, duty_ratio=duty_ratio, force_ratio=force_ratio,
                    binding_time=binding_time, sliding_time=sliding_time)
    except NoOnsetError:
        return None


def linear_onset(params: BundleParameters, motors: MotorParameters) -> Optional[HopfOnset]:
    """The first Hopf onset of the quiescent bundle at these parameters (None: none)."""
    return _onset(float(params.mu), float(params.gamma), motors.duty_ratio,
                  motors.force_ratio, motors.binding_time, motors.sliding_time)


@dataclass(frozen=True)
class Beating(Scene):
    """A held bundle (clamped base theta_b = 0, base point fixed, free tip) beating by its
    own dynein motors (module docstring). Time unit T = zeta_perp L^4/E (``Sp`` unused).

    Parameters
    ----------
    motors : MotorParameters or a mapping of its fields
        The motors' dimensionless groups (a scene file's ``[motors]`` table).
    duration : float, default 0.05
        Simulated time, in (0, 1e4] (a beat near onset lasts ~1e-3 T).
    perturbation : float, default 1e-3
        Largest initial |theta| (rad), in (0, 1].
    seed : int, default 0
        Seed of the perturbation's shape (start "perturbation"), >= 0.
    start : {"perturbation", "critical_mode"}, default "perturbation"
        The quiescent state with a smooth seeded shape theta(s) = sum_k c_k sin((k - 1/2)
        pi s) (k = 1..4, c_k standard normal), or the linear critical mode
        (``counterbend.linear.hopf(...).mode``: theta~, dn~, basal sliding), each scaled
        to max |theta| = perturbation.
    window : float, default 0.5
        The analysed part of the run, the last ``window`` of ``duration``, in (0, 1].

    Examples
    --------
    >>> from counterbend.nonlinear import Beating, BundleParameters, MotorParameters, simulate
    >>> res = simulate(BundleParameters(mu=100, gamma=0.5),
    ...                Beating(MotorParameters(800.0), duration=0.01), N=10, n_frames=5)
    >>> res.scene_output["growth_rate"] < 0      # below the onset mu_a* = 1066: it decays
    True
    """

    motors: MotorParameters
    duration: float = 0.05
    perturbation: float = 1e-3
    seed: int = 0
    start: str = "perturbation"
    window: float = 0.5
    kind = "beating"
    needs = ("mu", "gamma", "drag_ratio")
    #: the [motors] table of a scene file is this scene's ``motors`` field
    tables: ClassVar[Mapping[str, type]] = {"motors": MotorParameters}
    frame_observables = ("motors",)
    #: the sliding drawn as a kymograph beside theta and n+ - n- (counterbend plot)
    kymographs = ("sliding",)
    base_marker = "s"
    sweep_table = BEATING_SWEEP
    snapshot_caption = "over the last period"

    def __post_init__(self):
        object.__setattr__(self, "motors", motor_parameters(self.motors))
        object.__setattr__(self, "duration", _positive("duration", self.duration, DURATION_MAX))
        object.__setattr__(self, "perturbation", _positive("perturbation", self.perturbation,
                                                           PERTURBATION_MAX))
        object.__setattr__(self, "seed", check_seed(self.seed))
        _choice("start", self.start, STARTS)
        object.__setattr__(self, "window", scalar("window", self.window, 0.0, 1.0,
                                                  low_open=True))

    @property
    def analysis_window(self) -> float:              # type: ignore[override]
        """The analysed last part of the run, ``window * duration`` (T)."""
        return self.window * self.duration

    def zeta_perp(self, params: BundleParameters) -> float:
        return 1.0

    @property
    def t_span(self) -> tuple[float, float]:
        """(0, duration), time in zeta_perp L^4/E."""
        return (0.0, self.duration)

    def check_bundle(self, params: BundleParameters) -> None:
        check_motor_friction(params, self.motors)

    def build_model(self, params: BundleParameters, N: int,
                    lengths: Optional[np.ndarray] = None) -> Model:
        """The clamped, pinned bundle with the motors between its filaments."""
        check_motor_friction(params, self.motors)
        model = self.pinned_model(params, N, ConstantBase(0.0), lengths)
        return model.with_terms([Motors(int(N), self.motors, lengths=model.h)])

    def onset(self, params: BundleParameters) -> Optional[HopfOnset]:
        """The linear Hopf onset at these parameters (None: the motors have none)."""
        return linear_onset(params, self.motors)

    def initial_state(self, params: BundleParameters, N: int,
                      lengths: Optional[np.ndarray] = None) -> np.ndarray:
        N = int(N)
        s = segment_midpoints(N, lengths)
        model = self.build_model(params, N, lengths)
        if self.start == "perturbation":
            return model.complete_state(self.perturbation * seeded_shape(self.seed, s))
        onset = self.onset(params)
        if onset is None:
            raise ValueError("start 'critical_mode' needs a Hopf onset, and these motors have "
                             "none (counterbend.linear.hopf); use start 'perturbation'")
        mode = onset.mode
        theta = np.asarray(mode.theta_tilde(s), complex)
        scale = (self.perturbation / float(np.max(np.abs(theta)))) if mode.bending else \
            self.perturbation / max(abs(complex(mode.basal_sliding)), 1e-300)
        y = model.complete_state(np.real(scale * theta))
        dn = np.real(scale * np.asarray(mode.motor_tilde(s), complex))
        n0 = self.motors.quiescent_fraction
        o = y.size - 2 * N                        # n+ (N), n- (N): the states, last
        y[o:o + N] = n0 + 0.5 * dn
        y[o + N:o + 2 * N] = n0 - 0.5 * dn
        if model.sliding_coordinate:
            y[N] = float(np.real(scale * complex(mode.basal_sliding)))
        return y

    def state_from_frame(self, result: SimulationResult, j: int) -> np.ndarray:
        """The state of frame j of a stored run (restart): theta, the basal sliding when it
        is a coordinate, n+, n- (the ``motors`` frame fields)."""
        model = self.build_model(result.params, result.N, result.segment_lengths)
        return motor_state_from_frame(model, result, j, np.asarray(result.theta[j], float))

    def analyse(self, params: BundleParameters, model: Model,
                sample: DenseSolution) -> dict[str, Any]:
        onset = self.onset(params)
        periods = (self.analysis_window * onset.frequency / (2.0 * math.pi)
                   if onset is not None else math.inf)
        samples = int(min(max(SAMPLES_PER_PERIOD * periods, WINDOW_SAMPLES[0]),
                          WINDOW_SAMPLES[1]))
        out = beat_analysis(model, sample, self.analysis_window, samples)
        out["linear_activity"] = math.nan if onset is None else float(onset.activity)
        out["linear_frequency"] = math.nan if onset is None else float(onset.frequency)
        return out

    # -- outside the run -------------------------------------------------------------
    def amplitude_text(self) -> str:
        return f"mu_a = {self.motors.activity:g}"

    def plot_title(self) -> str:
        return f"motors μ_a = {self.motors.activity:g}"

    def linear_counterpart(self, result: SimulationResult) -> dict[str, float]:
        onset = self.onset(result.params)
        if onset is None:
            return {}
        return {"activity": float(onset.activity), "beat_frequency": float(onset.frequency),
                "direction": float(onset.direction)}

    def summary_lines(self, result: SimulationResult, units: Optional[str],
                      scales: Optional[dict[str, float]]) -> list[str]:
        out = result.scene_output
        if "tip_amplitude" not in out:
            return []
        lin = self.linear_counterpart(result)
        w = float(out["beat_frequency"])
        amp = float(out["tip_amplitude"])
        grow = float(out["growth_rate"])
        phys = window = ""
        if scales:
            window = f" = {self.analysis_window * scales['time']:.4g} s"
            if math.isfinite(w):
                phys = f" = {w / scales['time'] / (2 * math.pi):.4g} Hz"
        beat = (f"frequency omega = {w:.6g} /T{phys}, growth rate of the amplitude "
                f"{grow:.4g} /T, direction {int(out['direction']):+d} (+1: base to tip; "
                f"travelling index {float(out.get('travelling', math.nan)):.2f}, 1 "
                f"travelling, 0 standing)"
                if math.isfinite(w) else
                f"growth rate of |theta| {grow:.4g} /T; frequency and direction not measured "
                f"({FEW_PERIODS})")
        lines = [f"beat over the last {self.analysis_window:g} T{window} (nonlinear, mu_a = "
                 f"{self.motors.activity:g}, {n_text(result)}): tip amplitude {amp:.6g} rad "
                 f"(basal sliding {float(out['basal_sliding_amplitude']):.4g} a), {beat}"]
        if lin:
            lines.append(f"  linear Hopf onset: mu_a* = {lin['activity']:.6g} (mu_a/mu_a* = "
                         f"{self.motors.activity / lin['activity']:.4g}), omega* = "
                         f"{lin['beat_frequency']:.6g} /T (relative difference of omega = "
                         f"{percent(relative_difference(w, lin['beat_frequency']))}), "
                         f"direction {int(lin['direction']):+d}")
        else:
            lines.append("  linear theory: these motors have no Hopf onset "
                         "(counterbend.linear.hopf)")
        return lines

    def undefined_results(self, output: Mapping[str, Any]) -> dict[str, str]:
        """{result: why} for results that are NaN because they were not measured."""
        if not math.isfinite(float(output.get("beat_frequency", 0.0))):
            return {k: FEW_PERIODS for k in ("beat_frequency", "beat_period")}
        return {}

    def sweep_values(self, params: BundleParameters, result: SimulationResult,
                     want: tuple[str, ...]) -> dict[str, float]:
        so = result.scene_output
        if "tip_amplitude" not in so:
            raise RuntimeError("the beat analysis did not run (a failed or stopped run)")
        out = {k: float(np.asarray(so[k])) for k in BEATING_SWEEP if k in so}
        out["activity_ratio"] = self.motors.activity / out["linear_activity"] \
            if math.isfinite(out.get("linear_activity", math.nan)) else math.nan
        return out


def seeded_shape(seed: int, s: np.ndarray) -> np.ndarray:
    """The seeded perturbation's shape at arclengths s: sum_k c_k sin((k - 1/2) pi s), k =
    1..4, c_k standard normal from ``seed``, scaled to max |.| = 1 on [0, 1] (the same shape
    on every grid)."""
    c = np.random.default_rng(int(seed)).standard_normal(PERTURBATION_MODES)
    k = np.arange(1, PERTURBATION_MODES + 1) - 0.5

    def shape(x):
        return np.sin(np.pi * np.outer(np.asarray(x, float), k)) @ c
    return shape(s) / float(np.max(np.abs(shape(np.linspace(0.0, 1.0, 1001)))))


def upward_crossings(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Times where x crosses 0 upwards (linear interpolation)."""
    k = np.nonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
    return t[k] - x[k] * (t[k + 1] - t[k]) / (x[k + 1] - x[k])


def beat_analysis(model: Model, sample: DenseSolution, window: float,
                  samples: int) -> dict[str, Any]:
    """The beat of a held bundle over the last ``window`` of the dense solution, from
    ``samples`` uniform times: the tip segment's angle (or, for a beat that does not bend,
    |theta| at round-off beside the basal sliding, as the uniform sliding mode without a
    basal spring: the basal sliding Delta0/a); its periods from the upward crossings of its
    mean, the amplitude (half peak-to-peak) of each period and their growth rate (without
    two whole periods: the growth rate of |theta| over the window, no frequency); the
    amplitudes of the tip angle and of the basal sliding over the last period; the wave
    direction from the first harmonic theta^(s) over the whole periods
    (:func:`wave_direction`; 0 without bending) and its weight (:func:`travelling_index`)."""
    t = np.linspace(max(sample.t_start, sample.t_end - window), sample.t_end, int(samples))
    y = np.asarray(sample(t), float)
    theta = y[:, :model.N]
    tip = theta[:, -1]
    d0 = y[:, model.N] if model.sliding_coordinate else np.zeros(t.size)
    bends = float(np.max(np.abs(theta))) > BENDING_FLOOR * float(np.max(np.abs(d0)))
    signal = tip if bends else d0
    nan = math.nan
    ups = upward_crossings(t, signal - float(np.mean(signal)))
    if ups.size < 3:                      # fewer than two whole periods: no beat measured
        norm = np.sqrt(np.sum(theta * theta, axis=1))
        growth = float(np.polyfit(t, np.log(norm), 1)[0]) if np.all(norm > 0) else nan
        return dict(tip_amplitude=0.5 * float(np.ptp(tip)), beat_frequency=nan,
                    beat_period=nan, growth_rate=growth, direction=0, travelling=nan,
                    basal_sliding_amplitude=0.5 * float(np.ptp(d0)))
    period = float((ups[-1] - ups[0]) / (ups.size - 1))
    amps = np.array([0.5 * float(np.ptp(signal[(t >= a) & (t <= b)]))
                     for a, b in zip(ups[:-1], ups[1:])])
    mids = 0.5 * (ups[:-1] + ups[1:])
    if amps.size >= 2 and np.all(amps > 0):
        growth = float(np.polyfit(mids, np.log(amps), 1)[0])
    else:
        growth = nan
    omega = 2.0 * math.pi / period
    inside = (t >= ups[0]) & (t < ups[-1])
    last = (t >= ups[-2]) & (t <= ups[-1])
    phase = np.exp(-1j * omega * t[inside])
    hat = phase @ theta[inside] / inside.sum()               # theta^(s_i), e^{i omega t}
    return dict(tip_amplitude=0.5 * float(np.ptp(tip[last])), beat_frequency=omega,
                beat_period=period, growth_rate=growth,
                direction=wave_direction(hat) if bends else 0,
                travelling=travelling_index(hat) if bends else nan,
                basal_sliding_amplitude=0.5 * float(np.ptp(d0[last])))
