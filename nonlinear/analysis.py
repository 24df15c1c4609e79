"""Analysis of a run: first harmonics, spectral rates, the propulsive force Upsilon_x.

Scenes call these on the dense solution over their analysis window (``sample``, a
callable ``sample(times) -> states`` with ``t_end``); the model supplies the drag.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Optional

import numpy as np

from .parameters import BundleParameters

if TYPE_CHECKING:
    from .model import Model

__all__ = ["ENERGY_FLOOR", "PERIOD_SAMPLES", "decay_rate", "first_harmonic", "last_period",
           "period_mean_force", "periodic_analysis", "propulsive_force", "spectral_rates"]

#: samples per period for the last-period averages (trapezoid rule on a
#: periodic function converges spectrally)
PERIOD_SAMPLES = 128


def last_period(sample: Any) -> tuple[np.ndarray, np.ndarray]:
    """(t (M+1,), states (M+1, N)): PERIOD_SAMPLES + 1 uniform samples of the last
    period 2 pi before ``sample.t_end`` (both ends included)."""
    t1 = sample.t_end
    tp = t1 - 2.0 * math.pi + 2.0 * math.pi * np.arange(PERIOD_SAMPLES + 1) / PERIOD_SAMPLES
    tp[-1] = t1
    return tp, sample(tp)


def first_harmonic(t: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """theta(t) ~ c0 + A cos(t - Phi) from uniform samples over one period
    (t[0] included, t[-1] = t[0] + 2 pi excluded). Returns (A, Phi)."""
    c = 2.0 * np.mean(theta * np.cos(t)[:, None], axis=0)
    s = 2.0 * np.mean(theta * np.sin(t)[:, None], axis=0)
    return np.hypot(c, s), np.unwrap(np.arctan2(s, c))


def propulsive_force(fx_mean: float, params: BundleParameters) -> float:
    """Upsilon_x = -2 pi Fx_mean / ((1 - drag_ratio) Sp^2) (the normalisation
    of counterbend.linear.propulsive_force; zeta_perp = Sp^4, omega = 1)."""
    return -2.0 * math.pi * fx_mean / ((1.0 - params.drag_ratio) * params.Sp ** 2)


def spectral_rates(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Time derivative of uniform samples y(t_0..t_M), t_M = t_0 + 2 pi, by
    Fourier differentiation after removing the linear drift y_M - y_0 (exact
    for a periodic signal plus a linear drift). Returns rates at t_0..t_{M-1}.

    Used for the period-averaged fluid force: evaluating the stiff right-hand
    side on the integrated states amplifies the integrator's high-mode error
    by the fastest rate (~ N^4 / Sp^4), the spectral derivative does not.
    """
    M = t.size - 1
    drift = (y[-1] - y[0]) / (t[-1] - t[0])
    yp = y[:-1] - np.outer(t[:-1] - t[0], drift)
    c = np.fft.rfft(yp, axis=0)
    return np.fft.irfft(_derivative_factors(M) * c, n=M, axis=0) + drift


_FACTORS: dict[int, np.ndarray] = {}


def _derivative_factors(M: int) -> np.ndarray:
    """i k (M // 2 + 1, 1), the Fourier derivative's factors of M samples (the Nyquist
    mode's set to 0), kept per M (read-only)."""
    f = _FACTORS.get(M)
    if f is None:
        k = np.fft.rfftfreq(M, d=1.0 / M)
        if M % 2 == 0:
            k[-1] = 0.0
        f = 1j * k[:, None]
        f.flags.writeable = False
        if len(_FACTORS) < 16:
            _FACTORS[M] = f
    return f


def period_mean_force(model: Model, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Period average of the total fluid force, trapezoid rule on M uniform
    samples (spectrally accurate for periodic integrands), velocities from
    :func:`spectral_rates`; the model supplies the drag (a moving base included)."""
    w = spectral_rates(t, y)            # M rates, at t_0 .. t_{M-1}: one per sample used
    return model.total_drag_forces(t[:-1], y[:-1], w).sum(axis=0) / (t.size - 1)


def periodic_analysis(params: BundleParameters, model: Model, sample: Any) -> dict[str, Any]:
    """Last-beat results of a periodically driven scene.

    Returns ``upsilon_x`` (period-averaged propulsive force, normalised as
    ``counterbend.linear.propulsive_force``), ``mean_fluid_force``, the first harmonic
    ``harmonic_amplitude``/``harmonic_phase`` of theta at each segment and
    ``periodicity`` = max |theta(t_end) - theta(t_end - 2 pi)|.
    """
    tp, yp = last_period(sample)
    fbar = period_mean_force(model, tp, yp)
    amp, phase = first_harmonic(tp[:-1], yp[:-1])
    ups = float(propulsive_force(fbar[0], params)) if params.drag_ratio != 1.0 else math.nan
    return dict(upsilon_x=ups, mean_fluid_force=fbar, harmonic_amplitude=amp,
                harmonic_phase=phase, periodicity=float(np.max(np.abs(yp[-1] - yp[0]))))


#: energies below this fraction of the largest one (shape amplitudes below 1e-6 of the
#: largest) are the integrator's absolute-tolerance noise, not a decaying shape
ENERGY_FLOOR = 1e-12


def decay_rate(t: np.ndarray, energy: np.ndarray) -> Optional[float]:
    """-d ln E / dt / 2 fitted over the second half of the frames ``t`` (None with fewer
    than 5 frames there whose energy is above ``ENERGY_FLOOR`` of the largest: a shape
    relaxed to round-off has no measurable rate)."""
    t = np.asarray(t, float)
    e = np.asarray(energy, float)
    finite = np.isfinite(e)
    if not finite.any():
        return None
    floor = ENERGY_FLOOR * float(np.max(e[finite]))
    keep = (t >= t[0] + 0.5 * (t[-1] - t[0])) & (e > floor) & finite
    if np.count_nonzero(keep) < 5:
        return None
    slope = np.polyfit(t[keep], np.log(e[keep]), 1)[0]
    return float(-slope / 2)
