"""Hypothesis-driven versions of the oracle checks (derandomised: CI stays deterministic)."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.grid import INFINITE_COST, Grid
from companion.core.planning import PLANNERS, PlanStatus, make_planner
from companion.core.planning.iara_star import IARAStar
from companion.core.planning.mtdstar_lite import MTDStarLite
from tests.core.planning.oracle import episode_failures, optimal_cost, path_problems

FAST = settings(max_examples=60, deadline=None, derandomize=True)


@st.composite
def grids_with_two_cells(draw: st.DrawFn) -> tuple[Grid, tuple[int, int], tuple[int, int]]:
    width = draw(st.integers(6, 25))
    height = draw(st.integers(6, 25))
    density = draw(st.floats(0.0, 0.35))
    bits = draw(st.lists(st.floats(0.0, 1.0), min_size=width * height, max_size=width * height))
    blocked = [(i % width, i // width) for i, b in enumerate(bits) if b < density]
    grid = Grid(width, height, blocked)
    start = (draw(st.integers(0, width - 1)), draw(st.integers(0, height - 1)))
    goal = (draw(st.integers(0, width - 1)), draw(st.integers(0, height - 1)))
    grid.set_blocked([start, goal], blocked=False)
    return grid, start, goal


@FAST
@given(grids_with_two_cells())
def test_every_search_planner_matches_the_oracle_on_a_fresh_map(
    case: tuple[Grid, tuple[int, int], tuple[int, int]],
) -> None:
    grid, start, goal = case
    optimum = optimal_cost(grid, start, goal)
    for name in ("astar", "mtdstar", "iara"):
        plan = make_planner(name, grid).replan(start, goal)
        if optimum is None:
            assert plan.status is PlanStatus.NO_PATH
        else:
            assert path_problems(grid, plan.path, start, goal) == []
            assert plan.cost == grid.path_cost(plan.path) == optimum
    assert set(PLANNERS) == {"astar", "mtdstar", "iara", "straight"}


@FAST
@given(st.integers(0, 2**32 - 1))
def test_mtdstar_episode_with_flips(seed: int) -> None:
    assert episode_failures(MTDStarLite, seed, flips=True, budgets=True) == []


@FAST
@given(st.integers(0, 2**32 - 1))
def test_iara_episode_with_budgets(seed: int) -> None:
    assert episode_failures(IARAStar, seed, exact=False, budgets=True) == []


def iara_tree_problems(planner: IARAStar) -> list[str]:
    """Where the kept tree breaks an invariant the ε bound rests on (empty when none does)."""
    grid = planner.grid
    blocked, g, v, bp = grid.blocked, planner.g, planner.v, planner.bp
    root = planner._root
    problems = []
    for s in range(len(blocked)):
        if blocked[s] or s == root:
            continue
        legal = dict(grid.neighbours(s))
        if g[s] < INFINITE_COST and (bp[s] not in legal or g[s] != v[bp[s]] + legal[bp[s]]):
            problems.append(f"{grid.cell(s)}: g is not v(bp) + c over a legal edge")
        if any(g[s] > v[p] + cost for p, cost in legal.items()):
            problems.append(f"{grid.cell(s)}: g above v(p) + c of a predecessor")
        if v[s] < g[s]:
            problems.append(f"{grid.cell(s)}: under-consistent")
        if v[s] > g[s] and s not in planner.open_set and s not in planner.incons:
            problems.append(f"{grid.cell(s)}: over-consistent but neither on OPEN nor INCONS")
    return problems


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    grids_with_two_cells(),
    st.lists(
        st.lists(st.tuples(st.integers(0, 24), st.integers(0, 24)), min_size=1, max_size=6),
        min_size=1,
        max_size=4,
    ),
)
def test_iara_repaired_tree_equals_a_fresh_search(
    case: tuple[Grid, tuple[int, int], tuple[int, int]],
    rounds: list[list[tuple[int, int]]],
) -> None:
    grid, start, goal = case
    planner = IARAStar(grid)
    planner.replan(start, goal)
    for cells in rounds:
        flips = [c for c in cells if grid.in_bounds(c) and c not in (start, goal)]
        changed = []
        for cell in dict.fromkeys(flips):
            changed += grid.set_blocked([cell], blocked=grid.is_free(cell))
        plan = planner.replan(start, goal, changed)
        fresh = IARAStar(grid).replan(start, goal)
        assert (plan.status, plan.cost) == (fresh.status, fresh.cost)
        assert plan.cost == optimal_cost(grid, start, goal)
        if plan.ok:
            assert path_problems(grid, plan.path, start, goal) == []
        if not planner._unrepaired:  # a shortcut answer leaves the repair to the next search
            assert iara_tree_problems(planner) == []
    planner._use_shortcut = False  # the next search makes every repair left pending
    planner._use_octile_lines = False
    planner._use_bound_paths = False
    planner.replan(start, goal)
    assert not planner._unrepaired
    assert iara_tree_problems(planner) == []
