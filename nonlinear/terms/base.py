"""Base conditions: what is prescribed at s = 0.

Angle conditions give the base tangent angle theta_b = theta(0):

* :class:`DrivenAngle` -- theta_b(t) prescribed (e.g. the angular actuation
  A cos t); :class:`Clamped` is the constant case theta_b = alpha.
* :class:`Hinged` -- no base torque: theta_b is slaved to the segments by
  dU/dtheta_b = 0. Every term that sees theta_b is quadratic in it with constant
  coefficients and declares (c, H_bb) (``Term.base_coupling``) and the t-only part of
  dU/dtheta_b (its ``base_force`` kernel), so

      theta_b = -(c . theta + sum_terms base_force(t)) / H_bb,
      c = sum_terms c,   H_bb = sum_terms H_bb

  (bending + sliding on segments h_i: theta_b = (theta_1/d_0 + mu (1 - gamma) I)
  / (1/d_0 + mu (1 - gamma)), d_0 = h_1/2, I = sum_i h_i theta_i; uniform grid:
  (2 theta_1/h + mu (1 - gamma) mean(theta)) / (2/h + mu (1 - gamma)); the discrete
  m(0) = 0). By the envelope theorem the gradient of the reduced energy is the clamped
  one at that theta_b, and its Hessian is the Schur complement H - c c^T / H_bb
  (:func:`slaved_correction`): a rank-one correction (diagonal when only segment 1
  couples, e.g. mu = 0, where it cancels the half-segment spring).
* :class:`~.head.FreeBase` (module :mod:`.head`) -- nothing held: the head's drag closes
  the system.

Translation conditions give the base joint r_0(t) and its velocity u_0(t):
:class:`Pinned` (r_0 = 0) and :class:`Moving` (a prescribed motion, e.g. the
transverse drive (0, A sin t)); u_0 enters the drag only.

A condition declares its form to the model assembly (:mod:`.._layout`): a prescribed
angle or motion of the form a0 + a1 cos t + b1 sin t (``harmonics()``,
``velocity_harmonics()`` of the callable or motion) is evaluated in compiled code; any
other callable is evaluated by Python (ChainBDF, the interpreted executor).
"""
from __future__ import annotations

from typing import Callable, ClassVar, Optional, Protocol, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ._core import HessianStructure, Term

__all__ = ["AngleCondition", "BaseMotion", "Clamped", "DrivenAngle", "Hinged", "Moving",
           "Pinned", "Translation", "base_couplings", "slaved_correction"]


class AngleCondition:
    """How the base tangent theta_b is given (``kind``: "prescribed", "slaved" or "free")."""

    kind: ClassVar[str] = ""

    @property
    def slaved(self) -> bool:
        """theta_b depends on theta (the model then uses the reduced energy)."""
        return self.kind == "slaved"

    def prescribed(self) -> Optional[Callable[[float], float]]:
        """theta_b as a function of t alone, or None when it depends on the state."""
        return None


class DrivenAngle(AngleCondition):
    """theta_b = base_angle(t) (a callable; None means theta_b = 0)."""

    kind = "prescribed"

    def __init__(self, base_angle: Optional[Callable[[float], float]]):
        self.base_angle = base_angle

    def prescribed(self) -> Callable[[float], float]:
        return self.base_angle if self.base_angle is not None else _Constant(0.0)


class Clamped(DrivenAngle):
    """theta_b = alpha, constant."""

    def __init__(self, alpha: float = 0.0):
        self.alpha = float(alpha)
        super().__init__(None)

    def prescribed(self) -> Callable[[float], float]:
        return _Constant(self.alpha)


class _Constant:
    """t -> alpha."""

    __slots__ = ("alpha",)

    def __init__(self, alpha):
        self.alpha = alpha

    def __call__(self, t):
        return self.alpha

    def harmonics(self):
        """(a0, a1, b1) of a0 + a1 cos t + b1 sin t (read by the compiled integrator)."""
        return self.alpha, 0.0, 0.0


def base_couplings(terms: Sequence[Term], N: int, coordinate: bool = False) -> tuple:
    """(c (N,), H_bb, coupled): the terms' base couplings summed (``coupled``: some term
    sees theta_b; ``coordinate``: the basal sliding is a coordinate)."""
    c, hbb, coupled = np.zeros(N), 0.0, False
    for term in terms:
        cpl = term.base_coupling(coordinate)
        if cpl is not None:
            c = c + cpl[0]
            hbb += cpl[1]
            coupled = True
    return c, hbb, coupled


def slaved_correction(c: np.ndarray, hbb: float, N: int) -> HessianStructure:
    """-c c^T / H_bb: the Hessian of the reduced energy minus the held one (module
    docstring), diagonal when only one segment couples."""
    nz = np.flatnonzero(c)
    if nz.size == 1:               # only one segment couples: a diagonal correction
        d = np.zeros(N)
        d[nz[0]] = -c[nz[0]] ** 2 / hbb
        return HessianStructure(d, np.zeros(N - 1), ())
    return HessianStructure(np.zeros(N), np.zeros(N - 1), ((c, -1.0 / hbb),))


class Hinged(AngleCondition):
    """No base torque: theta_b minimises the energy (module docstring)."""

    kind = "slaved"


class BaseMotion(Protocol):
    """A prescribed base joint motion."""

    def position(self, t: float) -> ArrayLike:
        """r_0(t), (x, y) in units of L."""

    def velocity(self, t: float) -> ArrayLike:
        """u_0(t) = r_0'(t), (x, y)."""


class Translation:
    """Position r_0(t) and velocity u_0(t) of the base joint."""

    moving = False

    def harmonics(self) -> Optional[tuple]:
        """((a0x, a0y), (a1x, a1y), (b1x, b1y)) of u_0 = a0 + a1 cos t + b1 sin t, or None
        when the motion declares none (then Python evaluates it: ChainBDF)."""
        return ((0.0, 0.0),) * 3

    def position(self, t: float) -> np.ndarray:
        """r_0(t), (2,), units L."""
        raise NotImplementedError

    def velocity(self, t: float) -> np.ndarray:
        """u_0(t) = r_0'(t), (2,)."""
        raise NotImplementedError


class Pinned(Translation):
    """Base joint fixed at the origin."""

    def __init__(self):
        self._zero = np.zeros(2)

    def position(self, t: float) -> np.ndarray:
        return self._zero

    def velocity(self, t: float) -> np.ndarray:
        return self._zero


class Moving(Translation):
    """Base joint moved by ``motion`` (``position(t)``, ``velocity(t)`` -> (x, y))."""

    moving = True

    def __init__(self, motion: BaseMotion):
        self.motion = motion

    def position(self, t: float) -> np.ndarray:
        return np.asarray(self.motion.position(t), dtype=float).reshape(2)

    def velocity(self, t: float) -> np.ndarray:
        return np.asarray(self.motion.velocity(t), dtype=float).reshape(2)

    def harmonics(self) -> Optional[tuple]:
        decl = getattr(self.motion, "velocity_harmonics", None)
        return None if decl is None else decl()
