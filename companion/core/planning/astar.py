"""A*: the reference planner and the baseline every incremental planner is measured against."""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from heapq import heappop, heappush

from companion.core.grid import (
    DIAGONAL_COST,
    DIAGONAL_EXTRA,
    INFINITE_COST,
    STRAIGHT_COST,
    Cell,
    Grid,
)
from companion.core.planning.base import UNLIMITED, Budget, Plan, PlanStatus

#: How many expansions run between two reads of a time budget's clock.
CLOCK_CHECK_INTERVAL = 64


def checked_index(grid: Grid, cell: Cell, role: str) -> int:
    """Padded id of ``cell``, refusing cells off the map (the ``Planner.replan`` contract).

    Raises:
        ValueError: the cell lies outside the grid.
    """
    if not grid.in_bounds(cell):
        raise ValueError(f"{role} {cell} is outside the {grid.width}x{grid.height} grid")
    return grid.index(int(cell[0]), int(cell[1]))


def expansion_limit(budget: Budget) -> int:
    """Expansions ``budget`` allows one call (INFINITE_COST when unlimited)."""
    if budget.max_expansions is None:
        return INFINITE_COST
    return budget.max_expansions


def moves_with_offsets(grid: Grid) -> list[tuple[int, int, int, int, int, int]]:
    """``grid.moves`` with each move's ``(dx, dy)`` appended, for inlined heuristics."""
    stride = grid.stride
    # delta = dy * stride + dx with |dx| <= 1 and stride >= 3, so dy = (delta + 1) // stride.
    return [
        (delta, cost, ca, cb, delta - (delta + 1) // stride * stride, (delta + 1) // stride)
        for delta, cost, ca, cb in grid.moves
    ]


def neighbours_all_at_least(values: Sequence[int], u: int, stride: int, floor: int) -> bool:
    """Whether all eight neighbours of padded id ``u`` hold at least ``floor`` in ``values``.

    One read of each, for the deletions: most of a deleted trail borders only deleted states
    (value ∞), and this skips rating them move by move.
    """
    up, down = u - stride, u + stride
    return (
        min(
            values[up - 1],
            values[up],
            values[up + 1],
            values[u - 1],
            values[u + 1],
            values[down - 1],
            values[down],
            values[down + 1],
        )
        >= floor
    )


def distance_table(grid: Grid) -> tuple[list[int], int]:
    """``(table, offset)`` with ``table[i] == abs(i - offset)`` for any row or column delta.

    Planners keep ``goal_row - offset`` and ``goal_col - offset`` per goal, so both octile
    components are one list read each, with nothing rebuilt when the goal moves.
    """
    offset = max(grid.stride, grid.height + 2)
    return [abs(i - offset) for i in range(2 * offset + 1)], offset


def clock_deadline(budget: Budget) -> tuple[Callable[[], float] | None, float]:
    """The budget's clock and the time it runs out, or ``(None, 0.0)`` without a time budget."""
    if budget.time_s is None or budget.clock is None:
        return None, 0.0
    return budget.clock, budget.clock() + budget.time_s


class AStar:
    """A* with the octile heuristic (Hart, Nilsson & Raphael 1968).

    Open-list entries are ``(f, -g, id)``: equal f prefers the larger g (on an empty grid that
    expands the path only, not the plateau of equal f) and the cell id makes the order total,
    so runs are reproducible. ``heapq`` has no decrease-key, so an improvement pushes a new
    entry and popped entries whose g no longer matches are skipped. The heuristic is consistent,
    so an expanded cell's g is final and no CLOSED set is needed: ``ng < g[v]`` is never true
    for it.

    Each call plans from scratch, except that a call cut short by its budget leaves the search
    in place and the next call resumes it when start, goal and the grid's occupancy are the same.
    """

    name = "astar"

    def __init__(self, grid: Grid) -> None:
        self.grid = grid
        size = grid.stride * (grid.height + 2)
        # g and parent live across calls; only the ids a search touched are reset before the
        # next one, so repeated searches on a big map do not pay for the whole map each time.
        self._g: list[int] = [INFINITE_COST] * size
        self._parent: list[int] = [-1] * size
        self._heap: list[tuple[int, int, int]] = []
        self._expanded: list[int] = []
        self._suspended: tuple[int, int, int] | None = None
        self._ab, self._ab_offset = distance_table(grid)

    def reset(self) -> None:
        """Forget the search (the next call plans from scratch)."""
        g = self._g
        for u in self._expanded:
            g[u] = INFINITE_COST
        for entry in self._heap:
            g[entry[2]] = INFINITE_COST
        self._expanded = []
        self._heap = []
        self._suspended = None

    def replan(
        self,
        start: Cell,
        goal: Cell,
        changed_cells: Sequence[Cell] = (),
        budget: Budget = UNLIMITED,
    ) -> Plan:
        """Plan from ``start`` to ``goal``; see ``base.Planner.replan``."""
        grid = self.grid
        s = checked_index(grid, start, "start")
        t = checked_index(grid, goal, "goal")
        if s == t:
            self.reset()
            return Plan(PlanStatus.OK, (grid.cell(s),), 0, 0, 1.0, self.name)
        if grid.blocked[s] or grid.blocked[t]:
            self.reset()
            return Plan(PlanStatus.NO_PATH, (), None, 0, 1.0, self.name)
        suspended = self._suspended
        if suspended is None or changed_cells or suspended != (s, t, zlib.crc32(grid.blocked)):
            self.reset()
            self._g[s] = 0
            self._heap = [(grid.heuristic(s, t), 0, s)]
        return self._search(s, t, budget)

    def _search(self, s: int, t: int, budget: Budget) -> Plan:
        grid = self.grid
        g = self._g
        parent = self._parent
        heap = self._heap
        expanded = self._expanded
        blocked = grid.blocked
        stride = grid.stride
        straight = STRAIGHT_COST
        extra = DIAGONAL_EXTRA
        ab = self._ab
        goal_row, goal_col = divmod(t, stride)
        goal_row -= self._ab_offset
        goal_col -= self._ab_offset
        moves = moves_with_offsets(grid)
        # Straight moves have no corner cells to test; diagonal ones test both.
        straight_moves = [(d, mdx, mdy) for d, cost, _, _, mdx, mdy in moves if cost == straight]
        diagonal_moves = [(d, ca, cb, mdx, mdy) for d, cost, ca, cb, mdx, mdy in moves if ca]
        diagonal = DIAGONAL_COST
        limit = expansion_limit(budget)
        clock, deadline = clock_deadline(budget)
        # One comparison per expansion: the next count at which budget or clock is checked.
        checkpoint = 0 if clock is not None else limit
        count = 0
        while heap:
            f, neg_g, u = heappop(heap)
            gu = -neg_g
            if gu != g[u]:
                continue
            if u == t:
                # Back on the heap so reset() finds the goal's g and clears it.
                heappush(heap, (f, neg_g, u))
                self._suspended = None
                return self._finish(s, t, count)
            if count >= checkpoint:
                if count >= limit or (clock is not None and clock() >= deadline):
                    heappush(heap, (f, neg_g, u))
                    self._suspended = (s, t, zlib.crc32(blocked))
                    return Plan(
                        PlanStatus.BUDGET_EXHAUSTED, (), None, count, float("inf"), self.name
                    )
                checkpoint = min(limit, count + CLOCK_CHECK_INTERVAL) if clock else limit
            count += 1
            expanded.append(u)
            row, col = divmod(u, stride)
            row -= goal_row
            col -= goal_col
            ng = gu + straight
            for delta, mdx, mdy in straight_moves:
                v = u + delta
                if ng < g[v] and not blocked[v]:
                    g[v] = ng
                    parent[v] = u
                    dx = ab[col + mdx]
                    dy = ab[row + mdy]
                    if dx > dy:
                        heappush(heap, (ng + straight * dx + extra * dy, -ng, v))
                    else:
                        heappush(heap, (ng + straight * dy + extra * dx, -ng, v))
            ng = gu + diagonal
            for delta, ca, cb, mdx, mdy in diagonal_moves:
                v = u + delta
                if ng < g[v] and not (blocked[v] or blocked[u + ca] or blocked[u + cb]):
                    g[v] = ng
                    parent[v] = u
                    dx = ab[col + mdx]
                    dy = ab[row + mdy]
                    if dx > dy:
                        heappush(heap, (ng + straight * dx + extra * dy, -ng, v))
                    else:
                        heappush(heap, (ng + straight * dy + extra * dx, -ng, v))
        self._suspended = None
        return Plan(PlanStatus.NO_PATH, (), None, count, 1.0, self.name)

    def _finish(self, s: int, t: int, count: int) -> Plan:
        grid = self.grid
        parent = self._parent
        ids = [t]
        u = t
        while u != s:
            u = parent[u]
            ids.append(u)
        ids.reverse()
        path = tuple(grid.cell(i) for i in ids)
        return Plan(PlanStatus.OK, path, self._g[t], count, 1.0, self.name)


def make_astar(grid: Grid) -> AStar:
    """Registry factory for ``AStar`` (it takes no options)."""
    return AStar(grid)
