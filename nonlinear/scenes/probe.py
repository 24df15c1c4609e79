"""Probe scene: a clamped bundle bent by a point force (micro-probe experiments).

Clamped base (theta(0) = clamp_angle, base point pinned at the origin), free
tip, a constant force F = (Fx, Fy), fixed in the lab frame, applied at the
material point of arclength s_p in (0, 1] (s_p = 1: the tip). Units: L = 1,
E = 1, force in E/L^2, time in zeta_perp L^4 / E (zeta_perp = 1).

Discrete generalised force (virtual work of F on the load point
r_p = sum_{j<k} h t_j + l t_k, k the segment containing s_p, l = s_p - (k-1) h)::

    Q_i = F . dr_p/dtheta_i = c_i F . n_i,   c_i = h (i < k), l (i = k), 0 (i > k)

and the motion is R(theta) thetadot = -grad U + Q = -grad(U - F . r_p):
U - F . r_p never increases and its minima are the static equilibria.

Static balance (what the equilibrium satisfies). Continuum: contact force
N(s) = F for s < s_p, 0 beyond; m(s) = theta_s + mu int_s^1 Delta/a ds' balances
the moment of F about r(s): m(s) = ((r_p - r(s)) x F)_z for s < s_p, 0 beyond.
Discrete (0-based segments i = 0..N-1, joints j = 0..N at s = j h): with the
joint bending moments M_0 = 2 (theta_1 - theta_b)/h (half-segment clamp
spring), M_j = (theta_{j+1} - theta_j)/h (1-based angles), M_N = 0, the
equilibrium grad U = Q summed over the segments beyond joint j gives the
EXACT identity

    M_j + mu sum_{i >= j} h Delta_i/a = ((r_p - r_j) x F)_z   (j <= k-1, 0-based k)
                                      = 0                     (joints beyond s_p)

(the sum of c_i n_i beyond joint j is e_z x (r_p - r_j)). Its continuum limit
is the balance above, reached at second order in h (midpoint quadrature of the
couple, central differences of the curvature).

The linear static solution (small F) is :func:`counterbend.linear.probe_shape`
(alias :data:`linear_probe_shape`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, TYPE_CHECKING

import numpy as np

from counterbend.linear import probe_shape

from ..model import BundleModel, Model
from ..parameters import BundleParameters, brief, scalar
from ..report import plus_minus
from ..terms.bending import joint_spacings
from ..units import unit_string
from .base import DenseSolution, ANGLE_MAX, DURATION_MAX, ConstantBase, Scene, _finite, _positive

if TYPE_CHECKING:                      # results are built above the scenes
    from ..result import SimulationResult

__all__ = ["PROBE_SWEEP", "STOP_TOLERANCE", "Probe", "balance_residual", "linear_probe_shape", "newton_equilibrium", "probe_analysis", "sign_changes"]

#: default relative stop tolerance: the run stops when max|thetadot| <
#: STOP_TOLERANCE * |F| (relaxation time unit). The round-off floor of the
#: right-hand side is ~ 1e-16 N^4 |F| (N = 160: ~1e-7), hence 1e-6 and not less:
#: the equilibrium itself is then polished by Newton's method (see Probe.polish).
STOP_TOLERANCE = 1e-6
#: largest stop tolerance asked for: the floor above sits at 1e-16 N^4, and 1e-12
#: is already below it for N > 10 (the run then simply goes on to ``duration``)
TOLERANCE_MIN = 1e-12
#: largest force component (E/L^2): |F| = 1e6 (measured, N = 80, mu = 100) still
#: reaches its equilibrium in ~8500 steps, 7 s; beyond, the bend is confined to a
#: boundary layer of width ~ |F|^(-1/2) < 1e-3 L that no affordable N resolves
FORCE_MAX = 1e6
#: what a sweep of probes records (name: description)
PROBE_SWEEP = {
    "counterbend": "reversed curvature beyond the probe (1) or not (0)",
    "counterbend_ratio": "distal turning / loaded turning (minus sign: counterbend)",
    "reversed_curvature": "largest reversed curvature beyond the probe",
    "static_residual": "max |dtheta/dt| / |F| at the end",
    "balance_residual": "relative residual of the discrete moment balance",
}


@dataclass(frozen=True)
class Probe(Scene):
    """A clamped bundle pushed by a lab-fixed point force, run until static.

    Time unit zeta_perp L^4 / E (``Sp`` is not used).

    Parameters
    ----------
    force : (float, float), default (0, 1)
        (Fx, Fy), units E/L^2, each in [-1e6, 1e6].
    position : float, default 0.5
        Arclength s_p of the loaded point, in (0, 1] (1: the tip).
    clamp_angle : float, default 0
        Base angle alpha, rad, |alpha| <= 2 pi; the run starts straight along it.
    duration : float, default 5
        Upper bound of the run, in (0, 1e4].
    tolerance : float, default 1e-6
        The run stops when max |dtheta/dt| < tolerance |F|, in [1e-12, 1).
    polish : bool, default True
        Refine the final state by Newton's method on grad(U - F . r_p) = 0, so the
        equilibrium does not carry the integrator's error.

    Reports (``result.scene_output``): ``equilibrium_theta``, ``equilibrium_positions``,
    ``equilibrium_sliding``, ``curvature``, ``counterbend`` (True when the curvature
    reverses beyond the probe), ``counterbend_ratio`` (turning of the unloaded part over
    that of the loaded part), ``tip_position``, ``balance_residual``.

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters, Probe, simulate
    >>> res = simulate(BundleParameters(mu=100, gamma=0), Probe(force=(0, 50), position=0.5), N=80)
    >>> res.scene_output["counterbend"], round(res.scene_output["counterbend_ratio"], 2)
    (True, 0.99)
    """

    force: tuple = (0.0, 1.0)
    position: float = 0.5
    clamp_angle: float = 0.0
    duration: float = 5.0
    tolerance: float = STOP_TOLERANCE
    polish: bool = True
    kind = "probe"
    needs = ("mu", "gamma", "drag_ratio")
    output_quantities = {"equilibrium_positions": "length", "load_point": "length",
                         "tip_position": "length", "equilibrium_sliding": "sliding",
                         "curvature": "curvature", "reversed_curvature": "curvature",
                         "curvature_sign_changes": "length", "t_end": "time"}
    #: the equilibrium's tip angle and counterbend ratio
    error_estimated = ("tip_angle", "counterbend_ratio")
    sweep_table = PROBE_SWEEP
    sweep_estimated = ("tip_angle", "counterbend_ratio")
    waveform = "equilibrium"
    base_marker = "s"

    def __post_init__(self):
        f = self.force
        if isinstance(f, (str, bytes, dict)) or np.ndim(f) != 1 or len(f) != 2:
            raise ValueError(f"force must be a pair (Fx, Fy), got {brief(self.force)}")
        object.__setattr__(self, "force", (_finite("force Fx", f[0], FORCE_MAX),
                                           _finite("force Fy", f[1], FORCE_MAX)))
        object.__setattr__(self, "position",
                           scalar("position", self.position, 0.0, 1.0, low_open=True))
        object.__setattr__(self, "clamp_angle", _finite("clamp_angle", self.clamp_angle, ANGLE_MAX))
        object.__setattr__(self, "duration", _positive("duration", self.duration, DURATION_MAX))
        object.__setattr__(self, "tolerance", scalar("tolerance", self.tolerance,
                                                     TOLERANCE_MIN, 1.0, high_open=True))
        if not isinstance(self.polish, bool):
            raise ValueError(f"polish must be True or False, got {brief(self.polish)}")

    # -- scene interface -------------------------------------------------------
    @property
    def force_magnitude(self) -> float:
        """|F|, units E/L^2."""
        return math.hypot(*self.force)

    @property
    def stop_tolerance(self) -> float:  # type: ignore[override]  # scales with the force
        """Absolute stop threshold on max|thetadot|: tolerance * |F| (tolerance
        itself when F = 0)."""
        fm = self.force_magnitude
        return self.tolerance * (fm if fm > 0 else 1.0)

    #: analyse needs only the final state (the loop hands it over as sample.y_end)
    analysis_window = 0.0

    def zeta_perp(self, params: BundleParameters) -> float:
        return 1.0

    @property
    def t_span(self) -> tuple[float, float]:
        """(0, duration), time in zeta_perp L^4/E (the run may stop earlier, once static)."""
        return (0.0, self.duration)

    def initial_state(self, params: BundleParameters, N: int,
                      lengths: Optional[np.ndarray] = None) -> np.ndarray:
        return np.full(int(N), self.clamp_angle)

    def build_model(self, params: BundleParameters, N: int,
                    lengths: Optional[np.ndarray] = None) -> Model:
        return BundleModel(N, params.mu, params.gamma, self.zeta_perp(params), params.drag_ratio,
                           ConstantBase(self.clamp_angle), point_force=self.force,
                           force_position=self.position, lengths=lengths,
                           sliding_friction=params.sliding_friction)

    def dimensional_inputs(self) -> dict[str, tuple[Any, str]]:
        return {"force": (np.asarray(self.force, float), "force")}

    def layer_points(self) -> tuple[float, ...]:
        """The point load: theta'' jumps there, a layer of width mu^(-1/2) at large mu."""
        return (self.position,) if self.position < 1.0 else ()

    def analyse(self, params: BundleParameters, model: Model,
                sample: DenseSolution) -> dict[str, Any]:
        theta_end = _final_state(sample)
        assert isinstance(model, BundleModel)              # build_model's
        return probe_analysis(self, model, sample.t_end, theta_end, bool(sample.stopped))

    # -- outside the run -------------------------------------------------------------
    def plot_title(self) -> str:
        return f"F = ({self.force[0]:g}, {self.force[1]:g}) E/L² at s_p = {self.position:g}"

    def point_load(self) -> Optional[tuple[np.ndarray, float]]:
        return np.asarray(self.force, float), float(self.position)

    def summary_lines(self, result: SimulationResult, units: Optional[str],
                      scales: Optional[dict[str, float]]) -> list[str]:
        out = result.scene_output
        sc = scales if units is not None else None
        u = units or "SI"                     # the unit system (used with sc only)
        if "counterbend" not in out:
            return ([f"static_residual: {out['static_residual']}"] if "static_residual" in out
                    else [])
        f = np.asarray(self.force, float)
        fphys = (f" = ({f[0] * sc['force']:.4g}, {f[1] * sc['force']:.4g}) "
                 f"{unit_string('force', u)}") if sc else ""
        lines = [f"probe equilibrium (nonlinear, N = {result.N}): F = ({f[0]:g}, {f[1]:g}) "
                 f"E/L^2{fphys} at s_p = {self.position:g} L; max|dtheta/dt| = "
                 f"{out.get('static_residual', math.nan):.2e} at the stop"
                 + (f", {out.get('equilibrium_residual', math.nan):.1e} after Newton polishing"
                    if out.get("newton_polished") else "")]
        tip = np.asarray(out["tip_position"], float)
        tphys = (f" = ({tip[0] * sc['length']:.4g}, {tip[1] * sc['length']:.4g}) "
                 f"{unit_string('length', u)}") if sc else ""
        lines.append(f"tip at ({tip[0]:.4g}, {tip[1]:.4g}) L{tphys}")
        flips = np.atleast_1d(np.asarray(out.get("curvature_sign_changes", []), float))
        ftxt = ", ".join(f"{x:.3g}" for x in flips) or "none"
        if sc and flips.size:
            ftxt += (" (" + ", ".join(f"{x * sc['length']:.3g}" for x in flips)
                     + f" {unit_string('length', u)})")
        lines.append(f"counterbend: {'yes' if out['counterbend'] else 'no'}; the unloaded part "
                     f"turns back {out.get('counterbend_ratio', math.nan):.3g}"
                     f"{plus_minus(result, 'counterbend_ratio')} of the loaded turning; "
                     f"curvature changes sign at s = {ftxt}")
        return lines

    def error_observables(self, result: SimulationResult) -> dict[str, float]:
        out = result.scene_output
        if "equilibrium_theta" not in out:
            return {}
        return {"tip_angle": float(np.asarray(out["equilibrium_theta"])[-1]),
                "counterbend_ratio": float(out["counterbend_ratio"])}

    def error_roughness(self, result: SimulationResult,
                        companions: list[SimulationResult]) -> Optional[str]:
        """The load point off the joints of some level: its place inside a segment then
        jumps with N (measured: true/estimate up to 3.5 when that is ignored)."""
        sp = float(self.position)
        off = [c.N for c in [*companions, result]
               if np.min(np.abs(np.concatenate([[0.0], np.cumsum(c.h)]) - sp))
               > 1e-9 * max(1.0, c.N)]
        if not off:
            return None
        return (f"the load point s_p = {sp:g} lies inside a segment at N = "
                f"{', '.join(str(n) for n in off)}")

    def sweep_values(self, params: BundleParameters, result: SimulationResult,
                     want: tuple[str, ...]) -> dict[str, float]:
        so = result.scene_output
        return {k: float(so[k]) for k in self.sweep_table if k in so}


def _final_state(sample):
    return np.asarray(sample.y_end, float)


def newton_equilibrium(model: BundleModel, theta: np.ndarray, tol: float = 1e-13,
                       maxiter: int = 30) -> tuple[np.ndarray, bool, int]:
    """Solve grad(U - F.r_p) = 0 by Newton's method from theta (exact Hessian:
    elastic + diagonal load stiffness, solved in O(N) from its structure).
    Returns (theta, converged, iterations)."""
    th = np.array(theta, dtype=float)
    scale = max(float(np.max(np.abs(model.point_force))), 1e-300) * float(np.min(model.h))
    for it in range(maxiter):
        g = model.potential_gradient(0.0, th)
        if np.max(np.abs(g)) <= tol * scale:
            return th, True, it
        th = th - model.hessian_structure(0.0, th).solve(g)      # O(N)
    g = model.potential_gradient(0.0, th)
    return th, bool(np.max(np.abs(g)) <= 1e3 * tol * scale), maxiter


def balance_residual(model: BundleModel, theta: np.ndarray) -> tuple[np.ndarray, float]:
    """Residual of the exact discrete moment balance at the joints j = 0..N-1:

        M_j + mu sum_{i>=j} h_i Delta_i - ((r_p - r_j) x F)_z [joint j before s_p]

    (module docstring; M_j the joint moments of the bending term, on any grid); zero at
    an equilibrium. Returns (residual (N,), scale) with scale = max |moment of F| for
    a relative measure."""
    theta = np.asarray(theta, float)
    N, h = model.N, model.h
    tb = model.base_tangent(0.0, theta)
    M = np.diff(np.concatenate([[tb], theta])) / joint_spacings(h)
    d, _ = model.sliding(0.0, theta)
    couple = model.mu * np.cumsum((h * d)[::-1])[::-1]
    r = model.joint_positions(0.0, theta)[:-1]
    rp = model.load_point(0.0, theta)
    F = model.point_force
    arm = rp[None, :] - r
    mom = arm[:, 0] * F[1] - arm[:, 1] * F[0]
    k, _ = model.load.segment()
    mom[np.arange(N) > k] = 0.0
    res = M + couple - mom
    return res, max(float(np.max(np.abs(mom))), 1e-300)


def sign_changes(s: np.ndarray, kappa: np.ndarray, floor: float) -> np.ndarray:
    """Arclengths where kappa(s) changes sign, ignoring |kappa| <= floor
    (zero by linear interpolation between the bracketing significant points)."""
    sel = np.abs(kappa) > floor
    ss, kk = s[sel], kappa[sel]
    out = []
    for i in range(kk.size - 1):
        if kk[i] * kk[i + 1] < 0:
            out.append(ss[i] + (ss[i + 1] - ss[i]) * kk[i] / (kk[i] - kk[i + 1]))
    return np.array(out)


def probe_analysis(scene: Probe, model: BundleModel, t_end: float, theta_end: np.ndarray,
                   stopped: bool) -> dict[str, Any]:
    """The probe scene's results from the final state (see Probe.analyse).

    curvature: joint curvatures (theta_{i+1} - theta_i)/d_i at the joints s_i,
    i = 1..N-1 (d_i = (h_i + h_{i+1})/2; uniform: h and s_i = i h). Noise floor of the sign changes: 1e-6 max|kappa| plus twice
    the angle error (the state's max|thetadot|, an upper bound of the distance
    to equilibrium for relaxation rates >= 1) over h. counterbend: the net
    turning beyond the probe, theta(1) - theta(s_p), is opposite to the loaded
    part's, theta(s_p) - theta(0), and above that floor (never for s_p = 1).
    reversed_curvature: max over joints beyond s_p of -sign(loaded turning)
    kappa (0 if none reversed); counterbend_ratio: -(distal turning)/(loaded
    turning); reversed_curvature_ratio: reversed_curvature over the peak
    curvature of the loaded part (same sign as its turning).
    """
    h, N = model.h, model.N
    theta_end = np.asarray(theta_end, float)
    residual = float(np.max(np.abs(model.rhs(t_end, theta_end))))
    th = theta_end
    newton_ok = False
    correction = 0.0
    if scene.polish and model.loaded:
        th_new, newton_ok, _ = newton_equilibrium(model, theta_end)
        correction = float(np.max(np.abs(th_new - theta_end)))
        # accept only a nearby equilibrium (the one the dynamics approached)
        scale = max(float(np.max(np.abs(theta_end - scene.clamp_angle))), 1e-12)
        if newton_ok and correction <= 0.1 * scale + 1e-10:
            th = th_new
        else:
            newton_ok = False
            correction = 0.0
    err = float(np.max(np.abs(model.rhs(t_end, th))))
    kappa = np.diff(th) / joint_spacings(h)[1:]
    sj = model.joints[1:N]
    floor = 1e-6 * float(np.max(np.abs(kappa), initial=0.0)) + 2.0 * err / float(np.min(h))
    sp = model.force_position
    tb = model.base_tangent(t_end, th)
    before = sj < sp - 1e-12
    beyond = sj > sp + 1e-12
    # net turning of the loaded part, theta(s_p) - theta(0), and of the distal part,
    # theta(1) - theta(s_p), with theta(s_p) interpolated linearly between the segment
    # midpoints (theta_b at s = 0; theta(1) = theta_N + O(h^2), the free tip has no
    # curvature). Summing the joint curvatures on either side instead drops the joint
    # at s_p, where the curvature peaks: an O(h) error (ratio 0.77, 0.87, 0.93 at
    # N = 40, 80, 160 for mu = 100, gamma = 0; 0.99 converged).
    s_mid = model.midpoints
    theta_p = float(np.interp(sp, np.concatenate([[0.0], s_mid]), np.concatenate([[tb], th])))
    loaded = theta_p - tb
    distal = float(th[-1]) - theta_p if sp < 1.0 else 0.0
    rev = 0.0
    if beyond.any() and loaded != 0.0:
        rev = max(0.0, float(np.max(-np.sign(loaded) * kappa[beyond])))
    peak = float(np.max(np.sign(loaded) * kappa[before], initial=0.0)) if loaded != 0.0 else 0.0
    counterbend = bool(beyond.any() and loaded * distal < 0
                       and abs(distal) > floor * (1.0 - sp) and rev > floor)
    pos = model.joint_positions(t_end, th)
    sl, _ = model.sliding(t_end, th)
    bal, bscale = balance_residual(model, th)
    return {
        "equilibrium_theta": th,
        "equilibrium_positions": pos,
        "equilibrium_sliding": sl,
        "curvature": kappa,
        "curvature_sign_changes": sign_changes(sj, kappa, floor),
        "counterbend": counterbend,
        "counterbend_ratio": (-distal / loaded) if loaded != 0.0 else 0.0,
        "reversed_curvature": rev,
        "reversed_curvature_ratio": rev / peak if peak > 0 else 0.0,
        "load_point": model.load_point(t_end, th),
        "tip_position": pos[-1],
        "static_residual": residual,
        "equilibrium_residual": err,
        "balance_residual": float(np.max(np.abs(bal)) / bscale),
        "newton_polished": bool(newton_ok),
        "newton_correction": correction,
        "converged": bool(stopped or residual < scene.stop_tolerance),
        "t_end": float(t_end),
    }


#: the linear static solution (it lives with the linear theory)
linear_probe_shape = probe_shape
