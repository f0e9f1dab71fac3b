"""The target's route: given waypoints, or shortest paths on the true map to the exit column
(an ``evasive`` target has none: it starts at its start cell's centre, ``sitl_mock.evasion``).

A ``waypoints`` route flies straight between the centres of its cells; a planned route flies
8-connected shortest paths (no corner cutting, octile costs) through the waypoints, in order, and
then to the nearest free cell of the last column (the exit), as a real UAV avoiding obstacles.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Sequence
from typing import TYPE_CHECKING

from companion.core.grid import Cell, Grid
from companion.core.mission import ConfigError, Mission

if TYPE_CHECKING:
    from companion.core.geometry import Point


def centre(cell: Sequence[int]) -> Point:
    return (cell[0] + 0.5, cell[1] + 0.5)


def target_route(mission: Mission, grid: Grid) -> list[Point]:
    """The polyline the target flies, from its start cell's centre (see the module docstring).

    Raises:
        ConfigError: a waypoint is an obstacle, or no path joins two stops on the true map.
    """
    t = mission.target
    start = (int(t.start[0]), int(t.start[1]))
    if t.route.kind == "evasive":
        return [centre(start)]  # it picks its path step by step (sitl_mock.evasion)
    if t.route.kind == "waypoints":
        points = [centre(start)] + [centre(w) for w in t.route.waypoints]
        route: list[Point] = []
        for p in points:  # a repeated point would be a zero-length leg
            if not route or route[-1] != p:
                route.append(p)
        return route
    # A planned route flies shortest paths on the true map through the waypoints (if any),
    # in order, and then to the exit cell: the target avoids obstacles as a real UAV would.
    goal = _exit_cell(mission, grid, start)
    stops = [start, *[(int(w[0]), int(w[1])) for w in t.route.waypoints], goal]
    cells: list[Cell] = [start]
    for a, b in itertools.pairwise(stops):
        if grid.is_blocked(b):
            raise ConfigError(
                mission.mission.name,
                "target.route.waypoints",
                f"waypoint {list(b)} is an obstacle on the true map",
            )
        leg = _planned_leg(grid, a, b)
        if leg is None:
            raise ConfigError(
                mission.mission.name,
                "target.route",
                f"no path on the true map from {list(a)} to {list(b)}",
            )
        cells.extend(leg[1:])
    return [centre(c) for c in cells]


def _exit_cell(mission: Mission, grid: Grid, start: Cell) -> Cell:
    width, height = grid.width, grid.height
    exit_y = mission.target.route.exit_y
    y0 = start[1] if exit_y is None else exit_y
    x = width - 1
    # Nearest free cell in the last column; ties go south first (deterministic).
    for dy in range(height):
        for y in (y0 - dy, y0 + dy):
            if 0 <= y < height and not grid.is_blocked((x, y)):
                return (x, y)
    raise ConfigError(
        mission.mission.name, "target.route", f"the exit column x={x} is fully blocked"
    )


#: Legs already planned, by map occupancy and end points: a lockstep run plans its route twice
#: (the world and the bound's preview) and a sweep flies the same routes on the same maps.
_LEG_CACHE_SIZE = 256
_leg_cache: dict[tuple[bytes, int, Cell, Cell], tuple[Cell, ...] | None] = {}


def _planned_leg(grid: Grid, start: Cell, goal: Cell) -> tuple[Cell, ...] | None:
    """``shortest_path``, kept per map and end points (the same path every time)."""
    key = (bytes(grid.blocked), grid.width, start, goal)
    if key in _leg_cache:
        return _leg_cache[key]
    path = shortest_path(grid, start, goal)
    leg = None if path is None else tuple(path)
    if len(_leg_cache) >= _LEG_CACHE_SIZE:
        del _leg_cache[next(iter(_leg_cache))]  # the oldest
    _leg_cache[key] = leg
    return leg


def shortest_path(grid: Grid, start: Cell, goal: Cell) -> list[Cell] | None:
    """A* on the 8-connected grid (no corner cutting, octile costs); None if unreachable."""
    s, g = grid.index(*start), grid.index(*goal)
    if grid.blocked[s] or grid.blocked[g]:
        return None
    best: dict[int, int] = {s: 0}
    parent: dict[int, int] = {}
    # (f, h, counter): ties broken toward the goal, then by insertion order (deterministic).
    counter = 0
    heap: list[tuple[int, int, int, int]] = [(grid.heuristic(s, g), 0, counter, s)]
    closed: set[int] = set()
    while heap:
        _, _, _, node = heapq.heappop(heap)
        if node in closed:
            continue
        if node == g:
            path = [node]
            while path[-1] != s:
                path.append(parent[path[-1]])
            return [grid.cell(i) for i in reversed(path)]
        closed.add(node)
        base = best[node]
        for nxt, cost in grid.neighbours(node):
            new = base + cost
            if new < best.get(nxt, 1 << 62):
                best[nxt] = new
                parent[nxt] = node
                counter += 1
                h = grid.heuristic(nxt, g)
                heapq.heappush(heap, (new + h, h, counter, nxt))
    return None
