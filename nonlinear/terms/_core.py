"""The contract of a physical term: its equations as numba kernels, declared on its class.

A term is one potential (or generalised force) of the discrete bundle. Its class
declares its **compiled form** (:class:`TermKernels`); the model assembly
(:mod:`counterbend.nonlinear._assembly`) derives everything else from it -- the
right-hand side, the O(N) Newton operator, the dense Jacobian -- and runs the same
assembly compiled (CompiledBDF) or interpreted (ChainBDF). The kernels have fixed
signatures (arrays in, arrays out; ``cache=True``; no closures over run parameters):

* ``gradient(t, y, b, h, q, out)``: ``out[:N] += dU/dtheta`` at fixed base (and, for a
  term that sees the basal sliding coordinate, ``out[i_Delta0] += dU/dDelta0``). ``y`` is
  the whole integrated state (theta = y[:N]), ``b = (theta_b, x_0, y_0)`` the base
  (tangent angle and base joint), ``h`` the segment lengths (N,), ``q`` the term's packed
  parameters (:meth:`Term.packed`). A generalised force Q enters as gradient = -Q.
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

__all__ = ["BaseState", "HessianStructure", "Term", "TermKernels", "base_array",
           "registered_kernels", "segment_lengths"]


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

    __slots__ = ("t", "theta_b", "velocity", "position")

    def __init__(self, t: float, theta_b: float, velocity: np.ndarray, position: np.ndarray):
        self.t, self.theta_b, self.velocity, self.position = t, theta_b, velocity, position


def base_array(base: BaseState) -> np.ndarray:
    """The kernels' base argument b = (theta_b, x_0, y_0) of a :class:`BaseState`."""
    b = np.empty(3)
    b[0] = base.theta_b
    b[1:] = base.position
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

    def __post_init__(self):
        if self.low_rank is not None and self.stiffness is None:
            raise ValueError("a state-dependent low-rank Hessian needs its stiffness "
                             "(diagonal) kernel too")
        if (self.low_rank is None) != (self.rank == 0) or self.rank < 0:
            raise ValueError(f"low_rank and rank go together (rank >= 1), got rank "
                             f"{self.rank!r}")

    def functions(self) -> tuple:
        """The kernels given (for the cache digest)."""
        return tuple(f for f in (self.gradient, self.stiffness, self.low_rank,
                                 self.base_force) if f is not None)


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

    def packed(self) -> tuple:
        """The parameters the kernels receive as ``q`` (floats)."""
        return ()

    @property
    def state_dependent(self) -> bool:
        """The Hessian depends on (t, theta): the class declares a stiffness kernel."""
        return self.kernels is not None and self.kernels.stiffness is not None

    def constant_hessian(self) -> HessianStructure:
        """The constant part of the Hessian (tridiagonal + low rank; zeros by default)."""
        return HessianStructure.zeros(self.N)

    def base_coupling(self) -> Optional[tuple]:
        """(c, H_bb): c_i = d^2 U / dtheta_i dtheta_b (N,), H_bb = d^2 U / dtheta_b^2,
        or None when the term does not depend on theta_b."""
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

    def gradient(self, theta: np.ndarray, base: BaseState) -> np.ndarray:
        """dU/dtheta at fixed theta_b (or -Q), the state's length: the kernel's."""
        theta = np.ascontiguousarray(theta, dtype=float)
        out = np.zeros(theta.shape[0])
        if self.kernels is None:
            raise TypeError(f"the term {type(self).__name__} declares no kernels (TermKernels)")
        self.kernels.gradient(float(base.t), theta, base_array(base), self.h, self._q(), out)
        return out

    def add_gradient(self, theta: np.ndarray, base: BaseState, out: np.ndarray) -> None:
        """out += gradient."""
        out += self.gradient(theta, base)

    def hessian(self, theta: Any, base: Any) -> HessianStructure:
        """d gradient / d theta as a :class:`HessianStructure`: the constant part, plus
        the stiffness and low-rank kernels' at (theta, base) for a state-dependent one."""
        H = self.constant_hessian()
        k = self.kernels
        if k is None or k.stiffness is None:
            return H
        theta = np.ascontiguousarray(theta, dtype=float)
        b, q = base_array(base), self._q()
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
        cpl = self.base_coupling()
        if cpl is not None:
            g += float(cpl[0] @ np.asarray(theta, float)[:self.N]) + cpl[1] * theta_b
        return g

    def base_gradient(self, theta: np.ndarray, theta_b: float) -> float:
        """dU/dtheta_b of a term without a time-dependent part (base_gradient_at at t = 0)."""
        return self.base_gradient_at(0.0, theta, theta_b)
