"""Statistics for comparing agents over few seeds (Agarwal et al., NeurIPS 2021, "Deep RL at the
Edge of the Statistical Precipice"): the seed is the sampling unit.

- within one run, a rate over k independent episodes gets a Wilson score interval;
- per variant, the mean over seeds gets a percentile bootstrap interval over seeds (exact: every
  one of the n^n resamples is enumerated for n <= `EXACT_BOOTSTRAP_MAX_N`, so the interval does not
  depend on a random generator), and the interquartile mean where there are >= 5 seeds;
- between two variants, an exact two-sided permutation test of the difference of their means over
  every relabeling of the seeds (smallest possible p-value 2 / C(2n, n): 0.33 at n = 2, 0.1 at 3,
  0.008 at 5); over several pairs, Holm's step-down adjustment for the number of pairs tested
  (with 4 variants, 6 pairs: 5 seeds each can reach 6 x 0.008 = 0.048 at best).

Pure numpy and the standard library; no torch, no simulator.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

Z_95 = 1.959963984540054
"""The standard normal's 97.5% quantile: 95% two-sided intervals."""
EXACT_BOOTSTRAP_MAX_N = 7
"""Up to this many seeds the bootstrap enumerates every resample (7^7 = 823,543 means)."""
BOOTSTRAP_RESAMPLES = 100_000
"""Resamples of the Monte-Carlo bootstrap beyond EXACT_BOOTSTRAP_MAX_N seeds."""


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a rate `successes / trials` (fractions in [0, 1]).

    p_hat = k / n; centre = (p_hat + z^2 / 2n) / (1 + z^2 / n); half-width =
    z sqrt(p_hat (1 - p_hat) / n + z^2 / 4n^2) / (1 + z^2 / n) (Wilson 1927).
    """
    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(f"wilson_interval needs 0 <= successes <= trials, trials >= 1; got "
                         f"{successes} of {trials}")  # fmt: skip
    n, p = trials, successes / trials
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def _percentile_interval(means: np.ndarray, weights: np.ndarray | None, level: float):
    """The (1 - level) / 2 and (1 + level) / 2 quantiles of a (weighted) distribution of means,
    each the smallest value whose cumulative weight reaches the quantile (inverted CDF)."""
    order = np.argsort(means, kind="stable")
    m = means[order]
    w = np.full(m.size, 1.0 / m.size) if weights is None else weights[order] / weights.sum()
    cdf = np.cumsum(w)
    lo_q, hi_q = (1.0 - level) / 2.0, (1.0 + level) / 2.0
    eps = 1e-12  # cumulative sums of exact fractions land a hair below a quantile they reach
    lo = m[min(np.searchsorted(cdf, lo_q - eps), m.size - 1)]
    hi = m[min(np.searchsorted(cdf, hi_q - eps), m.size - 1)]
    return float(lo), float(hi)


def bootstrap_interval(values: Sequence[float], level: float = 0.95, seed: int = 0):
    """Percentile bootstrap interval of the mean of `values` (one value per seed).

    Up to EXACT_BOOTSTRAP_MAX_N values the bootstrap distribution is computed exactly: the
    distinct resamples are the multisets of n draws, each weighted by its multinomial
    probability. Beyond that, BOOTSTRAP_RESAMPLES resamples from a generator seeded by `seed`.
    One value gives the degenerate interval (value, value).
    """
    x = np.asarray(values, float)
    if x.ndim != 1 or x.size == 0 or not np.isfinite(x).all():
        raise ValueError(f"bootstrap_interval needs a non-empty 1-D list of finite values, "
                         f"got {values!r}")  # fmt: skip
    n = x.size
    if n <= EXACT_BOOTSTRAP_MAX_N:
        means, weights = [], []
        for counts in _compositions(n, n):
            means.append(float(np.dot(counts, x)) / n)
            weights.append(_multinomial(counts) / n**n)
        return _percentile_interval(np.array(means), np.array(weights), level)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, (BOOTSTRAP_RESAMPLES, n))
    return _percentile_interval(x[idx].mean(axis=1), None, level)


def _compositions(total: int, parts: int):
    """Every tuple of `parts` non-negative integers summing to `total`."""
    if parts == 1:
        yield (total,)
        return
    for first in range(total + 1):
        for rest in _compositions(total - first, parts - 1):
            yield (first, *rest)


def _multinomial(counts: Sequence[int]) -> int:
    """n! / prod(k_i!) for counts k summing to n."""
    out, n = 1, 0
    for k in counts:
        n += k
        out *= math.comb(n, k)
    return out


def interquartile_mean(values: Sequence[float]) -> float:
    """Mean of the middle half: the lowest and highest floor(n / 4) values dropped (scipy's
    trim_mean(x, 0.25), as rliable's IQM). Meant for n >= 5 (below that it trims nothing or
    little)."""
    x = np.sort(np.asarray(values, float))
    if x.size == 0:
        raise ValueError("interquartile_mean needs at least one value")
    cut = x.size // 4
    return float(x[cut : x.size - cut].mean())


def permutation_test(a: Sequence[float], b: Sequence[float]) -> float:
    """Exact two-sided permutation p-value of mean(a) - mean(b): the fraction of the
    C(n_a + n_b, n_a) ways to split the pooled values into groups of n_a and n_b whose
    |difference of means| is at least the observed one (the observed split included)."""
    x = np.concatenate([np.asarray(a, float), np.asarray(b, float)])
    na = len(a)
    if na == 0 or len(b) == 0:
        raise ValueError("permutation_test needs at least one value in each group")
    if math.comb(x.size, na) > 2_000_000:
        raise ValueError(f"permutation_test enumerates C({x.size}, {na}) splits: too many")
    total = x.sum()
    observed = abs(x[:na].mean() - x[na:].mean())
    hits = count = 0
    for group in itertools.combinations(range(x.size), na):
        s = x[list(group)].sum()
        diff = abs(s / na - (total - s) / (x.size - na))
        hits += diff >= observed - 1e-12 * max(1.0, observed)
        count += 1
    return hits / count


def smallest_p_value(n_a: int, n_b: int) -> float:
    """The smallest two-sided p-value `permutation_test` can give with these group sizes."""
    return 2.0 / math.comb(n_a + n_b, n_a) if n_a == n_b else 1.0 / math.comb(n_a + n_b, n_a)


def holm_adjusted(p_values: Sequence[float]) -> list[float]:
    """Holm's (1979) step-down adjusted p-values, in the given order: with the m p-values sorted
    ascending, the i-th (from 1) becomes the running maximum of min(1, (m - i + 1) p_(i)). It
    controls the chance of any false rejection among the m tests at the level the adjusted p is
    compared with, for any dependence between the tests."""
    p = np.asarray(p_values, float)
    if p.ndim != 1 or not ((p >= 0) & (p <= 1)).all():
        raise ValueError(f"holm_adjusted needs p-values in [0, 1], got {p_values!r}")
    m = p.size
    order = np.argsort(p, kind="stable")
    adjusted = np.minimum(1.0, (m - np.arange(m)) * p[order])
    out = np.empty(m)
    out[order] = np.maximum.accumulate(adjusted)
    return out.tolist()
