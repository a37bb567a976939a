"""Statistics for success rates and paired comparisons (rollout benchmarks, haptics studies).

Thin, named wrappers over SciPy so that reports state exactly which test they used:

- `wilson_interval(k, n)`: the Wilson score interval of a binomial proportion
  (`scipy.stats.binomtest(...).proportion_ci(method="wilson")`).
- `mcnemar_exact(a, b)`: the exact McNemar test of paired binary outcomes: with b01 pairs where
  only the second succeeded and b10 where only the first did, p = the two-sided binomial test of
  b10 successes in b10 + b01 trials at 1/2 (1 when there are no discordant pairs).
- `fisher_exact(k1, n1, k2, n2)`: Fisher's exact test of the 2 x 2 table (unpaired check).
- `wilcoxon_signed_rank(x, y, zero_method)`: two-sided Wilcoxon signed-rank test of paired
  samples (`scipy.stats.wilcoxon`), with SciPy's zero handling ("wilcox": zero differences are
  dropped; "pratt": kept for ranking, dropped from the sums; "zsplit": split between signs).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as _stats


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    if trials <= 0:
        return (0.0, 1.0)
    ci = _stats.binomtest(int(successes), int(trials)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


@dataclass(frozen=True)
class PairedTest:
    only_first: int
    """Pairs in which only the first condition succeeded."""
    only_second: int
    both: int
    neither: int
    p_value: float


def mcnemar_exact(first: Sequence[bool], second: Sequence[bool]) -> PairedTest:
    """Exact McNemar test of two paired success sequences (same seeds, same order)."""
    a = np.asarray(first, bool)
    b = np.asarray(second, bool)
    if a.shape != b.shape:
        raise ValueError(f"paired outcomes must have the same length, got {a.shape} and {b.shape}")
    only_a, only_b = int(np.sum(a & ~b)), int(np.sum(~a & b))
    discordant = only_a + only_b
    p = 1.0 if discordant == 0 else float(_stats.binomtest(only_a, discordant, 0.5).pvalue)
    return PairedTest(only_a, only_b, int(np.sum(a & b)), int(np.sum(~a & ~b)), p)


def fisher_exact(successes_1: int, trials_1: int, successes_2: int, trials_2: int) -> float:
    table = [[successes_1, trials_1 - successes_1], [successes_2, trials_2 - successes_2]]
    return float(_stats.fisher_exact(table).pvalue)


def wilcoxon_signed_rank(x: Sequence[float], y: Sequence[float], zero_method: str = "wilcox") -> float | None:
    """Two-sided p-value, or None when no pair differs (the test is undefined)."""
    d = np.asarray(x, float) - np.asarray(y, float)
    if d.size == 0 or np.all(d == 0):
        return None
    return float(_stats.wilcoxon(x, y, zero_method=zero_method, alternative="two-sided").pvalue)
