"""The reproduction's statistics: Wilson intervals, the bootstrap, the paired tests, the verdict
rule and the example-seed rule (tools/paper_stats.py)."""

from __future__ import annotations

import itertools
import math
import statistics

import pytest

from tools.paper_stats import (
    EXACT_MAX_N,
    PairedTest,
    bootstrap,
    median_seed,
    sign_test,
    verdict,
    wilcoxon,
    wilson,
)


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [
        (0, 10, 0.0, 0.27753),
        (1, 10, 0.01787, 0.40415),
        (5, 10, 0.23659, 0.76341),
        (10, 10, 0.72247, 1.0),
        (38, 50, 0.62587, 0.85703),
    ],
    ids=["none", "one", "half", "all", "38-of-50"],
)
def test_wilson_interval_matches_published_values(k: int, n: int, low: float, high: float) -> None:
    interval = wilson(k, n)
    assert interval.estimate == k / n
    assert interval.low == pytest.approx(low, abs=1e-5)
    assert interval.high == pytest.approx(high, abs=1e-5)


@pytest.mark.parametrize(("k", "n"), [(0, 0), (3, 2), (-1, 4)], ids=["no-trials", "k>n", "k<0"])
def test_wilson_refuses_impossible_counts(k: int, n: int) -> None:
    with pytest.raises(ValueError, match="successes"):
        wilson(k, n)


@pytest.mark.parametrize(
    ("wins", "losses", "p"),
    [(9, 1, 22 / 1024), (10, 0, 2 / 1024), (5, 5, 1.0), (0, 0, 1.0), (1, 9, 22 / 1024)],
    ids=["9-1", "10-0", "even", "all-ties", "1-9"],
)
def test_sign_test_is_the_exact_binomial_test(wins: int, losses: int, p: float) -> None:
    test = sign_test(wins, losses, ties=3)
    assert test.p_value == pytest.approx(p, rel=1e-9)
    assert (test.a_better, test.b_better, test.ties) == (wins, losses, 3)


def _brute_force_signed_rank_p(diffs: list[float]) -> float:
    """Every sign flip of the non-zero differences, mid-ranks of their magnitudes."""
    nonzero = [d for d in diffs if d != 0]
    mags = sorted(abs(d) for d in nonzero)
    rank = {m: statistics.fmean(i + 1 for i, x in enumerate(mags) if x == m) for m in mags}
    ranks = [rank[abs(d)] for d in nonzero]
    mean = sum(ranks) / 2
    observed = abs(sum(r for r, d in zip(ranks, nonzero, strict=True) if d > 0) - mean)
    flips = list(itertools.product((False, True), repeat=len(ranks)))
    extreme = sum(
        abs(sum(r for r, pos in zip(ranks, signs, strict=True) if pos) - mean) >= observed - 1e-9
        for signs in flips
    )
    return extreme / len(flips)


@pytest.mark.parametrize(
    "diffs",
    [
        [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0],
        [1, 2, 2, -3, 4, 5, 5, 5, -6, 7],
        [0, 0, 3, -1, 2, -2, 4, 0.5, 1],
        [-5, -4, -3, 1, -2, -6, -7],
    ],
    ids=["all-positive", "tied-magnitudes", "zeros-and-ties", "mostly-negative"],
)
def test_wilcoxon_exact_p_equals_the_full_permutation_distribution(diffs: list[float]) -> None:
    test = wilcoxon(diffs)
    assert test.p_value == pytest.approx(_brute_force_signed_rank_p(diffs), rel=1e-12)
    assert test.ties == sum(d == 0 for d in diffs)
    assert test.a_better == sum(d > 0 for d in diffs)


def test_wilcoxon_all_positive_eight_pairs_is_two_over_256() -> None:
    assert wilcoxon([float(i) for i in range(1, 9)]).p_value == pytest.approx(2 / 256)


def test_wilcoxon_large_samples_use_the_normal_approximation() -> None:
    # SciPy 1.11+: wilcoxon(diffs, method="approx", correction=True).pvalue
    diffs = [3.1, -1.2, 4.5, 2.2, 0.7, 5.1, -0.4, 2.9, 1.8, 3.3] * 8
    assert len(diffs) > EXACT_MAX_N
    assert wilcoxon(diffs).p_value == pytest.approx(9.324161200783005e-12, rel=1e-9)
    balanced = [float(i) * (-1) ** i for i in range(1, 101)]
    assert wilcoxon(balanced).p_value > 0.5


def test_bootstrap_is_deterministic_for_a_seed() -> None:
    values = [float(v) for v in (12, 40, 33, 7, 19, 25, 61, 18, 44, 30)]
    first = bootstrap(values, seed=3)
    assert bootstrap(values, seed=3) == first
    assert first.estimate == statistics.median(values)
    assert first.low <= first.estimate <= first.high
    mean = bootstrap(values, statistics.fmean, seed=3)
    assert bootstrap(values, statistics.fmean, seed=3) == mean
    assert bootstrap(values, statistics.fmean, seed=4) != mean  # the seed is used


def test_bootstrap_of_a_mean_and_of_constant_values() -> None:
    mean = bootstrap([1.0, 2.0, 3.0, 10.0], statistics.fmean)
    assert mean.estimate == 4.0
    assert 1.0 <= mean.low < 4.0 < mean.high <= 10.0
    constant = bootstrap([5.0] * 7)
    assert (constant.low, constant.estimate, constant.high) == (5.0, 5.0, 5.0)
    with pytest.raises(ValueError, match="no values"):
        bootstrap([])


def test_bootstrap_keeps_infinite_values_for_uncaught_runs() -> None:
    mostly_uncaught = bootstrap([10.0, math.inf, math.inf, math.inf])
    assert math.isinf(mostly_uncaught.estimate)


@pytest.mark.parametrize(
    ("test", "paper_says_a_better", "expected"),
    [
        (PairedTest("sign", 20, 2, 5, 0.0001), True, "agrees"),
        (PairedTest("sign", 2, 20, 5, 0.0001), True, "disagrees"),
        (PairedTest("sign", 2, 20, 5, 0.0001), False, "agrees"),
        (PairedTest("sign", 6, 3, 5, 0.51), True, "no difference"),
        (PairedTest("sign", 0, 0, 9, 1.0), True, "no difference"),
    ],
    ids=["rejects-paper-way", "rejects-other-way", "claim-b-better", "not-significant", "ties"],
)
def test_verdict_rule(test: PairedTest, paper_says_a_better: bool, expected: str) -> None:
    assert verdict(test, paper_says_a_better) == expected


@pytest.mark.parametrize(
    ("steps", "seed"),
    [
        ({1: 30, 2: 10, 3: None, 4: 20}, 4),
        ({1: 30, 2: 10, 3: 20}, 3),
        ({5: 7, 6: 7, 7: 7}, 6),
        ({1: None, 2: None, 3: 50}, 1),
        ({9: 12}, 9),
    ],
    ids=["even-lower-median", "odd", "ties-by-seed", "uncaught-rank-last", "one-seed"],
)
def test_median_seed_rule(steps: dict[int, int | None], seed: int) -> None:
    assert median_seed(steps) == seed


def test_median_seed_needs_seeds() -> None:
    with pytest.raises(ValueError, match="no seeds"):
        median_seed({})
