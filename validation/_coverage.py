"""When is an observed coverage consistent with honest 95 % intervals?

A fit's 95 % interval misses the truth in 1 realisation of the noise out of 20 by design,
so a single draw that misses proves nothing, and a coverage of 17/20 (85 %) happens in
7.5 % of honest runs.  The scripts and tests judge a count of hits with the binomial law
instead of a fixed fraction: they fail only when the count is improbable (one-sided tail
probability below ``alpha`` = 1 %) for intervals of the nominal level.
"""
from __future__ import annotations

from scipy.stats import binom

__all__ = ["coverage_consistent", "lowest_consistent_hits"]


def coverage_consistent(hits: int, draws: int, nominal: float = 0.95,
                        alpha: float = 0.01) -> bool:
    """True unless ``hits`` of ``draws`` is improbably low for a coverage of ``nominal``:
    P(X <= hits) >= alpha for X ~ Binomial(draws, nominal)."""
    if draws <= 0:
        raise ValueError(f"draws must be >= 1, got {draws!r}")
    return bool(binom.cdf(int(hits), int(draws), nominal) >= alpha)


def lowest_consistent_hits(draws: int, nominal: float = 0.95, alpha: float = 0.01) -> int:
    """The smallest number of hits out of ``draws`` that :func:`coverage_consistent` accepts."""
    return next(h for h in range(draws + 1) if coverage_consistent(h, draws, nominal, alpha))
