"""I-ARA* against the Dijkstra oracle: ε′ bounds, anytime behaviour, tree reuse, mutants."""

from __future__ import annotations

import itertools
import math
import random

import pytest

from companion.core.grid import Grid
from companion.core.planning import Budget, PlanStatus, make_planner
from companion.core.planning.astar import AStar
from companion.core.planning.iara_star import IARAStar
from tests.core.planning.oracle import (
    episode_failures,
    optimal_cost,
    path_problems,
    random_free_cell,
    random_grid,
)

SCHEDULES = [
    pytest.param(2.0, 0.5, id="eps2-step0.5"),
    pytest.param(3.0, 0.25, id="eps3-step0.25"),
    pytest.param(1.5, 1.0, id="eps1.5-step1"),
]


class TreeOnly(IARAStar):
    """Without the answers from free lines and from the last path: every call goes through the search tree
    and its repair."""

    _use_octile_lines = False
    _use_bound_paths = False
    _restart_on_cut = False


class BoundsOnly(IARAStar):
    """Answers from the last path, but none from free lines (which would take most calls)."""

    _use_octile_lines = False


PLANNERS = [
    pytest.param(IARAStar, id="shipped"),
    pytest.param(BoundsOnly, id="bounds-only"),
    pytest.param(TreeOnly, id="tree-only"),
]


class NoOffsetInBound(TreeOnly):
    _skip_offset_in_bound = True


class NoOffsetInCost(TreeOnly):
    _skip_offset_in_cost = True


class ShallowRepair(TreeOnly):
    _shallow_repair = True


@pytest.mark.parametrize(("epsilon_start", "epsilon_step"), SCHEDULES)
@pytest.mark.parametrize("seed", range(60))
def test_every_published_path_meets_its_bound(
    seed: int, epsilon_start: float, epsilon_step: float
) -> None:
    def make(grid: Grid) -> IARAStar:
        return IARAStar(grid, epsilon_start=epsilon_start, epsilon_step=epsilon_step)

    assert episode_failures(make, seed, exact=False, budgets=True) == []


@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize("seed", range(60))
def test_unlimited_budget_ends_optimal(seed: int, planner: type[IARAStar]) -> None:
    assert episode_failures(planner, seed) == []


@pytest.mark.parametrize("seed", range(60))
def test_tracker_displaced_off_its_path(seed: int) -> None:
    # Re-rooting at any expanded cell keeps a valid subtree; others restart the search.
    assert episode_failures(IARAStar, seed, exact=False, budgets=True, jumps=True) == []


@pytest.mark.parametrize(
    "mutant",
    [
        pytest.param(NoOffsetInBound, id="eps-prime-without-offset"),
        pytest.param(NoOffsetInCost, id="cost-without-offset"),
    ],
)
def test_oracle_harness_catches_the_mutant(mutant: type[IARAStar]) -> None:
    # With budgets: an unlimited call runs at ε = 1 only, where ε′ is 1 whatever its offset.
    caught = [
        seed for seed in range(60) if episode_failures(mutant, seed, exact=False, budgets=True)
    ]
    assert caught, "the property test no longer detects this known-bad variant"


def test_oracle_harness_catches_a_repair_that_keeps_stale_subtrees() -> None:
    caught = [seed for seed in range(40) if episode_failures(ShallowRepair, seed, flips=True)]
    assert caught, "the property test no longer detects this known-bad variant"


def test_anytime_costs_and_bounds_only_improve_within_an_episode() -> None:
    rng = random.Random(2)
    grid = random_grid(rng, 25, 25, 0.3)
    grid.set_blocked([(0, 0), (24, 20)], blocked=False)
    optimum = optimal_cost(grid, (0, 0), (24, 20))
    assert optimum is not None
    planner = IARAStar(grid, epsilon_start=3.0, epsilon_step=0.5)
    plans = []
    for _ in range(500):
        plan = planner.replan((0, 0), (24, 20), budget=Budget(max_expansions=15))
        plans.append(plan)
        if plan.ok and plan.bound == 1.0:
            break
    finished = [p for p in plans if p.ok]
    assert plans[0].status is PlanStatus.BUDGET_EXHAUSTED
    assert plans[-1].cost == optimum
    for earlier, later in itertools.pairwise(finished):
        assert later.cost is not None
        assert earlier.cost is not None
        assert later.cost <= earlier.cost
        assert later.bound <= earlier.bound
    for plan in finished:
        assert plan.cost is not None
        assert plan.cost <= plan.bound * optimum
        assert path_problems(grid, plan.path, (0, 0), (24, 20)) == []
    # Several iterations published a bound above 1 on the way.
    assert len({p.bound for p in finished}) > 1


def test_bound_is_reported_and_clamped() -> None:
    planner = make_planner("iara", Grid(30, 30, [(15, y) for y in range(25)]))
    plan = planner.replan((0, 0), (29, 0), budget=Budget(max_expansions=10_000))
    assert plan.ok
    assert 1.0 <= plan.bound <= 2.0
    assert planner.replan((0, 0), (29, 0)).bound == 1.0


def test_moving_tracker_reuses_the_tree() -> None:
    rng = random.Random(4)
    grid = random_grid(rng, 25, 25, 0.15)
    start, goal = random_free_cell(rng, grid), random_free_cell(rng, grid)
    planner = TreeOnly(grid)
    plan = planner.replan(start, goal)
    fresh_cost = 0
    reused_cost = 0
    for _ in range(5):
        if len(plan.path) < 3:
            break
        start = plan.path[1]
        plan = planner.replan(start, goal)
        assert planner.last_deleted > 0
        reused_cost += plan.expansions
        fresh_cost += TreeOnly(grid).replan(start, goal).expansions
        assert plan.cost == optimal_cost(grid, start, goal)
    assert reused_cost < fresh_cost


def test_changed_cells_are_repaired_not_restarted() -> None:
    grid = Grid(12, 6)
    planner = TreeOnly(grid)
    planner.replan((0, 0), (11, 0))
    changed = grid.set_blocked([(5, 0), (5, 1), (5, 2)])
    plan = planner.replan((1, 0), (11, 0), changed)
    # The new root keeps its old value (the tree was re-rooted, not rebuilt) and only the part
    # of the tree behind the wall was deleted.
    assert planner.g[grid.index(1, 0)] == 10000
    assert 0 < planner.last_repaired < 12 * 6
    assert plan.cost == optimal_cost(grid, (1, 0), (11, 0))
    assert path_problems(grid, plan.path, (1, 0), (11, 0)) == []
    assert plan.expansions < TreeOnly(grid).replan((1, 0), (11, 0)).expansions
    # Opening the wall again makes the straight line available again.
    changed = grid.set_blocked([(5, 0), (5, 1), (5, 2)], blocked=False)
    assert planner.replan((1, 0), (11, 0), changed).cost == 100000


class RestartOnCut(TreeOnly):
    _restart_on_cut = True


def test_a_cut_in_the_first_half_of_the_path_starts_afresh() -> None:
    grid = Grid(12, 6)
    planner = RestartOnCut(grid)
    planner.replan((0, 0), (11, 0))
    plan = planner.replan((1, 0), (11, 0), grid.set_blocked([(3, 0), (3, 1), (3, 2)]))
    assert plan.cost == optimal_cost(grid, (1, 0), (11, 0))
    # A fresh root (g 0), not the old tree re-rooted (g 10000), and A*'s expansions.
    assert planner.g[grid.index(1, 0)] == 0
    assert plan.expansions == RestartOnCut(grid.copy()).replan((1, 0), (11, 0)).expansions
    # A cut beyond the first half is repaired.
    planner.replan((1, 0), (11, 0))
    plan = planner.replan((2, 0), (11, 0), grid.set_blocked([(9, 3), (9, 4), (9, 5)]))
    assert planner.g[grid.index(2, 0)] == 10000
    assert plan.cost == optimal_cost(grid, (2, 0), (11, 0))


def test_change_with_the_tracker_on_a_blocked_cell_then_recovers() -> None:
    grid = Grid(10, 4)
    planner = IARAStar(grid)
    planner.replan((0, 0), (9, 0))
    changed = grid.set_blocked([(1, 0)])
    assert planner.replan((1, 0), (9, 0), changed).status is PlanStatus.NO_PATH
    changed = grid.set_blocked([(1, 0)], blocked=False)
    plan = planner.replan((1, 0), (9, 3), changed)
    assert plan.cost == optimal_cost(grid, (1, 0), (9, 3))


@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize("seed", range(30))
def test_obstacle_flips_end_optimal(seed: int, planner: type[IARAStar]) -> None:
    assert episode_failures(planner, seed, flips=True) == []


@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize("seed", range(60))
def test_head_on_pursuit_with_flips_ends_optimal(seed: int, planner: type[IARAStar]) -> None:
    assert episode_failures(planner, seed, flips=True, head_on=True) == []


@pytest.mark.parametrize("seed", range(30))
def test_obstacle_flips_with_budgets_meet_their_bounds(seed: int) -> None:
    assert episode_failures(IARAStar, seed, flips=True, exact=False, budgets=True) == []


@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize("seed", range(30))
def test_obstacle_flips_with_the_tracker_displaced(seed: int, planner: type[IARAStar]) -> None:
    assert episode_failures(planner, seed, flips=True, exact=False, budgets=True, jumps=True) == []


def test_unlimited_call_runs_at_epsilon_one_and_a_budgeted_one_runs_the_schedule() -> None:
    rng = random.Random(7)
    grid = random_grid(rng, 30, 30, 0.25)
    grid.set_blocked([(0, 0), (29, 29)], blocked=False)
    optimum = optimal_cost(grid, (0, 0), (29, 29))
    unlimited = IARAStar(grid)
    plan = unlimited.replan((0, 0), (29, 29))
    assert (plan.cost, plan.bound, unlimited.published) == (optimum, 1.0, [(optimum, 1.0)])
    # At ε = 1 from scratch it is A*, tie-breaking included.
    assert plan.expansions == AStar(grid).replan((0, 0), (29, 29)).expansions
    budgeted = IARAStar(grid)
    plan = budgeted.replan((0, 0), (29, 29), budget=Budget(max_expansions=10**6))
    assert plan.cost == optimum
    assert len(budgeted.published) > 1
    assert budgeted.published[0][1] > 1.0


def test_options_are_checked() -> None:
    with pytest.raises(ValueError, match="epsilon_start"):
        make_planner("iara", Grid(3, 3), epsilon_start=0.5)
    with pytest.raises(ValueError, match="epsilon_step"):
        make_planner("iara", Grid(3, 3), epsilon_step=0.0)
    with pytest.raises(ValueError, match="epsilon_step"):
        make_planner("iara", Grid(3, 3), epsilon_step=math.nan)
    planner = make_planner("iara", Grid(3, 3), epsilon_start=3.0, epsilon_step=1.0)
    assert isinstance(planner, IARAStar)
    assert (planner.epsilon_start, planner.epsilon_step) == (3.0, 1.0)
