"""Any-angle line of sight and shortest flyable distances, against an exact brute force."""

from __future__ import annotations

import heapq
import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from companion.core.any_angle import FlyableMap
from companion.core.grid import Grid

FPoint = tuple[Fraction, Fraction]


def _oracle_clear(grid: Grid, a: FPoint, b: FPoint) -> bool:
    """Exact, by another route: cut the segment at every grid line, then judge each piece by
    its midpoint (inside a free cell, or on a grid line with a free cell beside it) and every
    lattice point passed through (no pinch between two diagonal blocked cells)."""
    (ax, ay), (bx, by) = a, b
    cuts = {Fraction(0), Fraction(1)}
    for lo, hi, start, delta in ((ax, bx, ax, bx - ax), (ay, by, ay, by - ay)):
        if delta:
            for m in range(math.ceil(min(lo, hi)), math.floor(max(lo, hi)) + 1):
                t = (m - start) / delta
                if 0 < t < 1:
                    cuts.add(t)
    ts = sorted(cuts)
    free = grid.is_free
    for t0, t1 in itertools.pairwise(ts):
        t = (t0 + t1) / 2
        x, y = ax + (bx - ax) * t, ay + (by - ay) * t
        fx, fy = math.floor(x), math.floor(y)
        on_x, on_y = x == fx, y == fy
        if on_x and on_y:
            continue  # a zero-length piece cannot happen; kept for clarity
        if on_x:
            if not (free((fx - 1, fy)) or free((fx, fy))):
                return False
        elif on_y:
            if not (free((fx, fy - 1)) or free((fx, fy))):
                return False
        elif not free((fx, fy)):
            return False
    for t in ts[1:-1]:
        x, y = ax + (bx - ax) * t, ay + (by - ay) * t
        if x.denominator == 1 and y.denominator == 1:
            i, j = int(x), int(y)
            sw, se = not free((i - 1, j - 1)), not free((i, j - 1))
            nw, ne = not free((i - 1, j)), not free((i, j))
            if (sw and ne and not (se or nw)) or (se and nw and not (sw or ne)):
                return False
    return True


def _oracle_distance(grid: Grid, a: FPoint, b: FPoint) -> float:
    """Dijkstra over every lattice point of the map (and the two ends), exact line of sight.

    A pinch point is no place to turn either: flying through it, straight or not, slips
    between its two blocked cells.
    """
    nodes: list[FPoint] = [a, b]
    for i in range(grid.width + 1):
        for j in range(grid.height + 1):
            sw, se = grid.is_blocked((i - 1, j - 1)), grid.is_blocked((i, j - 1))
            nw, ne = grid.is_blocked((i - 1, j)), grid.is_blocked((i, j))
            pinch = (sw and ne and not (se or nw)) or (se and nw and not (sw or ne))
            if not (sw and se and nw and ne) and not pinch:
                nodes.append((Fraction(i), Fraction(j)))
    dist = [math.inf] * len(nodes)
    dist[0] = 0.0
    heap = [(0.0, 0)]
    done: set[int] = set()
    while heap:
        d, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        if u == 1:
            return d
        for v in range(len(nodes)):
            if v in done:
                continue
            if _oracle_clear(grid, nodes[u], nodes[v]):
                nd = d + math.dist(nodes[u], nodes[v])
                if nd < dist[v]:
                    dist[v] = nd
                    heapq.heappush(heap, (nd, v))
    return math.inf


def _distance(grid: Grid, a: tuple[float, float], b: tuple[float, float]) -> float:
    flyable = FlyableMap(grid)
    return flyable.distance(a, flyable.corner_distances(a), b)


def test_around_one_blocked_cell_the_line_bends_at_one_corner() -> None:
    # From (0.5, 0.5) to (2.5, 2.5) around cell (1, 1): via corner (2, 1), twice sqrt(2.5).
    grid = Grid(4, 4, [(1, 1)])
    assert _distance(grid, (0.5, 0.5), (2.5, 2.5)) == pytest.approx(math.sqrt(10.0), abs=1e-12)


def test_a_line_may_graze_an_edge_and_a_corner() -> None:
    grid = Grid(6, 4, [(2, 1), (3, 1)])
    # Along the top edge of the wall, then past its corner: straight, so the straight length.
    assert _distance(grid, (0.0, 2.0), (6.0, 2.0)) == pytest.approx(6.0)
    assert _distance(grid, (0.0, 1.0), (4.0, 3.0)) == pytest.approx(math.hypot(4, 2))


@pytest.mark.parametrize(
    ("blocked", "a", "b"),
    [
        ([(i, i) for i in range(6)], (0.5, 3.5), (3.5, 0.5)),
        ([(i, 5 - i) for i in range(6)], (0.5, 0.5), (5.5, 5.5)),
    ],
    ids=["rising-diagonal-wall", "falling-diagonal-wall"],
)
def test_a_diagonal_wall_of_pinches_cannot_be_crossed(
    blocked: list[tuple[int, int]], a: tuple[float, float], b: tuple[float, float]
) -> None:
    assert _distance(Grid(6, 6, blocked), a, b) == math.inf


def test_a_line_along_a_grid_line_between_two_blocked_cells_is_blocked() -> None:
    flyable = FlyableMap(Grid(4, 3, [(1, 0), (1, 1)]))
    clear = flyable.segments_clear(
        np.array([1.0, 1.0, 0.5]),
        np.array([0.0, 2.0, 1.0]),
        np.array([1.0, 1.0, 2.5]),
        np.array([2.0, 3.0, 1.0]),
    )
    # Inside the wall along x = 1; along the wall's top side; straight through the wall.
    assert clear.tolist() == [True, True, False]


def test_corner_distances_are_the_shortest_flyable_distances() -> None:
    grid = Grid(5, 5, [(2, 1), (2, 2), (2, 3)])
    flyable = FlyableMap(grid)
    start = (0.5, 2.5)
    dist = flyable.corner_distances(start)
    for (x, y), d in zip(flyable.corners.tolist(), dist.tolist(), strict=True):
        oracle = _oracle_distance(
            grid, (Fraction(1, 2), Fraction(5, 2)), (Fraction(x), Fraction(y))
        )
        assert d == pytest.approx(oracle, abs=1e-9)


@st.composite
def _tiny_map(draw: st.DrawFn) -> tuple[Grid, tuple[int, int], tuple[Fraction, Fraction]]:
    width = draw(st.integers(3, 5))
    height = draw(st.integers(3, 5))
    cells = [(x, y) for x in range(width) for y in range(height)]
    blocked = draw(st.sets(st.sampled_from(cells), max_size=len(cells) // 2))
    free = [c for c in cells if c not in blocked]
    start = draw(st.sampled_from(free))
    goal_cell = draw(st.sampled_from(free))
    fx = draw(st.integers(0, 4))
    fy = draw(st.integers(0, 4))
    goal = (Fraction(goal_cell[0]) + Fraction(fx, 4), Fraction(goal_cell[1]) + Fraction(fy, 4))
    return Grid(width, height, blocked), start, goal


@settings(max_examples=25, deadline=None)
@given(_tiny_map())
def test_distance_equals_the_brute_force_over_every_lattice_point(
    case: tuple[Grid, tuple[int, int], tuple[Fraction, Fraction]],
) -> None:
    grid, start, goal = case
    a = (Fraction(2 * start[0] + 1, 2), Fraction(2 * start[1] + 1, 2))
    expected = _oracle_distance(grid, a, goal)
    got = _distance(grid, (float(a[0]), float(a[1])), (float(goal[0]), float(goal[1])))
    if math.isinf(expected):
        assert math.isinf(got)
    else:
        assert got == pytest.approx(expected, abs=1e-9)


_QUARTERS = st.integers(0, 24).map(lambda q: Fraction(q, 4))


@settings(max_examples=40, deadline=None)
@given(_tiny_map(), _QUARTERS, _QUARTERS, _QUARTERS, _QUARTERS)
def test_line_of_sight_matches_the_exact_test(
    case: tuple[Grid, tuple[int, int], tuple[Fraction, Fraction]],
    ax: Fraction,
    ay: Fraction,
    bx: Fraction,
    by: Fraction,
) -> None:
    grid = case[0]
    # Any two points of the map with quarter-cell coordinates, lattice points included.
    w, h = Fraction(grid.width), Fraction(grid.height)
    a, b = (min(ax, w), min(ay, h)), (min(bx, w), min(by, h))
    # a point is no segment: see test_a_point_on_an_obstacles_face_is_visible
    assume(a != b)
    clear = FlyableMap(grid).segments_clear(
        np.array([float(a[0])]),
        np.array([float(a[1])]),
        np.array([float(b[0])]),
        np.array([float(b[1])]),
    )
    assert bool(clear[0]) == _oracle_clear(grid, a, b)


def test_a_point_on_an_obstacles_face_is_visible() -> None:
    # Where the oracle needs a free cell beside a piece of the segment, a zero-length one on the
    # face between a blocked cell and the map's edge has no piece at all: the flyable map errs
    # towards visible there, which keeps every distance a lower bound.
    grid = Grid(3, 3, [(0, 0)])
    x, y = np.array([0.0]), np.array([0.25])
    assert bool(FlyableMap(grid).segments_clear(x, y, x, y)[0])
