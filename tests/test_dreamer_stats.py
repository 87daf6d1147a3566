"""The study's statistics against cases worked by hand (dreamer/stats.py)."""

import math

import numpy as np
import pytest

from dreamer.stats import (
    bootstrap_interval,
    holm_adjusted,
    interquartile_mean,
    permutation_test,
    smallest_p_value,
    wilson_interval,
)


def test_wilson_interval_by_hand():
    # 30 of 30: centre (1 + z^2/60) / (1 + z^2/30), half-width (z^2/60) / (1 + z^2/30), so the
    # lower end is 1 / (1 + z^2/30) = 0.8865 (REFERENCE.md: 30/30 -> [88.6, 100] %).
    z2 = 1.959963984540054**2
    lo, hi = wilson_interval(30, 30)
    assert lo == pytest.approx(1.0 / (1.0 + z2 / 30), abs=1e-12) and hi == pytest.approx(1.0)
    assert lo == pytest.approx(0.8865, abs=5e-5)
    # 15 of 30: symmetric around 0.5, half-width z sqrt(0.25/30 + z^2/3600) / (1 + z^2/30)
    lo, hi = wilson_interval(15, 30)
    half = math.sqrt(z2) * math.sqrt(0.25 / 30 + z2 / 3600) / (1 + z2 / 30)
    assert (lo, hi) == pytest.approx((0.5 - half, 0.5 + half), abs=1e-12)
    assert (lo, hi) == pytest.approx((0.3315, 0.6685), abs=5e-5)
    # 0 of 30 mirrors 30 of 30
    assert wilson_interval(0, 30) == pytest.approx((0.0, 1.0 - 0.8865), abs=5e-5)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(31, 30)


def test_bootstrap_interval_is_the_exact_resampling_distribution():
    # [0, 1]: resample means 0, 1/2, 1 with weights 1/4, 1/2, 1/4 -> 2.5% and 97.5% quantiles 0, 1
    assert bootstrap_interval([0.0, 1.0]) == (0.0, 1.0)
    # [0, 0, 1]: means k/3, k ~ Binomial(3, 1/3): P = 8/27, 12/27, 6/27, 1/27; the 97.5% quantile
    # is 1 (cumulative 26/27 = 0.963 at 2/3); at level 0.9 (95% quantile) it is 2/3.
    assert bootstrap_interval([0.0, 0.0, 1.0]) == (0.0, 1.0)
    assert bootstrap_interval([0.0, 0.0, 1.0], level=0.9) == pytest.approx((0.0, 2 / 3))
    # [0, 0, 0, 0, 1] at level 0.5 (25% and 75% quantiles of k/5, k ~ Binomial(5, 1/5)):
    # P(0) = 0.32768 < 0.25? no: >= 0.25 -> 0; P(<= 1) = 0.73728 < 0.75, P(<= 2) = 0.94208 -> 2/5
    assert bootstrap_interval([0, 0, 0, 0, 1], level=0.5) == pytest.approx((0.0, 0.4))
    assert bootstrap_interval([0.3]) == (0.3, 0.3)
    # the Monte-Carlo branch agrees with the exact one's answer on a large symmetric case
    lo, hi = bootstrap_interval(np.arange(20.0))
    se = np.arange(20.0).std() / math.sqrt(20)
    assert lo == pytest.approx(9.5 - 1.96 * se, abs=0.15) and hi == pytest.approx(
        9.5 + 1.96 * se, abs=0.15
    )


def test_interquartile_mean_drops_the_outer_quarters():
    assert interquartile_mean([1, 2, 3, 4, 100]) == 3.0  # n = 5: one dropped at each end
    # n = 8: two dropped at each end, [3, 4, 5, 60] (one each end would give 13.83)
    assert interquartile_mean([5, 1, 2, 3, 4, 60, 70, 100]) == 18.0
    scipy_stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(0)
    for n in range(1, 13):  # scipy's trim_mean(x, 0.25), rliable's IQM, at every size
        x = rng.exponential(size=n)
        assert interquartile_mean(x) == pytest.approx(scipy_stats.trim_mean(x, 0.25), rel=1e-12)
    assert interquartile_mean([2, 9]) == 5.5  # nothing to drop


def test_permutation_test_by_hand():
    # [1, 2] vs [3, 4]: the six splits give differences -2, -1, 0, 0, 1, 2: |d| >= 2 twice
    assert permutation_test([1, 2], [3, 4]) == pytest.approx(2 / 6)
    # five seeds each, fully separated: the two most extreme of C(10, 5) = 252 splits
    assert permutation_test([0.9, 1, 1, 0.95, 0.97], [0, 0.1, 0.05, 0, 0.2]) == pytest.approx(
        2 / 252
    )
    assert smallest_p_value(5, 5) == pytest.approx(0.0079, abs=1e-4)
    assert smallest_p_value(2, 2) == pytest.approx(1 / 3)
    # identical groups: every split is at least as extreme as a zero difference
    assert permutation_test([1, 1], [1, 1]) == 1.0
    # [0, 1] vs [1, 3]: observed |0.5 - 2| = 1.5; splits (means a, b): {0,1}{1,3} 1.5,
    # {0,1}{1,3} (the other 1) 1.5, {0,3}{1,1} 0.5, {1,1}{0,3} 0.5, {1,3}{0,1} 1.5 (twice)
    assert permutation_test([0, 1], [1, 3]) == pytest.approx(4 / 6)


def test_the_study_tables_give_one_seed_no_interval_and_say_how_small_p_can_be():
    """One seed per variant: the bootstrap 'interval' is that seed's value and the permutation
    test cannot go below 1, so the table says so instead of printing [x, x] and p = 1 as if
    they were results; two seeds each can reach 2 / C(4, 2) = 0.333 at best."""
    from dreamer.report import RATES, mean_interval, over_seeds, pvalue_table, variant_table

    def rows(per_variant):
        return {v: {key: over_seeds(vals) for key, _ in RATES} for v, vals in per_variant.items()}

    one = rows({"multimodal": [100.0], "lidar": [0.0]})
    table = variant_table(one)
    assert "[one seed: no interval]" in table and "[100.0, 100.0]" not in table
    assert pvalue_table(one).splitlines()[-1].endswith("| 1.000 | 1.000 | 1.000 |")
    two = rows({"multimodal": [100.0, 90.0], "lidar": [0.0, 10.0]})
    assert "95.0 [90.0, 100.0]" in variant_table(two)
    # the observed split is the most extreme of C(4, 2) = 6: p = 2/6, the floor
    assert pvalue_table(two).splitlines()[-1].endswith("| 0.333 | 0.333 | 0.333 |")  # one pair
    # the pace tables' cells (wins and collisions against the opponent's speed) alike
    assert mean_interval(over_seeds([30.0]), digits=0) == "30.0 [one seed: no interval]"
    assert mean_interval(over_seeds([30.0, 50.0]), digits=0) == "40.0 [30, 50]"


def test_variant_rows_are_the_mean_over_every_seed_of_each_runs_rate():
    """Table II's rows from an evaluation: per variant, each rate is the mean over all of its
    runs (not the median, not the first), with the IQM only from 5 seeds on; runs the results
    lack are left out, not counted as 0."""
    from dreamer.report import over_seeds, variant_rows

    def run(wins, collisions):
        row = {
            "race_wins_pct": wins,
            "collisions_pct": collisions,
            "finishes_pct": 100 - collisions,
        }
        return {"tracks": {"head_to_head": row}}

    wins = [100.0, 90.0, 0.0, 80.0, 70.0]  # mean 68, median 80, IQM (middle 3) 80
    results = {"agents": {f"mm_s{i}": run(w, 100 - w) for i, w in enumerate(wins)}}
    results["agents"] |= {"cam_s0": run(40.0, 50.0), "cam_s1": run(20.0, 30.0)}
    variants = {"mm": [f"mm_s{i}" for i in range(5)], "cam": ["cam_s0", "cam_s1", "cam_s2"]}
    rows = variant_rows(results, variants, "head_to_head")
    mm, cam = rows["mm"]["race_wins_pct"], rows["cam"]["race_wins_pct"]
    assert mm["seeds"] == 5 and mm["mean"] == pytest.approx(68.0) and mm["iqm"] == 80.0
    assert mm["values"] == wins and rows["mm"]["collisions_pct"]["mean"] == pytest.approx(32.0)
    assert cam["seeds"] == 2 and cam["mean"] == 30.0 and cam["iqm"] is None  # cam_s2 missing
    assert rows["cam"]["finishes_pct"]["values"] == [50.0, 70.0]
    assert over_seeds([])["mean"] is None


def test_diagnostics_table_means_every_seed_and_counts_zeros():
    """What the races did, per variant: the mean over all seeds (a 0 is a value, a None is not)
    beside the per-seed values; a variant without results is left out of the p-value table
    rather than tested."""
    from dreamer.report import RATES, diagnostics_table, over_seeds, pvalue_table

    def run(solo, passes):
        return {"tracks": {"h": {"mean_solo_lap_time_s": solo, "passes": passes}}}

    results = {"agents": {"a_s0": run(20.0, 0), "a_s1": run(21.0, 3), "a_s2": run(28.0, None)}}
    table = diagnostics_table(results, {"a": ["a_s0", "a_s1", "a_s2"]}, "h")
    row = next(line for line in table.splitlines() if line.startswith("| a |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    header = [c.strip() for c in table.splitlines()[0].strip("|").split("|")]
    assert cells[header.index("solo lap (s)")] == "23.00 (20.00, 21.00, 28.00)"  # median 21
    assert cells[header.index("passes")] == "2 (0, 3)"  # the 0 counts; a_s2's None does not
    assert cells[header.index("min gap (m)")] == "n/a"
    rows = {
        "a": {key: over_seeds([10.0, 20.0]) for key, _ in RATES},
        "b": {key: over_seeds([]) for key, _ in RATES},
        "c": {key: over_seeds([0.0, 0.0]) for key, _ in RATES},
    }
    lines = pvalue_table(rows).splitlines()[2:]
    assert [line.split("|")[1:3] for line in lines] == [[" a ", " c "]]


def test_holm_adjustment_by_hand_and_in_the_study_table():
    # m = 3: sorted 0.01, 0.03, 0.04 -> 3 x 0.01 = 0.03, 2 x 0.03 = 0.06, max(0.06, 1 x 0.04)
    assert holm_adjusted([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm_adjusted([0.5, 0.9]) == pytest.approx([1.0, 1.0])  # capped at 1
    assert holm_adjusted([]) == []
    with pytest.raises(ValueError, match=r"p-values in \[0, 1\]"):
        holm_adjusted([0.2, 1.5])
    from dreamer.report import RATES, over_seeds, pvalue_table

    # four variants of five seeds, two of them fully separated from the others: the raw p of
    # a fully separated pair is 2 / 252 = 0.0079, Holm over 6 pairs makes the smallest 0.048
    seeds = {"a": [90, 95, 100, 92, 97], "b": [91, 96, 99, 93, 98], "c": [0, 5, 2, 8, 3],
             "d": [1, 4, 6, 7, 9]}  # fmt: skip
    rows = {v: {key: over_seeds([float(x) for x in vals]) for key, _ in RATES}
            for v, vals in seeds.items()}  # fmt: skip
    table = pvalue_table(rows).splitlines()
    assert table[0].endswith("| Holm-adjusted p |") and len(table) == 2 + 6
    ac = next(line for line in table if line.startswith("| a | c |"))
    assert ac.endswith("| 0.008 | 0.008 | 0.048 |")
