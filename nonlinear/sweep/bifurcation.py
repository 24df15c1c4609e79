"""The Hopf bifurcation's type from a bifurcation diagram (amplitude against activity).

Normal form of a Hopf bifurcation at mu_a*: near onset the cycle's amplitude A obeys
A^2 = s (mu_a/mu_a* - 1) + O((mu_a - mu_a*)^2).  **Supercritical** (s > 0): a small stable
cycle grows continuously from A = 0 at the linear onset, with no cycle below it.
**Subcritical** (s < 0): the small cycle is unstable and exists below the onset; a
simulation jumps to a large beat at onset, and one started there keeps beating below it
(hysteresis).  :func:`classify_hopf` decides from the data:

1. a cycle (A > ``threshold``) at an activity below the linear onset: subcritical
   (hysteresis, or the unstable branch find_limit_cycle follows below the onset);
2. else a straight-line fit of A^2 against eps = mu_a/mu_a* - 1 on the cycles with
   0 < eps <= ``window`` (at least 3): a slope s <= 0 is subcritical (the branch bends
   back); the fit's own onset eps0 = -b/s is compared with the linear one: within
   ``onset_tolerance`` (or three standard errors of eps0), supercritical; eps0 < 0 beyond
   that (A^2 > 0 at the onset: a jump) subcritical; eps0 > 0 beyond that undetermined
   (the data do not reach the onset);
3. fewer than 3 cycles in the window: undetermined.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["HopfType", "classify_hopf", "HOPF_TYPES"]

HOPF_TYPES = ("supercritical", "subcritical", "undetermined")


@dataclass(frozen=True)
class HopfType:
    """What :func:`classify_hopf` decided and from what.

    Attributes
    ----------
    kind : {"supercritical", "subcritical", "undetermined"}
    reason : str
        One line: the rule that decided.
    slope, slope_error : float
        s of A^2 = s eps + b (eps = mu_a/mu_a* - 1) and its standard error (nan: no fit).
    fitted_onset, fitted_onset_error : float
        The fit's onset mu_a* (1 + eps0), eps0 = -b/s, and its standard error.
    points : int
        Cycles in the fit window.
    """

    kind: str
    reason: str
    slope: float
    slope_error: float
    fitted_onset: float
    fitted_onset_error: float
    points: int


def _vector(name: str, value: ArrayLike) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers, got {type(value).__name__}") \
            from None
    return a


def classify_hopf(activities: ArrayLike, amplitudes: ArrayLike, onset: float, *,
                  window: float = 0.1, threshold: float = 1e-6,
                  onset_tolerance: float = 0.01) -> HopfType:
    """Super- or subcritical, from amplitudes A (rad; nan or <= ``threshold``: no cycle)
    at ``activities`` mu_a around the linear ``onset`` mu_a* (module docstring).

    >>> import numpy as np
    >>> a = 1000 * (1 + np.linspace(-0.05, 0.08, 14))
    >>> A = np.sqrt(np.clip(2.0 * (a / 1000 - 1), 0, None))        # A^2 = 2 eps
    >>> classify_hopf(a, A, 1000.0).kind
    'supercritical'
    """
    a = _vector("activities", activities)
    A = _vector("amplitudes", amplitudes)
    if a.size != A.size:
        raise ValueError(f"activities and amplitudes must have the same length, got "
                         f"{a.size} and {A.size}")
    if not (isinstance(onset, (int, float, np.floating)) and math.isfinite(onset)
            and onset > 0):
        raise ValueError(f"onset must be a finite number > 0 (the linear mu_a*), got {onset!r}")
    for name, v in (("window", window), ("threshold", threshold),
                    ("onset_tolerance", onset_tolerance)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    if not np.all(np.isfinite(a)):
        raise ValueError("activities must be finite")
    eps = a / float(onset) - 1.0
    cyc = np.isfinite(A) & (A > threshold)
    nan = (math.nan, math.nan)
    below = cyc & (eps < -onset_tolerance)
    if np.any(below):
        e = eps[below].min()
        return HopfType("subcritical", f"a cycle of amplitude {A[below].max():.3g} rad exists "
                        f"at mu_a = {float(onset) * (1 + e):.6g}, {-100 * e:.3g} % below the "
                        f"linear onset (hysteresis)", *nan, *nan, int(np.sum(below)))
    near = cyc & (eps > 0) & (eps <= window)
    n = int(np.sum(near))
    if n < 3:
        return HopfType("undetermined", f"{n} cycles with 0 < mu_a/mu_a* - 1 <= {window:g}: "
                        f"the amplitude law needs 3", *nan, *nan, n)
    x, y = eps[near], A[near] ** 2
    X = np.column_stack([x, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    s, b = float(coef[0]), float(coef[1])
    dof = max(n - 2, 1)
    r = y - X @ coef
    sigma2 = float(r @ r) / dof
    # the fit's noise floor: the amplitudes' own round-off-level scatter
    sigma2 = max(sigma2, (1e-12 * float(np.max(y))) ** 2)
    cov = sigma2 * np.linalg.inv(X.T @ X)
    ds = math.sqrt(cov[0, 0])
    if s <= 0.0:
        return HopfType("subcritical", f"A^2 falls with the activity above the onset (slope "
                        f"{s:.3g} +- {ds:.2g}): the branch bends back", s, ds,
                        math.nan, math.nan, n)
    e0 = -b / s
    # d eps0 = eps0 (db/b - ds/s) with their covariance
    g = np.array([b / s ** 2, -1.0 / s])
    de0 = math.sqrt(max(float(g @ cov @ g), 0.0))
    fo, dfo = float(onset) * (1 + e0), float(onset) * de0
    margin = max(onset_tolerance, 3.0 * de0)
    if abs(e0) <= margin:
        return HopfType("supercritical", f"A^2 grows linearly from 0 at the onset: slope "
                        f"{s:.3g}, fitted onset {fo:.6g} against {float(onset):.6g} "
                        f"(within {100 * margin:.2g} %), no cycle below it", s, ds, fo, dfo, n)
    if e0 < 0:
        return HopfType("subcritical", f"A^2 > 0 at the onset (fitted onset {fo:.6g}, "
                        f"{-100 * e0:.3g} % below the linear {float(onset):.6g}): the "
                        f"amplitude jumps", s, ds, fo, dfo, n)
    return HopfType("undetermined", f"the amplitude law's onset {fo:.6g} lies {100 * e0:.3g} "
                    f"% above the linear {float(onset):.6g}: the data do not reach the onset",
                    s, ds, fo, dfo, n)
