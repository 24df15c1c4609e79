"""A model packed into one float64 array p: what the assembly's kernels read.

:func:`pack` turns the model's declarations -- its terms' packed parameters and Hessian
classes (:class:`.terms.TermKernels`), its drag, its base condition -- into ``p``; the
kernels of :mod:`._assembly` read it through the offsets below and know nothing else
of the model. One float array (not a tuple of arrays) so that every model of every
scene has the same numba type (one compiled specialisation) and problems of one
structure stack into a batch (:mod:`._grouploop`).

Layout: a header of :data:`HEADER` scalars (``P_*``), then the arrays the header's
offsets point to: h (N), the constant Hessian's diagonal (N) and off-diagonal (N-1),
the summed base coupling c (N), a zero diagonal (N), the coupling of the basal sliding
coordinate (N), the constant low-rank part (sigma_k (nlow), u_k (nlow x N)), and the term
table, one row per active term: (code, m, flags, rank, q_1 .. q_m) (:data:`T_STIFFNESS`...).

The state: theta (N), then a free base's [phi] and r_0 (2), then the basal sliding
Delta0/a when it is a coordinate (sliding friction), then the terms' internal states.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .terms import HessianStructure, Term
from .terms.base import (AngleCondition, Pinned, Translation, base_couplings,
                         slaved_correction)
from .terms.drag import RFTDrag
from .terms.head import FreeBase

__all__ = ["ANGLE_FREE", "ANGLE_FREE_SLAVED", "ANGLE_PRESCRIBED", "ANGLE_SLAVED", "HEADER",
           "Layout", "P_A0", "P_A1", "P_ANGLE", "P_B1", "P_EXACT", "P_FRICTION", "P_HBB",
           "P_HDB", "P_HDD", "P_HEAD", "P_I_D0", "P_I_PHI", "P_I_R0", "P_I_S0", "P_MOVING",
           "P_N", "P_NLOW", "P_NSTATE", "P_NTERMS", "P_OFF_CPL", "P_OFF_DCPL", "P_OFF_H",
           "P_OFF_HDIAG", "P_OFF_HOFF", "P_OFF_LOW", "P_OFF_RDIAG", "P_OFF_TABLE", "P_R0",
           "P_RDYN", "P_U0", "P_ZP", "P_ZPAR", "T_BASE_FORCE", "T_FRICTION", "T_LOW_RANK",
           "T_STATES", "T_STIFFNESS", "check_drag", "check_lengths", "pack"]

# -- the header ---------------------------------------------------------------------------
P_N, P_NSTATE, P_ZP, P_ZPAR, P_EXACT, P_ANGLE, P_A0, P_A1, P_B1 = range(9)
P_U0 = 9            # u_0 = a0 + a1 cos t + b1 sin t: a0 (2), a1 (2), b1 (2)
P_R0 = 15           # r_0(0) (2): r_0(t) = r_0(0) + a0 t + a1 sin t + b1 (1 - cos t)
P_MOVING = 17       # 1: the base joint moves (prescribed)
P_HBB = 18          # sum of the terms' H_bb
P_HEAD = 19         # the head's drag (c_par, c_perp, c_rot, b) (4)
P_NLOW, P_NTERMS, P_RDYN = 23, 24, 25     # constant low rank, active terms, dynamic rank
P_I_PHI, P_I_R0 = 26, 27                  # where phi and r_0 sit in the state (-1: not)
P_OFF_H, P_OFF_HDIAG, P_OFF_HOFF, P_OFF_CPL, P_OFF_RDIAG, P_OFF_LOW, P_OFF_TABLE = \
    range(28, 35)
P_I_D0 = 35         # where the basal sliding Delta0/a sits in the state (-1: slaved)
P_FRICTION = 36     # 1: some term dissipates in the sliding
P_HDD, P_HDB = 37, 38                     # d2U/dDelta0^2, d2U/dDelta0 dtheta_b
P_OFF_DCPL = 39     # d2U/dtheta_i dDelta0 (N)
P_I_S0 = 40         # the first internal state in y (-1: none)
HEADER = 41

#: p[P_ANGLE]: theta_b prescribed (harmonics), slaved (hinged), a free head's integrated
#: phi, or a free base's slaved phi (no head)
ANGLE_PRESCRIBED, ANGLE_SLAVED, ANGLE_FREE, ANGLE_FREE_SLAVED = 0.0, 1.0, 2.0, 3.0
#: term-table flags: the kernels a row has besides its gradient
T_STIFFNESS, T_LOW_RANK, T_BASE_FORCE, T_FRICTION, T_STATES = 1, 2, 4, 8, 16


#: times at which declared harmonics are checked against the callable they stand for
_CHECK_T = (0.37, 2.9)


class Layout:
    """What :func:`pack` found besides p: Python callables the interpreted executor must
    evaluate (``angle_fn``, ``motion``: not of the harmonic form) and the reason the
    compiled executor cannot run the model (None: it can)."""

    __slots__ = ("angle_fn", "motion", "not_compiled")

    def __init__(self):
        self.angle_fn = None
        self.motion = None
        self.not_compiled = None


def check_drag(drag) -> None:
    """The drag protocol (:class:`.terms.RFTDrag`): ValueError unless the drag's class
    declares the law the assembly solves."""
    if not isinstance(drag, RFTDrag) or type(drag).__dict__.get("assembly") != "rft":
        raise ValueError(f"drag must be resistive force theory (RFTDrag, or a subclass that "
                         f"declares assembly = 'rft'), got {type(drag).__name__}: the model "
                         f"assembly solves no other drag law")


def _close(a, b, rtol=1e-12, atol=1e-14) -> bool:
    """``np.allclose(a, b, rtol, atol)`` for finite values, without its overhead (it runs
    twice per model build); an infinite or NaN value is never close."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return bool(np.all(np.abs(a - b) <= atol + rtol * np.abs(b)))


def _harmonics(f, vector=False):
    """(a0, a1, b1) the callable/motion f declares, checked at two times; None when it
    declares none or they do not match (then Python evaluates f)."""
    if vector:
        decl = f.harmonics()
    else:
        decl = getattr(f, "harmonics", None)
        decl = None if decl is None else decl()
    if decl is None:
        return None
    a0, a1, b1 = (np.asarray(v, dtype=float).reshape(2 if vector else ()) for v in decl)
    for t in _CHECK_T:
        value = f.velocity(t) if vector else f(t)
        if not _close(a0 + a1 * np.cos(t) + b1 * np.sin(t), value):
            raise ValueError(f"the base {'motion' if vector else 'angle'} "
                             f"{type(getattr(f, 'motion', f)).__name__} does not match its "
                             f"declared harmonics")
    return a0, a1, b1


def pack(N: int, terms, drag, angle: AngleCondition, translation: Optional[Translation],
         codes: dict,
         exact: bool = False):
    """(p, layout, active terms) of a model (module docstring); ``codes`` maps each
    active term's TermKernels to its code in the term table (the model's program).
    ValueError (one line) for what no executor can run."""
    check_drag(drag)
    active = [t for t in terms if not t.is_zero]
    lay = Layout()
    head = np.zeros(HEADER)
    free = isinstance(angle, FreeBase)
    if not isinstance(angle, AngleCondition) or angle.kind not in ("prescribed", "slaved",
                                                                   "free"):
        raise ValueError(f"angle must be a base condition of terms.base (Clamped, DrivenAngle, "
                         f"Hinged, FreeBase), got {type(angle).__name__}")
    friction = any(t.frictional for t in active)
    # with sliding friction the basal sliding is a coordinate (unless a term pins it)
    coordinate = friction and not any(t.pins_basal_sliding for t in active)
    coupling, hbb, coupled = base_couplings(active, N, coordinate)
    const = HessianStructure.zeros(N)
    for term in active:
        const = const + term.constant_hessian(coordinate)
    n_state = N
    head[P_I_PHI] = head[P_I_R0] = head[P_I_D0] = head[P_I_S0] = -1.0
    if friction and (angle.kind == "slaved" if not isinstance(angle, FreeBase)
                     else not angle.head.free_angle):
        raise ValueError("sliding friction needs a base angle that is prescribed or has a "
                         "drag of its own (a head): the hinged base and a free base without "
                         "head are not covered (their angle would carry the friction)")
    if isinstance(angle, FreeBase):
        bad = [type(t).__name__ for t in active if not t.internal]
        if bad:
            raise ValueError(f"a free base takes internal terms only (no net force or torque "
                             f"on the swimmer), got {', '.join(bad)}")
        if angle.head.free_angle:
            head[P_ANGLE] = ANGLE_FREE
            head[P_I_PHI] = N
            n_state += 1
        else:
            head[P_ANGLE] = ANGLE_FREE_SLAVED
        head[P_I_R0] = n_state
        n_state += 2
        head[P_HEAD:P_HEAD + 4] = angle.head.drag
    elif angle.kind == "slaved":
        head[P_ANGLE] = ANGLE_SLAVED
    else:
        head[P_ANGLE] = ANGLE_PRESCRIBED
        fn = angle.prescribed()
        harm = _harmonics(fn)
        if harm is None and friction:
            raise ValueError(f"sliding friction needs a base angle with declared harmonics() "
                             f"(its rate enters the friction), got {type(fn).__name__}")
        if harm is None:
            lay.angle_fn = fn
            lay.not_compiled = (f"the base angle {type(fn).__name__} declares no harmonics() "
                                f"(a0 + a1 cos t + b1 sin t)")
        else:
            head[[P_A0, P_A1, P_B1]] = harm
    if head[P_ANGLE] in (ANGLE_SLAVED, ANGLE_FREE_SLAVED):
        if not coupled or hbb == 0.0:
            raise ValueError(f"a {'hinged' if not free else 'free'} base angle without a head "
                             f"needs a term that couples to it (H_bb > 0)")
        head[P_HBB] = hbb
        const = const + slaved_correction(coupling, hbb, N)
    elif free:
        head[P_HBB] = hbb
    if free:
        if translation is not None and not isinstance(translation, Pinned):
            raise ValueError("a free base has no prescribed base motion (its base joint is "
                             "state)")
    elif translation is not None and translation.moving:
        harm = _harmonics(translation, vector=True)
        if harm is None:
            lay.motion = translation
            lay.not_compiled = lay.not_compiled or (
                f"the base motion {type(getattr(translation, 'motion', translation)).__name__} "
                f"declares no velocity_harmonics()")
        else:
            a0, a1, b1 = harm
            r0 = np.asarray(translation.position(0.0), float).reshape(2)
            for t in _CHECK_T:
                pos = r0 + a0 * t + a1 * np.sin(t) + b1 * (1.0 - np.cos(t))
                if not _close(pos, translation.position(t)):
                    raise ValueError(f"the base motion "
                                     f"{type(getattr(translation, 'motion', translation)).__name__}: "
                                     f"its position is not the integral of its velocity")
            head[P_U0:P_U0 + 6] = np.concatenate([a0, a1, b1])
            head[P_R0:P_R0 + 2] = r0
        head[P_MOVING] = 1.0
    elif translation is not None and any(np.any(np.asarray(translation.velocity(t), float))
                                         for t in _CHECK_T):
        raise ValueError(f"the base of {type(translation).__name__} moves but does not say so "
                         f"(moving = False)")
    dcpl = np.zeros(N)
    if coordinate:
        head[P_I_D0] = n_state
        n_state += 1
        for term in active:
            cpl = term.sliding_coupling()
            if cpl is not None:
                dcpl = dcpl + cpl[0]
                head[P_HDD] += cpl[1]
                head[P_HDB] += cpl[2]
    head[P_FRICTION] = 1.0 if friction else 0.0
    stateful = [t for t in active if t.state_count() > 0]
    if stateful and not (coordinate or any(t.pins_basal_sliding for t in active)):
        raise ValueError(f"the internal states of {type(stateful[0]).__name__} need the basal "
                         f"sliding a coordinate (some sliding friction) or pinned (gamma = 0)")
    for term in stateful:
        if term.state_count() % N:
            raise ValueError(f"{type(term).__name__}.state_count() must be a multiple of N "
                             f"(blocks of one state per segment), got {term.state_count()}")
    if stateful:
        head[P_I_S0] = n_state
    offsets_of = {}
    for term in stateful:
        k = term.kernels
        if k.state_rates is None:
            raise ValueError(f"the term {type(term).__name__} has internal states but no "
                             f"state_rates kernel")
        offsets_of[id(term)] = n_state
        n_state += term.state_count()
    head[[P_N, P_NSTATE, P_ZP, P_ZPAR, P_EXACT]] = (N, n_state, drag.zeta_perp, drag.zeta_par,
                                                    1.0 if exact else 0.0)
    low = [(np.asarray(u, float), float(s)) for u, s in const.low if s != 0.0]
    table, rdyn = [], 0
    for term in active:
        k = term.kernels
        q = tuple(float(v) for v in term.packed())
        if id(term) in offsets_of:           # a term with states: their offset, last
            q = q + (float(offsets_of[id(term)]),)
        flags = ((T_STIFFNESS if k.stiffness is not None else 0)
                 | (T_LOW_RANK if k.low_rank is not None else 0)
                 | (T_BASE_FORCE if k.base_force is not None else 0)
                 | (T_FRICTION if term.frictional else 0)
                 | (T_STATES if id(term) in offsets_of else 0))
        table.append((codes[id(k)], len(q), flags, k.rank) + q)
        rdyn += k.rank
    head[P_NLOW], head[P_NTERMS], head[P_RDYN] = len(low), len(table), rdyn
    parts = [np.asarray(drag.h, float), const.diag, const.off, coupling, np.zeros(N), dcpl,
             np.array([s for _, s in low], dtype=float)] + [u for u, _ in low]
    offsets = (P_OFF_H, P_OFF_HDIAG, P_OFF_HOFF, P_OFF_CPL, P_OFF_RDIAG, P_OFF_DCPL, P_OFF_LOW)
    pos = HEADER
    for off, part in zip(offsets, parts):      # the u_k follow the sigma_k
        head[off] = pos
        pos += len(part)
    head[P_OFF_TABLE] = HEADER + sum(len(x) for x in parts)
    flat = [v for row in table for v in row]
    p = np.concatenate([head] + [np.asarray(x, float) for x in parts]
                       + [np.array(flat, dtype=float)])
    return p, lay, active


def check_lengths(terms, drag) -> None:
    """ValueError unless every term has the drag's segment lengths."""
    h = np.asarray(drag.h, float)
    for term in terms:
        if not isinstance(term, Term):
            raise ValueError(f"terms must be Term instances, got {type(term).__name__}")
        if term.h.shape != h.shape or np.any(term.h != h):
            raise ValueError(f"every term must have the drag's segment lengths; "
                             f"{type(term).__name__} has others")

