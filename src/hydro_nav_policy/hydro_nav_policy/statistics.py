"""Statistics of results files: a mean with its Student-t confidence interval, exact McNemar.

Both come from scipy.stats (``t.ppf`` for the t quantile, ``binomtest`` for the exact
binomial test); this module only states how the results tables use them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from scipy import stats


def mean_ci(values: Iterable[float | None], level: float = 0.95) -> tuple[float, float]:
    """(mean, half-width of the two-sided ``level`` Student-t interval) of the finite values;
    half-width 0 for a single value, (nan, nan) for none. ``None`` and non-finite values are
    left out."""
    if not 0.0 < level < 1.0:
        raise ValueError(f'level: {level!r} is outside the allowed range (0, 1)')
    arr = np.asarray([v for v in values if v is not None and math.isfinite(v)], float)
    if arr.size == 0:
        return math.nan, math.nan
    if arr.size == 1:
        return float(arr[0]), 0.0
    t = float(stats.t.ppf(0.5 + level / 2.0, arr.size - 1))
    return float(arr.mean()), float(t * arr.std(ddof=1) / math.sqrt(arr.size))


def mcnemar_p(only_a: int, only_b: int) -> float:
    """Exact two-sided McNemar p of a paired comparison: the binomial test of ``only_a``
    successes of one method alone out of ``only_a + only_b`` discordant pairs at 1/2; 1 when
    there is no discordant pair."""
    if only_a < 0 or only_b < 0:
        raise ValueError(f'only_a, only_b: counts must be >= 0, got {only_a}, {only_b}')
    n = only_a + only_b
    if n == 0:
        return 1.0
    return float(stats.binomtest(only_a, n, 0.5, alternative='two-sided').pvalue)
