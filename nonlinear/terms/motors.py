"""Dynein motors: two antagonistic populations between the filaments (physics.md, round
3, "Dynein motors"; Camalet & Julicher 2000, Oriola, Gadelha & Casademunt 2017), bound
fractions n+, n- per segment as internal states (issue 21), time in T = zeta_perp L^4/E:

    F = mu Delta^ - f_a,     f_a = mu_a [(n+ - n-) - c (n+ + n-) dDelta^/dt],
    tau dn+-/dt = eta (1 - n+-) - (1 - eta) n+- exp(f* (1 -+ c dDelta^/dt)).

The term is the motors' part of F (the cross-links' mu Delta^ is :class:`~.sliding.Sliding`'s):
a force -mu_a (n+ - n-) on every sliding Delta_i (dU/dtheta_i += -mu_a h_i (n+ - n-), the
same summed on the basal sliding coordinate Delta0/a) and the friction mu_a c (n+ + n-)
(the motors' load dependence: it makes Delta0/a a coordinate, physics.md). The states'
kernels give their rates and, for the Newton operator, the blocks d(rate)/dn (diagonal),
d(rate)/dw (w = dDelta_i/dt of its segment) and the sliding force's dF/dn (friction part at
the current w included) (:mod:`._core`, "internal states").

Quiescent state theta = 0, n+- = n0 = eta / (eta + (1 - eta) e^{f*}); its Hopf onset:
:func:`counterbend.linear.hopf`.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping, Optional

import numpy as np

from counterbend.linear import check_motor_rate
from counterbend.linear.checks import check_scalar

from .._jit import njit as kernel
from ..parameters import MU_MAX, XI_MAX
from ..fields import FrameField, frame_group
from ._core import Term, TermKernels

__all__ = ["MOTOR_FIELDS", "MotorParameters", "Motors", "motor_friction", "motor_gradient",
           "motor_power_rows", "motor_rows", "motor_state_jacobian", "motor_state_rates"]

#: largest force_ratio f* (e^{f*(1 + c w)} must stay finite at the sliding rates of a beat)
FORCE_RATIO_MAX = 100.0
#: largest binding_time and sliding_time (units T)
TIME_MAX = 1e6
#: largest activity: the motors' force mu_a (n+ - n-) enters the sliding force where the
#: cross-links' mu Delta does, so mu's bound holds (round-off of the sliding part drowns
#: the bending part beyond it: parameters.MU_MAX)
ACTIVITY_MAX = MU_MAX
#: largest motor friction mu_a c: the bound motors' load dependence is a sliding friction
#: of up to 2 mu_a c, held to the cross-links' viscosity bound (parameters.XI_MAX)
MOTOR_FRICTION_MAX = XI_MAX

#: from_dimensional: the input each group's range error names, and the group's formula
_SOURCES = {"activity": ("density", "a L^2 density stall_force / E"),
            "duty_ratio": ("binding_rate", "binding_rate / (binding_rate + unbinding_rate)"),
            "force_ratio": ("detachment_force", "stall_force / detachment_force"),
            "binding_time": ("unbinding_rate", "1 / ((binding_rate + unbinding_rate) T)"),
            "sliding_time": ("speed", "a / (speed T)")}


@dataclass(frozen=True)
class MotorParameters:
    """The motors' dimensionless groups (physics.md, "Dynein motors"; time unit T =
    zeta_perp L^4/E).

    Parameters
    ----------
    activity : float
        mu_a = a L^2 rho f0 / E (rho motors per length, f0 their stall force), in
        [0, 1e11], with mu_a c <= 1e4 (the motors' friction, as the cross-links').
    duty_ratio : float, default 0.1
        eta = pi0 / (pi0 + eps0), in (0, 1).
    force_ratio : float, default 2.0
        Load sensitivity f* = f0 / fc, in [0, 100].
    binding_time : float, default 1e-3
        tau = 1 / ((pi0 + eps0) T), in (0, 1e6], with the motor rate
        (eta + (1 - eta) e^{f*}) / tau in [0.05, 1e8] per T (as ``counterbend.linear.hopf``:
        the rates the solvers resolve; this bounds f* by about 32).
    sliding_time : float, default 1e-3
        c = a / (v0 T) (v0 the zero-load speed), in [0, 1e6].

    From dimensional values: :meth:`from_dimensional`; on a bundle: the ``beating`` scene
    (:class:`~counterbend.nonlinear.Beating`) and the swimmer with ``drive="motors"``.

    Examples
    --------
    >>> from counterbend.nonlinear import MotorParameters
    >>> m = MotorParameters(1300.0)
    >>> round(m.quiescent_fraction, 6)           # n0 = eta / (eta + (1 - eta) e^{f*})
    0.014814
    """

    #: from_dimensional: the input behind each group, and the group's formula (messages)
    dimensional_sources: ClassVar[Mapping[str, tuple[str, str]]] = _SOURCES

    activity: float
    duty_ratio: float = 0.1
    force_ratio: float = 2.0
    binding_time: float = 1e-3
    sliding_time: float = 1e-3

    def __post_init__(self) -> None:
        for name, lo, hi, lo_open, hi_open in (
                ("activity", 0.0, ACTIVITY_MAX, False, False),
                ("duty_ratio", 0.0, 1.0, True, True),
                ("force_ratio", 0.0, FORCE_RATIO_MAX, False, False),
                ("binding_time", 0.0, TIME_MAX, True, False),
                ("sliding_time", 0.0, TIME_MAX, False, False)):
            object.__setattr__(self, name, check_scalar(getattr(self, name), name, low=lo,
                                                        high=hi, low_open=lo_open,
                                                        high_open=hi_open))
        # the rates the solvers resolve (and the linear onset is defined for)
        check_motor_rate(self.duty_ratio, self.force_ratio, self.binding_time)
        if self.activity * self.sliding_time > MOTOR_FRICTION_MAX:
            raise ValueError(f"activity: the motors' friction activity * sliding_time must be "
                             f"at most {MOTOR_FRICTION_MAX:g}, got {self.activity:g} * "
                             f"{self.sliding_time:g}")

    @classmethod
    def from_dimensional(cls, density: float, stall_force: float, detachment_force: float,
                         speed: float, binding_rate: float, unbinding_rate: float,
                         bundle: Any) -> "MotorParameters":
        """The groups from the motors' dimensional values and the bundle's (physics.md,
        "Dynein motors"), in the unit system of the bundle's dimensional inputs
        (``BundleParameters.from_dimensional``: "SI" or "um-s-pN").

        Parameters
        ----------
        density : float
            rho, motors per length of the bundle (m^-1; um^-1), >= 0.
        stall_force : float
            f0, a motor's stall force (N; pN), > 0.
        detachment_force : float
            fc, the force scale of load-dependent detachment (N; pN), > 0.
        speed : float
            v0, a motor's zero-load speed (m/s; um/s), > 0.
        binding_rate, unbinding_rate : float
            pi0 and eps0 (s^-1), > 0.
        bundle : BundleParameters
            Made by ``BundleParameters.from_dimensional`` (E, a, L and zeta_perp are used:
            time unit T = zeta_perp L^4 / E).

        Returns
        -------
        MotorParameters
            ``activity = a L^2 rho f0 / E``, ``duty_ratio = pi0 / (pi0 + eps0)``,
            ``force_ratio = f0 / fc``, ``binding_time = 1 / ((pi0 + eps0) T)``,
            ``sliding_time = a / (v0 T)``.

        Examples
        --------
        >>> from counterbend.nonlinear import BundleParameters, MotorParameters
        >>> bundle = BundleParameters.from_dimensional(E=4e-22, a=2e-7, k=1e3, kappa_e=1e-4,
        ...                                            zeta_perp=3e-3, zeta_par=1.5e-3, L=5e-5)
        >>> m = MotorParameters.from_dimensional(density=1e8, stall_force=1e-12,
        ...     detachment_force=5e-13, speed=5e-6, binding_rate=10.0, unbinding_rate=90.0,
        ...     bundle=bundle)
        >>> round(m.activity), m.duty_ratio, m.force_ratio
        (125, 0.1, 2.0)
        """
        dim = getattr(bundle, "dimensional", None)
        if not dim:
            raise ValueError("bundle must carry dimensional inputs (BundleParameters."
                             f"from_dimensional), got {type(bundle).__name__}")
        rho = check_scalar(density, "density", low=0.0, high=math.inf, high_open=True)
        vals = {name: check_scalar(v, name, low=0.0, high=math.inf, low_open=True,
                                   high_open=True)
                for name, v in (("stall_force", stall_force),
                                ("detachment_force", detachment_force), ("speed", speed),
                                ("binding_rate", binding_rate),
                                ("unbinding_rate", unbinding_rate))}
        E, a, L, zp = (float(dim[k]) for k in ("E", "a", "L", "zeta_perp"))
        T = zp * L ** 4 / E
        rate = vals["binding_rate"] + vals["unbinding_rate"]
        groups = dict(activity=a * L * L * rho * vals["stall_force"] / E,
                      duty_ratio=vals["binding_rate"] / rate,
                      force_ratio=vals["stall_force"] / vals["detachment_force"],
                      binding_time=1.0 / (rate * T), sliding_time=a / (vals["speed"] * T))
        try:
            return cls(**groups)
        except ValueError as exc:             # name the input the user gave, and the group
            group = str(exc).split()[0].rstrip(":")
            if group not in _SOURCES:
                raise
            source, formula = _SOURCES[group]
            raise ValueError(f"{source} gives {group} = {formula} = {groups[group]:.6g}: "
                             f"{exc}") from None

    def in_time_unit(self, unit: float) -> "MotorParameters":
        """These motors with binding_time and sliding_time in the time unit T / ``unit`` (a
        run whose unit is not T: the swimmer's 1/omega, ``unit`` = omega T = Sp^4).  The
        ranges above are the groups' in T, checked on construction, not again here."""
        times = (self.binding_time * unit, self.sliding_time * unit)
        if not all(math.isfinite(v) for v in times) or times[0] <= 0.0:
            raise ValueError(f"binding_time, sliding_time: in the time unit T / {unit:.4g} "
                             f"they must stay finite and binding_time > 0, got "
                             f"{times[0]:.4g}, {times[1]:.4g}")
        run = copy.copy(self)
        object.__setattr__(run, "binding_time", times[0])
        object.__setattr__(run, "sliding_time", times[1])
        return run

    @property
    def quiescent_fraction(self) -> float:
        """n0 = eta / (eta + (1 - eta) e^{f*}): both populations at rest."""
        eta = self.duty_ratio
        return eta / (eta + (1.0 - eta) * math.exp(self.force_ratio))


@kernel(inline="always")
def motor_gradient(t: float, y: np.ndarray, b: np.ndarray, h: np.ndarray, q: np.ndarray,
                   out: np.ndarray) -> None:
    """out += -mu_a h_i (n+ - n-) on theta_i, summed on Delta0/a when it is a coordinate;
    q = (mu_a, eta, f*, tau, c, offset)."""
    n = h.shape[0]
    o = int(q[5])
    s = 0.0
    for i in range(n):
        f = -q[0] * h[i] * (y[o + i] - y[o + n + i])
        out[i] += f
        s += f
    if b[6] >= 0.0:
        out[int(b[6])] += s


@kernel(inline="always")
def motor_friction(t: float, y: np.ndarray, b: np.ndarray, h: np.ndarray, q: np.ndarray,
                   out: np.ndarray) -> None:
    """out[i] += mu_a c (n+ + n-): the bound motors' load dependence."""
    n = h.shape[0]
    o = int(q[5])
    for i in range(n):
        out[i] += q[0] * q[4] * (y[o + i] + y[o + n + i])


@kernel(inline="always")
def motor_state_rates(t: float, y: np.ndarray, b: np.ndarray, h: np.ndarray, q: np.ndarray,
                      w: np.ndarray, out: np.ndarray) -> None:
    """tau dn+-/dt = eta (1 - n+-) - (1 - eta) n+- exp(f* (1 -+ c w_i))."""
    n = h.shape[0]
    o = int(q[5])
    eta, fs, tau, c = q[1], q[2], q[3], q[4]
    for i in range(n):
        npl, nmi = y[o + i], y[o + n + i]
        out[o + i] = (eta * (1.0 - npl) - (1.0 - eta) * npl * np.exp(fs * (1.0 - c * w[i]))) / tau
        out[o + n + i] = (eta * (1.0 - nmi)
                          - (1.0 - eta) * nmi * np.exp(fs * (1.0 + c * w[i]))) / tau


@kernel(inline="always")
def motor_state_jacobian(t: float, y: np.ndarray, b: np.ndarray, h: np.ndarray, q: np.ndarray,
                         w: np.ndarray, out: np.ndarray) -> None:
    """D, Phi, K of n+- (:mod:`._core`): D = -(eta + (1 - eta) e+-)/tau, Phi = +-(1 - eta)
    n+- f* c e+- / tau, K = -+mu_a + mu_a c w_i (e+- = exp(f* (1 -+ c w_i)))."""
    n = h.shape[0]
    o = int(q[5])
    mua, eta, fs, tau, c = q[0], q[1], q[2], q[3], q[4]
    for i in range(n):
        for j in range(2):
            k = o + j * n + i
            sg = 1.0 - 2.0 * j                 # +1: n+, -1: n-
            e = np.exp(fs * (1.0 - sg * c * w[i]))
            out[0, k] = -(eta + (1.0 - eta) * e) / tau
            out[1, k] = sg * (1.0 - eta) * y[k] * fs * c * e / tau
            out[2, k] = -sg * mua + mua * c * w[i]


class Motors(Term):
    """Two antagonistic dynein populations (module docstring); states n+ (N), n- (N)."""

    kernels = TermKernels(gradient=motor_gradient, friction=motor_friction,
                          state_rates=motor_state_rates, state_jacobian=motor_state_jacobian)
    internal = True

    def __init__(self, N: int, motors: MotorParameters,
                 lengths: Optional[np.ndarray] = None):
        super().__init__(N, lengths)
        if not isinstance(motors, MotorParameters):
            raise TypeError(f"motors must be MotorParameters, got {type(motors).__name__}")
        self.motors = motors

    @property
    def is_zero(self) -> bool:
        """Never: the states evolve even without activity."""
        return False

    @property
    def frictional(self) -> bool:
        """The bound motors' load dependence is on (mu_a c > 0)."""
        return self.motors.activity * self.motors.sliding_time > 0.0

    def packed(self) -> tuple[float, ...]:
        m = self.motors
        return (m.activity, m.duty_ratio, m.force_ratio, m.binding_time, m.sliding_time)

    def state_count(self) -> int:
        return 2 * self.N

    def initial_states(self, theta: np.ndarray) -> np.ndarray:
        return np.full(2 * self.N, self.motors.quiescent_fraction)


# ---------------------------------------------------------------------------
# the motors' frame fields (the "motors" observable: recorded by the motor scenes)
# ---------------------------------------------------------------------------
@kernel(cache=True)
def motor_power_rows(n_plus: np.ndarray, n_minus: np.ndarray, w: np.ndarray,
                     friction: np.ndarray, h: np.ndarray, activity: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """(motor power, internal dissipation) (M,) of M frames: P_m = mu_a sum_i h_i (n+ -
    n-)_i w_i, the motors' power input (their force's active part on the sliding rates w =
    dDelta_i/dt), and D = sum_i f_i w_i^2 (f = h_i sum xi_i, the friction diagonal: the
    cross-links' viscosity and the bound motors' load dependence mu_a c (n+ + n-))."""
    m, n = w.shape
    power = np.zeros(m)
    dissipation = np.zeros(m)
    for k in range(m):
        p = 0.0
        d = 0.0
        for i in range(n):
            p += h[i] * (n_plus[k, i] - n_minus[k, i]) * w[k, i]
            d += friction[k, i] * w[k, i] * w[k, i]
        power[k] = activity * p
        dissipation[k] = d
    return power, dissipation


def motor_rows(model, t: np.ndarray, states: np.ndarray,
               rates: np.ndarray) -> dict[str, np.ndarray]:
    """The motors' frame fields of M frames (times t (M,), states and their rates (M, n)):
    n_plus, n_minus, n_difference = n_plus - n_minus (M, N), motor_power,
    internal_dissipation and fluid_dissipation (M,) (zeros for a model without motors):
    motor_power = fluid + internal dissipation + dU/dt."""
    term = model.term(Motors)
    m, N = states.shape[0], model.N
    if term is None:
        zero = np.zeros((m, N))
        return {"n_plus": zero, "n_minus": zero.copy(), "n_difference": zero.copy(),
                "motor_power": np.zeros(m), "internal_dissipation": np.zeros(m),
                "fluid_dissipation": np.zeros(m)}
    sl = model.state_slice(term)
    n_plus = np.ascontiguousarray(states[:, sl.start:sl.start + N])
    n_minus = np.ascontiguousarray(states[:, sl.start + N:sl.stop])
    w = np.empty((m, N))
    f = np.empty((m, N))
    fluid = np.empty(m)
    for k in range(m):
        w[k] = model.sliding_rates(float(t[k]), states[k], rates[k])
        f[k] = model.friction_diagonal(float(t[k]), states[k])
        fluid[k] = model.power(float(t[k]), states[k], rates[k])
    power, dissipation = motor_power_rows(n_plus, n_minus, w, f, model.h,
                                          float(term.motors.activity))
    return {"n_plus": n_plus, "n_minus": n_minus, "n_difference": n_plus - n_minus,
            "motor_power": power, "internal_dissipation": dissipation,
            "fluid_dissipation": fluid}


def _motor_frame(model, t, y):
    y = np.asarray(y, float)
    one = motor_rows(model, np.array([t], float), y[None, :], model.rhs(t, y)[None, :])
    return {k: v[0] for k, v in one.items()}


#: the motors' frame fields: recorded by every scene with motors (its frame_observables)
MOTOR_FIELDS = frame_group("motors", _motor_frame, (
    FrameField("n_plus", ("s",), "dimensionless", "bound fraction of the plus motors"),
    FrameField("n_minus", ("s",), "dimensionless", "bound fraction of the minus motors"),
    FrameField("n_difference", ("s",), "dimensionless",
               "n+ − n−, the motors' net bound fraction",
               plot="kymograph"),
    FrameField("motor_power", (), "power", "power input of the motors",
               plot="timeseries"),
    FrameField("internal_dissipation", (), "power",
               "power dissipated in the sliding (cross-link and motor friction)",
               plot="timeseries"),
    FrameField("fluid_dissipation", (), "power",
               "power dissipated in the fluid (the bundle's and a head's drag)",
               plot="timeseries")),
    "the dynein motors: bound fractions n+, n- and n+ - n- per segment, their power input "
    "mu_a int (n+ - n-) dDelta/dt ds, and where it goes: the internal and the fluid's "
    "dissipation (motor power = fluid + internal dissipation + dU/dt)", selectable=False)
