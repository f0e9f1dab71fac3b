"""Straight: fly the direct line when nothing lies on it (the BT-OPP open-area planner)."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from itertools import pairwise

from companion.core.grid import DIAGONAL_COST, STRAIGHT_COST, Cell, Grid, octile_cells
from companion.core.planning.astar import checked_index
from companion.core.planning.base import UNLIMITED, Budget, Plan, PlanStatus


def supercover(a: Cell, b: Cell) -> Iterator[Cell]:
    """Every cell the closed segment between the centres of ``a`` and ``b`` touches.

    A cell counts when the segment meets its closed square, so passing exactly through a
    lattice corner yields all four cells around it. Exact integer arithmetic: coordinates are
    doubled so cell centres are odd and cell edges even. Cells come column by column from the
    endpoint with the smaller x (a cell may repeat at a column boundary).
    """
    if a[0] > b[0]:
        a, b = b, a
    x0, y0 = 2 * a[0] + 1, 2 * a[1] + 1
    x1, y1 = 2 * b[0] + 1, 2 * b[1] + 1
    dx, dy = x1 - x0, y1 - y0
    if dx == 0:
        for cy in range(min(a[1], b[1]), max(a[1], b[1]) + 1):
            yield (a[0], cy)
        return
    span = 2 * dx
    for cx in range(a[0], b[0] + 1):
        xa = max(2 * cx, x0)
        xb = min(2 * cx + 2, x1)
        # y * dx at both ends of the segment's piece inside this column.
        ya = y0 * dx + (xa - x0) * dy
        yb = y0 * dx + (xb - x0) * dy
        lo, hi = min(ya, yb), max(ya, yb)
        # Cells [2cy, 2cy + 2] meeting [lo, hi] / dx: cy from ceil(lo / span) - 1 to
        # floor(hi / span); an end exactly on an edge includes the cell on both sides.
        for cy in range(-(-lo // span) - 1, hi // span + 1):
            yield (cx, cy)


def line_cells(a: Cell, b: Cell) -> list[Cell]:
    """The 8-connected cell line from ``a`` to ``b`` (one cell per step along the major axis).

    Each cell holds the segment's point at that step's centre line (ties at an exact half go
    to the larger coordinate), so the cells are a subset of ``supercover(a, b)``.
    """
    dx, dy = b[0] - a[0], b[1] - a[1]
    n = max(abs(dx), abs(dy))
    if n == 0:
        return [a]

    def offset(i: int, d: int) -> int:
        # round(i * d / n) with halves rounded up, in integers.
        return (2 * i * d + n) // (2 * n)

    return [(a[0] + offset(i, dx), a[1] + offset(i, dy)) for i in range(n + 1)]


class Straight:
    """The direct line from the tracker to the target, when it is clear.

    The continuous segment between the two cell centres must touch no blocked cell (supercover;
    touching a blocked corner counts). The returned path is the 8-connected cell line along the
    segment (``line_cells``); should one of its diagonal steps cut a blocked corner that the
    segment itself misses, the line is refused too, so every path obeys the grid's move rule.
    Otherwise the plan is ``no_path`` and the caller falls back to a search planner;
    ``last_blocking_cell`` then says what was in the way. No search: 0 expansions. The bound is
    ``cost / octile(start, goal)``, valid because octile is a lower bound of the optimum.
    """

    name = "straight"

    def __init__(self, grid: Grid) -> None:
        self.grid = grid
        #: The blocked cell that refused the last line (None after a clear line).
        self.last_blocking_cell: Cell | None = None

    def reset(self) -> None:
        """Nothing is kept between calls; clears the diagnostics."""
        self.last_blocking_cell = None

    def replan(
        self,
        start: Cell,
        goal: Cell,
        changed_cells: Sequence[Cell] = (),
        budget: Budget = UNLIMITED,
    ) -> Plan:
        """Plan the direct line; see ``base.Planner.replan`` (changes and budget are unused)."""
        grid = self.grid
        checked_index(grid, start, "start")
        checked_index(grid, goal, "goal")
        a = (int(start[0]), int(start[1]))
        b = (int(goal[0]), int(goal[1]))
        self.last_blocking_cell = None
        if a == b:
            return Plan(PlanStatus.OK, (a,), 0, 0, 1.0, self.name)
        blocked = grid.blocked
        index = grid.index
        for cell in supercover(a, b):
            if blocked[index(*cell)]:
                return self._refuse(cell)
        path = line_cells(a, b)
        cost = 0
        for (ax, ay), (bx, by) in pairwise(path):
            if ax != bx and ay != by:
                # The segment clears one side cell of this diagonal, not necessarily both.
                for corner in ((bx, ay), (ax, by)):
                    if blocked[index(*corner)]:
                        return self._refuse(corner)
                cost += DIAGONAL_COST
            else:
                cost += STRAIGHT_COST
        return Plan(PlanStatus.OK, tuple(path), cost, 0, cost / octile_cells(a, b), self.name)

    def _refuse(self, cell: Cell) -> Plan:
        self.last_blocking_cell = cell
        return Plan(PlanStatus.NO_PATH, (), None, 0, float("inf"), self.name)


def make_straight(grid: Grid) -> Straight:
    """Registry factory for ``Straight`` (it takes no options)."""
    return Straight(grid)
