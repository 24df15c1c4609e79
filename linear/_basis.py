r"""Well-conditioned solution bases of the bundle equation.

Both linear problems of the paper reduce to the constant-coefficient ODE

.. math::  f'''' - \mu f'' - q f = 0,\qquad s\in[0,1],

with ``q = i Sp^4`` (angular actuation, time factor ``e^{-it}``) or ``q = lambda^4``
(relaxation).  With ``rho`` a root of ``rho^2 - mu rho - q = 0`` the solutions are
``exp(+-sqrt(rho) s)``.  We never use ``cosh``/``sinh`` of a large argument; instead each
root pair gets the basis that is bounded and well separated on ``[0, 1]``:

* ``E`` pair (``Re r > 1``): scaled exponentials ``e^{-r s}`` and ``e^{r (s-1)}`` (both
  at most 1 in modulus, so ``mu = 1e8`` cannot overflow);
* ``CS`` pair (``Re r <= 1``): ``cosh(r s)`` and ``sinh(r s)/r`` written through entire
  functions of ``z = rho s^2`` (exact as ``r -> 0``);
* ``Taylor`` (both pairs small, ``|r| <= 1.5``): the fundamental solutions ``Y_k`` with
  ``Y_k^{(j)}(0) = delta_jk`` from their power series, because there the four
  exponentials are nearly linearly dependent.

Every basis function ``f`` is delivered together with its value at the base ``f(0)``
and its *increment* ``fhat(s) = f(s) - f(0)``, computed without cancellation
(``expm1`` and the entire functions below).  The solutions are then written as
``theta = A phi_0 + sum_k c_k psi_k`` with ``phi_0(0) = 1`` and ``psi_k(0) = 0``, so the
small deviation ``theta - theta(0)`` that drives the propulsive force at low Sp keeps
its full relative precision.

Index 0 of every basis is ``phi_0``; the functions are returned as arrays with shape
``(P, 4, ns)`` for ``P`` parameter points and ``ns`` arclengths.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["KIND_CS_CS", "KIND_CS_E", "KIND_E_E", "KIND_TAYLOR", "TAYLOR_RADIUS", "Basis", "Ends",
           "ends", "ends_pairs", "evaluate", "evaluate_pairs", "kinds", "real_harmonic", "roots"]

TAYLOR_RADIUS = 1.5   # use the power-series basis when every |r| <= this
_SERIES_Z = 4.0       # entire functions by series for |z| <= this
_N_SERIES = 22        # terms of those series (4**22 / 44! ~ 1e-41)
_N_TAYLOR = 48        # Taylor terms of the fundamental solutions (1.5**48/48! ~ 1e-53)

#: basis kinds: Taylor (both pairs small); first pair cosh/sinh (CS) or scaled exponentials (E),
#: second pair E or (KIND_CS_CS) also CS.  ``evaluate`` puts the small root in the first pair
#: and the big one in the second; ``evaluate_pairs`` takes the two roots in the caller's order.
KIND_TAYLOR, KIND_CS_E, KIND_E_E, KIND_CS_CS = 0, 1, 2, 3

# 1/(2n+2k)! and 1/(2n+2k+1)! for the entire functions below.
_INV_EVEN = np.array([[1.0 / math.factorial(2 * (n + k)) for n in range(_N_SERIES)] for k in range(3)])
_INV_ODD = np.array([[1.0 / math.factorial(2 * (n + k) + 1) for n in range(_N_SERIES)] for k in range(3)])


def roots(mu: ArrayLike, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Roots ``(rho_big, rho_small)`` of ``rho^2 - mu rho - q = 0``, ``|rho_big| >= |rho_small|``.

    ``rho_big = (mu + d)/2`` with the sign of ``d = +-sqrt(mu^2 + 4 q)`` that makes
    ``Re(conj(mu) d) >= 0``: no cancellation for any complex ``mu`` (for ``mu >= 0`` the
    principal root is always that sign).  ``rho_small = -q / rho_big`` avoids the
    cancellation of the other sign.
    """
    mu = np.asarray(mu, dtype=complex)
    q = np.asarray(q, dtype=complex)
    d = np.sqrt(mu * mu + 4.0 * q)
    d = np.where(mu.real * d.real + mu.imag * d.imag < 0.0, -d, d)
    rho_big = 0.5 * (mu + d)
    rho_small = -q / rho_big
    return rho_big, rho_small


def _series(z, table):
    """Horner evaluation of ``sum_n z^n table[n]``."""
    out = np.full(z.shape, table[-1], dtype=complex)
    for c in table[-2::-1]:
        out = out * z + c
    return out


def _entire(x, z):
    r"""``C0 = cosh x``, ``C1 = (cosh x - 1)/z``, ``C2 = (cosh x - 1 - z/2)/z^2``,
    ``S0 = sinh x / x``, ``S1 = (S0 - 1)/z`` with ``z = x^2``; exact for small ``z``."""
    small = np.abs(z) <= _SERIES_Z
    C0 = np.empty(z.shape, complex); C1 = np.empty_like(C0); C2 = np.empty_like(C0)
    S0 = np.empty_like(C0); S1 = np.empty_like(C0)
    if np.any(small):
        zs = z[small]
        C0[small] = _series(zs, _INV_EVEN[0]); C1[small] = _series(zs, _INV_EVEN[1])
        C2[small] = _series(zs, _INV_EVEN[2])
        S0[small] = _series(zs, _INV_ODD[0]); S1[small] = _series(zs, _INV_ODD[1])
    big = ~small
    if np.any(big):
        xb, zb = x[big], z[big]
        ch = np.cosh(xb)
        s0 = np.sinh(xb) / xb
        c1 = (ch - 1.0) / zb
        C0[big] = ch; C1[big] = c1; C2[big] = (c1 - 0.5) / zb
        S0[big] = s0; S1[big] = (s0 - 1.0) / zb
    return C0, C1, C2, S0, S1


class Basis:
    """Four basis functions of the ODE for ``P`` parameter points, evaluated at ``s``.

    Attributes (complex arrays): ``hat, d1, d2, d3, Fhat, G`` with shape ``(P, 4, ns)``
    — increment ``f - f(0)``, the first three derivatives, ``int_0^s fhat`` and
    ``int_0^s int_0^s' fhat``; ``f0`` with shape ``(P, 4)``; and ``base_row``, the pinned
    base condition ``-f'''(0) + mu f'(0)`` with shape ``(P, 4)``.
    """

    fields = ("hat", "d1", "d2", "d3", "Fhat", "G")
    # (None for a field not asked for: see ``fields`` below)
    hat: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    d3: np.ndarray
    Fhat: np.ndarray
    G: np.ndarray

    def __init__(self, P: int, ns: int, fields: Sequence[str] | None = None):
        # ``fields``: only those are evaluated (the others stay None): a caller that needs
        # theta~ alone skips the derivatives and integrals (the same numbers otherwise)
        wanted = self.fields if fields is None else tuple(fields)
        unknown = [f for f in wanted if f not in self.fields]
        if unknown:
            raise ValueError(f"fields must be names from {self.fields}, got {unknown}")
        self.wanted = wanted
        for name in self.fields:
            setattr(self, name, np.zeros((P, 4, ns), complex) if name in wanted else None)
        self.f0 = np.zeros((P, 4), complex)
        self.base_row = np.zeros((P, 4), complex)
        self.rho_other = np.full((P, 4), np.nan, complex)   # mu - rho of the slot's pair

    def assign(self, mask: np.ndarray, other: "Basis") -> None:
        for name in self.wanted + ("f0", "base_row", "rho_other"):
            getattr(self, name)[mask] = getattr(other, name)


def _put(out: "Basis", j, **fields: Callable[[], np.ndarray]) -> None:
    """out.<name>[:, j] = make() for each wanted field (those of ``out.wanted``)."""
    for name, make in fields.items():
        a = getattr(out, name)
        if a is not None:
            a[:, j] = make()


def _pair_cs(rho, rho_other, s, out, j):
    """``cosh(r s)`` (slot j) and ``sinh(r s)/r`` (slot j+1) for the root pair ``rho``.

    With ``z = rho s^2``: ``c = C0``, ``c - 1 = z C1``, ``c' = rho s S0``, ``c'' = rho C0``,
    ``int(c-1) = s z S1``, ``iint(c-1) = s^2 z C2``; ``sigma = s S0``, ``sigma' = C0``,
    ``int sigma = s^2 C1``, ``iint sigma = s^3 S1``.  Both satisfy ``f''' = rho f'``,
    so the pinned-base row is ``-f''' + mu f' = rho_other f'(0)``.
    """
    rho_ = rho[:, None]
    r = np.sqrt(rho_)
    z = rho_ * s * s
    C0, C1, C2, S0, S1 = _entire(r * s, z)
    _put(out, j, hat=lambda: z * C1, d1=lambda: rho_ * s * S0, d2=lambda: rho_ * C0,
         d3=lambda: rho_ * rho_ * s * S0, Fhat=lambda: s * z * S1, G=lambda: s * s * z * C2)
    out.f0[:, j] = 1.0
    out.base_row[:, j] = 0.0                        # c'(0) = 0
    _put(out, j + 1, hat=lambda: s * S0, d1=lambda: C0, d2=lambda: rho_ * s * S0,
         d3=lambda: rho_ * C0, Fhat=lambda: s * s * C1, G=lambda: s * s * s * S1)
    out.f0[:, j + 1] = 0.0
    out.base_row[:, j + 1] = rho_other              # sigma'(0) = 1
    out.rho_other[:, j] = out.rho_other[:, j + 1] = rho_other


def _pair_e(rho, rho_other, s, out, j):
    """``e^{-r s}`` (slot j) and ``e^{r(s-1)}`` (slot j+1), ``Re r > 1``: bounded by 1."""
    r = np.sqrt(rho)[:, None]
    em = np.expm1(-r * s)
    e1 = em + 1.0
    _put(out, j, hat=lambda: em, d1=lambda: -r * e1, d2=lambda: r * r * e1,
         d3=lambda: -r * r * r * e1, Fhat=lambda: -em / r - s,
         G=lambda: s / r + em / (r * r) - 0.5 * s * s)
    out.f0[:, j] = 1.0
    out.base_row[:, j] = -(rho_other * np.sqrt(rho))
    e2 = np.exp(r * (s - 1.0))
    e20 = np.exp(-r)
    h = e2 - e20
    _put(out, j + 1, hat=lambda: h, d1=lambda: r * e2, d2=lambda: r * r * e2,
         d3=lambda: r * r * r * e2, Fhat=lambda: h / r - s * e20,
         G=lambda: h / (r * r) - s * e20 / r - 0.5 * s * s * e20)
    out.f0[:, j + 1] = e20[:, 0]
    out.base_row[:, j + 1] = (rho_other * np.sqrt(rho)) * e20[:, 0]
    out.rho_other[:, j] = out.rho_other[:, j + 1] = rho_other


def _taylor(mu, q, s, out):
    r"""Fundamental solutions ``Y_0..Y_3`` by their Taylor series.

    With ``Y = sum a_n s^n`` the ODE gives
    ``(n+4)(n+3)(n+2)(n+1) a_{n+4} = mu (n+2)(n+1) a_{n+2} + q a_n``.
    """
    P = mu.shape[0]
    a = np.zeros((P, 4, _N_TAYLOR), complex)
    for k in range(4):
        a[:, k, k] = 1.0 / math.factorial(k)
    for n in range(_N_TAYLOR - 4):
        a[:, :, n + 4] = (mu[:, None] * ((n + 2) * (n + 1)) * a[:, :, n + 2] + q[:, None] * a[:, :, n]) / (
            (n + 4) * (n + 3) * (n + 2) * (n + 1))
    nn = np.arange(_N_TAYLOR)
    # Horner on s for each needed derivative/antiderivative of the series without a_0.
    ah = a.copy(); ah[:, :, 0] = 0.0

    def poly(coef, shift):  # sum coef_n s^(n+shift), shift may be negative for derivatives
        res = np.zeros((P, 4, s.size), complex)
        for m in range(_N_TAYLOR - 1, -1, -1):
            res = res * s + coef[:, :, m, None]
        if shift > 0:
            res = res * s ** shift
        return res

    d1 = np.zeros_like(a); d1[:, :, :-1] = a[:, :, 1:] * nn[1:]
    d2 = np.zeros_like(a); d2[:, :, :-1] = d1[:, :, 1:] * nn[1:]
    d3 = np.zeros_like(a); d3[:, :, :-1] = d2[:, :, 1:] * nn[1:]
    _put(out, slice(None), hat=lambda: poly(ah, 0), d1=lambda: poly(d1, 0),
         d2=lambda: poly(d2, 0), d3=lambda: poly(d3, 0), Fhat=lambda: poly(ah / (nn + 1), 1),
         G=lambda: poly(ah / ((nn + 1) * (nn + 2)), 2))
    out.f0[:] = a[:, :, 0]
    out.base_row[:] = -6.0 * a[:, :, 3] + mu[:, None] * a[:, :, 1]


def kinds(mu: ArrayLike, q: ArrayLike) -> np.ndarray:
    """Basis kind for each parameter point (see module docstring)."""
    rho_big, rho_small = roots(mu, q)
    r_small = np.sqrt(rho_small)
    kind = np.where(np.real(r_small) > 1.0, KIND_E_E, KIND_CS_E)
    taylor = np.maximum(np.abs(rho_big), np.abs(rho_small)) <= TAYLOR_RADIUS ** 2
    return np.where(taylor, KIND_TAYLOR, kind)


def _mu_array(mu: ArrayLike) -> np.ndarray:
    """``mu`` as a 1-D float array, or complex if it is complex (an effective stiffness)."""
    mu = np.asarray(mu)
    return mu.astype(complex if np.iscomplexobj(mu) else float).ravel()


def evaluate(mu: ArrayLike, q: ArrayLike, s: ArrayLike, kind: ArrayLike | None = None,
             fields: Sequence[str] | None = None) -> Basis:
    """Evaluate the basis for parameter points ``mu, q`` (1-D) at arclengths ``s`` (1-D).

    ``kind`` (array of KIND_*) forces the basis kind; by default it is chosen per point.
    ``mu`` may be complex (the effective stiffness of visco-elastic or active cross-links).
    ``fields``: the names of :attr:`Basis.fields` to evaluate (None: all).
    """
    mu = _mu_array(mu)
    q = np.asarray(q, complex).ravel()
    if kind is None:
        kind = kinds(mu, q)
    rho_big, rho_small = roots(mu, q)
    return evaluate_pairs(mu, q, rho_small, rho_big, s, kind, fields)


def evaluate_pairs(mu: ArrayLike, q: ArrayLike, rho_a: ArrayLike, rho_b: ArrayLike, s: ArrayLike, kind: ArrayLike,
                   fields: Sequence[str] | None = None) -> Basis:
    """The basis with the root ``rho_a`` in slots 0-1 and ``rho_b`` in slots 2-3.

    ``rho_a + rho_b = mu`` and ``rho_a rho_b = -q`` (the two roots, in the caller's order);
    ``kind`` (KIND_*, scalar or per point) says which pair is CS and which E.  A caller that
    scans a parameter keeps the order and the kinds continuous, so the determinant does not
    change sign by a relabelling (CS -> E multiplies it by ``2 r e^{-r}``, > 0 for real r).
    """
    mu = _mu_array(mu)
    q = np.asarray(q, complex).ravel()
    rho_a = np.asarray(rho_a, complex).ravel()
    rho_b = np.asarray(rho_b, complex).ravel()
    s = np.asarray(s, float).ravel()
    P = mu.size
    kind = np.broadcast_to(np.asarray(kind), (P,))
    present = [k for k in (KIND_TAYLOR, KIND_CS_E, KIND_E_E, KIND_CS_CS) if np.any(kind == k)]
    if len(present) == 1:                       # common case: no gather/scatter copies
        out = Basis(P, s.size, fields)
        _fill(present[0], mu, q, rho_a, rho_b, s, out)
        return out
    out = Basis(P, s.size, fields)
    for k in present:
        m = np.flatnonzero(kind == k)           # integer scatter is much faster than a mask
        part = Basis(m.size, s.size, fields)
        _fill(k, mu[m], q[m], rho_a[m], rho_b[m], s, part)
        out.assign(m, part)
    return out


def _fill(kind, mu, q, rho_a, rho_b, s, out):
    if kind == KIND_TAYLOR:
        _taylor(mu, q, s, out)
        return
    first = _pair_e if kind == KIND_E_E else _pair_cs
    second = _pair_cs if kind == KIND_CS_CS else _pair_e
    first(rho_a, rho_b, s, out, 0)
    second(rho_b, rho_a, s, out, 2)


class Ends:
    """Boundary values of the four basis functions, each an array of shape ``(P, 4)``.

    ``f0`` value at the base, ``base_row`` = ``-f'''(0) + mu f'(0)``, ``slope0 = f'(0)``,
    ``hat1 = f(1) - f(0)``, ``slope1 = f'(1)``, ``curv1 = f''(1)``, ``Fhat1 = int_0^1 fhat``,
    ``G1 = int_0^1 int_0^s fhat``, and ``rho_other`` (NaN for Taylor slots).
    """

    fields = ("f0", "base_row", "rho_other", "slope0", "hat1", "slope1", "curv1", "Fhat1", "G1")

    def __init__(self, *, f0: np.ndarray, base_row: np.ndarray, rho_other: np.ndarray, slope0: np.ndarray,
                 hat1: np.ndarray, slope1: np.ndarray, curv1: np.ndarray, Fhat1: np.ndarray, G1: np.ndarray):
        self.f0, self.base_row, self.rho_other, self.slope0 = f0, base_row, rho_other, slope0
        self.hat1, self.slope1, self.curv1, self.Fhat1, self.G1 = hat1, slope1, curv1, Fhat1, G1

    def take(self, idx: np.ndarray) -> Ends:
        return Ends(**{name: getattr(self, name)[idx] for name in self.fields})

    def broadcast(self, shape: tuple[int, ...], full_shape: tuple[int, ...]) -> Ends:
        """Fields for points laid out in ``shape``, broadcast to ``full_shape`` and flattened.

        The basis depends on ``(mu, q)`` only, not on ``gamma``: a grid over ``gamma`` is
        evaluated once per ``(mu, Sp)`` and expanded here.
        """
        def expand(a):
            a = a.reshape(tuple(shape) + (4,))
            a = a.reshape((1,) * (len(full_shape) - len(shape)) + a.shape)
            return np.broadcast_to(a, tuple(full_shape) + (4,)).reshape(-1, 4)
        return Ends(**{name: expand(getattr(self, name)) for name in self.fields})


def _ends_of(B: Basis) -> Ends:
    return Ends(f0=B.f0, base_row=B.base_row, rho_other=B.rho_other, slope0=B.d1[:, :, 0],
                hat1=B.hat[:, :, 1], slope1=B.d1[:, :, 1], curv1=B.d2[:, :, 1],
                Fhat1=B.Fhat[:, :, 1], G1=B.G[:, :, 1])


def ends(mu: ArrayLike, q: ArrayLike, kind: ArrayLike | None = None) -> Ends:
    """Boundary values for parameter points ``mu, q`` (1-D)."""
    return _ends_of(evaluate(_mu_array(mu), np.asarray(q, complex).ravel(), [0.0, 1.0], kind))


def ends_pairs(mu: ArrayLike, q: ArrayLike, rho_a: ArrayLike, rho_b: ArrayLike, kind: ArrayLike) -> Ends:
    """Boundary values of :func:`evaluate_pairs`."""
    return _ends_of(evaluate_pairs(mu, q, rho_a, rho_b, [0.0, 1.0], kind))


def real_harmonic(amp_fn: Callable[[np.ndarray], np.ndarray], s: ArrayLike, t: ArrayLike) -> np.ndarray:
    """``Re{amp_fn(s) e^{-i t}}`` on broadcast ``s``, ``t``; the complex amplitude is
    evaluated once per distinct ``s``."""
    s_b, t_b = np.broadcast_arrays(np.asarray(s, float), np.asarray(t, float))
    uniq, inv = np.unique(s_b, return_inverse=True)
    amp = amp_fn(uniq)[inv.reshape(s_b.shape)]
    return np.real(amp * np.exp(-1j * t_b))
