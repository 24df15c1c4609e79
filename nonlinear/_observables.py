"""The frame fields of a block of frames in compiled code: the registry's ``block=`` forms.

A run hands its frames to :func:`.fields.record_block` in blocks (times t (M,), states
(M, n)); each observable of the registry computes its fields for the whole block here, in
kernels over the M frames (arrays in, arrays out, cached), with Python once per block and
observable.  They return the very numbers the per-frame forms (:mod:`.fields`, the
model's diagnostics) give -- the same kernels, the same order of operations (numpy's
pairwise summation where the per-frame form sums with numpy, :func:`pairwise_sum`) --
bit for bit (tests/test_block_fields.py).

What every observable shares is computed once per block (:class:`Rows`): the base
(theta_b, r_0, u_0) of every frame and, for the fluid's loads, the rates y' of every
frame, both by the model's own compiled assembly over the block (:func:`_rows_family`,
one specialisation per program); a model the compiled assembly does not cover (ChainBDF's)
gets them from its Python methods, frame by frame.

A term's energy (and a drive's basal shift) over a block is declared once, by the class
whose per-frame method it reproduces (:func:`energy_block`, :func:`shift_block`); a term
without a block form is evaluated frame by frame by its own ``energies`` (correct, slower).
A new observable with a compiled block is one declaration, e.g. the motors'::

    frame_group("motors", lambda model, t, y: model.motor_frame(t, y), fields, "...",
                selectable=False, block=motor_block)    # motor_block(model, t, states)

where ``motor_block`` calls a kernel over the (M, n) states (:func:`rows` gives the
block's shared base and rates) and returns one (M, ...) array per field.
"""
from __future__ import annotations

import math
import threading
import weakref
from typing import Callable

import numpy as np

from . import _ndf
from ._jit import njit as kernel
from .fields import ENERGY_PREFIX, frame_groups, set_block, shared_block_data
from .model import Model
from .solvers import compiled_coverage
from ._assembly import BASE_SIG, M_BASE, M_RHS, RHS_SIG
from ._jit import function_at
from ._layout import P_I_PHI, P_I_R0
from .terms import ActiveMoment, ActiveSliding, Bending, PointLoad, Sliding, Term
from .terms.active import active_force
from .terms.bending import bending_energy
from .terms.drag import segment_drag
from .terms.head import head_load
from .terms.loads import load_point
from .terms.motors import motor_rows
from .terms.sliding import sliding_displacement, sliding_energy

__all__ = ["Rows", "energy_block", "pairwise_sum", "rows", "shift_block"]


# ---------------------------------------------------------------------------
# kernels over blocks of frames
# ---------------------------------------------------------------------------
@kernel(cache=True)
def _pairwise_block(a, lo, n):
    """numpy's sum of a block of n <= 128 values a[lo:lo + n] (8 accumulators)."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0 = a[lo]
    r1 = a[lo + 1]
    r2 = a[lo + 2]
    r3 = a[lo + 3]
    r4 = a[lo + 4]
    r5 = a[lo + 5]
    r6 = a[lo + 6]
    r7 = a[lo + 7]
    i = 8
    m = n - n % 8
    while i < m:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@kernel(cache=True)
def _half(n):
    """Where numpy's pairwise sum splits n > 128 values: n/2, less its remainder mod 8."""
    n2 = n // 2
    return n2 - n2 % 8


@kernel(cache=True)
def pairwise_sum(a):
    """``np.sum(a)`` of a 1-D float64 array in numpy's order: its add.reduce of contiguous
    float64 (blocks of up to 128 values, halves beyond), from 0; by an explicit stack
    (numba's cache does not load recursive kernels reliably)."""
    los = np.empty(64, dtype=np.int64)
    ns = np.empty(64, dtype=np.int64)
    left_done = np.zeros(64, dtype=np.bool_)
    acc = np.empty(64)
    top = 0
    los[0] = 0
    ns[0] = a.shape[0]
    while True:
        if ns[top] > 128:                  # descend into the left half
            n2 = _half(ns[top])
            los[top + 1] = los[top]
            ns[top + 1] = n2
            left_done[top + 1] = False
            top += 1
            continue
        v = _pairwise_block(a, los[top], ns[top])
        while True:                        # hand v to the parents
            top -= 1
            if top < 0:
                return 0.0 + v
            if not left_done[top]:         # v is the left half: now the right one
                acc[top] = v
                left_done[top] = True
                n2 = _half(ns[top])
                los[top + 1] = los[top] + n2
                ns[top + 1] = ns[top] - n2
                left_done[top + 1] = False
                top += 1
                break
            v = acc[top] + v


@kernel(cache=True)
def frame_tangents(theta, k, c, s):
    """c, s (N,) = cos, sin of the angles theta[k] of frame k (the libm values the
    per-frame kernels take)."""
    for i in range(c.shape[0]):
        c[i] = np.cos(theta[k, i])
        s[i] = np.sin(theta[k, i])


@kernel(cache=True)
def frame_joints(c, s, h, base, shifted, r, k):
    """r[k] (N + 1, 2) = the joint positions of frame k from its tangents (c, s): r_j =
    sum_{i<=j} h_i t_i (numpy's cumsum), plus r_0 (base[k, 1:3]) when ``shifted`` (a free
    or moving base)."""
    n = c.shape[0]
    x = h[0] * c[0]
    y = h[0] * s[0]
    r[k, 1, 0] = x
    r[k, 1, 1] = y
    for i in range(1, n):
        x += h[i] * c[i]
        y += h[i] * s[i]
        r[k, i + 1, 0] = x
        r[k, i + 1, 1] = y
    if shifted:
        for j in range(n + 1):
            r[k, j, 0] += base[k, 1]
            r[k, j, 1] += base[k, 2]


@kernel(cache=True)
def frame_load(c, s, w, ux, uy, r, k, h, zeta_perp, zeta_par, arm, tq):
    """(F_x, F_y, T) of frame k: the fluid's total force on the bundle and its torque about
    the base joint r_0 (:meth:`Model.fluid_load`: :func:`.terms.drag.segment_drag` along
    the chain from the tangents (c, s), the angular rates w[:N] and the base velocity
    (ux, uy), the torques about the midpoints and the midpoints' arms from r_0 = r[k, 0];
    arm, tq: scratch (N,))."""
    n = c.shape[0]
    fx = 0.0
    fy = 0.0
    x0 = r[k, 0, 0]
    y0 = r[k, 0, 1]
    for i in range(n):
        f0, f1, tq[i], ux, uy = segment_drag(c[i], s[i], h[i], w[i], ux, uy, zeta_perp,
                                             zeta_par)
        fx += f0                       # numpy's f.sum(axis=0): from 0, in order
        fy += f1
        mx = 0.5 * ((r[k, i, 0] - x0) + (r[k, i + 1, 0] - x0))
        my = 0.5 * ((r[k, i, 1] - y0) + (r[k, i + 1, 1] - y0))
        arm[i] = mx * f1 - my * f0
    return fx, fy, pairwise_sum(arm) + pairwise_sum(tq)


@kernel(cache=True)
def joint_rows(theta, h, base, shifted):
    """Joint positions (M, N + 1, 2) of M frames (:func:`frame_joints`)."""
    m, n = theta.shape
    r = np.zeros((m, n + 1, 2))
    c = np.empty(n)
    s = np.empty(n)
    for k in range(m):
        frame_tangents(theta, k, c, s)
        frame_joints(c, s, h, base, shifted, r, k)
    return r


@kernel(cache=True)
def sliding_rows(theta, base, h, gamma):
    """(Delta_i/a (M, N), Delta0/a (M,)): the sliding term's displacement at each frame."""
    m, n = theta.shape
    d = np.empty((m, n))
    d0 = np.empty(m)
    row = np.empty(n)
    for k in range(m):
        for i in range(n):
            row[i] = theta[k, i]
        dk, d0[k] = sliding_displacement(row, base[k, 0], h, gamma)
        for i in range(n):
            d[k, i] = dk[i]
    return d, d0


@kernel(cache=True)
def bending_rows(theta, base, h):
    """U_b at each frame (:func:`.terms.bending.bending_energy`)."""
    m, n = theta.shape
    out = np.empty(m)
    row = np.empty(n)
    for k in range(m):
        for i in range(n):
            row[i] = theta[k, i]
        out[k] = bending_energy(row, base[k, 0], h)
    return out


@kernel(cache=True)
def sliding_energy_rows(theta, base, h, mu, gamma):
    """(U_s, U_0) at each frame (:func:`.terms.sliding.sliding_energy`)."""
    m, n = theta.shape
    us = np.empty(m)
    u0 = np.empty(m)
    row = np.empty(n)
    for k in range(m):
        for i in range(n):
            row[i] = theta[k, i]
        us[k], u0[k] = sliding_energy(row, base[k, 0], h, mu, gamma)
    return us, u0


@kernel(cache=True)
def shifted_energy_rows(d, d0, shift, h, mu, gamma):
    """(U_s, U_0) of the shifted sliding (the motors' basal shift, :meth:`Model.energy_terms`):
    mu/2 sum_i h_i Delta_i^2 (numpy's pairwise sum) and mu (1 - gamma)/(2 gamma) Delta0^2,
    at the frames with a shift (else NaN: not used)."""
    m, n = d.shape
    us = np.full(m, np.nan)
    u0 = np.full(m, np.nan)
    row = np.empty(n)
    for k in range(m):
        if shift[k] == 0.0:
            continue
        for i in range(n):
            row[i] = (h[i] * d[k, i]) * d[k, i]
        us[k] = 0.5 * mu * pairwise_sum(row)
        u0[k] = (0.5 * mu * (1 - gamma) / gamma * d0[k] * d0[k]
                 if gamma > 0 and mu > 0 else 0.0)
    return us, u0


@kernel(cache=True)
def load_energy_rows(theta, base, h, force, s_p):
    """-F . r_p at each frame (:meth:`.terms.PointLoad.energies`)."""
    m, n = theta.shape
    out = np.empty(m)
    row = np.empty(n)
    for k in range(m):
        for i in range(n):
            row[i] = theta[k, i]
        x, y = load_point(row, h, s_p)
        out[k] = -(force[0] * (x + base[k, 1]) + force[1] * (y + base[k, 2]))
    return out


@kernel(cache=True)
def active_shift_rows(t, h, amplitude, wavenumber, gamma, mu):
    """The motors' basal shift (gamma/mu) J at each time (:meth:`.terms.ActiveSliding.
    basal_shift`, J = sum_i F_i in numpy's order); mu > 0."""
    m = t.shape[0]
    out = np.empty(m)
    for k in range(m):
        j = pairwise_sum(active_force(t[k], h, amplitude, wavenumber))
        out[k] = 0.0 if gamma * j == 0.0 else gamma * j / mu
    return out


@kernel(cache=True)
def bundle_load_rows(theta, rates, u0, r, h, zeta_perp, zeta_par):
    """(force (M, 2), torque (M,)): the fluid's load on the bundle at each frame
    (:func:`frame_load`) from the rates (M, n) and base velocities u0 (M, 2)."""
    m, n = theta.shape
    force = np.empty((m, 2))
    torque = np.empty(m)
    c = np.empty(n)
    s = np.empty(n)
    arm = np.empty(n)
    tq = np.empty(n)
    for k in range(m):
        frame_tangents(theta, k, c, s)
        force[k, 0], force[k, 1], torque[k] = frame_load(
            c, s, rates[k], u0[k, 0], u0[k, 1], r, k, h, zeta_perp, zeta_par, arm, tq)
    return force, torque


@kernel(cache=True)
def head_rows(base, r0, phidot, u0, zeta_perp, drag, bundle_force, bundle_torque):
    """(centre (M, 1, 2), angle (M, 1), net force (M, 2), net torque (M,)) of a free head
    (:meth:`Model.head_frame`): r_c = r_0 - b t(phi), the head's load (its drag about its
    centre, moved to r_0) plus the bundle's."""
    m = base.shape[0]
    centre = np.empty((m, 1, 2))
    angle = np.empty((m, 1))
    net = np.empty((m, 2))
    net_torque = np.empty(m)
    b = drag[3]
    u = np.empty(2)
    for k in range(m):
        phi = base[k, 0]
        c = math.cos(phi)
        s = math.sin(phi)
        centre[k, 0, 0] = r0[k, 0] - b * c
        centre[k, 0, 1] = r0[k, 1] - b * s
        angle[k, 0] = phi
        u[0] = u0[k, 0]
        u[1] = u0[k, 1]
        fh, th, _ = head_load(phi, phidot[k], u, zeta_perp, drag)
        ax = -b * c
        ay = -b * s
        net[k, 0] = bundle_force[k, 0] + fh[0]
        net[k, 1] = bundle_force[k, 1] + fh[1]
        net_torque[k] = bundle_torque[k] + (ax * fh[1] - ay * fh[0] + th)
    return centre, angle, net, net_torque


# the model's own assembly over a block, called through the program's addresses
# (_assembly.Program.pointers): compiled once for every program
def _base_rows(prob, t, states, p):
    """The base (theta_b, x_0, y_0, u_0x, u_0y) at each frame: the base vector's first five
    entries (terms._core.B_THETA .. B_U0Y; Delta0/a and the base rate follow them)."""
    m = states.shape[0]
    out = np.empty((m, 5))
    for k in range(m):
        b = BASE_AT(prob[M_BASE])(t[k], states[k], p)
        for j in range(5):
            out[k, j] = b[j]
    return out


def _rate_rows(prob, t, states, p):
    """y' at each frame."""
    out = np.empty(states.shape)
    for k in range(states.shape[0]):
        f = RATES_AT(prob[M_RHS])(t[k], states[k], p)
        for j in range(states.shape[1]):
            out[k, j] = f[j]
    return out


def _kinematic_rows(prob, t, states, p, base, h, shifted, zeta_perp, zeta_par):
    """(positions (M, N + 1, 2), force (M, 2), torque (M,)) of M frames of a held base in
    one pass: per frame the tangents once, the joints, the rates y' by the model's
    assembly and the fluid's load (:func:`joint_rows` and :func:`bundle_load_rows` without
    their (M, N) intermediates)."""
    m = states.shape[0]
    n = h.shape[0]
    r = np.zeros((m, n + 1, 2))
    force = np.empty((m, 2))
    torque = np.empty(m)
    c = np.empty(n)
    s = np.empty(n)
    arm = np.empty(n)
    tq = np.empty(n)
    for k in range(m):
        frame_tangents(states, k, c, s)
        frame_joints(c, s, h, base, shifted, r, k)
        w = RATES_AT(prob[M_RHS])(t[k], states[k], p)
        force[k, 0], force[k, 1], torque[k] = frame_load(
            c, s, w, base[k, 3], base[k, 4], r, k, h, zeta_perp, zeta_par, arm, tq)
    return r, force, torque


RATES_AT, BASE_AT = function_at(RHS_SIG), function_at(BASE_SIG)
_FAMILY: list = []
_LOCK = threading.Lock()


def _rows_family(model):
    """(base_rows, rate_rows, kinematic_rows, m): the block functions (compiled once, for
    every program) and the model's program's addresses, None when the compiled assembly
    does not cover the model."""
    try:
        if compiled_coverage(model) is not None:
            return None
    except ValueError:
        return None
    with _LOCK:
        if not _FAMILY:
            scope = dict(globals())
            fam = _ndf.compile_family("rows", (_base_rows, _rate_rows, _kinematic_rows), scope)
            _FAMILY.append((fam["_base_rows"], fam["_rate_rows"], fam["_kinematic_rows"]))
    return (*_FAMILY[0], model.program.pointers())


# ---------------------------------------------------------------------------
# what the observables of a block share
# ---------------------------------------------------------------------------
class Rows:
    """A block's frames and what its observables share, computed once, when first asked:
    ``theta`` (M, N), ``base`` (M, 5: theta_b, r_0, u_0), ``rates`` (M, n), ``positions``
    (M, N + 1, 2), ``u0`` (M, 2: the base velocity), ``bundle_load`` (force, torque)."""

    def __init__(self, model: Model, t: np.ndarray, states: np.ndarray,
                 observables: tuple = ("fluid",)):
        self.model, self.t = model, np.ascontiguousarray(t, dtype=float)
        self.observables = observables          # what the block records
        self.states = np.ascontiguousarray(states, dtype=float)
        self.plan = _plan(model)
        self._family = self.plan.family
        self._cache: dict = {}

    def _get(self, name, make):
        if name not in self._cache:
            self._cache[name] = make()
        return self._cache[name]

    @property
    def theta(self) -> np.ndarray:
        return self._get("theta", lambda: self.states[:, :self.model.N].copy())

    @property
    def base(self) -> np.ndarray:
        return self._get("base", self._base)

    @property
    def rates(self) -> np.ndarray:
        return self._get("rates", self._rates)

    def _base(self) -> np.ndarray:
        if self._family is not None:
            return self._family[0](self._family[3], self.t, self.states,
                                   self.model.packed())
        out = np.empty((self.t.size, 5))
        for k, (tk, y) in enumerate(zip(self.t, self.states)):
            b = self.model.base(float(tk), y)
            out[k] = (b.theta_b, *b.position, *b.velocity)
        return out

    def _rates(self) -> np.ndarray:
        if self._family is not None:
            return self._family[1](self._family[3], self.t, self.states,
                                   self.model.packed())
        return np.array([self.model.rhs(float(tk), y) for tk, y in zip(self.t, self.states)],
                        dtype=float).reshape(self.states.shape)

    @property
    def positions(self) -> np.ndarray:
        if self._fused:
            return self._kinematics[0]
        return self._get("positions", lambda: joint_rows(self.theta, self.model.h, self.base,
                                                         self.plan.shifted))

    @property
    def _fused(self) -> bool:
        """Positions and the fluid's load in one pass (:func:`_kinematic_rows`): a held
        base under the compiled assembly, the fluid's load recorded."""
        return (self._family is not None and not self.model.free
                and "fluid" in self.observables)

    @property
    def _kinematics(self):
        return self._get("kinematics", self._kinematic)

    def _kinematic(self):
        m = self.model
        return self._family[2](self._family[3], self.t, self.states, m.packed(), self.base,
                               m.h, self.plan.shifted, m.drag.zeta_perp, m.drag.zeta_par)

    @property
    def u0(self) -> np.ndarray:
        """The base velocity: a free base's rate, a held base's prescribed u_0."""
        def make():
            i = self.plan.i_r0
            if self.model.free:
                return np.ascontiguousarray(self.rates[:, i:i + 2])
            return np.ascontiguousarray(self.base[:, 3:5])
        return self._get("u0", make)

    @property
    def bundle_load(self):
        if self._fused:
            return self._kinematics[1:]
        m = self.model
        return self._get("bundle_load", lambda: bundle_load_rows(
            self.theta, self.rates, self.u0, self.positions, m.h, m.drag.zeta_perp,
            m.drag.zeta_par))


def rows(model: Model, t: np.ndarray, states: np.ndarray) -> Rows:
    """The block's :class:`Rows`, made once per block: kept in the dict the groups of one
    :func:`.fields.record_block` call share (:func:`.fields.shared_block_data`)."""
    shared = shared_block_data()
    r = shared.get(Rows)
    if r is None or r.model is not model or r.t.shape != t.shape:
        r = shared[Rows] = Rows(model, t, states, shared.get("observables", ("fluid",)))
    return r


# ---------------------------------------------------------------------------
# terms: their energies and basal shifts over a block
# ---------------------------------------------------------------------------
#: per-frame method -> its block form (term, Rows) -> {name: (M,)} / (M,)
_ENERGY_BLOCKS: dict = {}
_SHIFT_BLOCKS: dict = {}


def energy_block(cls: type) -> Callable:
    """Declare ``fn(term, rows) -> {energy name: (M,) array}``, the block form of
    ``cls.energies`` (used for every term whose ``energies`` is that very method)."""
    def declare(fn):
        _ENERGY_BLOCKS[cls.energies] = fn
        return fn
    return declare


def shift_block(cls: type) -> Callable:
    """Declare ``fn(term, rows, mu) -> (M,)``, the block form of ``cls.basal_shift``."""
    def declare(fn):
        _SHIFT_BLOCKS[cls.basal_shift] = fn
        return fn
    return declare


@energy_block(Bending)
def _bending_energy(term, r):
    return {"bending": bending_rows(r.theta, r.base, term.h)}


@energy_block(Sliding)
def _sliding_energy(term, r):
    if term.mu == 0.0:
        return {"sliding": np.zeros(r.t.size), "basal": np.zeros(r.t.size)}
    us, u0 = sliding_energy_rows(r.theta, r.base, term.h, term.mu, term.gamma)
    return {"sliding": us, "basal": u0}


@energy_block(PointLoad)
def _load_energy(term, r):
    if term.is_zero:
        return {"load": np.zeros(r.t.size)}
    return {"load": load_energy_rows(r.theta, r.base, term.h, term.force, term.position)}


@shift_block(ActiveSliding)
def _active_shift(term, r, mu):
    return active_shift_rows(r.t, term.h, term.amplitude, term.wavenumber, term.gamma, mu)


@shift_block(ActiveMoment)
def _no_shift(term, r, mu):
    return np.zeros(r.t.size)


def _frame_by_frame_energies(term, r):
    """{name: (M,)} of a term without a block form: its ``energies``, frame by frame."""
    out: dict = {}
    for k, (tk, y) in enumerate(zip(r.t, r.states)):
        for name, value in term.energies(y, r.model.base(float(tk), y)).items():
            out.setdefault(name, np.zeros(r.t.size))[k] = value
    return out


def _frame_by_frame_shift(term, r, mu):
    return np.array([term.basal_shift(float(tk), mu) for tk in r.t], dtype=float)


class _Plan:
    """What a model's observables need besides the frames, found once per model: each
    term's energy (its block form, its own method frame by frame, or none), the drives'
    basal shifts, the sliding term, where r_0 and phi sit in the state, the compiled
    rows of its program."""

    def __init__(self, model: Model):
        self.family = _rows_family(model)
        held = model.translation                      # None for a free base
        self.shifted = bool(model.free or (held is not None and held.moving))
        p = model.packed()
        self.i_r0, self.i_phi = int(p[P_I_R0]), int(p[P_I_PHI])
        self.sliding = model.term(Sliding)
        self.mu, self.gamma = model.mu, model.gamma
        # the block forms of the sliding assume Delta0/a slaved to the angles; a model whose
        # state carries it (viscoelastic cross-links) is evaluated frame by frame there
        self.slaved = not getattr(model, "sliding_coordinate", False)
        self.energies = []
        for term in model.terms:
            method = type(term).energies
            if method is not Term.energies:           # the base class: no energy
                block = _ENERGY_BLOCKS.get(method, _frame_by_frame_energies)
                if not self.slaved and isinstance(term, Sliding):
                    block = _frame_by_frame_energies
                self.energies.append((term, block))
        self.shifts = []
        if self.mu > 0.0:                             # (no shift at mu = 0: Model.sliding)
            for term in model.terms:
                shift = type(term).basal_shift
                if not term.is_zero and shift is not Term.basal_shift:
                    self.shifts.append((term, _SHIFT_BLOCKS.get(shift,
                                                                _frame_by_frame_shift)))


_PLANS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _plan(model: Model) -> _Plan:
    plan = _PLANS.get(model)
    if plan is None:
        plan = _PLANS[model] = _Plan(model)
    return plan


def _basal_shift(r):
    """The drives' part of Delta0/a at each frame (:meth:`Model.sliding`), or None (0)."""
    total = None
    for term, block in r.plan.shifts:
        s = block(term, r, r.plan.mu)
        total = (0 + s) if total is None else total + s
    return total


def _sliding(r):
    """(Delta/a (M, N), Delta0/a (M,)) with the drives' basal shift."""
    term = r.plan.sliding
    if term is None:
        return np.zeros((r.t.size, r.model.N)), np.zeros(r.t.size)
    if not r.plan.slaved:
        return r._get("sliding", lambda: _frame_by_frame_sliding(r))
    return r._get("sliding", lambda: _shifted(r, *sliding_rows(r.theta, r.base, term.h,
                                                                term.gamma)))


def _frame_by_frame_sliding(r):
    """(Delta/a, Delta0/a) by the model's own :meth:`Model.sliding`, frame by frame."""
    pairs = [r.model.sliding(float(tk), y) for tk, y in zip(r.t, r.states)]
    return (np.array([p[0] for p in pairs], dtype=float).reshape(r.t.size, r.model.N),
            np.array([p[1] for p in pairs], dtype=float))


def _shifted(r, d, d0):
    shift = _basal_shift(r)
    if shift is None or not np.any(shift != 0.0):
        return d, d0
    on = shift != 0.0
    d = d.copy()
    d0 = d0.copy()
    d[on] += shift[on, None]
    d0[on] += shift[on]
    return d, d0


# ---------------------------------------------------------------------------
# the registry's generic observables (fields.py), and the free head
# ---------------------------------------------------------------------------
def _theta_block(model, t, states):
    return {"theta": rows(model, t, states).theta}


def _positions_block(model, t, states):
    return {"positions": rows(model, t, states).positions}


def _sliding_block(model, t, states):
    d, d0 = _sliding(rows(model, t, states))
    return {"sliding": d, "basal_sliding": d0}


def _energies_block(model, t, states):
    r = rows(model, t, states)
    acc: dict = {}
    for term, block in r.plan.energies:
        for name, value in block(term, r).items():
            acc[name] = (0.0 + value) if name not in acc else acc[name] + value
    shift = _basal_shift(r)
    if shift is not None and np.any(shift != 0.0):       # energies of the shifted sliding
        d, d0 = _sliding(r)
        us, u0 = shifted_energy_rows(d, d0, shift, model.h, r.plan.mu, r.plan.gamma)
        on = shift != 0.0
        for name, value in (("sliding", us), ("basal", u0)):
            acc[name] = np.where(on, value, acc.get(name, 0.0))
    zero = np.zeros(t.shape[0])
    return {f.name: np.asarray(acc.get(f.name[len(ENERGY_PREFIX):], zero), dtype=float)
            for f in frame_groups()["energies"].fields}


def _fluid_block(model, t, states):
    force, torque = rows(model, t, states).bundle_load
    return {"fluid_force": force, "fluid_torque": torque}


def head_block(model, t, states):
    """The free head's fields over a block (the block form of :meth:`Model.head_frame`)."""
    r = rows(model, t, states)
    force, torque = r.bundle_load
    head = model.head
    i = r.plan.i_r0
    phidot = (np.ascontiguousarray(r.rates[:, r.plan.i_phi]) if model.free_angle
              else np.zeros(t.shape[0]))
    centre, angle, net, net_torque = head_rows(
        r.base, np.ascontiguousarray(states[:, i:i + 2]), phidot, r.u0, head.zeta_perp,
        head.drag, force, torque)
    return {"head_position": centre, "head_orientation": angle, "net_force": net,
            "net_torque": net_torque}


def _motors_block(model, t, states):
    """The motors' fields over a block: the block's shared rates (the model's compiled
    assembly), :func:`.terms.motors.motor_rows` as the per-frame form."""
    r = rows(model, t, states)
    return motor_rows(model, r.t, r.states, r.rates)


for _name, _block in (("theta", _theta_block), ("positions", _positions_block),
                      ("sliding", _sliding_block), ("energies", _energies_block),
                      ("fluid", _fluid_block), ("motors", _motors_block)):
    set_block(_name, _block)
