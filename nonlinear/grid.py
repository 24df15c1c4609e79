"""Segment grids: the lengths h_1..h_N of the N segments (units L = 1).

At large sliding resistance mu the solution has boundary layers of width ~ mu^(-1/2)
at the base and at the tip (linear/PHYSICS.md, section 3c): bending matters only there.
A uniform grid then needs h << mu^(-1/2) before it reaches its second-order regime
(mu = 1000, N = 80: h = 0.0125, the layer ~0.03). A *graded* grid puts shorter segments
in the layers. It is the smooth image of a uniform one, s = g(sigma), so every term
keeps its second order (the term modules state the discrete equations on any grid):

    joints s_j = g(j/N),   h_j = s_j - s_{j-1},

    g^{-1}(s) = G(s)/G(1),  G(s) = int_0^s w,
    w(s) = 1 + (r - 1) [exp(-s/delta) + exp(-(1 - s)/delta)
                        + sum_p exp(-(s - p)^2 / (2 delta^2))],

a segment density w that is about r times larger in the layers than in the middle
(segments there about r times shorter), over the width delta = 1.5/sqrt(mu) (at most
1/4). The sum runs over interior layer points p a scene names (``Scene.layer_points``:
the probe's point load makes a layer of the same width at s_p). The map depends on (r, delta) only, not on N: the grids at N and N/2
are the same map sampled twice as finely (Richardson extrapolation stays valid).

``grid`` names the choice (a ``grading`` given makes "auto" graded with that ratio):
"uniform" (h = 1/N), "graded" (ratio r = ``grading``,
default :data:`GRADING_DEFAULT` = 12) or "auto" (the default: graded with the ratio
:func:`auto_grading` (mu), which is 1, i.e. exactly the uniform grid, for mu <= 100,
12 at mu = 1000, a smooth step between, and 12 (mu/1000)^0.2 beyond, e.g. 19 at 1e4). Measured at mu = 1000, N = 80
(validation/graded_grid.py, README "Graded segments"): the worst error of Upsilon_x
over gamma in {0, 0.5, 1} x Sp in {1, ..., 16} drops from 5.8 % (uniform) to 0.4 %,
and the observed order is 2 again.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Optional

import numpy as np

from .parameters import brief

__all__ = ["GRADING_DEFAULT", "GRADING_RANGE", "GRIDS", "auto_grading", "check_grid",
           "graded_joints", "grid_ratio", "layer_width", "segment_grid"]

#: grid choices
GRIDS = ("auto", "uniform", "graded")
#: ratio r of the segment density in the layers to the middle: 1 is uniform; beyond
#: ~100 the middle segments are so long that the smooth-map assumption fails at usable N
GRADING_RANGE = (1.0, 100.0)
#: r of grid = "graded" when none is given (measured: validation/graded_grid.py)
GRADING_DEFAULT = 12.0
#: auto grading: uniform up to this mu, full GRADING_DEFAULT at MU_FULL, then growing
#: like (mu/MU_FULL)^GROWTH (thinner layers need finer ones: measured at mu = 1e4, ratio 12
#: leaves 1.1 % on Upsilon_x at N = 80, ratio 19 0.6 %)
MU_UNIFORM = 100.0
MU_FULL = 1000.0
GROWTH = 0.2
#: widest refined layer
WIDTH_MAX = 0.25
#: refined layer width in units of the boundary-layer width mu^(-1/2)
WIDTH_FACTOR = 1.5


def layer_width(mu: float) -> float:
    """delta = WIDTH_FACTOR/sqrt(mu), at most WIDTH_MAX (the boundary layers at large mu)."""
    mu = float(mu)
    if mu <= (WIDTH_FACTOR / WIDTH_MAX) ** 2:
        return WIDTH_MAX
    return WIDTH_FACTOR / math.sqrt(mu)


def _smoothstep(x):
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


def auto_grading(mu: float) -> float:
    """The ratio r of grid = "auto": 1 for mu <= MU_UNIFORM, a smooth step in log mu up
    to GRADING_DEFAULT at MU_FULL, then GRADING_DEFAULT (mu/MU_FULL)^GROWTH, blended in
    over a decade (at most GRADING_RANGE[1]). C^1 in mu, so results depend continuously
    and differentiably on mu, as fitting needs."""
    mu = float(mu)
    if mu <= MU_UNIFORM:
        return 1.0
    if mu <= MU_FULL:
        x = math.log(mu / MU_UNIFORM) / math.log(MU_FULL / MU_UNIFORM)
        return 1.0 + (GRADING_DEFAULT - 1.0) * _smoothstep(x)
    grow = _smoothstep(math.log10(mu / MU_FULL)) * ((mu / MU_FULL) ** GROWTH - 1.0)
    return min(GRADING_DEFAULT * (1.0 + grow), GRADING_RANGE[1])


def check_grid(grid: str, grading: Optional[float] = None) -> None:
    """Range checks (one-line errors naming the field and the allowed values)."""
    if not isinstance(grid, str) or grid not in GRIDS:
        raise ValueError(f"grid must be one of {', '.join(GRIDS)}, got {brief(grid)}")
    if grading is None:
        return
    lo, hi = GRADING_RANGE
    ok = (not isinstance(grading, bool) and isinstance(grading, (int, float, np.integer,
                                                                   np.floating))
          and lo <= grading <= hi and math.isfinite(float(grading)))
    if not ok:
        raise ValueError(f"grading (segment density ratio, layers to middle) must be in "
                         f"[{lo:g}, {hi:g}], got {brief(grading)}")
    if grid == "uniform":
        raise ValueError("grid must be 'graded' or 'auto' when a grading is given, got "
                         "'uniform'")


def grid_ratio(grid: str = "auto", mu: float = 0.0, grading: Optional[float] = None) -> float:
    """The density ratio r a grid choice gives at this mu (1: uniform)."""
    check_grid(grid, grading)
    if grid == "uniform":
        return 1.0
    if grading is not None:            # "graded", or "auto" with an explicit grading
        return float(grading)
    return GRADING_DEFAULT if grid == "graded" else auto_grading(mu)


def _cumulative(s, r, delta, points=()):
    """G(s) = int_0^s w (module docstring)."""
    from scipy.special import erf     # here: start-up time of a uniform-grid run
    a = r - 1.0
    g = s + a * delta * ((1.0 - np.exp(-s / delta))
                         + (np.exp(-(1.0 - s) / delta) - math.exp(-1.0 / delta)))
    c = math.sqrt(2.0) * delta
    for p in points:
        g = g + a * delta * math.sqrt(math.pi / 2.0) * (erf((s - p) / c) + erf(p / c))
    return g


def graded_joints(N: int, r: float, delta: float,
                  points: Sequence[float] = ()) -> np.ndarray:
    """Joints s_0 = 0 < s_1 < ... < s_N = 1 of the graded map (module docstring),
    by bisection on the monotone G (to round-off)."""
    N = int(N)
    target = np.arange(N + 1) / N * _cumulative(1.0, r, delta, points)
    lo = np.zeros(N + 1)
    hi = np.ones(N + 1)
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        below = _cumulative(mid, r, delta, points) < target
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    s = 0.5 * (lo + hi)
    s[0], s[-1] = 0.0, 1.0
    return s


def segment_grid(N: int, grid: str = "auto", mu: float = 0.0, grading: Optional[float] = None,
                 points: Sequence[float] = ()) -> Optional[np.ndarray]:
    """Segment lengths h (N,) of a grid choice, or None for the uniform grid (ratio 1:
    every term then uses h = 1/N exactly). ``points``: interior layer points in (0, 1)."""
    N = int(N)
    r = grid_ratio(grid, mu, grading)
    if r == 1.0:
        return None
    points = tuple(float(p) for p in points if 0.0 < float(p) < 1.0)
    h = np.diff(graded_joints(N, r, layer_width(mu), points))
    return h / h.sum()
