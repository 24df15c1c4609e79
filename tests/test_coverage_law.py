"""The binomial judgement of interval coverage used by the fitting validations."""
import pytest
from scipy.stats import binom

from counterbend.validation._coverage import coverage_consistent, lowest_consistent_hits


def test_coverage_judged_by_the_binomial_tail():
    # 17/20 is probable for honest 95 % intervals (7.5 %), 15/20 is not (0.26 %)
    assert coverage_consistent(17, 20) and coverage_consistent(16, 20)
    assert not coverage_consistent(15, 20)
    assert lowest_consistent_hits(20) == 16 and lowest_consistent_hits(1) == 0
    # the threshold is the binomial quantile, at every size
    for n in (3, 10, 40, 100):
        h = lowest_consistent_hits(n)
        assert binom.cdf(h, n, 0.95) >= 0.01 > (binom.cdf(h - 1, n, 0.95) if h else 0.0)
    with pytest.raises(ValueError, match="draws"):
        coverage_consistent(0, 0)
