"""Posterior intervals by MCMC (emcee, optional: ``pip install counterbend[mcmc]``).

The posterior of all fitted coordinates (physical and nuisance) at the final stage's
model and N: ``log p(x) = -RSS(x) / (2 s2)`` with ``s2`` the stage's noise variance times
its residual-correlation inflation (as for the Laplace and profile intervals), and a flat
prior in the fit coordinates (``log(1 + mu)``, ``gamma``, ``log time_scale``, ``log Sp``)
inside their ranges.  The affine-invariant ensemble sampler starts its walkers from the
Laplace approximation (a coordinate the data do not constrain: uniformly over its range,
or a unit spread when the range is unbounded); the first half of the chain is discarded,
and the 2.5 % and 97.5 % quantiles of the rest are the interval.  Each step costs one
model evaluation per walker: cheap for the linear model and the probe, minutes for the
simulator's relaxation and beat.
"""
from __future__ import annotations

import math
from types import ModuleType
from typing import Callable, Optional

import numpy as np

from .estimator import Estimate
from .profile import Intervals, prof_s2

__all__ = ['mcmc_intervals', 'check_steps', 'require_emcee', 'DEFAULT_STEPS']

DEFAULT_STEPS = 600


def require_emcee() -> ModuleType:
    """The emcee module, or a one-line error naming the extra that installs it."""
    try:
        import emcee
    except ImportError:
        raise ValueError("--method mcmc needs the emcee package: pip install "
                         "'counterbend[mcmc]' (or use --method profile)") from None
    return emcee


def check_steps(steps: int) -> int:
    """MCMC steps per walker as an int >= 20 (ValueError otherwise)."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 20:
        raise ValueError(f"mcmc steps must be an integer >= 20, got {steps!r}")
    return int(steps)


def mcmc_intervals(est: Estimate, steps: int = DEFAULT_STEPS, walkers: Optional[int] = None,
                   seed: int = 0, progress: Optional[Callable[[str], None]] = None) -> Intervals:
    """:class:`.profile.Intervals` of the physical parameters from an emcee run at
    ``est``'s final stage (``steps`` per walker, ``walkers`` >= 2 (number of coordinates)
    + 2)."""
    steps = check_steps(steps)
    emcee = require_emcee()
    say = progress or (lambda msg: None)
    pb, st = est.problem, est.final
    free = list(pb.free)
    p = len(free)
    n_walk = int(walkers or max(2 * p + 2, 16))
    if n_walk < 2 * p + 2:
        raise ValueError(f"mcmc walkers must be >= {2 * p + 2} (2 x coordinates + 2), "
                         f"got {n_walk}")
    lo, hi = pb.bounds()
    s2 = prof_s2(st)
    count = [0]

    def log_prob(x):
        if np.any(x < lo) or np.any(x > hi):
            return -math.inf
        count[0] += 1
        try:
            r = pb.residuals(x, st.N, st.model)
        except (RuntimeError, ValueError):
            return -math.inf
        rss = float(np.dot(r, r))
        return -0.5 * rss / s2 if math.isfinite(rss) else -math.inf

    rng = np.random.default_rng(seed)
    sig = st.sigma
    start = np.empty((n_walk, p))
    for i in range(p):
        if math.isfinite(sig[i]) and sig[i] > 0:
            start[:, i] = st.x[i] + 0.5 * sig[i] * rng.standard_normal(n_walk)
        elif math.isfinite(lo[i]) and math.isfinite(hi[i]):
            start[:, i] = rng.uniform(lo[i], hi[i], n_walk)
        else:
            start[:, i] = st.x[i] + rng.standard_normal(n_walk)
    start = np.clip(start, lo, hi)
    sampler = emcee.EnsembleSampler(n_walk, p, log_prob)
    sampler.random_state = np.random.RandomState(int(seed)).get_state()   # reproducible
    say(f"mcmc: {n_walk} walkers x {int(steps)} steps")
    sampler.run_mcmc(start, int(steps), progress=False)
    chain = sampler.get_chain(discard=int(steps) // 2, flat=True)
    try:
        tau = sampler.get_autocorr_time(discard=int(steps) // 2, quiet=True)
    except Exception:          # emcee raises its own AutocorrError on short chains
        tau = np.full(p, np.nan)
    bounds = {}
    for i, name in enumerate(free):
        if name in pb.physical:
            a, b = np.quantile(chain[:, i], [0.025, 0.975])
            bounds[name] = (float(a), float(b))
    kept = chain.shape[0] / n_walk
    info = {"walkers": n_walk, "steps": int(steps), "evaluations": count[0],
            "acceptance_fraction": float(np.mean(sampler.acceptance_fraction)),
            "autocorrelation_time": {n: (float(t) if math.isfinite(t) else None)
                                     for n, t in zip(free, tau)},
            "effective_samples": {n: (float(n_walk * kept / t) if math.isfinite(t) and t > 0
                                      else None) for n, t in zip(free, tau)}}
    say(f"mcmc: acceptance {info['acceptance_fraction']:.2f}, {count[0]} evaluations")
    description = ("MCMC (emcee): 2.5-97.5 % posterior quantiles, flat prior in the fit "
                   "coordinate within the range, likelihood exp(-RSS / 2 s^2), s^2 = "
                   "RSS/(n - p) times the residual-correlation inflation; first half of "
                   f"the chains discarded ({n_walk} walkers x {int(steps)} steps)")
    return Intervals("mcmc", bounds, description, info)
