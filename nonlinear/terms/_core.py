"""The contract of a physical term and the Hessian structure the model assembles."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

__all__ = ["BaseState", "HessianStructure", "Term", "segment_lengths"]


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
    (A slotted class: one is made per right-hand side evaluation.)"""

    __slots__ = ("t", "theta_b", "velocity", "position")

    def __init__(self, t: float, theta_b: float, velocity: np.ndarray, position: np.ndarray):
        self.t, self.theta_b, self.velocity, self.position = t, theta_b, velocity, position


@dataclass
class HessianStructure:
    """H = tridiag(off, diag, off) + sum_k sigma_k u_k u_k^T  (symmetric).

    ``diag`` (N,), ``off`` (N-1,) with H[i, i+1] = H[i+1, i]; ``low`` a tuple of
    (u_k (N,), sigma_k). The banded Newton operator factorises the tridiagonal
    part inside the chain's KKT band and handles ``low`` by Woodbury; the dense
    reference (:meth:`dense`) is for tests and the dense-Jacobian integrators only.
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


class Term:
    """One potential or generalised force acting on the segment angles theta.

    The model sums the terms: grad U = sum gradient, the motion is
    R(theta) thetadot + B u_0 = -grad U. A non-conservative force Q (e.g. an
    active sliding drive) enters as gradient = -Q, hessian = -dQ/dtheta, with no
    energies.

    Subclasses implement ``gradient`` and ``hessian``; ``energies`` names each
    energy they store (frame field ``energy_<name>``). ``constant_hessian``:
    the Hessian does not depend on (t, theta) (the model then caches it).
    A term that depends on the base angle theta_b must be quadratic in it and
    declare ``base_coupling`` (used by the hinged base, which slaves theta_b).
    The ``base`` passed in is valid during the call only (the model reuses it).
    ``self.h`` is the array of the N segment lengths (uniform or graded grid): the
    kernels take it as an array, never a scalar.
    """

    #: the Hessian is the same for every (t, theta)
    constant_hessian: bool = True
    #: the term exerts no force (e.g. mu = 0): skipped by the dynamics, kept for diagnostics
    is_zero: bool = False

    def __init__(self, N: int, lengths=None):
        self.N = int(N)
        #: segment lengths h_i, (N,) (:func:`segment_lengths`)
        self.h = segment_lengths(self.N, lengths)

    def energies(self, theta: np.ndarray, base: BaseState) -> dict:
        """Energies by name (empty for a non-conservative force)."""
        return {}

    def gradient(self, theta: np.ndarray, base: BaseState) -> np.ndarray:
        """dU/dtheta at fixed theta_b (or -Q), shape (N,)."""
        raise NotImplementedError

    def hessian(self, theta: np.ndarray, base: BaseState) -> HessianStructure:
        """d gradient / d theta as a :class:`HessianStructure`."""
        raise NotImplementedError

    def add_gradient(self, theta: np.ndarray, base: BaseState, out: np.ndarray) -> None:
        """out += gradient (a term may do it in place, without a temporary)."""
        out += self.gradient(theta, base)

    def base_gradient(self, theta: np.ndarray, theta_b: float) -> float:
        """dU/dtheta_b (0 for terms that do not see the base angle)."""
        return 0.0

    def base_gradient_at(self, t: float, theta: np.ndarray, theta_b: float) -> float:
        """dU/dtheta_b at time t (a time-dependent term, e.g. the active drive, overrides
        this; the others have no t)."""
        return self.base_gradient(theta, theta_b)

    def base_coupling(self) -> Optional[tuple]:
        """(c, H_bb): c_i = d^2 U / dtheta_i dtheta_b (N,), H_bb = d^2 U / dtheta_b^2,
        or None when the term does not depend on theta_b."""
        return None
