"""Synthetic experiments from the simulator (fine N) plus Gaussian noise: example data for
the README and the tests (``counterbend fit synthesize``)."""
from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from typing import Any, Union

import numpy as np

from counterbend.linear import relaxation_eigenvalues

from ..parameters import BundleParameters
from ..scenes.probe import Probe
from ..scenes import Actuation, Relaxation
from ..estimate import find_periodic, simulate
from .models import midpoint_interpolant, quiet_model

__all__ = ['relaxation_data', 'probe_data', 'beat_data', 'write_csv']


def _positions(s_fine, theta_fine, s_out):
    """x, y at s_out by the trapezoid rule on a fine grid of theta(s)."""
    ds = np.diff(s_fine)
    x = np.concatenate([[0.0], np.cumsum(0.5 * ds * (np.cos(theta_fine[1:]) + np.cos(theta_fine[:-1])))])
    y = np.concatenate([[0.0], np.cumsum(0.5 * ds * (np.sin(theta_fine[1:]) + np.sin(theta_fine[:-1])))])
    return np.interp(s_out, s_fine, x), np.interp(s_out, s_fine, y)


def _table(times, s, frames, base, noise, rng, positions, with_time=True):
    """Rows (t, s, theta) or (t, x, y) with noise on the angles (or the positions)."""
    rows = []
    s_fine = np.linspace(0.0, 1.0, 2001)
    spl = midpoint_interpolant(frames, base)
    for k, t in enumerate(times):
        if positions:
            x, y = _positions(s_fine, spl(s_fine)[k], s)
            x = x + noise * rng.standard_normal(s.size)
            y = y + noise * rng.standard_normal(s.size)
            rows += [(t, a, b) for a, b in zip(x, y)]
        else:
            th = spl(s)[k] + noise * rng.standard_normal(s.size)
            rows += [(t, a, b) for a, b in zip(s, th)]
    rows = np.array(rows)
    return rows if with_time else rows[:, 1:]


def relaxation_data(mu: float, gamma: float, time_scale: float = 1.0,
                    initial: Any = ("arc", 1.0), clamp_angle: float = 0.0,
                    relaxation_times: float = 2.0, n_times: int = 21, n_s: int = 41,
                    noise: float = 0.0, seed: int = 0, N: int = 200, drag_ratio: float = 0.5,
                    positions: bool = False) -> tuple[str, np.ndarray]:
    """Relaxation frames at n_times uniform times over ``relaxation_times`` fundamental
    relaxation times (linear tau_1 = time_scale / lambda_1^4), n_s uniform arclengths
    (s = 0 and 1 included). Returns (header, rows (t, s, theta))."""
    lam = relaxation_eigenvalues(mu, gamma, 1)[0]
    duration = relaxation_times / lam ** 4
    p = BundleParameters(mu=mu, gamma=gamma, drag_ratio=drag_ratio)
    scene = Relaxation(initial=initial, duration=duration, clamp_angle=clamp_angle)
    with quiet_model():
        # uniform grid: _table interpolates between the uniform segment midpoints
        res = simulate(p, scene, N=N, rtol=1e-10, atol=1e-12, n_frames=n_times, observables=(),
                       grid="uniform")
    rng = np.random.default_rng(seed)
    rows = _table(res.t * time_scale, np.linspace(0, 1, n_s), res.theta,
                  np.full(res.t.size, clamp_angle), noise, rng, positions)
    head = (f"synthetic relaxation: mu = {mu:g}, gamma = {gamma:g}, time_scale = {time_scale:g}, "
            f"initial = {initial!r}, clamp_angle = {clamp_angle:g}, drag_ratio = {drag_ratio:g}, "
            f"noise = {noise:g} {'L (positions)' if positions else 'rad'}, simulator N = {N}, "
            f"seed = {seed}")
    return head, rows


def probe_data(mu: float, gamma: float, force: tuple[float, float] = (0.0, 2.0),
               position: float = 0.5, clamp_angle: float = 0.0, n_s: int = 41,
               noise: float = 0.0, seed: int = 0, N: int = 200,
               positions: bool = False) -> tuple[str, np.ndarray]:
    """The static shape under a point force; returns (header, rows (s, theta))."""
    p = BundleParameters(mu=mu, gamma=gamma)
    with quiet_model():
        res = simulate(p, Probe(force=force, position=position, clamp_angle=clamp_angle), N=N,
                       rtol=1e-9, atol=1e-11, n_frames=2, observables=(), grid="uniform")
    th = np.asarray(res.scene_output["equilibrium_theta"])[None]
    rng = np.random.default_rng(seed)
    rows = _table([0.0], np.linspace(0, 1, n_s), th, [clamp_angle], noise, rng, positions,
                  with_time=False)
    head = (f"synthetic probe: mu = {mu:g}, gamma = {gamma:g}, force = {force[0]:g},{force[1]:g} "
            f"(E/L^2) at s = {position:g}, clamp_angle = {clamp_angle:g}, noise = {noise:g} "
            f"{'L (positions)' if positions else 'rad'}, simulator N = {N}, seed = {seed}")
    return head, rows


def beat_data(mu: float, gamma: float, Sp: float, amplitude: float = 0.4362,
              frequency: float = 1.0, phase: float = 0.0, periods: float = 1.0,
              n_times: int = 32, n_s: int = 41, noise: float = 0.0, seed: int = 0,
              N: int = 200, drag_ratio: float = 0.5,
              positions: bool = False) -> tuple[str, np.ndarray]:
    """The periodic beat, n_times per period over ``periods`` periods, t in seconds for
    ``frequency`` Hz, base angle amplitude cos(omega t + phase). Returns (header, rows)."""
    p = BundleParameters(mu=mu, gamma=gamma, Sp=Sp, drag_ratio=drag_ratio)
    M = 128
    with quiet_model():
        res, info = find_periodic(p, Actuation(amplitude=amplitude, start="linear"), N=N,
                                  rtol=1e-10, atol=1e-12, tol=1e-10, n_frames=M + 1,
                                  grid="uniform")
    omega = 2 * math.pi * frequency
    n_total = int(round(n_times * periods))
    t = np.arange(n_total) / (n_times * frequency)
    tp = np.mod(omega * t + phase, 2 * math.pi)
    coef = np.fft.rfft(res.theta[:M], axis=0) / M
    coef[-1] *= 0.5
    k = np.arange(coef.shape[0])
    frames = 2.0 * (np.exp(1j * np.outer(tp, k)) @ coef).real - coef[0].real
    rng = np.random.default_rng(seed)
    rows = _table(t, np.linspace(0, 1, n_s), frames, amplitude * np.cos(tp), noise, rng,
                  positions)
    head = (f"synthetic beat: mu = {mu:g}, gamma = {gamma:g}, Sp = {Sp:g}, base angle "
            f"{amplitude:g} cos(2 pi {frequency:g} t + {phase:g}), drag_ratio = {drag_ratio:g}, "
            f"noise = {noise:g} {'L (positions)' if positions else 'rad'}, simulator N = {N}, "
            f"seed = {seed}")
    return head, rows


def write_csv(path: Union[str, os.PathLike[str]], header: str, rows: Iterable[Sequence[float]],
              columns: Sequence[str]) -> Union[str, os.PathLike[str]]:
    """Write ``rows`` under a ``# header`` comment and a ``columns`` line as CSV; returns
    ``path``."""
    with open(path, "w") as fh:
        fh.write(f"# {header}\n")
        fh.write(",".join(columns) + "\n")
        for r in rows:
            fh.write(",".join(f"{v:.10g}" for v in r) + "\n")
    return path
