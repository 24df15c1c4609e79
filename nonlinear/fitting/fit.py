"""The three fits (fit_relaxation, fit_probe, fit_beat): check the arguments, read the
data, build the problem (:mod:`.models`), estimate (:mod:`.estimator`), intervals
(:mod:`.profile`, :mod:`.mcmc`) and the result (:mod:`.report`).  The package face
(:mod:`counterbend.nonlinear.fitting`) exports them."""
from __future__ import annotations

import math
import os
from typing import Callable, Optional, Union

import numpy as np

from .data import (DataError, ShapeData, read_beat, read_probe, read_relaxation,
                   shape_data)
from .estimator import estimate
from .mcmc import DEFAULT_STEPS, check_steps, mcmc_intervals, require_emcee
from .models import BeatProblem, ProbeProblem, RelaxationProblem
from .profile import INTERVAL_METHODS, compute_intervals
from .report import FitResult, build_result
from ..simulation import N_MAX, check_count, check_real

#: the data of a fit: a CSV file's path or the data read from it
DataInput = Union[str, os.PathLike[str], ShapeData]

__all__ = ["fit_relaxation", "fit_probe", "fit_beat"]


def _data(data, reader, length):
    if isinstance(data, ShapeData):
        return data
    if not isinstance(data, (str, os.PathLike)):
        raise ValueError(f"data must be a CSV file name or shape_data(...), got "
                         f"{type(data).__name__}")
    return reader(data, length=length)


def _check_args(drag_ratio, known, N, N_max, length, **numbers):
    """The fit functions' arguments, before anything is read or fitted (one line each,
    naming the argument and its range)."""
    check_real("drag_ratio", drag_ratio, 0.0, 10.0, low_open=True)
    check_real("length", length, 0.0, math.inf, low_open=True)
    for name, value in numbers.items():     # their ranges: the fit problems' own checks
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ValueError(f"{name} must be a real number, got {value!r}")
        if isinstance(value, int) and abs(value) > 1e300:
            raise ValueError(f"{name} must be a finite number, got an integer of "
                             f"{len(str(abs(value)))} digits")
    for name, value in (("N", N), ("N_max", N_max)):
        if check_count(name, value, 8) > N_MAX:
            raise ValueError(f"{name} must be an integer in [8, {N_MAX}], got {value}")
    if known is not None and not isinstance(known, dict):
        raise ValueError(f"known must be a dict {{name: value}}, got {type(known).__name__}")
    for name, value in (known or {}).items():
        check_real(f"known {name}", value, -math.inf, math.inf)


def _check_method(method):
    if method not in INTERVAL_METHODS:
        raise ValueError(f"method must be one of {', '.join(INTERVAL_METHODS)}, got {method!r}")


def _finish(pb, method, extra, progress, mcmc_steps, **fit):
    """Estimate, intervals by ``method``, result."""
    _check_method(method)
    check_steps(mcmc_steps)
    if method == "mcmc":
        require_emcee()                  # before the fit, not after it
    est = estimate(pb, progress=progress, **fit)
    if method == "mcmc":
        intervals = mcmc_intervals(est, steps=mcmc_steps, progress=progress)
    else:
        intervals = compute_intervals(est, method, progress=progress)
    return build_result(est, extra, intervals)


def fit_relaxation(data: DataInput, *, drag_ratio: float = 0.5, known: Optional[dict[str, float]] = None,
                   model: str = "auto", N: int = 32, N_max: int = 256, length: float = 1.0,
                   progress: Optional[Callable[[str], None]] = None, method: str = "profile",
                   mcmc_steps: int = DEFAULT_STEPS) -> FitResult:
    """Fit mu, gamma and time_scale (zeta_perp L^4 / E in the data's time unit) to the
    relaxation of a clamped bundle (columns t,s,theta or t,x,y)."""
    _check_args(drag_ratio, known, N, N_max, length)
    pb = RelaxationProblem(_data(data, read_relaxation, length), drag_ratio, known)
    return _finish(pb, method, {"time_unit": "the data's time unit",
                                "initial_shape_degree": pb.K}, progress,
                   mcmc_steps, model=model, N=N, N_max=N_max)


def fit_probe(data: DataInput, force: tuple[float, float], position: float, *,
                   drag_ratio: float = 0.5, known: Optional[dict[str, float]] = None,
                   model: str = "auto", N: int = 32, N_max: int = 256, length: float = 1.0,
                   progress: Optional[Callable[[str], None]] = None, method: str = "profile",
                   mcmc_steps: int = DEFAULT_STEPS) -> FitResult:
    """Fit mu and gamma to the static shape of a clamped bundle under the lab-fixed point
    force ``force`` = (Fx, Fy) (units E/L^2) at arclength ``position`` (columns s,theta
    or x,y)."""
    _check_args(drag_ratio, known, N, N_max, length, position=position)
    pb = ProbeProblem(_data(data, read_probe, length), force, position, drag_ratio, known)
    return _finish(pb, method, {"force": list(pb.force), "position": pb.position}, progress,
                   mcmc_steps, model=model, N=N, N_max=N_max)


def fit_beat(data: DataInput, frequency: float, *,
                   drag_ratio: float = 0.5, known: Optional[dict[str, float]] = None,
                   model: str = "auto", N: int = 32, N_max: int = 256, length: float = 1.0,
                   progress: Optional[Callable[[str], None]] = None, method: str = "profile",
                   mcmc_steps: int = DEFAULT_STEPS) -> FitResult:
    """Fit mu, gamma and Sp to at least one period of the beat of a pinned bundle driven
    by its base angle, at ``frequency`` (Hz, in the data's time unit)."""
    _check_args(drag_ratio, known, N, N_max, length, frequency=frequency)
    pb = BeatProblem(_data(data, read_beat, length), frequency, drag_ratio, known)
    return _finish(pb, method, {"frequency": frequency}, progress, mcmc_steps, model=model,
                   N=N, N_max=N_max)
