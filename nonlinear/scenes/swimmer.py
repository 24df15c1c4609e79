r"""Free swimmer: a head at s = 0, dynein motors driving sliding, nothing held.

Units as the linear theory's (:func:`counterbend.linear.swimming`, ``linear/PHYSICS.md``
section 10): L = 1, E = 1, time 1/omega (zeta_perp = Sp^4, one beat lasts 2 pi).  The
motors add the sliding force density ``f_a = amplitude sin(wavenumber s - t)`` (units
E/(a L^2), the shear force's; positive f_a drives Delta > 0; wavenumber > 0: a wave from
base to tip), :class:`~counterbend.nonlinear.terms.ActiveSliding`.  The head is a
prolate spheroid (semi-major axis ``head_radius`` L along the axis, ``head_aspect``,
viscosity ``eta/zeta_perp``), the base tangent fixed along its axis
(:mod:`counterbend.nonlinear.terms.head`); head_radius = 0 is a bare free bundle.  The
swimmer is force- and torque-free at every instant
(a :class:`~counterbend.nonlinear.model.Model` with the free base condition
:class:`~counterbend.nonlinear.terms.FreeBase`).

Results (``result.scene_output``, ``/counterbend/results`` of the file), over the last
beat: ``swimming_speed`` U (the mean velocity of the head centre along the mean heading,
the head's forward axis -t(phi): U > 0 head first, as the linear theory's),
``mean_velocity`` (2,), ``heading`` (2,), ``lateral_speed`` (across the heading),
``rotation_rate`` (mean dphi/dt), ``power`` (mean power dissipated, E omega/L),
``efficiency`` (Lighthill: (zeta_par L + zeta_h,par) U^2 / power, as the linear theory's;
undefined at zero drive, amplitude = 0 with no active moment: stored as NaN, its dataset's
``undefined`` attribute saying why),
``periodicity`` (max change of the shape theta - phi over the beat) and
``linear_swimming_speed`` / ``linear_efficiency`` (the small-amplitude theory at these
parameters).  Frames: the head centre and angle (``/particles/head``) and the net force
and torque on the swimmer (``/observables/net_force``, ``net_torque``: round-off).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Optional

import numpy as np

from counterbend.linear import SwimmerSolution, swimming
from counterbend.linear.checks import number_text

from .._observables import head_block
from ..analysis import last_period, spectral_rates
from ..fields import FrameField, frame_group
from ..model import Model
from ..report import percent, relative_difference
from ..terms import (ActiveMoment, ActiveSliding, Bending, FreeBase, Head, MotorParameters,
                     Motors, RFTDrag, Sliding, segment_lengths)
from ..units import unit_string
from ._drive import deviation
from .beating import (PERTURBATION_MAX, check_motor_friction, check_seed, motor_parameters,
                      motor_state_from_frame, seeded_shape, travelling_index, upward_crossings,
                      wave_direction)
from .base import (DenseSolution, PERIODS_MAX, Scene, _choice, _finite, _positive, frame_sliding,
                   segment_midpoints)
from ..parameters import BundleParameters, scalar

if TYPE_CHECKING:                      # results are built above the scenes
    from ..result import SimulationResult

__all__ = ["AMPLITUDE_MAX", "HEAD", "HEAD_RADIUS_MAX", "SWIMMER_SWEEP", "Swimmer", "WAVENUMBER_MAX",
           "swimmer_analysis"]

#: largest |amplitude| (E/(a L^2)): cross-links of mu = 1e4 need A ~ mu k theta ~ 6e4
#: for a 1-rad beat at k = 2 pi; at small mu such forces coil the bundle (measured, N = 40,
#: Sp = 4: mu = 0, A = 1e3 runs a beat in 4400 steps, 2 s; A = 1e4 stalls, a clear failure)
AMPLITUDE_MAX = 1e5
#: largest |wavenumber| (per L): 16 wavelengths on the bundle (each needs >= 8 segments)
WAVENUMBER_MAX = 32 * math.pi
#: segments per wavelength at least (the drive's segment integrals are exact, the shape's
#: h^2 error at 8 per wavelength is ~ (2 pi / 8)^2 / 24 = 3 %)
SEGMENTS_PER_WAVELENGTH = 8
#: largest head (units of L): at 10 L the head is ~ held (its drags 1e2-1e4 x the bundle's)
HEAD_RADIUS_MAX = 10.0
#: smallest head other than none: its pitch relaxes at ~ (2/h)/(zeta_perp c_rot) ~ 1e12 at
#: 1e-4 L (measured: N = 40, Sp = 4, one beat in 570 steps, as without a head); far below,
#: c_rot ~ b^3 underflows and the head angle's equation degenerates
HEAD_RADIUS_MIN = 1e-4
#: most elongated head (semi-major / semi-minor axis)
HEAD_ASPECT_MAX = 100.0
#: viscosity eta/zeta_perp: slender-body theory gives (ln(L/r_f) + 1/2)/(4 pi), 0.22-0.77
#: for L/r_f = 10-1e4; (0, 10] leaves room for other drag laws
VISCOSITY_MAX = 10.0
STARTS = ("rest", "linear", "perturbation")
#: what drives the sliding: the prescribed active sliding A sin(k s - t), or dynein motors
DRIVES = ("sliding", "motors")
#: samples of the analysed window of a motor-driven swimmer (its beat is its own: whole
#: beats are found in it, ~100 samples per beat over ~half the run)
MOTOR_WINDOW_SAMPLES = 2048
#: the last-beat scalars (error bars extrapolate them; validation/error_estimate.py)
SCALARS = ("swimming_speed", "efficiency", "rotation_rate", "power")
#: what a sweep of swimmers records over the last beat (name: description)
SWIMMER_SWEEP = {
    "swimming_speed": "speed along the mean heading over the last beat, L omega (> 0: head first)",
    "swimming_speed_linear": "the small-amplitude theory's swimming speed (counterbend.linear.swimming)",
    "swimming_speed_deviation": "relative deviation of the swimming speed from the linear theory",
    "efficiency": "Lighthill efficiency over the last beat",
    "efficiency_linear": "the linear theory's Lighthill efficiency",
    "rotation_rate": "mean rotation rate of the head over the last beat, rad omega",
    "power": "mean power dissipated over the last beat, E omega / L",
}


def _head_frame(model, t, y):
    """The head's pose and the net fluid load on the swimmer at one state."""
    return model.head_frame(t, y)


#: the free swimmer's own frame fields (recorded in every swimmer run)
HEAD = frame_group("head", _head_frame, (
    FrameField("head_position", ("head", "xy"), "length", "swimmer's head centre",
               path="particles/head/position"),
    FrameField("head_orientation", ("head",), "angle", "swimmer's head angle",
               path="particles/head/orientation"),
    FrameField("net_force", ("xy",), "force", "fluid force on the whole swimmer"),
    FrameField("net_torque", (), "torque", "fluid torque on the whole swimmer")),
    "the head's centre and angle phi = theta(0), and the net fluid force and torque "
    "(about the base joint) on the whole swimmer (zero: round-off)", selectable=False,
    block=head_block)


@dataclass(frozen=True)
class Swimmer(Scene):
    """A free swimmer: a rigid head at s = 0, motors driving the sliding, nothing held.

    The motors add the sliding force f_a(s, t) = A sin(k s - t) between the filaments;
    head and bundle are force- and torque-free (module docstring). Time unit 1/omega
    (needs ``Sp``).

    Parameters
    ----------
    amplitude : float, default 100
        A, units E/(a L^2) (the shear force's), |A| <= 1e5.
    wavenumber : float, default 2 pi
        k per L, |k| <= 32 pi (> 0: a wave from base to tip).
    periods : float, default 4
        Beats to simulate, in (0, 1e4].
    head_radius : float, default 0.1
        Semi-major axis of the prolate head, units of L: 0 (no head) or in [1e-4, 10].
    head_aspect : float, default 2
        Semi-major over semi-minor axis, in [1, 100] (1: a sphere).
    viscosity : float, default 0.5
        eta / zeta_perp of the head's Stokes drags, in (0, 10].
    start : {"linear", "rest"}, default "linear"
        The linear periodic waveform (with the head's heave and pitch) at t = 0, or
        straight along +x (needed with an active moment).
    active_moment : float, default 0
        B of an optional active moment density m_a = B sin(k s - t), units E/L^2,
        |B| <= 1e5 (its reaction at the base, not on the basal spring; no linear
        counterpart).
    drive : {"sliding", "motors"}, default "sliding"
        The prescribed active sliding (amplitude, wavenumber), or dynein motors
        (``motors``; :class:`~counterbend.nonlinear.terms.Motors`): a sperm that beats and
        swims by itself, started with ``start = "perturbation"``. The motors' times are in
        T = zeta_perp L^4/E as always; the run's unit 1/omega is set by ``Sp`` (T = Sp^4
        in it: pick Sp ~ (omega* T)^(1/4), omega* of ``counterbend.linear.hopf``, so that
        a beat lasts ~2 pi). Amplitude and wavenumber are then unused.
    motors : MotorParameters or a mapping of its fields, optional
        The motors (a scene file's ``[motors]`` table), with drive "motors" only.
    perturbation : float, default 0.01
        start "perturbation": largest initial |theta| (rad) of a smooth seeded shape (as
        the beating scene's), in (0, 1]; the motors at their quiescent fractions.
    seed : int, default 0
        The perturbation's seed, >= 0.

    Reports over the last beat (``result.scene_output``): ``swimming_speed`` (L omega,
    > 0 head first), ``heading``, ``lateral_speed``, ``rotation_rate``, ``power``
    (E omega / L), ``efficiency`` (Lighthill), ``periodicity``, and the linear theory's
    ``linear_swimming_speed``, ``linear_efficiency``; frames add the head's ``path``,
    ``head_orientation`` and the ``net_force`` / ``net_torque`` on the swimmer. Driven by
    motors, over the whole beats of the last half of the run (its own frequency): the same
    and ``beat_frequency`` (omega), ``beats`` (how many), ``direction`` (of the wave along
    the flagellum: +1 base to tip), ``travelling`` (its weight in [0, 1]: 1 a travelling,
    0 a standing wave; :func:`~.beating.travelling_index`), ``phase_change`` (of the
    shape's first harmonic from base to tip, rad: < 0 a wave base to tip), ``displacement`` (of the head along the heading over
    those beats); frames add the motors' n+-, power and internal dissipation.

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters, Swimmer, simulate
    >>> res = simulate(BundleParameters(mu=100, gamma=0, Sp=4), Swimmer(periods=2), N=40)
    >>> res.scene_output["swimming_speed"] > 0       # head first
    True
    """

    amplitude: float = 100.0
    wavenumber: float = 2.0 * math.pi
    periods: float = 4.0
    head_radius: float = 0.1
    head_aspect: float = 2.0
    viscosity: float = 0.5
    start: str = "linear"
    active_moment: float = 0.0
    drive: str = "sliding"
    motors: Optional[MotorParameters] = None
    perturbation: float = 1e-2
    seed: int = 0
    kind = "swimmer"
    needs = ("mu", "gamma", "Sp", "drag_ratio")
    stop_tolerance = None
    #: the [motors] table of a scene file is the ``motors`` field (drive = "motors")
    tables = {"motors": MotorParameters}
    #: shape-periodic only (it swims and turns): find_periodic does not apply
    periodic = False
    output_quantities = {"swimming_speed": "velocity", "linear_swimming_speed": "velocity",
                         "lateral_speed": "velocity", "mean_velocity": "velocity",
                         "rotation_rate": "frequency", "power": "power"}
    #: second order in h as well (validation/error_estimate.py --swimmer)
    error_estimated = SCALARS
    #: its position drifts: no periodic orbit, the simulate route
    sweep_table = SWIMMER_SWEEP
    sweep_estimated = SCALARS
    beats = True
    snapshot_caption = "over the last beat, head grey, its path red"

    def __post_init__(self):
        object.__setattr__(self, "amplitude", _finite("amplitude", self.amplitude, AMPLITUDE_MAX))
        object.__setattr__(self, "wavenumber", _finite("wavenumber", self.wavenumber,
                                                       WAVENUMBER_MAX))
        object.__setattr__(self, "periods", _positive("periods", self.periods, PERIODS_MAX))
        object.__setattr__(self, "head_radius", scalar("head_radius", self.head_radius, 0.0,
                                                       HEAD_RADIUS_MAX))
        if 0.0 < self.head_radius < HEAD_RADIUS_MIN:
            raise ValueError(f"head_radius must be 0 (no head) or in [{HEAD_RADIUS_MIN:g}, "
                             f"{HEAD_RADIUS_MAX:g}], got {number_text(self.head_radius, HEAD_RADIUS_MIN)}")
        object.__setattr__(self, "head_aspect", scalar("head_aspect", self.head_aspect, 1.0,
                                                       HEAD_ASPECT_MAX))
        object.__setattr__(self, "viscosity", _positive("viscosity", self.viscosity,
                                                        VISCOSITY_MAX))
        _choice("start", self.start, STARTS)
        object.__setattr__(self, "active_moment", _finite("active_moment", self.active_moment,
                                                          AMPLITUDE_MAX))
        _choice("drive", self.drive, DRIVES)
        object.__setattr__(self, "perturbation", _positive("perturbation", self.perturbation,
                                                           PERTURBATION_MAX))
        object.__setattr__(self, "seed", check_seed(self.seed))
        if self.drive == "motors":
            if self.motors is None:
                raise ValueError("motors: drive 'motors' needs the motors "
                                 "(motors=MotorParameters(...), a scene file's [motors])")
            object.__setattr__(self, "motors", motor_parameters(self.motors))
            if self.start == "linear":
                raise ValueError("start 'linear' is the active-sliding drive's linear "
                                 "waveform; with drive 'motors' use start 'perturbation'")
        elif self.motors is not None:
            raise ValueError(f"motors: given with drive {self.drive!r}; set drive = 'motors'")
        elif self.start == "perturbation":
            raise ValueError("start 'perturbation' is the motors' (drive 'motors'); the "
                             "active sliding starts from 'rest' or 'linear'")
        if self.start == "linear" and self.active_moment != 0.0:
            raise ValueError("start 'linear' needs active_moment = 0 (the linear theory has "
                             f"no active moment), got active_moment {self.active_moment!r}")

    @property
    def analysis_window(self) -> float:              # type: ignore[override]
        """The last beat (2 pi) of the sliding drive; the last half of the run with
        motors (whole beats of their own frequency are found in it)."""
        return math.pi * self.periods if self.drive == "motors" else 2.0 * math.pi

    @property
    def frame_observables(self) -> tuple[str, ...]:  # type: ignore[override]
        """The head's fields, and the motors' with drive "motors"."""
        return ("head", "motors") if self.drive == "motors" else ("head",)

    def check_bundle(self, params: BundleParameters) -> None:
        if self.drive == "motors" and self.motors is not None:
            check_motor_friction(params, self.motors)

    def check_resolution(self, params: BundleParameters, N: int) -> None:
        if self.drive == "motors":
            return
        need = math.ceil(SEGMENTS_PER_WAVELENGTH * abs(self.wavenumber) / (2.0 * math.pi))
        if N < need:
            raise ValueError(f"N must be at least {need} for wavenumber {self.wavenumber:g} "
                             f"({SEGMENTS_PER_WAVELENGTH} segments per wavelength), got {N}")

    def zeta_perp(self, params: BundleParameters) -> float:
        return params.Sp ** 4

    @property
    def t_span(self) -> tuple[float, float]:
        """(0, 2 pi periods), time in 1/omega."""
        return (0.0, 2.0 * math.pi * self.periods)

    def head(self, params: BundleParameters) -> Head:
        """The head at these parameters (its radius, aspect and drag in the scene's units)."""
        return Head(self.head_radius, self.head_aspect, self.viscosity, self.zeta_perp(params))

    def build_model(self, params: BundleParameters, N: int,
                    lengths: Optional[np.ndarray] = None) -> Model:
        """Bending + sliding + active sliding (+ the active moment) against RFT drag, the
        free base with this scene's head."""
        N = int(N)
        h = segment_lengths(N, lengths)
        zp = self.zeta_perp(params)
        drive = (ActiveSliding(N, self.amplitude, self.wavenumber, params.gamma, h)
                 if self.motors is None else Motors(N, self.motors_in_run_units(params), h))
        terms = (Bending(N, h), Sliding(N, params.mu, params.gamma, h,
                                        friction=params.sliding_friction),
                 drive, ActiveMoment(N, self.active_moment, self.wavenumber, h))
        return Model(N, terms, RFTDrag(N, zp, params.drag_ratio * zp, h),
                     FreeBase(self.head(params)))

    def motors_in_run_units(self, params: BundleParameters) -> MotorParameters:
        """The motors with their times in the run's unit 1/omega (T = Sp^4 in it)."""
        assert self.motors is not None
        check_motor_friction(params, self.motors)
        t = float(params.Sp) ** 4 if params.Sp < 1e75 else math.inf
        try:
            return self.motors.in_time_unit(t)
        except ValueError as exc:
            raise ValueError(f"motors: in the swimmer's time unit 1/omega (T = Sp^4 = {t:.4g})"
                             f" {exc}") from None

    def linear(self, params: BundleParameters) -> SwimmerSolution:
        """The small-amplitude theory at these parameters (:func:`counterbend.linear.swimming`)."""
        return swimming(params.Sp, params.mu, params.gamma, self.amplitude, self.wavenumber,
                        head_radius=self.head_radius, drag_ratio=params.drag_ratio,
                        head_aspect=self.head_aspect, viscosity=self.viscosity)

    def initial_state(self, params: BundleParameters, N: int,
                      lengths: Optional[np.ndarray] = None) -> np.ndarray:
        N = int(N)
        free = self.head(params).free_angle
        if self.start == "rest":
            return np.zeros(N + (3 if free else 2))
        if self.start == "perturbation":        # the motors' quiescent state, perturbed
            theta = self.perturbation * seeded_shape(self.seed, segment_midpoints(N, lengths))
            y = np.concatenate([theta, [0.0] if free else [], [0.0, 0.0]])
            return self.build_model(params, N, lengths).complete_state(y)
        lin = self.linear(params)
        theta = np.asarray(lin.theta(segment_midpoints(N, lengths), 0.0), float).reshape(N)
        phi = [float(lin.theta(0.0, 0.0))] if free else []
        return np.concatenate([theta, phi, [0.0, float(lin.y(0.0, 0.0))]])

    def state_from_frame(self, result: SimulationResult, j: int) -> np.ndarray:
        """The state of frame j of a stored run (restart): theta, phi, r_0 = r_c + b t(phi)."""
        assert result.head_orientation is not None and result.head_position is not None
        phi = float(result.head_orientation[j, 0])
        rc = np.asarray(result.head_position[j, 0], float)
        r0 = rc + self.head_radius * np.array([math.cos(phi), math.sin(phi)])
        free = self.head(result.params).free_angle
        y = np.concatenate([result.theta[j], [phi] if free else [], r0])
        if self.drive != "motors":
            return frame_sliding(result, j, y)
        model = self.build_model(result.params, result.N, result.segment_lengths)
        return motor_state_from_frame(model, result, j, y)

    def undefined_results(self, output: Mapping[str, Any]) -> dict[str, str]:
        """{result: why} for results that are NaN because they have no meaning here."""
        if output.get("power") == 0.0:
            why = ("undefined at zero drive: the swimmer neither swims nor spends power "
                   "(U = P = 0)")
            return {k: why for k in ("efficiency", "linear_efficiency")
                    if k in output and math.isnan(output[k])}
        return {}

    def analyse(self, params: BundleParameters, model: Model,
                sample: DenseSolution) -> dict[str, Any]:
        if self.drive == "motors":
            return motor_swimmer_analysis(params, model, sample, self.analysis_window,
                                          MOTOR_WINDOW_SAMPLES)
        if sample.t_end - sample.t_start < 2.0 * math.pi * (1 - 1e-12):
            return {}
        out = swimmer_analysis(params, model, sample)
        if self.active_moment != 0.0:      # no linear counterpart
            return out
        lin = self.linear(params)
        out["linear_swimming_speed"] = float(lin.swimming_speed)
        out["linear_efficiency"] = float(lin.efficiency)
        return out


    # -- outside the run -------------------------------------------------------------
    def head_axes(self) -> tuple[float, float]:
        return float(self.head_radius), float(self.head_radius) / float(self.head_aspect)

    def summary_lines(self, result: SimulationResult, units: Optional[str],
                      scales: Optional[dict[str, float]]) -> list[str]:
        out = result.scene_output
        if "swimming_speed" not in out:
            return []
        U = float(out["swimming_speed"])
        ul = float(out.get("linear_swimming_speed", math.nan))
        phys = ""
        if scales and units is not None:
            phys = f" = {U * scales['length'] / scales['time']:.4g} {unit_string('length', units)}/s"
        head = np.asarray(out["heading"], float)
        moment = f", m_a = {self.active_moment:g} E/L^2" if self.active_moment else ""
        drive = (f"A = {self.amplitude:g} E/(a L^2){moment}, k = {self.wavenumber:.4g}/L"
                 if self.motors is None else f"motors mu_a = {self.motors.activity:g}{moment}")
        over = "the last beat" if self.motors is None else \
            f"{int(out.get('beats', 0))} whole beats of the last half"
        lines = [f"swimming over {over} (nonlinear, {drive}, head_radius = "
                 f"{self.head_radius:g} L, N = {result.N}): speed along the mean heading U = {U:.6g} L omega{phys} (> 0: head "
                 f"first), heading ({head[0]:.4g}, {head[1]:.4g})"]
        if "beat_frequency" in out:
            lines.append(f"  the motors' beat: omega = {float(out['beat_frequency']):.6g} "
                         f"(units of the run's 1/omega), wave direction "
                         f"{int(out['direction']):+d} (+1: base to tip; travelling index "
                         f"{float(out['travelling']):.2f}, 1 travelling, 0 standing; net "
                         f"phase base to tip {float(out['phase_change']):+.3g} rad), head "
                         f"displacement "
                         f"{float(out['displacement']):.4g} L along the heading")
        if math.isfinite(ul):
            lines.append(f"  linear theory (U ~ A^2), same parameters: U = {ul:.6g} L omega; "
                         f"relative difference = {percent(relative_difference(U, ul))}")
        net = result.net_force
        ul_eff = float(out.get("linear_efficiency", math.nan))
        span = "T - 2 pi" if self.motors is None else "T - the beats"
        lines += [f"rotation rate {float(out['rotation_rate']):.3g} rad omega, lateral speed "
                  f"{float(out['lateral_speed']):.3g} L omega; Lighthill efficiency "
                  f"{float(out['efficiency']):.4g}"
                  + (f" (linear {ul_eff:.4g})" if math.isfinite(ul_eff) else "")
                  + f"; mean power {float(out['power']):.4g} E omega/L",
                  f"periodicity of the shape max|(theta - phi)(T) - (theta - phi)({span})| = "
                  f"{float(out['periodicity']):.2e} rad; max |net force| on the swimmer "
                  f"{float(np.max(np.abs(net))) if net is not None else math.nan:.1e} E/L^2"]
        return lines

    def error_observables(self, result: SimulationResult) -> dict[str, float]:
        out = result.scene_output
        if "swimming_speed" not in out:
            return {}
        return {k: float(out[k]) for k in SCALARS}

    def sweep_values(self, params: BundleParameters, result: SimulationResult,
                     want: tuple[str, ...]) -> dict[str, float]:
        so = result.scene_output
        if "swimming_speed" not in so:
            raise RuntimeError("less than one beat simulated: no last-beat values "
                               "(set [scene] periods >= 1)")
        out = {k: float(so[k]) for k in SCALARS}
        out["swimming_speed_linear"] = float(so.get("linear_swimming_speed", math.nan))
        out["efficiency_linear"] = float(so.get("linear_efficiency", math.nan))
        out["swimming_speed_deviation"] = deviation(out["swimming_speed"],
                                                    out["swimming_speed_linear"])
        return out


def motor_swimmer_analysis(params: BundleParameters, model: Model, sample: DenseSolution,
                           window: float, samples: int) -> dict[str, Any]:
    """Swimming of a motor-driven free swimmer over the whole beats in the last ``window``
    (one set of ``samples`` uniform times, as a batch records them): its beat from the
    upward mean crossings of the tip's angle to the head, theta_N - phi; the head centre's
    displacement and the shape between the first and last crossing (linear interpolation
    between samples), the mean heading, power (the fluid's dissipation at the model's rates,
    trapezoid rule) and rotation over those beats (module docstring for the keys)."""
    t = np.linspace(max(sample.t_start, sample.t_end - window), sample.t_end, int(samples))
    y = np.asarray(sample(t), float)
    poses = [model.head_pose(tk, yk) for tk, yk in zip(t, y)]
    rc = np.array([p[0] for p in poses])
    phi = np.array([p[1] for p in poses])
    shape = y[:, :model.N] - phi[:, None]
    tip = shape[:, -1]
    ups = upward_crossings(t, tip - float(np.mean(tip)))
    if ups.size < 2:          # no whole beat (below the onset, or too short a run)
        return {}
    t0, t1 = float(ups[0]), float(ups[-1])

    def at(values, when):     # values (M, ...) at a time between samples, linearly
        k = int(np.clip(np.searchsorted(t, when) - 1, 0, t.size - 2))
        w = (when - t[k]) / (t[k + 1] - t[k])
        return (1.0 - w) * values[k] + w * values[k + 1]

    inside = (t > t0) & (t < t1)
    tb = np.concatenate([[t0], t[inside], [t1]])
    ph = np.concatenate([[at(phi, t0)], phi[inside], [at(phi, t1)]])
    power = np.array([model.power(tk, yk, model.rhs(tk, yk)) for tk, yk in zip(t, y)])
    pb = np.concatenate([[at(power, t0)], power[inside], [at(power, t1)]])
    forward = -np.stack([np.cos(ph), np.sin(ph)], axis=1).mean(axis=0)
    heading = forward / np.linalg.norm(forward)
    shift = at(rc, t1) - at(rc, t0)
    velocity = shift / (t1 - t0)
    speed = float(velocity @ heading)
    mean_power = float(np.sum(0.5 * (pb[1:] + pb[:-1]) * np.diff(tb)) / (t1 - t0))
    assert model.head is not None                      # a free-base model
    towing = (params.drag_ratio + model.head.coefficients[0]) * model.zeta_perp
    omega = 2.0 * math.pi * (ups.size - 1) / (t1 - t0)
    hat = np.exp(-1j * omega * t[inside]) @ shape[inside] / inside.sum()
    return dict(swimming_speed=speed, mean_velocity=velocity, heading=heading,
                lateral_speed=float(heading[0] * velocity[1] - heading[1] * velocity[0]),
                rotation_rate=float((ph[-1] - ph[0]) / (t1 - t0)), power=mean_power,
                efficiency=towing * speed * speed / mean_power if mean_power > 0 else math.nan,
                periodicity=float(np.max(np.abs(at(shape, t1) - at(shape, t0)))),
                beat_frequency=omega, beats=int(ups.size - 1),
                displacement=float(shift @ heading), direction=wave_direction(hat),
                travelling=travelling_index(hat),
                phase_change=float(np.unwrap(np.angle(hat))[-1] - np.angle(hat[0])))


def swimmer_analysis(params: BundleParameters, model: Model, sample: DenseSolution) -> dict[str, Any]:
    """Last-beat swimming of a free-base model's run (module docstring for the keys)."""
    tp, yp = last_period(sample)
    poses = [model.head_pose(t, y) for t, y in zip(tp, yp)]
    rc = np.array([p[0] for p in poses])
    phi = np.array([p[1] for p in poses])
    velocity = (rc[-1] - rc[0]) / (tp[-1] - tp[0])
    forward = -np.stack([np.cos(phi[:-1]), np.sin(phi[:-1])], axis=1).mean(axis=0)
    heading = forward / np.linalg.norm(forward)
    speed = float(velocity @ heading)
    lateral = float(heading[0] * velocity[1] - heading[1] * velocity[0])
    rates = spectral_rates(tp, yp)
    power = float(np.mean([model.power(t, y, r) for t, y, r in zip(tp[:-1], yp[:-1], rates)]))
    assert model.head is not None                      # a free-base model
    towing = (params.drag_ratio + model.head.coefficients[0]) * model.zeta_perp
    shape = np.asarray(yp[:, :model.N]) - phi[:, None]
    return dict(swimming_speed=speed, mean_velocity=velocity, heading=heading,
                lateral_speed=lateral, rotation_rate=float((phi[-1] - phi[0]) / (tp[-1] - tp[0])),
                power=power, efficiency=towing * speed * speed / power if power > 0 else math.nan,
                periodicity=float(np.max(np.abs(shape[-1] - shape[0]))))
