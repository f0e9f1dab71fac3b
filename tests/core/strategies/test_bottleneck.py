"""Bottleneck assignment: the least possible worst cost, then the least sum; no crossings."""

from __future__ import annotations

import itertools
import math
import random

import pytest

from companion.core.strategies.bottleneck import bottleneck_assignment, least_sum_assignment


def brute_force(cost: list[list[float]]) -> tuple[float, float]:
    best = (math.inf, math.inf)
    for cols in itertools.permutations(range(len(cost[0])), len(cost)):
        values = [cost[r][c] for r, c in enumerate(cols)]
        best = min(best, (max(values), sum(values)))
    return best


def score(cost: list[list[float]], cols: tuple[int, ...]) -> tuple[float, float]:
    values = [cost[r][c] for r, c in enumerate(cols)]
    return max(values), sum(values)


def test_the_worst_cost_wins_over_the_sum() -> None:
    # Least sum: row 0 -> 0, row 1 -> 1 (1 + 10 = 11, worst 10); least worst: 6 + 6 = 12.
    cost = [[1.0, 6.0], [6.0, 10.0]]
    assert least_sum_assignment(cost) == (0, 1)
    assert bottleneck_assignment(cost) == (1, 0)


@pytest.mark.parametrize("seed", range(12), ids=lambda s: f"seed{s}")
def test_it_matches_brute_force_on_small_matrices(seed: int) -> None:
    rng = random.Random(seed)
    rows = rng.randint(1, 5)
    cols = rng.randint(rows, 7)
    cost = [[float(rng.randint(0, 20)) for _ in range(cols)] for _ in range(rows)]
    cols_found = bottleneck_assignment(cost)
    assert len(set(cols_found)) == rows
    assert score(cost, cols_found) == brute_force(cost)


def test_trackers_are_never_sent_across_each_other() -> None:
    # Two trackers on the left, two points on the right; distances as costs.
    trackers = [(0.0, 0.0), (0.0, 10.0)]
    points = [(10.0, 9.0), (10.0, 1.0)]
    cost = [[math.dist(t, p) for p in points] for t in trackers]
    assert bottleneck_assignment(cost) == (1, 0)  # south to south, north to north


def test_equal_costs_go_to_the_lowest_indices_every_time() -> None:
    cost = [[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]]
    assert {bottleneck_assignment(cost) for _ in range(5)} == {(0, 1)}


def test_forbidden_pairs_are_avoided_and_an_impossible_matrix_is_refused() -> None:
    inf = math.inf
    assert bottleneck_assignment([[inf, 3.0], [1.0, inf]]) == (1, 0)
    with pytest.raises(ValueError, match="no complete assignment"):
        bottleneck_assignment([[inf, 1.0], [inf, 2.0]])
    with pytest.raises(ValueError, match="columns"):
        bottleneck_assignment([[1.0], [2.0]])


def test_no_rows_need_no_columns() -> None:
    assert bottleneck_assignment([]) == ()
    assert least_sum_assignment([]) == ()


def test_when_every_pair_costs_the_same_the_tie_break_keeps_trackers_from_crossing() -> None:
    # Both trackers are in time at both points: the meeting time is the target's step (5) for
    # every pair, so only the flight times tell the crossing assignment from the other.
    trackers = [(0.0, 0.0), (0.0, 10.0)]
    points = [(10.0, 9.0), (10.0, 1.0)]
    times = [[math.dist(t, p) for p in points] for t in trackers]
    saturated = [[5.0, 5.0], [5.0, 5.0]]
    assert bottleneck_assignment(saturated) == (0, 1)  # crossing: nothing says otherwise
    assert bottleneck_assignment(saturated, times) == (1, 0)
