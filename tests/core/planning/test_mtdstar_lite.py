"""MT-D* Lite against the Dijkstra oracle, and mutants the oracle harness must catch."""

from __future__ import annotations

import pytest

from companion.core.grid import Grid
from companion.core.planning import PlanStatus, make_planner
from companion.core.planning.mtdstar_lite import MTDStarLite
from tests.core.planning.oracle import episode_failures, optimal_cost

SEEDS = range(150)


class TreeOnly(MTDStarLite):
    """Without the answers from free lines and from the last path: every call goes through the
    search tree."""

    _use_octile_lines = False
    _use_bound_paths = False


class BoundsOnly(MTDStarLite):
    """Answers from the last path, but none from free lines (which would take most calls)."""

    _use_octile_lines = False


PLANNERS = [
    pytest.param(MTDStarLite, id="shipped"),
    pytest.param(BoundsOnly, id="bounds-only"),
    pytest.param(TreeOnly, id="tree-only"),
]


class NoKmUpdate(TreeOnly):
    _skip_km_update = True


class NoDeletion(TreeOnly):
    _skip_deletion = True


class BasicDeletion(TreeOnly):
    _basic_deletion = True


class PaperTieBreaking(TreeOnly):
    _paper_tie_breaking = True


class LazyRepair(TreeOnly):
    _lazy_repair = True


@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize("seed", SEEDS)
def test_moving_target_static_map(seed: int, planner: type[MTDStarLite]) -> None:
    assert episode_failures(planner, seed) == []


@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize("seed", SEEDS)
def test_moving_target_with_obstacle_flips_and_budgets(
    seed: int, planner: type[MTDStarLite]
) -> None:
    assert episode_failures(planner, seed, flips=True, budgets=True) == []


@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize("seed", range(60))
def test_tracker_displaced_off_its_path(seed: int, planner: type[MTDStarLite]) -> None:
    assert episode_failures(planner, seed, flips=True, budgets=True, jumps=True) == []


@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize("seed", range(60))
def test_head_on_pursuit_with_flips_and_budgets(seed: int, planner: type[MTDStarLite]) -> None:
    assert episode_failures(planner, seed, flips=True, budgets=True, head_on=True) == []


@pytest.mark.parametrize("seed", range(60))
def test_basic_deletion_variant_is_also_exact(seed: int) -> None:
    assert episode_failures(BasicDeletion, seed, flips=True) == []


@pytest.mark.parametrize("seed", range(40))
def test_paper_repair_variant_is_also_exact(seed: int) -> None:
    assert episode_failures(LazyRepair, seed, flips=True, budgets=True, jumps=True) == []


WALL_BEYOND_HALF = [(8, 0), (8, 1), (8, 2)]


def test_a_broken_edge_deletes_its_subtree_at_once() -> None:
    grid = Grid(12, 6)
    planner = TreeOnly(grid)
    planner.replan((0, 0), (11, 0))
    changed = grid.set_blocked(WALL_BEYOND_HALF)
    plan = planner.replan((0, 0), (11, 0), changed)
    assert plan.cost == optimal_cost(grid, (0, 0), (11, 0))
    # The straight run behind the wall went at once; the paper's repair raises it state by
    # state, each an expansion.
    assert planner.last_deleted_by_changes >= 3
    assert planner.restarts == 0
    lazy = LazyRepair(Grid(12, 6))
    lazy.replan((0, 0), (11, 0))
    lazy_plan = lazy.replan((0, 0), (11, 0), lazy.grid.set_blocked(WALL_BEYOND_HALF))
    assert lazy_plan.cost == plan.cost
    assert plan.expansions < lazy_plan.expansions


def test_a_cut_in_the_first_half_of_the_path_starts_afresh() -> None:
    grid = Grid(12, 6)
    planner = TreeOnly(grid)
    planner.replan((0, 0), (11, 0))
    plan = planner.replan((0, 0), (11, 0), grid.set_blocked([(3, 0), (3, 1), (3, 2)]))
    assert plan.cost == optimal_cost(grid, (0, 0), (11, 0))
    assert planner.restarts == 1
    # A fresh search expands what A* expands, no more.
    fresh = TreeOnly(grid.copy())
    assert plan.expansions == fresh.replan((0, 0), (11, 0)).expansions


@pytest.mark.parametrize("seed", range(100))
def test_paper_key_order_is_also_exact(seed: int) -> None:
    assert episode_failures(PaperTieBreaking, seed, flips=True, budgets=True) == []


def test_larger_g_ties_skip_the_plateau_on_an_open_grid() -> None:
    # All 39 x 60 cells of the parallelogram between the ends lie on some shortest path.
    grid = Grid(100, 100)
    ours = TreeOnly(grid).replan((0, 0), (99, 60))
    paper = PaperTieBreaking(grid).replan((0, 0), (99, 60))
    assert ours.cost == paper.cost == optimal_cost(grid, (0, 0), (99, 60))
    assert ours.expansions <= 2 * len(ours.path)
    assert paper.expansions > 10 * ours.expansions


@pytest.mark.parametrize(
    "mutant",
    [pytest.param(NoKmUpdate, id="no-km-update"), pytest.param(NoDeletion, id="no-re-rooting")],
)
def test_oracle_harness_catches_the_mutant(mutant: type[MTDStarLite]) -> None:
    caught = [seed for seed in range(100) if episode_failures(mutant, seed, flips=True)]
    assert caught, "the property test no longer detects this known-bad variant"


def test_path_cost_carries_the_root_offset() -> None:
    planner = TreeOnly(Grid(12, 3))
    first = planner.replan((0, 1), (11, 1))
    assert first.cost == 110000
    # The tracker moves two cells along its path: the new root keeps rhs = 20000.
    plan = planner.replan(first.path[2], (11, 1))
    assert planner.rhs[planner.grid.index(*first.path[2])] == 20000
    assert plan.cost == 90000 == optimal_cost(planner.grid, first.path[2], (11, 1))


def test_cell_freed_again_is_used_again() -> None:
    grid = Grid(9, 5)
    planner = make_planner("mtdstar", grid)
    wall = [(4, y) for y in range(4)]
    changed = grid.set_blocked(wall)
    detour = planner.replan((0, 0), (8, 0), changed)
    assert detour.cost == optimal_cost(grid, (0, 0), (8, 0))
    changed = grid.set_blocked(wall, blocked=False)
    plan = planner.replan((0, 0), (8, 0), changed)
    assert plan.cost == 80000


def test_tracker_displaced_outside_the_tree_reinitialises() -> None:
    # The tracker's side is sealed while the search runs, then it is teleported across.
    grid = Grid(10, 10, [(5, y) for y in range(10)])
    planner = make_planner("mtdstar", grid)
    assert planner.replan((0, 0), (9, 9)).status is PlanStatus.NO_PATH
    plan = planner.replan((7, 0), (9, 9))
    assert plan.ok
    assert plan.cost == optimal_cost(grid, (7, 0), (9, 9))


def test_unsensed_cells_are_free() -> None:
    grid = Grid(10, 1)
    planner = make_planner("mtdstar", grid)
    assert planner.replan((0, 0), (9, 0)).cost == 90000
    changed = grid.apply_sensed([(5, 0)])
    assert planner.replan((1, 0), (9, 0), changed).status is PlanStatus.NO_PATH
