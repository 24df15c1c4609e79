"""The discrete bundle model, assembled from its terms (:mod:`.terms`).

Equation of motion (virtual work, overdamped)::

    R(q) q' = -sum_terms gradient(q; base) (- B u_0(t))

R the RFT resistance of the chain (:class:`~.terms.drag.RFTDrag`), the base a base
condition (:mod:`.terms.base`): prescribed or hinged angle with a pinned or moving joint,
or free (:class:`~.terms.head.FreeBase`: the head's drag closes the system, state
(theta (N), [phi], x_0, y_0)). :class:`Model` packs its declarations (:mod:`._layout`) and
runs the one assembly (:mod:`._assembly`) for

* ``rhs(t, y)``: one O(N) chain elimination;
* ``newton_operator(t, y, c)``: (I - c J)^{-1} in O(N) (J ~ -R^{-1} H, or exact);
* ``jac(t, y)``: the exact dense Jacobian, O(N^2) (the scipy methods);

the compiled executor (CompiledBDF) runs the same assembly compiled. The rest are
diagnostics of one state (positions, sliding, energies, fluid loads).
"""
from __future__ import annotations

from typing import Any, Callable, Optional, Sequence, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from . import _assembly
from ._layout import (P_I_D0, P_I_PHI, P_I_R0, P_I_S0, P_NLOW, P_NSTATE, P_OFF_HDIAG,
                      P_OFF_HOFF, P_OFF_LOW, check_lengths, pack)
from .terms import (AngleCondition, BaseState, Bending, Clamped, DrivenAngle, FreeBase,
                    Head, HessianStructure, Hinged, Moving, Pinned, PointLoad, RFTDrag, Sliding, Term,
                    Translation, segment_lengths)
from .terms.base import BaseMotion
from .terms.drag import midpoint_velocities

#: a term class (Model.term's argument and result)
TermT = TypeVar("TermT", bound=Term)

__all__ = ["BundleModel", "Model", "NewtonOperator"]


class NewtonOperator:
    """(I - c J)^{-1} at one state: the assembly's factors and its solve (O(N))."""

    __slots__ = ("fac", "_solve", "_p")

    def __init__(self, fac: np.ndarray,
                 solve: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray], p: np.ndarray):
        self.fac, self._solve, self._p = fac, solve, p

    def solve(self, b: ArrayLike) -> np.ndarray:
        """x = (I - c J)^{-1} b."""
        return self._solve(self.fac, np.ascontiguousarray(b, dtype=float), self._p)


class Model:
    """A chain of N segments moved by ``terms`` against ``drag``.

    terms : the potentials and forces (:class:`~.terms.Term`)
    drag : the fluid (:class:`~.terms.RFTDrag`: the drag protocol)
    angle : the base condition: :class:`~.terms.Clamped` (default, at 0),
        :class:`~.terms.DrivenAngle`, :class:`~.terms.Hinged` or
        :class:`~.terms.FreeBase` (a free swimmer: no ``translation``)
    translation : the base joint motion (default pinned at the origin)

    The segment lengths ``h`` (N,) are the drag's; every term must have the same. A
    model the assembly cannot run (another drag law, a free base with an external load,
    ...) is refused here in one line.
    """

    def __init__(self, N: int, terms: Sequence[Term], drag: RFTDrag,
                 angle: Optional[AngleCondition] = None,
                 translation: Optional[Translation] = None):
        self.N = int(N)
        self.terms = tuple(terms)
        self.drag = drag
        #: segment lengths h_i (N,)
        self.h = np.asarray(drag.h, dtype=float)
        check_lengths(self.terms, drag)
        self.angle = angle if angle is not None else Clamped(0.0)
        #: the free base (a swimmer): its head (None: a held base)
        self.free = isinstance(self.angle, FreeBase)
        self.head: Optional[Head] = self.angle.head if isinstance(self.angle, FreeBase) else None
        self.free_angle = bool(self.head is not None and self.head.free_angle)
        if self.free:
            if translation is not None and not isinstance(translation, Pinned):
                raise ValueError("a free base has no prescribed base motion (its base joint "
                                 "is state)")
            self.translation = None
        else:
            self.translation = translation if translation is not None else Pinned()
        active = [t for t in self.terms if not t.is_zero]
        for t in active:
            if t.kernels is None:
                raise ValueError(f"the term {type(t).__name__} declares no kernels "
                                 f"(TermKernels)")
        #: the assembly for this model's term classes (:func:`._assembly.program`)
        self.program = _assembly.program(
            [t.kernels for t in active],
            _assembly.Features(self.free, any(t.frictional for t in active),
                               any(t.state_count() > 0 for t in active)))
        self._p, self.layout, self._active = pack(self.N, self.terms, drag, self.angle,
                                                  self.translation, self.program.codes)
        self._p_exact: Optional[np.ndarray] = None
        self._glue = self.program.interpreted(self.layout.angle_fn, self.layout.motion)

    # -- what the executors see ------------------------------------------------------
    def packed(self, exact: bool = False) -> np.ndarray:
        """The parameter array p of the assembly (exact: the exact-Jacobian flag set)."""
        if not exact:
            return self._p
        if self._p_exact is None:
            self._p_exact = pack(self.N, self.terms, self.drag, self.angle, self.translation,
                                 self.program.codes, exact=True)[0]
        return self._p_exact

    @property
    def glue(self) -> dict:
        """The interpreted assembly of this model (rhs, factor, solve, start, advance...)."""
        return self._glue

    @property
    def state_size(self) -> int:
        """Length of the integrated state: theta (N) [, phi, x_0, y_0 of a free base]."""
        return int(self._p[P_NSTATE])

    @property
    def state_parts(self) -> str:
        """The parts of the integrated state, in order, in words (for messages)."""
        n = self.state_size
        mech = int(self._p[P_I_D0]) if self.sliding_coordinate else (
            int(self._p[P_I_S0]) if self._p[P_I_S0] >= 0.0 else n)
        parts = [f"{self.N} angles"]
        if mech > self.N:
            parts.append("phi, x_0, y_0 of the free base")
        if self.sliding_coordinate:
            parts.append("the basal sliding Delta0/a")
        for term in self._active:
            if term.state_count():
                parts.append(f"{term.state_count()} {type(term).__name__} states")
        return ", ".join(parts)

    def _state(self, y) -> np.ndarray:
        y = np.ascontiguousarray(y, dtype=float)
        if y.shape != (self.state_size,):
            raise ValueError(f"the state must have {self.state_size} values, got shape "
                             f"{y.shape}")
        return y

    def angles(self, y: ArrayLike) -> np.ndarray:
        """The segment angles theta of a state y."""
        return np.asarray(y, float)[:self.N]

    def rhs(self, t: float, y: ArrayLike) -> np.ndarray:
        """y' at (t, y), O(N)."""
        return self._glue["rhs"](float(t), self._state(y), self._p)

    def newton_operator(self, t: float, y: ArrayLike, c: float,
                        exact: bool = False) -> NewtonOperator:
        """(I - c J)^{-1} in O(N), J exact (``exact``) or -R^{-1} H (modified Newton)."""
        p = self.packed(exact)
        fac, info = self._glue["factor"](float(t), self._state(y), float(c), p)
        if info != 0:
            raise np.linalg.LinAlgError(f"singular chain Newton matrix (info={info})")
        return NewtonOperator(fac, self._glue["solve"], p)

    def jac(self, t: float, y: ArrayLike) -> np.ndarray:
        """The exact dy'/dy, dense (state_size^2), O(N) per column."""
        return self._glue["jacobian"](float(t), self._state(y), self.packed(True))

    # -- the base ----------------------------------------------------------------
    def _base_vector(self, t, y):
        return self._glue["base_of"](float(t), self._state(y), self._p)

    def base(self, t: float, y: ArrayLike) -> BaseState:
        """theta_b, u_0, r_0 (and Delta0/a when it is a coordinate) at (t, y) (a free base's
        u_0 is a rate: 0 here)."""
        b = self._base_vector(t, y)
        return BaseState(t, float(b[0]), b[3:5].copy(), b[1:3].copy(),
                         float(b[5]) if self.sliding_coordinate else None)

    @property
    def sliding_coordinate(self) -> bool:
        """The basal sliding Delta0/a is a coordinate of the state (sliding friction)."""
        return self._p[P_I_D0] >= 0.0

    def complete_state(self, y: ArrayLike) -> np.ndarray:
        """The state from its mechanical part (theta [, phi, r_0]): the basal sliding at the
        elastic value for these angles (-gamma I, its slaved value) and the terms' internal
        states at their initial values appended; a whole state is returned as it is."""
        y = np.asarray(y, dtype=float).reshape(-1)
        n = self.state_size
        if y.size == n:
            return y
        mech = int(self._p[P_I_D0]) if self.sliding_coordinate else (
            int(self._p[P_I_S0]) if self._p[P_I_S0] >= 0.0 else n)
        if y.size != mech:
            raise ValueError(f"the state must have {n} values (or its {mech} mechanical "
                             f"ones), got {y.size}")
        parts = [y]
        if self.sliding_coordinate:
            term = self.term(Sliding)
            base = self.base(0.0, np.concatenate([y, np.zeros(n - mech)]))
            d0 = 0.0 if term is None else float(term.displacement(y[:self.N],
                                                                  base.theta_b)[1])
            parts.append(np.array([d0]))
        for term in self._active:
            if term.state_count():
                parts.append(np.asarray(term.initial_states(y[:self.N]), float))
        return np.concatenate(parts)

    def base_tangent(self, t: float, y: ArrayLike) -> float:
        """theta(0): prescribed, slaved to the segments (hinged), or the head angle phi."""
        return float(self._base_vector(t, y)[0])

    def head_angle(self, t: float, y: ArrayLike) -> float:
        """phi = theta(0) of a free base: integrated, or slaved by dU/dphi = 0."""
        return self.base_tangent(t, y)

    def _held(self) -> Translation:
        """The prescribed base motion (a held base's; a free base has none)."""
        if self.translation is None:
            raise ValueError("a free base has no prescribed base motion (its base joint is "
                             "state)")
        return self.translation

    def base_velocity(self, t: float) -> np.ndarray:
        """u_0(t) of a held base."""
        return np.array(self._held().velocity(t), dtype=float)

    def base_position(self, t: float, y: Optional[ArrayLike] = None) -> np.ndarray:
        """r_0: prescribed (held), or from the state y (free)."""
        if self.free:
            i = int(self._p[P_I_R0])
            return np.array(np.asarray(y, float)[i:i + 2])
        return np.array(self._held().position(t), dtype=float)

    def _rates_u0(self, t, rates):
        """u_0 of the state rates: the prescribed one, or a free base's own rate."""
        if self.free:
            i = int(self._p[P_I_R0])
            return np.asarray(rates, float)[i:i + 2]
        return np.asarray(self.translation.velocity(t), float).reshape(2)

    # -- the energy and its derivatives ---------------------------------------------
    def gradient(self, t: float, y: ArrayLike) -> np.ndarray:
        """sum of the terms' gradients over the state (zero at a static equilibrium;
        0 at a free base's phi and r_0)."""
        y = self._state(y)
        b = self._base_vector(t, y)
        return self._glue["terms_gradient"](float(t), y, b, self._p)

    @property
    def constant_hessian_structure(self) -> HessianStructure:
        """The (t, theta)-independent part of :meth:`hessian_structure`."""
        return self._hessian(self._p[int(self._p[P_OFF_HDIAG]):][:self.N].copy(), (), ())

    def _hessian(self, diag, u, s) -> HessianStructure:
        p, N = self._p, self.N
        off = p[int(p[P_OFF_HOFF]):][:N - 1].copy()
        nlow, o = int(p[P_NLOW]), int(p[P_OFF_LOW])
        low = tuple((p[o + nlow + k * N:o + nlow + (k + 1) * N].copy(), float(p[o + k]))
                    for k in range(nlow))
        low += tuple((u[k].copy(), float(s[k])) for k in range(len(s)))
        return HessianStructure(diag, off, low)

    def hessian_structure(self, t: float, y: ArrayLike,
                          base: Optional[BaseState] = None) -> HessianStructure:
        """d gradient / d theta as tridiagonal + low-rank parts (O(N)): what the Newton
        operator factorises (a hinged base: the reduced Hessian)."""
        y = self._state(y)
        b = self._base_vector(t, y)
        diag = self._glue["terms_stiffness"](float(t), y, b, self._p)
        u, s = self._glue["terms_low_rank"](float(t), y, b, self._p)
        return self._hessian(diag, u, s)

    # -- the grid ---------------------------------------------------------------------
    @property
    def joints(self) -> np.ndarray:
        """Arclengths of the joints s_0 = 0, s_1 .. s_N = 1, (N+1,)."""
        return np.concatenate([[0.0], np.cumsum(self.h)])

    @property
    def midpoints(self) -> np.ndarray:
        """Arclengths of the segment midpoints (where theta_i lives), (N,)."""
        return np.cumsum(self.h) - 0.5 * self.h

    zeta_perp = property(lambda self: self.drag.zeta_perp)
    zeta_par = property(lambda self: self.drag.zeta_par)

    @property
    def mu(self) -> float:
        """The sliding resistance of the cross-links (0 without)."""
        term = self.term(Sliding)
        return term.mu if term is not None else 0.0

    @property
    def gamma(self) -> float:
        """The basal compliance (0 without cross-links)."""
        term = self.term(Sliding)
        return term.gamma if term is not None else 0.0

    # -- diagnostics (one state) ----------------------------------------------------
    def term(self, kind: type[TermT]) -> Optional[TermT]:
        """The first term of this class, or None."""
        for term in self.terms:
            if isinstance(term, kind):
                return term
        return None

    def with_terms(self, extra: Sequence[Term]) -> "Model":
        """The same model with the terms ``extra`` added (same drag and base)."""
        return Model(self.N, self.terms + tuple(extra), self.drag, self.angle,
                     self.translation)

    def joint_positions(self, t: float, y: ArrayLike) -> np.ndarray:
        """Joint positions r_0(t)..r_N at time t, shape (N+1, 2)."""
        y = np.asarray(y, float)
        theta = y[:self.N]
        r = np.zeros((self.N + 1, 2))
        r[1:, 0] = np.cumsum(self.h * np.cos(theta))
        r[1:, 1] = np.cumsum(self.h * np.sin(theta))
        if self.free:
            return r + self.base_position(t, y)
        held = self._held()
        if held.moving:
            r += held.position(t)
        return r

    def positions(self, theta: ArrayLike, t: Optional[float] = None) -> np.ndarray:
        """Joint positions of a pinned base (a moving base needs t)."""
        if (self.translation is None or self.translation.moving) and t is None:
            raise ValueError("positions of a moving-base model need t: use "
                             "joint_positions(t, y)")
        return self.joint_positions(0.0 if t is None else t, theta)

    def _basal_shift(self, t) -> float:
        """The drives' part of Delta0/a (left out at mu = 0, where no spring holds the
        base and it is unbounded)."""
        mu = self.mu
        if mu <= 0.0:
            return 0.0
        return sum(term.basal_shift(t, mu) for term in self._active)

    def sliding(self, t: float, y: ArrayLike) -> tuple[np.ndarray, float]:
        """(Delta_i/a per segment, Delta0/a) (zeros without cross-links), the motors'
        basal shift (gamma/mu) J included; Delta0/a from the state when it is a coordinate."""
        term = self.term(Sliding)
        if term is None:
            return np.zeros(self.N), 0.0
        base = self.base(t, y)
        d, d0 = term.displacement(self.angles(y), base.theta_b, base.sliding)
        shift = self._basal_shift(t)
        if shift == 0.0:
            return d, d0
        return d + shift, d0 + shift

    def energy_terms(self, t: float, y: ArrayLike) -> dict:
        """Every term's energies by name (bending, sliding, basal, load, ...); terms that
        share a name add up (e.g. every external load's potential is "load"). With the
        motors' basal shift, the cross-link and basal-spring energies of the actual
        sliding (U_s = mu h/2 sum Delta_i^2, U_0 = mu (1 - gamma)/(2 gamma) Delta0^2)."""
        y = np.asarray(y, float)
        base = self.base(t, y)
        out: dict = {}
        for term in self.terms:
            for name, value in term.energies(y, base).items():
                out[name] = out.get(name, 0.0) + value
        if self._basal_shift(t) != 0.0:
            mu, gamma = self.mu, self.gamma
            d, d0 = self.sliding(t, y)
            # a pairwise sum, not BLAS: the same bits on every CPU (and in _observables)
            out["sliding"] = 0.5 * mu * float(np.sum((self.h * d) * d))
            out["basal"] = (0.5 * mu * (1 - gamma) / gamma * d0 * d0
                            if gamma > 0 and mu > 0 else 0.0)
        return out

    def energies(self, t: float, y: ArrayLike) -> tuple[float, float, float]:
        """(bending, sliding, basal) energies (0 for a term the model lacks)."""
        e = self.energy_terms(t, y)
        return e.get("bending", 0.0), e.get("sliding", 0.0), e.get("basal", 0.0)

    def load_potential(self, t: float, y: ArrayLike) -> float:
        """Potential of the external loads, e.g. -F . r_p (0 without load);
        U + load_potential never increases for a fixed base."""
        return self.energy_terms(t, y).get("load", 0.0)

    def sliding_rates(self, t: float, y: ArrayLike, rates: ArrayLike) -> np.ndarray:
        """dDelta_i/dt (N,) at the state rates: dDelta0/dt + dtheta_i/dt - dtheta_b/dt (the
        basal sliding's rate 0 unless it is a coordinate; theta_b' prescribed or a free
        head's), as the assembly's internal states see them."""
        y = self._state(y)
        rates = np.asarray(rates, dtype=float)
        b = self._base_vector(t, y)
        d0 = rates[int(self._p[P_I_D0])] if self.sliding_coordinate else 0.0
        rb = rates[int(self._p[P_I_PHI])] if self.free_angle else float(b[7])
        return d0 + rates[:self.N] - rb

    def friction_diagonal(self, t: float, y: ArrayLike) -> np.ndarray:
        """h_i sum_terms xi_i (N,): the sliding friction of every frictional term (the
        cross-links' viscosity, the bound motors' load dependence) per segment."""
        y = self._state(y)
        b = self._base_vector(t, y)
        return np.asarray(self._glue["terms_friction"](float(t), y, b, self._p), float)

    def internal_dissipation(self, t: float, y: ArrayLike, rates: np.ndarray) -> float:
        """Power dissipated in the sliding, sum_i xi_i h_i (dDelta_i/dt)^2 (E omega/L; 0
        without sliding friction), at the state rates (the cross-links' and the motors'
        friction)."""
        f = self.friction_diagonal(t, y)
        if not np.any(f):
            return 0.0
        w = self.sliding_rates(t, y, rates)
        return float(np.sum(f * w * w))

    def state_slice(self, term: Term) -> slice:
        """Where ``term``'s internal states sit in the integrated state (an empty slice for
        a term without states)."""
        o = int(self._p[P_I_S0])
        for t in self._active:
            n = t.state_count()
            if t is term:
                return slice(o, o + n) if n else slice(0, 0)
            o += n
        raise ValueError(f"the term {type(term).__name__} is not one of this model's")

    def drag_forces(self, t: float, y: ArrayLike,
                    rates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fluid force on each segment (N, 2) and torque about its midpoint (N,) at the
        state rates (a held base: the angular rates, the base velocity at t included)."""
        rates = np.asarray(rates, float)
        return self.drag.forces(self.angles(y), rates[:self.N], self._rates_u0(t, rates))

    def total_drag_forces(self, t: np.ndarray, y: np.ndarray, rates: np.ndarray) -> np.ndarray:
        """Total fluid force (M, 2) at M times t with states y, rates (M, n)."""
        y = np.ascontiguousarray(np.asarray(y, float)[:, :self.N])
        rates = np.asarray(rates, float)
        if not (len(t) == y.shape[0] == rates.shape[0]):
            raise ValueError(f"total_drag_forces needs as many times, states and rates, got "
                             f"{len(t)}, {y.shape[0]}, {rates.shape[0]}")
        if self.free:                     # u_0 is the base's own rate
            i = int(self._p[P_I_R0])
            u0 = np.ascontiguousarray(rates[:, i:i + 2])
        else:
            held = self._held()
            u0 = (np.array([held.velocity(ti) for ti in t], dtype=float).reshape(-1, 2)
                  if held.moving else np.zeros((len(t), 2)))
        return self.drag.total_forces(y, np.ascontiguousarray(rates[:, :self.N]), u0)

    def _bundle_load(self, t, y, rates):
        f, tq = self.drag_forces(t, y, rates)
        r = self.joint_positions(t, y)
        r = r - r[0]
        mid = 0.5 * (r[:-1] + r[1:])
        torque = float(np.sum(mid[:, 0] * f[:, 1] - mid[:, 1] * f[:, 0]) + np.sum(tq))
        return f.sum(axis=0), torque

    def fluid_load(self, t: float, y: ArrayLike) -> tuple[np.ndarray, float]:
        """Total fluid force on the bundle (2,) and torque about the base joint r_0(t)."""
        return self._bundle_load(t, y, self.rhs(t, y))

    # -- a free base ----------------------------------------------------------------
    def head_pose(self, t: float, y: ArrayLike) -> tuple[np.ndarray, float]:
        """(centre r_c (2,), angle phi) of the head."""
        phi = self.head_angle(t, y)
        assert self.head is not None, "head_pose is a free base's"
        return self.head.centre(self.base_position(t, y), phi), phi

    def loads(self, t: float, y: ArrayLike,
              rates: Optional[np.ndarray] = None) -> tuple[tuple[np.ndarray, float], tuple[np.ndarray, float]]:
        """Fluid force and torque (about the base joint r_0) on the bundle and on the head:
        ((F_bundle, T_bundle), (F_head, T_head)); rates default to rhs(t, y)."""
        assert self.head is not None, "loads is a free base's (fluid_load: a held base's)"
        rates = self.rhs(t, y) if rates is None else np.asarray(rates, float)
        bundle = self._bundle_load(t, y, rates)
        phi = self.head_angle(t, y)
        phidot = rates[int(self._p[P_I_PHI])] if self.free_angle else 0.0
        fh, th, _ = self.head.load(phi, phidot, self._rates_u0(t, rates))
        arm = -self.head.radius * np.array([np.cos(phi), np.sin(phi)])
        return bundle, (fh, float(arm[0] * fh[1] - arm[1] * fh[0] + th))

    def net_load(self, t: float, y: ArrayLike,
                 rates: Optional[np.ndarray] = None) -> tuple[np.ndarray, float]:
        """Total fluid force (2,) and torque about r_0 on the swimmer (bundle + head):
        zero at every instant (force- and torque-free)."""
        (fb, tb), (fh, th) = self.loads(t, y, rates)
        return fb + fh, tb + th

    def head_frame(self, t: float, y: ArrayLike) -> dict[str, Any]:
        """Per-frame fields of the head: centre (1, 2), angle (1,), and the net fluid force
        (2,) and torque about r_0 on the swimmer (round-off)."""
        rc, phi = self.head_pose(t, y)
        force, torque = self.net_load(t, y)
        return {"head_position": rc.reshape(1, 2), "head_orientation": np.array([phi]),
                "net_force": force, "net_torque": torque}

    def power(self, t: float, y: ArrayLike, rates: np.ndarray) -> float:
        """Power dissipated in the fluid at the state rates (bundle + head), E omega/L."""
        rates = np.asarray(rates, float)
        theta = self.angles(y)
        u0 = self._rates_u0(t, rates)
        f, tq = self.drag_forces(t, y, rates)
        v = midpoint_velocities(theta, rates[:self.N], self.h, np.ascontiguousarray(u0))
        p = -float(np.sum(f * v) + tq @ rates[:self.N])
        if self.head is None:
            return p
        phi = self.head_angle(t, y)
        phidot = rates[int(self._p[P_I_PHI])] if self.free_angle else 0.0
        return p + self.head.dissipation(phi, phidot, u0)


class BundleModel(Model):
    """The cross-linked bundle: bending + sliding (+ a point load) against RFT drag.

    Parameters
    ----------
    N : number of segments
    mu, gamma : sliding resistance, basal compliance
    zeta_perp : normal drag in the chosen time unit (Sp^4 for actuation with
        time unit 1/omega, 1 for relaxation with time unit zeta_perp L^4/E)
    drag_ratio : zeta_par / zeta_perp
    base_angle : callable t -> theta_b(t) (ignored, may be None, when hinged)
    hinged : no base torque (:class:`~.terms.Hinged`)
    base_motion : None (base joint fixed at the origin) or an object with
        ``position(t)`` and ``velocity(t)`` of the base joint (:class:`~.terms.Moving`)
    point_force : (Fx, Fy) at arclength ``force_position`` in (0, 1]
        (:class:`~.terms.PointLoad`)
    lengths : segment lengths h_i (N,) summing to 1 (None: uniform 1/N;
        graded grids: :func:`counterbend.nonlinear.grid.segment_grid`)
    sliding_friction : xi of viscoelastic (Kelvin-Voigt) cross-links (:class:`~.terms.Sliding`;
        0: elastic)
    """

    def __init__(self, N: int, mu: float, gamma: float, zeta_perp: float, drag_ratio: float,
                 base_angle: Optional[Callable[[float], float]], *, hinged: bool = False,
                 base_motion: Optional[BaseMotion] = None,
                 point_force: Optional[tuple[float, float]] = None, force_position: float = 1.0,
                 lengths: Optional[np.ndarray] = None,
                 sliding_friction: float = 0.0):
        N = int(N)
        lengths = segment_lengths(N, lengths)
        self.base_angle = base_angle
        self.hinged = bool(hinged)
        self.base_motion = base_motion
        self.load = PointLoad(N, (0.0, 0.0) if point_force is None else point_force,
                              force_position, lengths=lengths)
        self.sliding_term = Sliding(N, float(mu), float(gamma), lengths=lengths,
                                    friction=sliding_friction)
        drag = RFTDrag(N, zeta_perp, float(drag_ratio) * float(zeta_perp), lengths=lengths)
        super().__init__(N, (Bending(N, lengths), self.sliding_term, self.load), drag,
                         Hinged() if self.hinged else DrivenAngle(base_angle),
                         Pinned() if base_motion is None else Moving(base_motion))

    point_force = property(lambda self: self.load.force)
    force_position = property(lambda self: self.load.position)
    loaded = property(lambda self: not self.load.is_zero)

    def potential_gradient(self, t: float, theta: ArrayLike) -> np.ndarray:
        """grad (U - F . r_p): zero at a static equilibrium."""
        return self.gradient(t, theta)

    def load_point(self, t: float, theta: ArrayLike) -> np.ndarray:
        """Position r_p of the loaded material point, (2,)."""
        theta = np.asarray(theta, float)
        return self.load.point(theta, self.base(t, theta))

