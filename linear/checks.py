"""Input validation for the whole package: clear one-line errors naming the argument
and its allowed range (``gamma must be in [0, 1], got 1.5``)."""
from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["AMPLITUDE_MAX", "MU_MAX", "SP_MAX", "as_float_array", "check_amplitude", "check_arclength", "check_finite", "check_gamma",
           "check_mu", "check_positive", "check_positive_int", "check_range", "check_scalar",
           "check_sp", "number_text"]


#: largest Sp: beyond, the boundary layer 1/Sp is so thin that Upsilon_x loses digits
#: (relative error ~1e-9 at 1e4, 6e-7 at 1e5, 8e-5 at 1e6, 2e-3 at 1e7 against its
#: Sp -> inf limit); the simulator's Sp <= N <= 20000 stays inside
SP_MAX = 1e5
#: largest mu: beyond, products such as mu * amplitude^2 overflow (1e300 does)
MU_MAX = 1e20


def number_text(value: Any, *bounds: float | None) -> str:
    """A number as an error message shows it: ``{:g}`` (six significant digits, so 0.1 +
    0.2 reads 0.3, not 0.30000000000000004), or every digit it takes (its shortest
    round-trip form) where six would put it on a bound or the other side of one:
    gamma = 1.0000001 is refused as 1.0000001, never as "1"."""
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        text = " ".join(repr(value).split())
        return text if len(text) <= 60 else text[:57] + "..."
    short = f"{v:g}"
    if float(short) != v and any((float(short) - b) * (v - b) <= 0 for b in bounds
                                 if b is not None and np.isfinite(b) and v != b):
        return repr(v)
    return short


def as_float_array(value: Any, name: str) -> np.ndarray:
    """Convert ``value`` to a float array, rejecting non-numeric input (strings, booleans,
    None) by name."""
    bad = isinstance(value, (str, bytes, bool, np.bool_)) or value is None
    try:
        if not bad:
            arr = np.asarray(value)
            bad = arr.dtype.kind not in "iuf"
            if not bad:
                return np.asarray(arr, dtype=float)
    except (TypeError, ValueError, OverflowError):
        bad = True
    text = repr(value)
    raise ValueError(f"{name} must be a real number or array of real numbers, got "
                     f"{text if len(text) <= 60 else text[:57] + '...'}") from None


def check_range(value: Any, name: str, low: float | None=None, high: float | None=None, low_open: bool=False, high_open: bool=False,
                allow_inf: bool=False) -> np.ndarray:
    """Return ``value`` as a float array after checking ``low (<|<=) value (<|<=) high``.

    The error message names the argument and the allowed range, e.g.
    ``gamma must be in [0, 1], got 1.5``.
    """
    arr = as_float_array(value, name)
    if arr.ndim == 0:               # one number: the verdict of the checks below, in Python
        v = float(arr)
        if (v == v and (allow_inf or abs(v) != math.inf)
                and (low is None or (v > low if low_open else v >= low))
                and (high is None or (v < high if high_open else v <= high))):
            return arr
    lo = "(" if (low_open or low is None) else "["
    hi = ")" if (high_open or high is None) else "]"
    lo_txt = f"{low:g}" if low is not None else "-inf"
    hi_txt = f"{high:g}" if high is not None else "inf"
    allowed = f"{lo}{lo_txt}, {hi_txt}{hi}"
    where = "" if low is None and high is None else f" and in {allowed}"
    if np.any(np.isnan(arr)):
        raise ValueError(f"{name} must be finite{where}, got NaN")
    if not allow_inf and np.any(np.isinf(arr)):
        raise ValueError(f"{name} must be finite{where}, got {arr[np.isinf(arr)].flat[0]:g}")
    bad = np.zeros(arr.shape, dtype=bool)
    if low is not None:
        bad |= (arr <= low) if low_open else (arr < low)
    if high is not None:
        bad |= (arr >= high) if high_open else (arr > high)
    if np.any(bad):
        raise ValueError(f"{name} must be in {allowed}, got {number_text(arr[bad].flat[0], low, high)}")
    return arr


def check_mu(mu: ArrayLike) -> np.ndarray:
    """mu (sliding resistance) as an array, each in [0, MU_MAX] (ValueError naming it)."""
    return check_range(mu, "mu (sliding resistance)", low=0.0, high=MU_MAX)


def check_gamma(gamma: ArrayLike) -> np.ndarray:
    """gamma (basal compliance) as an array, each in [0, 1] (ValueError naming it)."""
    return check_range(gamma, "gamma (basal compliance)", low=0.0, high=1.0)


def check_sp(sp: ArrayLike) -> np.ndarray:
    """Sp (sperm number) as an array, each in (0, SP_MAX] (ValueError naming it)."""
    return check_range(sp, "Sp (sperm number)", low=0.0, low_open=True, high=SP_MAX)


#: largest |amplitude|: Upsilon_x ~ A^2 must stay a float (1e300 overflows to inf)
AMPLITUDE_MAX = 1e100


def check_amplitude(amplitude: ArrayLike) -> np.ndarray:
    """The base-angle amplitude (rad) as an array, each in [-AMPLITUDE_MAX, AMPLITUDE_MAX]."""
    return check_range(amplitude, "amplitude (base angle, rad)", low=-AMPLITUDE_MAX,
                       high=AMPLITUDE_MAX)


def check_positive_int(n: int, name: str) -> int:
    """``n`` as an int >= 1 (never a bool; ValueError naming ``name``)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise ValueError(f"{name} must be an integer >= 1, got {n!r}")
    if not 1 <= n <= 10 ** 9:                  # (a count beyond a billion is garbage)
        raise ValueError(f"{name} must be an integer in [1, 1e9], got {n}")
    return int(n)


def check_arclength(s: ArrayLike) -> np.ndarray:
    """Arclengths s (units of L) as an array, each in [0, 1] (ValueError naming s)."""
    return check_range(s, "s (arclength, units of L)", low=0.0, high=1.0)


def check_scalar(value: Any, name: str, low: float | None = None, high: float | None = None,
                 low_open: bool = False, high_open: bool = False) -> float:
    """One finite real number in the given range, as a float (messages as check_range)."""
    if isinstance(value, (bool, np.bool_, str, bytes)) or value is None or np.ndim(value) != 0:
        raise ValueError(f"{name} must be a real number, got {value!r}")
    try:
        v = float(value)
    except OverflowError:                      # an int beyond the float range
        v = float("inf") if value > 0 else float("-inf")
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    return float(check_range(v, name, low, high, low_open, high_open))


def check_positive(name: str, value: Any) -> float:
    """One finite real number > 0."""
    return check_scalar(value, name, low=0.0, low_open=True)


def check_finite(name: str, value: Any) -> float:
    """One finite real number."""
    return check_scalar(value, name)
