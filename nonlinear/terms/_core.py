"""The contract of a physical term: its equations as numba kernels, declared on its class.

A term is one potential (or generalised force) of the discrete bundle. Its class
declares its **compiled form** (:class:`TermKernels`); the model assembly
(:mod:`counterbend.nonlinear._assembly`) derives everything else from it -- the
right-hand side, the O(N) Newton operator, the dense Jacobian -- and runs the same
assembly compiled (CompiledBDF) or interpreted (ChainBDF). The kernels have fixed
signatures (arrays in, arrays out; ``cache=True``; no closures over run parameters):

* ``gradient(t, y, b, h, q, out)``: ``out[:N] += dU/dtheta`` at fixed base (and, for a
  term that sees the basal sliding coordinate, ``out[i_Delta0] += dU/dDelta0``). ``y`` is
  the whole integrated state (theta = y[:N]), ``b`` the base (:data:`B_THETA` ...:
  tangent angle theta_b, base joint r_0, its velocity u_0, the basal sliding Delta0/a and
  its index in y (-1: slaved), the rate of a prescribed theta_b), ``h`` the segment
  lengths (N,), ``q`` the term's packed parameters (:meth:`Term.packed`; a term with
  internal states gets their offset in y appended). A generalised force Q enters as
  gradient = -Q.
* its Hessian d gradient / d theta, one of three classes:

  - constant: tridiagonal + low rank (:meth:`Term.constant_hessian`), packed once;
  - state-dependent diagonal: ``stiffness(t, y, b, h, q, out)``, ``out += diag``;
  - state-dependent diagonal + low rank of fixed ``rank``: also
    ``low_rank(t, y, b, h, q, u, sigma)`` writes u (rank, N), sigma (rank,) of
    ``sum_k sigma_k u_k u_k^T``.

* ``base_force(t, h, q) -> float``: the part of dU/dtheta_b that depends on t only (the
  motors' moment on the base); with the constant :meth:`Term.base_coupling` (c, H_bb),
  dU/dtheta_b = c . theta + H_bb theta_b + base_force (every term is quadratic in theta_b
  with constant coefficients: the hinged base and a free base without head slave
  theta_b by dU/dtheta_b = 0).

**Internal dissipation and internal state** (the seam of the motors, issue 21):

* ``friction(t, y, b, h, q, out)``: ``out[i] += xi_i``, a sliding friction per length of
  segment i (state-dependent allowed): the dissipation (1/2) sum_i xi_i h_i
  (dDelta_i/dt)^2 adds xi_i h_i to the resistance of every sliding rate, Delta_i =
  Delta0 + theta_i - theta_b. With friction the basal sliding Delta0/a is a coordinate of
  the state, not slaved (unless a term pins it: :attr:`Term.pins_basal_sliding`);
* ``state_rates(t, y, b, h, q, w, out)``: the rates of the term's own internal states
  (``Term.state_count()`` of them, a multiple of N: blocks of one value per segment, at
  y[int(q[-1]):], e.g. the motors' bound fractions n+ (N), then n- (N)) into ``out`` at
  the same places, given the sliding rates ``w`` = dDelta_i/dt (N,) of the mechanical
  solve; ``state_jacobian(t, y, b, h, q, w, out)``: ``out`` (3, len(y)), at the states'
  places, D = d(rate)/d(state) (its own state), Phi = d(rate)/dw_i (its segment's sliding
  rate), K = dF_i/d(state), the state's part of the sliding force per length the term
  puts into its gradient (h_i F_i on theta_i, summed on Delta0/a) and friction (xi_i w_i).
  The Newton operator eliminates the states with these blocks (:mod:`.._assembly`), so
  the coupling to the mechanics is exact in it. A term with states needs the basal
  sliding a coordinate (some friction) or pinned (gamma = 0). The states' initial
  values: :meth:`Term.initial_states`.

Every term class with kernels is registered when it is defined (:func:`registered_kernels`);
the compiled term table is built from that registry: a term defined outside the package
(e.g. in a user's script, ``nonlinear/examples/user_term.py``) runs compiled as soon as its
kernels are numba functions. Its Python methods (:meth:`Term.gradient`, :meth:`Term.hessian`,
:meth:`Term.base_gradient_at`) call the same kernels: each equation is written once.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Optional

import numpy as np

__all__ = ["BASE_SIZE", "B_DELTA0", "B_I_DELTA0", "B_RATE", "B_THETA", "B_U0X", "B_U0Y",
           "B_X0", "B_Y0", "BaseState",
           "HessianStructure", "Term", "TermKernels", "base_array", "registered_kernels",
           "segment_lengths"]

#: the kernels' base vector b: theta_b, x_0, y_0, u_0x, u_0y, Delta0/a, the index of
#: Delta0 in y (-1: slaved), dtheta_b/dt of a prescribed angle
B_THETA, B_X0, B_Y0, B_U0X, B_U0Y, B_DELTA0, B_I_DELTA0, B_RATE = range(8)
BASE_SIZE = 8


def segment_lengths(N, lengths=None) -> np.ndarray:
    """The segment lengths h_1..h_N (units L = 1): uniform 1/N (``lengths`` None) or
    ``lengths`` (N positive numbers summing to 1, e.g. :mod:`counterbend.nonlinear.grid`).
    Every term and the drag take this array; joints s_j = h_1 + ... + h_j."""
    N = int(N)
    if lengths is None:
        return np.full(N, 1.0 / N)
    h = np.array(lengths, dtype=float).reshape(-1)
    if h.shape != (N,) or not np.all(np.isfinite(h)) or np.any(h <= 0.0) \
            or abs(h.sum() - 1.0) > 1e-12:
        raise ValueError(f"lengths must be {N} positive segment lengths summing to 1, "
                         f"got shape {h.shape}, sum {h.sum() if h.size else 0.0:g}")
    return h


class BaseState:
    """What the base imposes at time t: tangent angle theta_b = theta(0), the
    velocity u_0 of the base joint and its position r_0 (diagnostics).
    (A slotted class: one is made per diagnostic evaluation.)"""

    __slots__ = ("t", "theta_b", "velocity", "position", "sliding")

    def __init__(self, t: float, theta_b: float, velocity: np.ndarray, position: np.ndarray,
                 sliding: Optional[float] = None):
        self.t, self.theta_b, self.velocity, self.position = t, theta_b, velocity, position
        #: the basal sliding Delta0/a when it is a coordinate (None: slaved)
        self.sliding = sliding


def base_array(base: BaseState, index: int = -1) -> np.ndarray:
    """The kernels' base vector b of a :class:`BaseState` (``index``: where Delta0 sits in
    the state, -1: slaved)."""
    b = np.zeros(BASE_SIZE)
    b[B_THETA] = base.theta_b
    b[B_X0:B_Y0 + 1] = base.position
    b[B_U0X:B_U0Y + 1] = base.velocity
    if base.sliding is not None:
        b[B_DELTA0] = base.sliding
    b[B_I_DELTA0] = index
    return b


@dataclass
class HessianStructure:
    """H = tridiag(off, diag, off) + sum_k sigma_k u_k u_k^T  (symmetric).

    ``diag`` (N,), ``off`` (N-1,) with H[i, i+1] = H[i+1, i]; ``low`` a tuple of
    (u_k (N,), sigma_k). The Newton operator factorises the tridiagonal part inside the
    chain's elimination and handles ``low`` by Woodbury; :meth:`dense` is for tests.
    """

    diag: np.ndarray
    off: np.ndarray
    low: tuple = field(default=())

    @classmethod
    def zeros(cls, N: int) -> "HessianStructure":
        return cls(np.zeros(N), np.zeros(max(N - 1, 0)), ())

    def __add__(self, other: "HessianStructure") -> "HessianStructure":
        return HessianStructure(self.diag + other.diag, self.off + other.off,
                                tuple(self.low) + tuple(other.low))

    def matvec(self, b: np.ndarray) -> np.ndarray:
        """H b in O(N (1 + rank))."""
        out = self.diag * b
        out[:-1] += self.off * b[1:]
        out[1:] += self.off * b[:-1]
        for u, sigma in self.low:
            out += (sigma * (u @ b)) * u
        return out

    def solve(self, b: np.ndarray) -> np.ndarray:
        """H^{-1} b in O(N (1 + rank)): banded LU of the tridiagonal part, Woodbury for
        the low-rank part (H must be non-singular)."""
        from scipy.linalg import solve_banded     # here: start-up time (rarely used)
        N = self.diag.size
        ab = np.zeros((3, N))
        ab[0, 1:] = self.off
        ab[1] = self.diag
        ab[2, :-1] = self.off
        if not self.low:
            return solve_banded((1, 1), ab, b)
        U = np.array([u for u, _ in self.low]).T
        sig = np.array([s for _, s in self.low], dtype=float)
        rhs = solve_banded((1, 1), ab, np.column_stack([b, U]))
        x, W = rhs[:, 0], rhs[:, 1:]
        cap = np.diag(1.0 / sig) + U.T @ W
        return x - W @ np.linalg.solve(cap, U.T @ x)

    def dense(self) -> np.ndarray:
        """The N x N matrix (reference; O(N^2) memory)."""
        N = self.diag.size
        H = np.diag(self.diag)
        i = np.arange(N - 1)
        H[i, i + 1] += self.off
        H[i + 1, i] += self.off
        for u, sigma in self.low:
            H += sigma * np.outer(u, u)
        return H


@dataclass(frozen=True)
class TermKernels:
    """The compiled form of a term class (module docstring for the signatures).

    gradient : kernel adding dU/dtheta (required)
    stiffness : kernel adding the state-dependent diagonal of the Hessian (None: the
        Hessian is constant, :meth:`Term.constant_hessian`)
    low_rank, rank : kernel writing a state-dependent low-rank part of fixed rank
    base_force : kernel of the t-only part of dU/dtheta_b (None: 0)

    The table of compiled terms holds one row per distinct TermKernels: a subclass that
    keeps its parent's kernels shares its code.
    """

    gradient: Callable
    stiffness: Optional[Callable] = None
    low_rank: Optional[Callable] = None
    rank: int = 0
    base_force: Optional[Callable] = None
    friction: Optional[Callable] = None
    state_rates: Optional[Callable] = None
    state_jacobian: Optional[Callable] = None

    def __post_init__(self):
        if self.low_rank is not None and self.stiffness is None:
            raise ValueError("a state-dependent low-rank Hessian needs its stiffness "
                             "(diagonal) kernel too")
        if (self.low_rank is None) != (self.rank == 0) or self.rank < 0:
            raise ValueError(f"low_rank and rank go together (rank >= 1), got rank "
                             f"{self.rank!r}")
        if (self.state_rates is None) != (self.state_jacobian is None):
            raise ValueError("state_rates and state_jacobian go together")

    def functions(self) -> tuple:
        """The kernels given (for the cache digest)."""
        return tuple(f for f in (self.gradient, self.stiffness, self.low_rank,
                                 self.base_force, self.friction, self.state_rates,
                                 self.state_jacobian) if f is not None)


_REGISTRY: list = []          # TermKernels in the order their classes were defined
_OWNERS: dict = {}            # id(TermKernels) -> the first class that declared it


def registered_kernels() -> list:
    """[(TermKernels, owner class)] of every term class defined so far, in order."""
    return [(k, _OWNERS[id(k)]) for k in _REGISTRY]


class Term:
    """One potential or generalised force acting on the segment angles theta.

    The model sums the terms: R q' = -sum grad + (drag, base). Subclasses declare
    ``kernels`` (:class:`TermKernels`), :meth:`packed` (their parameters for the kernels)
    and, as needed, :meth:`constant_hessian`, :meth:`base_coupling` and
    :meth:`energies` (energies by name, frame fields ``energy_<name>``).
    ``internal``: the term depends on theta_i - theta_b only (rotation and translation
    invariant: no net force or torque on the body), the condition for a free base.
    ``self.h`` is the array of the N segment lengths (uniform or graded grid).
    """

    #: the compiled form (None: an abstract term)
    kernels: ClassVar[Optional[TermKernels]] = None
    #: exerts no net force or torque (allowed on a free base)
    internal: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        k = cls.__dict__.get("kernels")
        if k is not None:
            if not isinstance(k, TermKernels):
                raise TypeError(f"{cls.__name__}.kernels must be a TermKernels, got "
                                f"{type(k).__name__}")
            if id(k) not in _OWNERS:
                _OWNERS[id(k)] = cls
                _REGISTRY.append(k)

    def __init__(self, N: int, lengths=None):
        self.N = int(N)
        #: segment lengths h_i, (N,) (:func:`segment_lengths`)
        self.h = segment_lengths(self.N, lengths)

    # -- the declarations -----------------------------------------------------------
    @property
    def is_zero(self) -> bool:
        """The term exerts no force (e.g. mu = 0): skipped by the dynamics, kept for
        diagnostics."""
        return False

    @property
    def pins_basal_sliding(self) -> bool:
        """The term holds the basal sliding at 0 (a rigid basal spring, gamma = 0): with
        friction Delta0 is then no coordinate."""
        return False

    def packed(self) -> tuple:
        """The parameters the kernels receive as ``q`` (floats)."""
        return ()

    @property
    def state_dependent(self) -> bool:
        """The Hessian depends on (t, theta): the class declares a stiffness kernel."""
        return self.kernels is not None and self.kernels.stiffness is not None

    @property
    def frictional(self) -> bool:
        """The term dissipates in the sliding (its class has a friction kernel)."""
        return self.kernels is not None and self.kernels.friction is not None

    def state_count(self) -> int:
        """How many internal states the term integrates (0: none)."""
        return 0

    def initial_states(self, theta: np.ndarray) -> np.ndarray:
        """Their values at the start, for the initial angles theta."""
        return np.zeros(self.state_count())

    def constant_hessian(self, coordinate: bool = False) -> HessianStructure:
        """The constant part of the Hessian (tridiagonal + low rank; zeros by default);
        ``coordinate``: with the basal sliding a coordinate (sliding friction)."""
        return HessianStructure.zeros(self.N)

    def base_coupling(self, coordinate: bool = False) -> Optional[tuple]:
        """(c, H_bb): c_i = d^2 U / dtheta_i dtheta_b (N,), H_bb = d^2 U / dtheta_b^2,
        or None when the term does not depend on theta_b."""
        return None

    def sliding_coupling(self) -> Optional[tuple]:
        """(c (N,), H_DD, H_Db) of the basal sliding coordinate Delta0/a: c_i = d^2 U /
        dtheta_i dDelta0, H_DD = d^2 U / dDelta0^2, H_Db = d^2 U / dDelta0 dtheta_b (None:
        the term does not see it)."""
        return None

    def energies(self, theta: np.ndarray, base: BaseState) -> dict:
        """Energies by name (empty for a non-conservative force)."""
        return {}

    def basal_shift(self, t: float, mu: float) -> float:
        """The term's part of the slaved basal sliding Delta0/a (0 but for the motors'
        drive, carried by the basal spring)."""
        return 0.0

    # -- derived from the kernels (the model's Python diagnostics and the tests) --------
    def _q(self) -> np.ndarray:
        return np.array(self.packed(), dtype=float)

    def _kernel_q(self, size: int) -> np.ndarray:
        """The kernels' q for a state of ``size`` values: packed(), and for a term with
        internal states their offset, as packing appends it -- the states last in the
        state given (the term's own view: theta [, Delta0 ...], then its states)."""
        q = self._q()
        n = self.state_count()
        if not n:
            return q
        if size < self.N + n:
            raise ValueError(f"the state of {type(self).__name__} must hold its {n} internal "
                             f"states after the {self.N} angles, got {size} values")
        return np.append(q, float(size - n))

    def gradient(self, theta: np.ndarray, base: BaseState) -> np.ndarray:
        """dU/dtheta at fixed theta_b (or -Q), the state's length: the kernel's (a term with
        internal states finds them last in it)."""
        theta = np.ascontiguousarray(theta, dtype=float)
        out = np.zeros(theta.shape[0])
        if self.kernels is None:
            raise TypeError(f"the term {type(self).__name__} declares no kernels (TermKernels)")
        self.kernels.gradient(float(base.t), theta, base_array(base), self.h,
                              self._kernel_q(theta.shape[0]), out)
        return out

    def add_gradient(self, theta: np.ndarray, base: BaseState, out: np.ndarray) -> None:
        """out += gradient."""
        out += self.gradient(theta, base)

    def hessian(self, theta: Any, base: Any) -> HessianStructure:
        """d gradient / d theta as a :class:`HessianStructure`: the constant part, plus
        the stiffness and low-rank kernels' at (theta, base) for a state-dependent one."""
        H = self.constant_hessian(getattr(base, "sliding", None) is not None)
        k = self.kernels
        if k is None or k.stiffness is None:
            return H
        theta = np.ascontiguousarray(theta, dtype=float)
        b, q = base_array(base), self._kernel_q(theta.shape[0])
        d = np.zeros(self.N)
        k.stiffness(float(base.t), theta, b, self.h, q, d)
        low: tuple[tuple[np.ndarray, float], ...] = ()
        if k.low_rank is not None:
            u = np.zeros((k.rank, self.N))
            s = np.zeros(k.rank)
            k.low_rank(float(base.t), theta, b, self.h, q, u, s)
            low = tuple((u[r].copy(), float(s[r])) for r in range(k.rank))
        return H + HessianStructure(d, np.zeros(self.N - 1), low)

    def base_force(self, t: float) -> float:
        """The t-only part of dU/dtheta_b (the kernel's; 0 without one)."""
        k = self.kernels
        if k is None or k.base_force is None:
            return 0.0
        return float(k.base_force(float(t), self.h, self._q()))

    def base_gradient_at(self, t: float, theta: np.ndarray, theta_b: float) -> float:
        """dU/dtheta_b = c . theta + H_bb theta_b + base_force(t) (module docstring)."""
        g = self.base_force(t)
        cpl = self.base_coupling()      # (the slaved basal sliding: theta only)
        if cpl is not None:
            g += float(cpl[0] @ np.asarray(theta, float)[:self.N]) + cpl[1] * theta_b
        return g

    def base_gradient(self, theta: np.ndarray, theta_b: float) -> float:
        """dU/dtheta_b of a term without a time-dependent part (base_gradient_at at t = 0)."""
        return self.base_gradient_at(0.0, theta, theta_b)
