"""Error bars on results: Richardson extrapolation in the number of segments N.

The discrete model converges at second order in h = 1/N, and its error expands in
even powers of h (a symmetric scheme: midpoint angles, central differences, the
half-segment base spring), so a scalar observable q behaves as

    q(N) = q* + C h^2 + D h^4 + ...        (measured: all 12 cases of
                                             validation/error_estimate.py, A = 0.4362)

A run with ``error_estimate=True`` also runs the same scene at N/2 and N/4 (levels
N0 < N1 < N2 = N) and here

* the observed order ``p`` comes from the two differences d1 = q1 - q0, d2 = q2 - q1
  (``p = 2`` when q follows C h^2);
* the returned value is the Richardson extrapolation of the two finest levels,
  R1 = q2 + d2 / (r^2 - 1) (r = N2/N1 = 2), which cancels the h^2 term;
* its discretisation error is estimated from the change of the extrapolation between
  the level pairs (N0, N1) and (N1, N2): |R1 - R0| / (r^3 - 1).  That assumes only
  that what is left after h^2 is at least third order; for the h^4 remainder measured on
  the validation cases it overestimates about 2x (15/7).  It is never below the
  time-integration part (below);
* when the observed order is not within ``ORDER_WINDOW`` of 2 (pre-asymptotic: the
  grid does not resolve a boundary layer or the penetration length yet), or d1, d2
  differ in sign, the extrapolation is not trusted: the error is the whole last change
  max(|d2|, |R1 - R0|) (what the finest level itself may be off by for any order >= 1),
  and ``regime`` says so;
* with only two levels (N/4 too coarse) the order is not checked and the error is the
  size of the correction |d2| / (r^2 - 1), again flagged;
* where the error is not a smooth function of h at all (a probe's load point inside a
  segment at some level: its place in the segment jumps with N) no order is trusted and
  the error is the largest change between the levels, flagged "not smooth in N";
* levels that differ only by round-off (an exact discretisation) are "converged"; no
  error bar is below the round-off floor ``ROUND_OFF * N * max|q|``.

Time integration adds an error that does not shrink with h: the coarsest level is run
once more with rtol, atol (and a periodic search's tolerance) ten times smaller; the
change ``delta`` measures that level's time-integration error (the tighter run's own is
~10x smaller), and ``TIME_SAFETY * delta`` times the Richardson weights' sum
(r^2 + 1)/(r^2 - 1) (independent errors of q1, q2 carried into R1) is added.  When
|d2| is not well above it, the order is meaningless and ``regime`` says
"time-integration error dominates".

``observables(result)`` names the scalars that are extrapolated for each scene (each scene
declares them: ``Scene.error_estimated``, ``Scene.error_observables``):
actuation ``upsilon_x``, ``tip_amplitude``, ``tip_phase`` (first harmonic of theta at the
last segment midpoint, which tends to the tip s = 1 at O(h^2) since theta_s(1) = 0);
transverse drive ``upsilon_x`` and the tip displacement's ``tip_amplitude``,
``tip_phase``; probe ``tip_angle`` (equilibrium theta at the tip) and
``counterbend_ratio``; relaxation ``decay_rate`` (the late decay rate of the shape,
-d ln E / dt / 2 over the second half of the run) and ``tip_angle`` (theta at the tip at
the end); the free swimmer ``swimming_speed``, ``efficiency``, ``rotation_rate`` and
``power`` over the last beat (second order in h as well:
``validation/error_estimate.py --swimmer``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Optional, Sequence

import numpy as np

from .scenes import Scene, scene_classes

if TYPE_CHECKING:                      # results hold error estimates
    from .result import SimulationResult

__all__ = ["Estimate", "MIN_LEVEL_N", "ORDER_WINDOW", "TIME_SAFETY", "ErrorEstimate",
           "apply_estimate", "coarse_levels", "estimating_kinds", "extrapolate", "observables",
           "supports_estimate"]

#: coarsest level used: fewer segments resolve nothing (the order check would only
#: report it), and N/2 below it leaves no estimate at all
MIN_LEVEL_N = 8
#: |p - 2| within this counts as second order (Upsilon_x and the tip harmonic of the 12
#: validation cases: p = 1.84 ... 2.00 from N = 20, 40, 80, one tip phase 1.58 flagged)
ORDER_WINDOW = 0.3
#: the time-integration error of the finer levels may exceed the coarsest one's
#: (stiffer problems, more steps): a factor 2 of margin
TIME_SAFETY = 2.0
#: the order check needs |d2| at least this many times the time-integration error
TIME_MARGIN = 10.0
#: assumed order of what remains after the h^2 term is cancelled (measured: 4)
NEXT_ORDER = 3.0
#: no error bar below round-off: ROUND_OFF * N * max|q| (the right-hand side's round-off
#: grows with N; an exact discretisation, e.g. the mu = 0 cantilever under a point load,
#: otherwise reports differences of 1e-19)
ROUND_OFF = 16 * float(np.finfo(float).eps)


def coarse_levels(N: int, valid: Callable[[int], bool]) -> list[int]:
    """The coarse levels [N/4, N/2] (rounded down; those with fewer than MIN_LEVEL_N
    segments or rejected by ``valid(n)`` dropped), finest last."""
    out = []
    for k in (4, 2):
        n = int(N) // k
        if n >= MIN_LEVEL_N and n < N and valid(n):
            out.append(n)
    return out


@dataclass(frozen=True)
class Estimate:
    """One observable: extrapolated ``value``, estimated absolute ``error``,
    observed ``order`` (nan when not measurable), ``regime`` (how it was obtained),
    the per-level ``values`` and the ``time_error`` part."""

    value: float
    error: float
    order: float
    regime: str
    values: tuple[float, ...]
    time_error: float


def _observed_order(Ns: Sequence[int], d1: float, d2: float) -> float:
    """p with (h0^p - h1^p) / (h1^p - h2^p) = d1 / d2 (levels in any ratio)."""
    if d1 == 0.0 or d2 == 0.0 or (d1 > 0) != (d2 > 0):
        return math.nan
    h = 1.0 / np.asarray(Ns, float)
    target = math.log(d1 / d2)

    def g(p: float) -> float:
        return math.log((h[0] ** p - h[1] ** p) / (h[1] ** p - h[2] ** p)) - target

    lo, hi = 0.05, 12.0
    if g(lo) * g(hi) > 0:
        return lo if g(lo) > 0 else hi
    for _ in range(100):                   # bisection: g increases with p
        mid = 0.5 * (lo + hi)
        if g(mid) > 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def extrapolate(Ns: Sequence[int], values: Sequence[float], time_delta: float = 0.0,
                order: float = 2.0, rough: Optional[str] = None) -> Estimate:
    """Richardson extrapolation of ``values`` at levels ``Ns`` (ascending, 2 or 3 of
    them) with the error model of the module docstring; ``time_delta`` is the change of
    the coarsest level under tenfold tighter tolerances.  ``rough``: why the error is not
    a smooth function of h (e.g. a point load between joints, whose place in its segment
    changes with N); then no order is trusted and the error is the largest change."""
    Ns = [int(n) for n in Ns]
    q = [float(v) for v in values]
    if len(Ns) != len(q) or len(Ns) not in (2, 3) or sorted(Ns) != Ns or len(set(Ns)) != len(Ns):
        raise ValueError(f"extrapolate needs 2 or 3 ascending levels with a value each, got "
                         f"{Ns} and {len(q)} values")
    if not all(math.isfinite(v) for v in q):
        return Estimate(q[-1], math.nan, math.nan, "not finite at some level", tuple(q), math.nan)
    r = Ns[-1] / Ns[-2]
    w = r ** order - 1.0
    d2 = q[-1] - q[-2]
    value = q[-1] + d2 / w
    tau = TIME_SAFETY * abs(float(time_delta)) * (r ** order + 1.0) / w
    floor = ROUND_OFF * Ns[-1] * max(abs(v) for v in q)
    if len(Ns) == 2:
        if rough:
            return Estimate(value, abs(d2) + tau + floor, math.nan,
                            f"not smooth in N ({rough}); two levels", tuple(q), tau)
        return Estimate(value, abs(d2) / w + tau + floor, math.nan,
                        "two levels: order not checked", tuple(q), tau)
    d1 = q[1] - q[0]
    r0 = Ns[1] / Ns[0]
    R0 = q[1] + d1 / (r0 ** order - 1.0)
    change = abs(value - R0)
    p = _observed_order(Ns, d1, d2)
    if rough:
        regime = f"not smooth in N ({rough})"
        disc = max(abs(d1), abs(d2), change)
    elif max(abs(d1), abs(d2)) < TIME_MARGIN * floor:
        regime = "converged (the levels differ by round-off)"
        disc = max(abs(d1), abs(d2))
    elif abs(d2) < TIME_MARGIN * tau:
        regime = "time-integration error dominates (tighten rtol)"
        disc = max(abs(d2), change)
    elif not math.isfinite(p):
        regime = "not monotone in N (pre-asymptotic)"
        disc = max(abs(d1), abs(d2), change)
    elif abs(p - order) > ORDER_WINDOW:
        regime = f"pre-asymptotic (observed order {p:.2f})"
        disc = max(abs(d2), change)
    else:
        regime = "asymptotic"
        disc = change / (r ** NEXT_ORDER - 1.0)
    return Estimate(value, disc + tau + floor, p, regime, tuple(q), tau)


# ---------------------------------------------------------------------------
# which scalars each scene extrapolates (the scene says: Scene.error_observables)
# ---------------------------------------------------------------------------
def supports_estimate(scene: Scene) -> bool:
    """Whether ``error_estimate`` extrapolates anything of this scene."""
    return bool(getattr(scene, "error_estimated", ()))


def estimating_kinds() -> tuple[str, ...]:
    """The registered scene kinds whose results ``error_estimate`` extrapolates."""
    return tuple(k for k, cls in scene_classes().items() if cls.error_estimated)


def observables(res: SimulationResult) -> dict[str, float]:
    """{name: value} of the scalars extrapolated for the result's scene (module
    docstring); empty for a scene without any."""
    return {} if res.scene is None else res.scene.error_observables(res)


def _roughness(res: SimulationResult, companions: list[SimulationResult]) -> Optional[str]:
    """Why the observables are not smooth in h at these levels, or None (the scene says:
    a probe's load point off the joints of some level)."""
    return None if res.scene is None else res.scene.error_roughness(res, companions)


@dataclass
class ErrorEstimate:
    """What ``error_estimate=True`` did: the ``levels`` (N, ascending, the run's own
    last), the tighter-tolerance run (``tight_N`` segments at ``tight_rtol``; 0 when
    rtol is already the smallest allowed), every observable's :class:`Estimate`, a
    one-line ``status`` ("asymptotic" when every observable is) and the wall time of
    the extra runs (``wall_s``)."""

    levels: tuple[int, ...]
    tight_N: int
    tight_rtol: float
    estimates: dict[str, Estimate]
    status: str
    wall_s: float = math.nan

    @property
    def estimated_error(self) -> dict[str, float]:
        """{result: estimated error} of every extrapolated scalar (same units as the result)."""
        return {k: e.error for k, e in self.estimates.items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ErrorEstimate:
        """The inverse of :meth:`as_dict` (trajectory files)."""
        est = {k: Estimate(float(e["value"]), float(e["error"]), float(e["order"]),
                           str(e["regime"]), tuple(float(v) for v in e["values"]),
                           float(e["time_error"]))
               for k, e in d["observables"].items()}
        return cls(tuple(int(n) for n in d["levels"]), int(d["tight_N"]),
                   float(d["tight_rtol"]), est, str(d["status"]),
                   float(d.get("wall_s", math.nan)))

    def as_dict(self) -> dict[str, Any]:
        """Plain types (for files and JSON)."""
        return {"levels": list(self.levels), "tight_N": self.tight_N,
                "tight_rtol": self.tight_rtol, "status": self.status, "wall_s": self.wall_s,
                "observables": {k: {"value": e.value, "error": e.error, "order": e.order,
                                    "regime": e.regime, "values": list(e.values),
                                    "time_error": e.time_error}
                                for k, e in self.estimates.items()}}


def apply_estimate(res: SimulationResult, companions: list[SimulationResult],
                   tight: Optional[SimulationResult] = None, tight_rtol: float = math.nan,
                   failure: Optional[str] = None, wall_s: float = math.nan) -> ErrorEstimate:
    """Extrapolate the result's scalar observables with the coarse ``companions``
    (SimulationResults at the coarse levels, ascending N) and ``tight`` (the coarsest
    level again at tighter tolerances; None when rtol is already the smallest allowed),
    and store them in ``res``: the extrapolated values replace the scene outputs of the
    same name (``upsilon_x`` also as the attribute; new names become scene outputs),
    ``res.estimated_error`` = {name: absolute error} and ``res.error_estimate`` = the
    :class:`ErrorEstimate`.  ``failure``: why a companion run failed; then every error is
    nan, the values stay the run's own and the status says so; ``wall_s``: the extra
    runs' wall time."""
    fine = observables(res)
    levels = [c.N for c in companions] + [res.N]
    if failure is not None:
        est = ErrorEstimate(tuple(levels), tight.N if tight is not None else 0,
                            float(tight_rtol),
                            {k: Estimate(v, math.nan, math.nan, "failed", (v,), math.nan)
                             for k, v in fine.items()},
                            f"failed: {failure}", wall_s)
    else:
        coarse = [observables(c) for c in companions]
        tight_q = observables(tight) if tight is not None else {}
        rough = _roughness(res, companions)
        estimates = {}
        for name, value in fine.items():
            values = [c.get(name, math.nan) for c in coarse] + [value]
            delta = tight_q.get(name, math.nan) - values[0] if tight is not None else 0.0
            estimates[name] = extrapolate(levels, values, delta, rough=rough)
        odd = [f"{k}: {e.regime}" for k, e in estimates.items() if e.regime != "asymptotic"]
        est = ErrorEstimate(tuple(levels), tight.N if tight is not None else 0,
                            float(tight_rtol), estimates, "; ".join(odd) or "asymptotic",
                            wall_s)
        for name, e in estimates.items():
            res.set_scene_output(name, e.value)
    res.estimated_error = est.estimated_error
    res.error_estimate = est
    return est
