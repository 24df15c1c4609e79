"""The fit's result object and its JSON form."""
from __future__ import annotations

from dataclasses import dataclass
import json
import math
import os
from typing import TYPE_CHECKING, Any, Optional, Union

import numpy as np

from .estimator import Z95
from .models import transform

if TYPE_CHECKING:          # the intervals are computed above the report
    from .estimator import Estimate
    from .profile import Intervals

__all__ = ['FitResult', 'build_result', 'identifiable']

#: identifiability thresholds on the 95 % half-width in fit coordinates
GAMMA_HALF_WIDTH = 0.25            # interval narrower than half of [0, 1]
LOG_HALF_WIDTH = math.log(10.0)    # within a factor 10 either side
METHOD_NAMES = {"profile": "profile likelihood", "laplace": "Laplace (Jacobian)",
                "mcmc": "MCMC posterior (emcee)"}


def _num(v):
    """JSON number (None for inf/nan: JSON has neither)."""
    v = float(v)
    return v if math.isfinite(v) else None


@dataclass
class FitResult:
    """Fitted parameters with 95 % intervals (see :meth:`as_dict` for the fields)."""

    experiment: str
    parameters: dict
    nuisance: dict
    model: str
    N: int
    residual_rms: float
    noise: float
    info: dict
    estimate: Optional[Estimate] = None

    def __getitem__(self, name: str) -> dict[str, Any]:
        return self.parameters[name]

    def value(self, name: str) -> float:
        """The fitted value of parameter ``name``."""
        return self.parameters[name]["value"]

    def ci95(self, name: str) -> tuple[float, float]:
        """The 95 % interval (low, high) of parameter ``name``."""
        return tuple(self.parameters[name]["ci95"])

    def as_dict(self) -> dict[str, Any]:
        """The JSON report as a dict (parameters with intervals, residuals, model, N)."""
        out = {"experiment": self.experiment,
               "parameters": self.parameters,
               "residual_rms": self.residual_rms,
               "noise_estimate": self.noise,
               "model": self.model,
               "N": self.N,
               "nuisance": self.nuisance}
        out.update(self.info)
        return out

    def to_json(self, path: Union[str, os.PathLike[str]]) -> Union[str, os.PathLike[str]]:
        """Write the JSON report (atomically: an existing file is replaced only when the
        new one is complete)."""
        text = json.dumps(self.as_dict(), indent=2, allow_nan=False)
        tmp = f"{path}.tmp{os.getpid()}"
        with open(tmp, "w") as fh:
            fh.write(text + "\n")
        os.replace(tmp, path)
        return path

    def summary(self) -> str:
        """The report as printed by ``counterbend fit``: one line per parameter."""
        lines = [f"{self.experiment} fit, {self.model} model"
                 + (f", N = {self.N}" if self.N else "")
                 + f": residual rms {self.residual_rms:.3g} rad over {self.info['n_data']} points"]
        for name, p in self.parameters.items():
            lo, hi = p["ci95"]
            hi_txt = "inf" if hi is None else f"{hi:.4g}"
            lo_txt = "-inf" if lo is None else f"{lo:.4g}"
            flags = []
            if p.get("fixed"):
                flags.append("fixed")
            if p.get("at_bound"):
                flags.append("at bound")
            if not p.get("identifiable", True):
                flags.append("NOT identifiable")
            lines.append(f"  {name:10s} = {p['value']:.5g}   95% [{lo_txt}, {hi_txt}]"
                         + (f"   ({', '.join(flags)})" if flags else ""))
        method = self.info.get("interval_method")
        if method:
            lines.append(f"  95% intervals: {METHOD_NAMES.get(method, method)}, widened by the "
                         "discretisation error")
        bias = self.info.get("linear_fit")
        items = [f"{k} = {v['value']:.4g} ({v['relative_bias']:+.1%})"
                 for k, v in (bias or {}).get("parameters", {}).items()
                 if v.get("relative_bias") is not None]
        if items:
            lines.append("  linear-model fit, for comparison: " + ", ".join(items))
        return "\n".join(lines)


def identifiable(name: str, hw: float) -> bool:
    """Whether a 95 % half-width ``hw`` (fit coordinate) pins the parameter down."""
    if not math.isfinite(hw):
        return False
    if name == "gamma":
        return hw < GAMMA_HALF_WIDTH
    if transform(name).kind in ("log", "log1p"):
        return hw < LOG_HALF_WIDTH
    return True


def _widened(x, end, side, delta, bound):
    """An interval end ``end`` (fit coordinate) moved away from x by the discretisation
    error in quadrature, kept inside the range; an end at the range's bound stays."""
    if not math.isfinite(end) or abs(end - bound) < 1e-12:
        return bound
    w = math.hypot(end - x, delta)
    return min(x + w, bound) if side > 0 else max(x - w, bound)


def _entry(name, x, sigma, hw, delta, bounds=None):
    t = transform(name)
    lo_x, hi_x = t.x_bounds
    value = t.to_p(x)
    lo = t.to_p(max(x - hw, lo_x)) if math.isfinite(hw) else t.low
    hi = t.to_p(min(x + hw, hi_x)) if math.isfinite(hw) else t.high
    if t.kind == "log" and not math.isfinite(hw):
        lo = 0.0
    laplace = [_num(lo), _num(hi)]
    if bounds is not None:
        lo = t.to_p(_widened(x, bounds[0], -1, delta, lo_x))
        hi = t.to_p(_widened(x, bounds[1], +1, delta, hi_x))
    at_bound = bool((lo_x > -math.inf and abs(x - lo_x) < 1e-9) or
                    (hi_x < math.inf and abs(x - hi_x) < 1e-9))
    return {"value": _num(value), "ci95": [_num(lo), _num(hi)], "ci95_laplace": laplace,
            "std_fit_coordinate": _num(sigma), "coordinate": t.kind if t.kind != "id" else name,
            "discretisation_error": _num(delta),
            "identifiable": identifiable(name, hw) and (
                bounds is None or identifiable(name, 0.5 * (bounds[1] - bounds[0]))),
            "at_bound": at_bound, "fixed": False}


def build_result(est: Estimate, extra: Optional[dict[str, Any]] = None,
                 intervals: Optional[Intervals] = None) -> FitResult:
    """FitResult from an :class:`.estimator.Estimate`; ``intervals`` (a
    :class:`.profile.Intervals`) gives the ci95 (widened by the discretisation error),
    otherwise the Laplace interval is the ci95."""
    pb = est.problem
    st = est.final
    free = pb.free
    sig = st.sigma
    hw = est.half_width()
    params: dict[str, dict[str, Any]] = {}
    nuis: dict[str, dict[str, Any]] = {}
    for i, name in enumerate(free):
        b = intervals.bounds.get(name) if intervals is not None else None
        e = _entry(name, float(st.x[i]), float(sig[i]), float(hw[i]), float(est.delta[i]), b)
        (params if name in pb.physical else nuis)[name] = e
    for name, v in pb.known.items():
        params[name] = {"value": float(v), "ci95": [float(v), float(v)], "identifiable": True,
                        "fixed": True, "at_bound": False}
    params = {n: params[n] for n in pb.physical}
    cov = st.cov
    d = np.sqrt(np.where(np.isfinite(np.diag(cov)), np.diag(cov), np.nan))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(d, d)
    names_phys = [n for n in free if n in pb.physical]
    k = len(names_phys)
    info = {
        "n_data": int(st.n),
        "dof": int(st.dof),
        "data_file": pb.data.path,
        "data_columns": pb.data.source,
        "drag_ratio": pb.drag_ratio,
        "correlation": {"parameters": names_phys,
                        "matrix": [[_num(v) for v in row] for row in corr[:k, :k]]},
        "discretisation": {
            "N_levels": [s.N for s in est.stages if s.model == st.model] if st.model == "nonlinear"
            or pb.linear_uses_N else [],
            "converged": bool(est.converged_N),
            "rule": "estimates refitted at N, 2N, ...; the last change (discretisation_error, "
                    "fit coordinate) is added in quadrature to 1.96 sigma",
        },
        "residual_autocorrelation": st.rho,
        "variance_inflation": (1 + st.rho) / (1 - st.rho),
        "stages": [{"model": s.model, "N": s.N, "residual_rms": math.sqrt(s.rss / s.n),
                    "nfev": s.nfev, "wall_s": round(s.wall_s, 3)} for s in est.stages],
        "interval_method": "laplace" if intervals is None else intervals.method,
        "interval": ("Laplace (Jacobian) 95 % interval" if intervals is None else
                     intervals.description) + " (fit coordinates log(1+mu), gamma, log "
                    "time_scale, log Sp), widened by the discretisation error in quadrature, "
                    "clipped to the parameter's range; ci95_laplace: x +- 1.96 sigma for "
                    "comparison",
    }
    if intervals is not None and intervals.info:
        info["interval_details"] = intervals.info
    if est.linear is not None and est.linear is not st:
        lin = {}
        for i, name in enumerate(free):
            if name not in pb.physical:
                continue
            v_lin = transform(name).to_p(float(est.linear.x[i]))
            v = params[name]["value"]
            rel = ((v_lin - v) / v if (v is not None and abs(v) > 1e-6
                                       and params[name]["identifiable"]) else None)
            lin[name] = {"value": _num(v_lin), "difference": _num(v_lin - v) if v is not None
                         else None, "relative_bias": _num(rel) if rel is not None else None}
        info["linear_fit"] = {"parameters": lin,
                              "residual_rms": math.sqrt(est.linear.rss / est.linear.n)}
    if extra:
        info.update(extra)
    return FitResult(pb.experiment, params, nuis, st.model,
                     st.N if (st.model == "nonlinear" or pb.linear_uses_N) else 0,
                     math.sqrt(st.rss / st.n), math.sqrt(st.rss / st.dof), info, est)
