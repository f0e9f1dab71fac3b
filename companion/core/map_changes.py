"""Obstacles that appear and disappear during a run: the seeded schedule and its playback.

``[map.changes]`` (``mission_configs/README.md``) turns them on. ``change_schedule`` is a pure
function of the mission, its map and the target's route: every ``period_steps`` steps from
``first_step`` on, up to ``cells_per_change`` cells of the unknown areas become blocked at that
step and free again ``min_duration_steps`` to ``max_duration_steps`` steps later, with at most
``max_active`` blocked at once. A change never lands on

* a start cell, a cell of the target's route or a cell next to one (the target's route is
  planned once on the static map, so it must stay flyable), nor on a static obstacle;
* a cell whose blocking would cut two free cells apart (``keeps_connected``, a local test that
  is exact for that purpose: see its docstring), nor next to a cell blocked by another change.
  Together these keep the free region exactly as connected as the static map's at every step:
  a cell that clears again has its static neighbours free around it, so it rejoins its own.

``ChangePlayer`` plays a schedule on the world's true grid, step by step. An appearance is
skipped when a tracker is within ``clear_range_cells`` of the cell (the world passes the
sensor range: an obstacle appears out of every tracker's sight, so it is sensed before it can
be reached, however late a live companion reacts), or when ``keeps_connected`` fails on the grid
as it is then, or when it would touch a cell another change blocks (the skipped appearances of
earlier steps change the grid the schedule assumed).
The disappearance of a skipped appearance is skipped too.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from companion.core.grid import Cell, Grid
from companion.core.mission import Mission

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from companion.core.geometry import Point
    from companion.core.mission_sections import AreaKind

__all__ = [
    "ChangePlayer",
    "ObstacleChange",
    "change_schedule",
    "change_seed",
    "keeps_connected",
    "protected_cells",
    "touches",
]

#: The eight neighbours of a cell in ring order: consecutive entries are a straight move apart,
#: so a run of free ones along the ring is connected without the centre cell.
_RING: tuple[Cell, ...] = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))
#: Random cells tried per change before the change is given up (a crowded map yields fewer).
DRAWS_PER_CHANGE = 8
#: Spacing of the points sampled along each leg of the target's route, cells.
_ROUTE_SAMPLE_CELLS = 0.25


@dataclass(frozen=True, slots=True)
class ObstacleChange:
    """One cell blocked from ``on_step`` on and free again from ``off_step`` on."""

    cell: Cell
    on_step: int
    off_step: int


def change_seed(mission: Mission) -> int:
    """The schedule's seed: ``map.changes.seed``, else drawn from the mission seed."""
    seed = mission.map.changes.seed
    return seed if seed is not None else mission.mission.seed * 7919 + 104729


def keeps_connected(grid: Grid, cell: Cell) -> bool:
    """Whether blocking the free ``cell`` leaves every other pair of free cells connected.

    Blocking a cell removes only moves into it and the diagonal moves it flanks, and every such
    move joins two of its eight neighbours. When the free neighbours form one run around the
    ring, each consecutive pair is a straight move apart, so any path through the removed moves
    can go round the ring instead. Several runs count as a cut even when the map joins them
    further out: the test stays local (eight reads), and erring this way only skips a change.
    """
    x, y = cell
    free = [not grid.is_blocked((x + dx, y + dy)) for dx, dy in _RING]
    runs = sum(1 for i in range(len(free)) if free[i] and not free[i - 1])
    return runs <= 1


def touches(cells: set[Cell], cell: Cell) -> bool:
    """Whether one of ``cell``'s eight neighbours is in ``cells``."""
    x, y = cell
    return any((x + dx, y + dy) in cells for dx, dy in _RING)


def protected_cells(mission: Mission, route: Sequence[Point]) -> set[Cell]:
    """The starts and the cells the target's route crosses, each with its eight neighbours."""
    starts = (mission.target.start, *mission.pursuers.starts)
    cells: set[Cell] = {(int(s[0]), int(s[1])) for s in starts}
    points = list(route)
    for p in points:
        cells.add((math.floor(p[0]), math.floor(p[1])))
    for (ax, ay), (bx, by) in itertools.pairwise(points):
        samples = max(1, math.ceil(math.hypot(bx - ax, by - ay) / _ROUTE_SAMPLE_CELLS))
        for i in range(samples + 1):
            f = i / samples
            cells.add((math.floor(ax + (bx - ax) * f), math.floor(ay + (by - ay) * f)))
    return {(cx + dx, cy + dy) for cx, cy in cells for dx in (-1, 0, 1) for dy in (-1, 0, 1)}


def change_schedule(
    mission: Mission,
    truth: NDArray[np.bool_],
    area_kinds: Sequence[AreaKind],
    route: Sequence[Point],
) -> tuple[ObstacleChange, ...]:
    """The mission's changes in ``on_step`` order (empty when ``map.changes`` is off).

    Args:
        mission: the validated mission.
        truth: the static occupancy, ``(height, width)`` bool indexed ``[y, x]``.
        area_kinds: the area kind of each column.
        route: the target's route polyline (cell coordinates), kept clear of changes.
    """
    spec = mission.map.changes
    if not spec.enabled:
        return ()
    height, width = truth.shape
    protected = protected_cells(mission, route)
    candidates = [
        (x, y)
        for x in range(width)
        if area_kinds[x] == "unknown"
        for y in range(height)
        if not truth[y, x] and (x, y) not in protected
    ]
    if not candidates:
        return ()
    rng = np.random.default_rng(change_seed(mission))
    grid = Grid.from_array(truth)
    active: set[Cell] = set()
    ending: list[tuple[int, Cell]] = []
    changes: list[ObstacleChange] = []
    for step in range(spec.first_step, mission.mission.max_steps + 1, spec.period_steps):
        while ending and ending[0][0] <= step:
            _, cell = heapq.heappop(ending)
            active.discard(cell)
            grid.set_blocked((cell,), blocked=False)
        for _ in range(min(spec.cells_per_change, spec.max_active - len(active))):
            for _draw in range(DRAWS_PER_CHANGE):
                cell = candidates[int(rng.integers(len(candidates)))]
                if cell in active or touches(active, cell) or not keeps_connected(grid, cell):
                    continue
                duration = int(rng.integers(spec.min_duration_steps, spec.max_duration_steps + 1))
                changes.append(ObstacleChange(cell, step, step + duration))
                active.add(cell)
                grid.set_blocked((cell,))
                heapq.heappush(ending, (step + duration, cell))
                break
    return tuple(changes)


def _cell_distance(cell: Cell, point: Point) -> float:
    """Distance from a point to the cell's closed unit square, cells."""
    ex = max(cell[0] - point[0], 0.0, point[0] - (cell[0] + 1))
    ey = max(cell[1] - point[1], 0.0, point[1] - (cell[1] + 1))
    return math.hypot(ex, ey)


class ChangePlayer:
    """Plays a schedule on a grid (the world's truth), one step at a time.

    Args:
        schedule: the changes (``change_schedule``).
        grid: the grid the changes are applied to, in place.
        clear_range_cells: no cell appears within this distance of a tracker.

    Attributes:
        played_step: the last step whose changes were played (0 before the first).
        active: the cells blocked by a change now.
    """

    def __init__(
        self, schedule: Sequence[ObstacleChange], grid: Grid, clear_range_cells: float
    ) -> None:
        self._grid = grid
        self._clear_range_cells = clear_range_cells
        self._appearing: dict[int, list[ObstacleChange]] = {}
        for change in schedule:
            self._appearing.setdefault(change.on_step, []).append(change)
        self._clearing: dict[int, list[Cell]] = {}
        self.played_step = 0
        self.active: set[Cell] = set()

    def play_through(self, step: int, trackers: Sequence[Point]) -> list[tuple[int, Cell, bool]]:
        """Play the changes of every step after ``played_step`` up to ``step``.

        Args:
            step: the step reached.
            trackers: where the trackers are now (an appearance near one is skipped).

        Returns:
            ``(step, cell, blocked)`` per change applied, in order: per step the cells that
            clear first, then those that appear.
        """
        applied: list[tuple[int, Cell, bool]] = []
        grid = self._grid
        for k in range(self.played_step + 1, step + 1):
            for cell in self._clearing.pop(k, ()):
                self.active.discard(cell)
                grid.set_blocked((cell,), blocked=False)
                applied.append((k, cell, False))
            for change in self._appearing.get(k, ()):
                cell = change.cell
                if grid.is_blocked(cell) or touches(self.active, cell):
                    continue
                if not keeps_connected(grid, cell):
                    continue
                if any(_cell_distance(cell, p) <= self._clear_range_cells for p in trackers):
                    continue
                grid.set_blocked((cell,))
                self.active.add(cell)
                self._clearing.setdefault(change.off_step, []).append(cell)
                applied.append((k, cell, True))
        self.played_step = max(self.played_step, step)
        return applied
