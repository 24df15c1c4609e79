"""Dimensionless material and fluid parameters of a cross-linked bundle."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional
import math

import numpy as np

from counterbend.linear.checks import check_scalar

from .units import check_units

__all__ = ["BundleParameters", "MU_MAX", "XI_MAX", "brief", "scalar"]


def brief(value: object, width: int = 60) -> str:
    """repr(value) on one line, shortened: error messages stay one line."""
    text = " ".join(repr(value).split())
    return text if len(text) <= width else text[:width - 3] + "..."


def scalar(name: str, value: object, low: Optional[float] = None,
           high: Optional[float] = None, low_open: bool = False,
           high_open: bool = False) -> float:
    """One finite real number in the range (check_scalar), never a string, a bool or an
    array (whose repr would break the one-line message)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer,
                                                                      np.floating)):
        raise ValueError(f"{name} must be a real number, got {brief(value)}")
    try:
        v = float(value)
    except OverflowError:                      # an int beyond the float range
        value = math.inf if value > 0 else -math.inf
    else:
        # a finite value in range needs no array: check_scalar's verdict in a few
        # comparisons (every run checks a dozen of these); failures get its message
        if (math.isfinite(v) and (low is None or (v > low if low_open else v >= low))
                and (high is None or (v < high if high_open else v <= high))):
            return v
    return check_scalar(value, name, low, high, low_open, high_open)


def _check_range(name, value, lo, hi, lo_open=False, hi_open=False):
    """A finite float in the range (shared checker of counterbend.linear)."""
    return scalar(name, value, lo, None if hi == math.inf else hi, lo_open,
                  hi_open or hi == math.inf)


#: largest sliding friction xi (Kelvin-Voigt cross-links, in the scene's time unit): the
#: friction adds xi h to the resistance of each segment's sliding, whose fluid part is
#: ~ zeta_perp h^3/12; their ratio, the condition of the friction's Newton systems, reaches
#: 12 xi N^2 / zeta_perp ~ 1e11 at xi = 1e4 and N = 1000 (zeta_perp = 1, the relaxation
#: unit), where double precision keeps five digits of the bending part. Physically the
#: cross-links' own relaxation time is xi/mu: 1e4 is already far beyond any bending time.
XI_MAX = 1e4
#: largest sliding resistance accepted. Measured (actuation A = 0.05 from the linear
#: state, gamma = 0, Sp = 4, rtol 1e-8; validation/bench_input_ranges.py):
#: Upsilon_x agrees with the linear theory to the discretisation error up to mu = 1e12
#: at N = 10..640, and is off by 3 % (N = 640, mu = 1e13) to 20 % (N = 160, mu = 1e14)
#: beyond: the bending part of the Hessian (1/h) drowns in round-off of the sliding
#: part (mu h). 1e11 keeps a decade of margin (cross-link length 1/sqrt(mu) = 3e-6 L).
MU_MAX = 1e11


def _check_sp(value):
    """Sp is optional (NaN = not given: unactuated scenes do not use it)."""
    if value is None:
        return math.nan
    if isinstance(value, float) and math.isnan(value):
        return math.nan
    return _check_range("Sp", value, 0.0, math.inf, lo_open=True, hi_open=True)


@dataclass(frozen=True)
class BundleParameters:
    """The bundle's dimensionless groups (lengths in units of L, stiffness in E).

    Parameters
    ----------
    mu : float, default 0
        Sliding resistance ``a^2 L^2 k / E`` of the cross-links (a the filament spacing,
        k the cross-link stiffness per length, E the bending stiffness), in [0, 1e11]
        (beyond, round-off swamps the bending stiffness).
    gamma : float, default 0
        Basal compliance ``k L / (k L + kappa_e)``, in [0, 1]: 0 a rigid base (no basal
        sliding), 1 a freely sliding one.
    Sp : float, optional
        Sperm number ``L (zeta_perp omega / E)^(1/4)``, in (0, inf); required by the
        driven scenes (Actuation, TransverseDrive, Swimmer), unused by the others.
        Default: not given (stored as NaN so every group stays a float; ``has_Sp``
        tells).
    drag_ratio : float, default 0.5
        ``zeta_par / zeta_perp`` of resistive-force theory, in (0, 10].
    dimensional : dict, optional
        The dimensional inputs, set by :meth:`from_dimensional` (not compared).
    sliding_friction : float, default 0
        ``xi`` of viscoelastic (Kelvin-Voigt) cross-links, ``F = mu Delta^ + xi
        dDelta^/dt`` (the basal spring stays elastic), dimensionless in the scene's time
        unit (``zeta_perp L^4/E`` for relaxation, ``1/omega`` for the driven scenes), in
        [0, 1e4] (XI_MAX: beyond, round-off); 0 is the elastic bundle exactly.

    Raises
    ------
    ValueError
        A group out of its range, in one line naming it.

    Examples
    --------
    >>> from counterbend.nonlinear import BundleParameters
    >>> BundleParameters(mu=100, gamma=0, Sp=4)
    BundleParameters(mu=100.0, gamma=0.0, Sp=4.0, drag_ratio=0.5)
    >>> p = BundleParameters.from_dimensional(E=1e-21, a=2e-7, k=1000, kappa_e=0.03,
    ...         zeta_perp=1.822e-3, zeta_par=1.066e-3, L=30e-6, omega=2 * 3.14159 * 35)
    >>> round(p.mu, 6), round(p.gamma, 6)
    (36.0, 0.5)
    """

    mu: float = 0.0
    gamma: float = 0.0
    Sp: float = math.nan
    drag_ratio: float = 0.5
    dimensional: Optional[dict] = field(default=None, compare=False, repr=False)
    sliding_friction: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "mu", _check_range("mu", self.mu, 0.0, MU_MAX))
        object.__setattr__(self, "gamma", _check_range("gamma", self.gamma, 0.0, 1.0))
        object.__setattr__(self, "Sp", _check_sp(self.Sp))
        object.__setattr__(self, "drag_ratio",
                           _check_range("drag_ratio", self.drag_ratio, 0.0, 10.0, lo_open=True))
        object.__setattr__(self, "sliding_friction",
                           _check_range("sliding_friction", self.sliding_friction, 0.0,
                                        XI_MAX))

    @classmethod
    def from_dimensional(cls, E: float, a: float, k: float, kappa_e: float, zeta_perp: float,
                         zeta_par: float, L: float, omega: Optional[float] = None,
                         units: str = "SI") -> BundleParameters:
        """The groups from dimensional inputs, which are kept for results in physical
        units (``SimulationResult.to_dimensional``, the ``--units`` of the commands).

        Parameters
        ----------
        E : float
            Bending stiffness (SI: N m^2; "um-s-pN": pN um^2).
        a : float
            Spacing of the two filaments (m; um).
        k : float
            Cross-link stiffness per length (N m^-2; pN um^-2).
        kappa_e : float
            Basal spring (N m^-1; pN um^-1); ``math.inf``: no basal sliding.
        zeta_perp, zeta_par : float
            Resistive-force drag coefficients per length (N s m^-2; pN s um^-2).
        L : float
            Length (m; um).
        omega : float, optional
            Angular frequency of the drive (s^-1); None for unactuated scenes (``Sp``
            is then left not given).
        units : {"SI", "um-s-pN"}, default "SI"
            The unit system of the inputs, and of the results stated in physical units.

        Returns
        -------
        BundleParameters
            ``mu = a^2 L^2 k / E``, ``gamma = k L / (k L + kappa_e)``,
            ``Sp = L (zeta_perp omega / E)^(1/4)``, ``drag_ratio = zeta_par / zeta_perp``.
        """
        for name, val in (("E", E), ("a", a), ("L", L), ("zeta_perp", zeta_perp),
                          ("zeta_par", zeta_par)):
            _check_range(name, val, 0.0, math.inf, lo_open=True, hi_open=True)
        _check_range("k", k, 0.0, math.inf, hi_open=True)
        if not (kappa_e == math.inf):
            _check_range("kappa_e", kappa_e, 0.0, math.inf, hi_open=True)
        mu = a * a * L * L * k / E
        if kappa_e == math.inf:
            gamma = 0.0
        elif k == 0.0:
            gamma = 0.0                      # no cross-links: mu = 0 and gamma is irrelevant
        else:
            gamma = k * L / (k * L + kappa_e)
        kw: dict[str, Any] = dict(mu=mu, gamma=gamma, drag_ratio=zeta_par / zeta_perp)
        if omega is not None:
            _check_range("omega", omega, 0.0, math.inf, lo_open=True, hi_open=True)
            kw["Sp"] = L * (zeta_perp * omega / E) ** 0.25
        kw["dimensional"] = dict(E=E, a=a, k=k, kappa_e=kappa_e, zeta_perp=zeta_perp,
                                 zeta_par=zeta_par, L=L, omega=omega, units=check_units(units))
        return cls(**kw)

    # NaN (Sp not given) compares equal to NaN: equal parameter sets, equal hashes
    def _key(self):
        return (self.mu, self.gamma, self.Sp if self.has_Sp else None, self.drag_ratio,
                self.sliding_friction)

    def __repr__(self):
        # the elastic bundle's repr as before sliding friction existed
        xi = f", sliding_friction={self.sliding_friction!r}" if self.sliding_friction else ""
        return (f"BundleParameters(mu={self.mu!r}, gamma={self.gamma!r}, Sp={self.Sp!r}, "
                f"drag_ratio={self.drag_ratio!r}{xi})")

    def __eq__(self, other):
        if not isinstance(other, BundleParameters):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self):
        return hash(self._key())

    @property
    def has_Sp(self) -> bool:
        """True when the sperm number was given."""
        return not math.isnan(self.Sp)

    def as_dict(self) -> dict[str, Any]:
        """Dimensionless groups, derived lengths (in units of L) and, if known,
        the dimensional inputs (key "dimensional") with the time units
        1/omega (actuation) and zeta_perp L^4 / E (relaxation)."""
        out: dict[str, Any] = {
            "mu": self.mu,
            "gamma": self.gamma,
            "Sp": self.Sp,
            "drag_ratio": self.drag_ratio,
            "sliding_friction": self.sliding_friction,
            "crosslink_length": (1.0 / math.sqrt(self.mu)) if self.mu > 0 else math.inf,
            "penetration_length": 1.0 / self.Sp if self.has_Sp else math.nan,
        }
        if self.dimensional is not None:
            d = dict(self.dimensional)
            d["relaxation_time_unit"] = d["zeta_perp"] * d["L"] ** 4 / d["E"]
            if d.get("omega") is not None:
                d["actuation_time_unit"] = 1.0 / d["omega"]
            out["dimensional"] = d
        return out
