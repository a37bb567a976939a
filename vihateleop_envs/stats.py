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
- `seed_permutation_test(first, second)`: two conditions, each trained with several seeds and
  every run evaluated on the same episodes: an exact permutation test of the difference in
  success rate with training runs as the exchangeable units (below), and Welch's t-test on the
  per-run rates as the parametric check.
- `hierarchical_bootstrap_ci(first, second)`: a 95 % interval for that difference from both
  sources of variance at once: each resample draws the runs of each condition with replacement,
  then the episode seeds with replacement (the same seeds for every run, keeping the pairing).

Why runs are the units: two trainings of one recipe on the same data differ by more than the
binomial noise of 100 episodes (training-seed variance), so tests that treat episodes as the
units (McNemar, Fisher, a pooled Wilson interval) are too confident when a condition has more than
one run: they answer "do these two networks differ", not "does the recipe differ". Under the null
hypothesis that the condition does not matter, the runs' labels are exchangeable; permuting them
over all C(m + n, m) assignments gives the exact null distribution of the rate difference. Because
every run is evaluated on the same episode seeds, episode difficulty is common to all runs and
cancels out of the permutation distribution, so the seed pairing of the episodes is used, not
ignored. The price of exactness: with m = n = 3 runs the smallest attainable two-sided p is
2 / C(6, 3) = 0.1; p < 0.05 needs at least four runs per condition (2 / 70 = 0.029).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations
from math import comb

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


@dataclass(frozen=True)
class SeedLevelTest:
    """Two conditions over several training runs each (see the module docstring)."""

    rates_first: tuple[float, ...]
    """Success rate of each run of the first condition."""
    rates_second: tuple[float, ...]
    pooled_first: float
    """Successes over episodes, all runs of the condition pooled."""
    pooled_second: float
    delta: float
    """pooled_second - pooled_first."""
    permutation_p: float
    """Exact two-sided p of the run-label permutation test."""
    permutations: int
    min_attainable_p: float
    """The smallest p these numbers of runs can give: 2 / permutations for groups of equal size
    (the swapped labelling is as extreme as the observed one), else 1 / permutations."""
    welch_p: float | None
    """Welch's t-test on the per-run rates (None when both groups have zero spread or one run)."""
    bootstrap_95: tuple[float, float] = (float("nan"), float("nan"))
    """`hierarchical_bootstrap_ci` of `delta`."""


def seed_permutation_test(first: Sequence[Sequence[bool]], second: Sequence[Sequence[bool]]) -> SeedLevelTest:
    """Runs x episodes outcomes of two conditions (every run on the same episodes, in the same
    order) -> `SeedLevelTest`. The statistic is the difference in pooled success rate; with equal
    episodes per run it equals the difference of the mean per-run rates."""
    a, b = np.asarray(first, bool), np.asarray(second, bool)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise ValueError(f"outcomes must be (runs, episodes) with the same episodes, got {a.shape} and {b.shape}")
    if len(a) == 0 or len(b) == 0:
        raise ValueError("each condition needs at least one run")
    rates = np.concatenate([a.mean(1), b.mean(1)])
    m, total = len(a), len(rates)
    observed = rates[m:].mean() - rates[:m].mean()
    count, n_perm = 0, comb(total, m)
    for chosen in combinations(range(total), m):
        mask = np.zeros(total, bool)
        mask[list(chosen)] = True
        stat = rates[~mask].mean() - rates[mask].mean()
        count += abs(stat) >= abs(observed) - 1e-12
    welch = None
    if len(a) > 1 and len(b) > 1 and (np.ptp(a.mean(1)) > 0 or np.ptp(b.mean(1)) > 0):
        welch = float(_stats.ttest_ind(b.mean(1), a.mean(1), equal_var=False).pvalue)
    extreme = 2 if 2 * m == total else 1  # with equal groups the swapped labelling is always as extreme
    return SeedLevelTest(
        rates_first=tuple(float(r) for r in a.mean(1)), rates_second=tuple(float(r) for r in b.mean(1)),
        pooled_first=float(a.mean()), pooled_second=float(b.mean()), delta=float(b.mean() - a.mean()),
        permutation_p=count / n_perm, permutations=n_perm, min_attainable_p=min(1.0, extreme / n_perm), welch_p=welch,
        bootstrap_95=hierarchical_bootstrap_ci(a, b),
    )  # fmt: skip


def hierarchical_bootstrap_ci(first: Sequence[Sequence[bool]], second: Sequence[Sequence[bool]], resamples: int = 10_000,
                              confidence: float = 0.95, seed: int = 0) -> tuple[float, float]:  # fmt: skip
    """Percentile interval of pooled_second - pooled_first over `resamples` two-level resamples
    (runs, then shared episode seeds; module docstring). Deterministic for a given `seed`. With
    few runs it is optimistic (three runs give only ten distinct multisets per condition); the
    exact permutation test is the one to quote for significance."""
    a, b = np.asarray(first, bool), np.asarray(second, bool)
    rng = np.random.default_rng(seed)
    n = a.shape[1]
    runs_a = rng.integers(0, len(a), (resamples, len(a)))
    runs_b = rng.integers(0, len(b), (resamples, len(b)))
    episodes = rng.integers(0, n, (resamples, n))
    deltas = np.empty(resamples)
    for k in range(resamples):
        deltas[k] = b[runs_b[k]][:, episodes[k]].mean() - a[runs_a[k]][:, episodes[k]].mean()
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(deltas, [tail, 100 - tail])
    return float(low), float(high)
