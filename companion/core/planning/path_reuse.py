"""The last path a planner returned, and when it still answers the next call without a search.

A tracker re-plans every tick, usually one or two cells further along the path it was given,
while the target moves by at most a cell. The last path, advanced to the new start and moved to
the new goal, is then often still a shortest path, and proving it costs a scan of its first
cells instead of a search:

- it costs the octile distance between its ends, which no path beats on any grid; or
- it is a subpath of a path proven shortest (the goal stayed at the end or moved back onto
  the path), no cell has been freed since that proof (a free cell could open a shorter way),
  and none of its cells or corners has been blocked (blocking only raises other paths' costs);
- or, when neither holds, the last path is kept as far as it stays on an octile-distance path
  to the new goal and a short free line of octile shape completes it: again the octile
  distance, so again a shortest path.

The planner keeps its search tree as it is meanwhile and repairs it for the changes collected
here when it next searches.
"""

from __future__ import annotations

from collections.abc import Sequence

from companion.core.grid import DIAGONAL_COST, DIAGONAL_EXTRA, STRAIGHT_COST, Cell, Grid
from companion.core.planning.astar import checked_index

#: How far along the last path the new start may be (the tracker's cells per tick, generously).
MAX_ADVANCE_CELLS = 4
#: The longest line of octile shape that may replace the end of the last path.
MAX_SPLICE_CELLS = 8


def start_goal_ids(grid: Grid, start: Cell, goal: Cell) -> tuple[int, int]:
    """Padded ids of ``start`` and ``goal`` (``checked_index`` for both, in one call: a call
    the last path answers costs little more than this).

    Raises:
        ValueError: either cell lies outside the grid.
    """
    width, height = grid.width, grid.height
    sx, sy = start
    tx, ty = goal
    if not (0 <= sx < width and 0 <= sy < height and 0 <= tx < width and 0 <= ty < height):
        checked_index(grid, start, "start")
        checked_index(grid, goal, "goal")
    stride = grid.stride
    return (int(sy) + 1) * stride + int(sx) + 1, (int(ty) + 1) * stride + int(tx) + 1


class ReusedPath:
    """The last path (ids and cells, start first) with its cost and whether it is proven
    shortest; ``follow`` answers a new call from it when that provably gives a shortest path."""

    __slots__ = ("_corners", "_grid", "_straight", "cells", "cost", "ids", "shortest")

    def __init__(self, grid: Grid) -> None:
        self._grid = grid
        # The corner cells of the move ``delta``, as offsets from its source.
        self._corners = {delta: (ca, cb) for delta, _, ca, cb in grid.moves}
        self._straight = frozenset(
            delta for delta, cost, _, _ in grid.moves if cost == STRAIGHT_COST
        )
        self.ids: tuple[int, ...] = ()
        self.cells: tuple[Cell, ...] = ()
        self.cost = 0
        self.shortest = False

    def remember(
        self, ids: Sequence[int], cells: tuple[Cell, ...], cost: int, *, shortest: bool
    ) -> None:
        """Keep the path a search just returned (``shortest``: proven a shortest path)."""
        self.ids = tuple(ids)
        self.cells = cells
        self.cost = cost
        self.shortest = shortest

    def forget(self) -> None:
        """Drop the path (the planner searched, or its last call returned no path)."""
        self.ids = ()
        self.cells = ()

    def follow(
        self, s: int, t: int, changed_cells: Sequence[Cell]
    ) -> tuple[tuple[Cell, ...], int] | None:
        """The path from ``s`` to ``t`` and its cost if the last path gives a proven shortest
        one (it then becomes the last path), else None (the caller searches).

        Args:
            s: the new start's padded id, one of the last path's first
                ``MAX_ADVANCE_CELLS`` cells.
            t: the new goal's padded id: the path's end, the cell before it or one legal move
                beyond it, or any cell a short line reaches (see ``_splice``).
            changed_cells: cells whose blocked state changed since the last call.
        """
        ids = self.ids
        if len(ids) < 2 or s == t:
            return None
        try:
            first = ids.index(s, 0, MAX_ADVANCE_CELLS)
        except ValueError:
            return None
        grid = self._grid
        blocked = grid.blocked
        if blocked[s] or blocked[t]:
            return None
        shortest = self.shortest
        hits = False
        for cell in changed_cells:
            if blocked[checked_index(grid, cell, "changed cell")]:
                hits = True
            else:
                # A freed cell may open a shorter way: only the octile rule still holds.
                shortest = False
        self.shortest = shortest
        corners, straight = self._corners, self._straight
        cost = self.cost
        for i in range(first):
            cost -= STRAIGHT_COST if ids[i + 1] - ids[i] in straight else DIAGONAL_COST
        target = self._octile(s, t)
        end = ids[-1]
        last = len(ids)
        extend = t != end
        direct = True
        if extend:
            if last - first > 2 and ids[-2] == t:
                cost -= STRAIGHT_COST if end - t in straight else DIAGONAL_COST
                last -= 1
                extend = False
            elif t - end in corners:
                cost += STRAIGHT_COST if t - end in straight else DIAGONAL_COST
                ca, cb = corners[t - end]
                direct = not (blocked[end + ca] or blocked[end + cb])
            else:
                direct = False
        if direct and cost != target and (extend or not shortest):
            direct = False
        if direct and hits:
            # A blocked cell may lie on the path or on a corner of one of its moves.
            for p, q in zip(ids[first : last - 1], ids[first + 1 : last], strict=True):
                ca, cb = corners[q - p]
                if blocked[q] or blocked[p + ca] or blocked[p + cb]:
                    direct = False
                    break
        if not direct:
            return self._splice(first, t, target, hits)
        if extend:
            stride = grid.stride
            new_ids = (*ids[first:], t)
            new_cells = (*self.cells[first:], (t % stride - 1, t // stride - 1))
        else:
            new_ids, new_cells = ids[first:last], self.cells[first:last]
        self.ids, self.cells, self.cost, self.shortest = new_ids, new_cells, cost, True
        return new_cells, cost

    def _splice(
        self, first: int, t: int, target: int, hits: bool
    ) -> tuple[tuple[Cell, ...], int] | None:
        """The last path from ``ids[first]`` as far as it stays on some octile-distance path
        to ``t``, then a line of octile shape (diagonal moves first, or straight ones first) of
        at most ``MAX_SPLICE_CELLS`` to ``t``; it costs ``target``, the octile distance, so it
        is a shortest path if every move on it is legal. None when neither line is free."""
        ids = self.ids
        corners, straight = self._corners, self._straight
        blocked = self._grid.blocked
        k = first
        prefix = 0
        while k + 1 < len(ids):
            p, q = ids[k], ids[k + 1]
            step = STRAIGHT_COST if q - p in straight else DIAGONAL_COST
            if prefix + step + self._octile(q, t) != target:
                break
            if hits:
                ca, cb = corners[q - p]
                if blocked[q] or blocked[p + ca] or blocked[p + cb]:
                    break
            prefix += step
            k += 1
        stride = self._grid.stride
        a = ids[k]
        ay, ax = divmod(a, stride)
        ty, tx = divmod(t, stride)
        dx, dy = tx - ax, ty - ay
        sx = (dx > 0) - (dx < 0)
        sy = (dy > 0) - (dy < 0)
        diagonals = min(abs(dx), abs(dy))
        straights = max(abs(dx), abs(dy)) - diagonals
        if diagonals + straights > MAX_SPLICE_CELLS:
            return None
        diagonal_move = sx + sy * stride
        straight_move = sx if abs(dx) > abs(dy) else sy * stride
        for order in (
            [diagonal_move] * diagonals + [straight_move] * straights,
            [straight_move] * straights + [diagonal_move] * diagonals,
        ):
            line: list[int] = []
            u = a
            for delta in order:
                ca, cb = corners[delta]
                if blocked[u + delta] or blocked[u + ca] or blocked[u + cb]:
                    break
                u += delta
                line.append(u)
            else:
                new_ids = (*ids[first : k + 1], *line)
                new_cells = (
                    *self.cells[first : k + 1],
                    *((i % stride - 1, i // stride - 1) for i in line),
                )
                self.ids, self.cells, self.cost, self.shortest = new_ids, new_cells, target, True
                return new_cells, target
        return None

    def _octile(self, a: int, b: int) -> int:
        stride = self._grid.stride
        ay, ax = divmod(a, stride)
        by, bx = divmod(b, stride)
        dx, dy = abs(ax - bx), abs(ay - by)
        if dx > dy:
            return STRAIGHT_COST * dx + DIAGONAL_EXTRA * dy
        return STRAIGHT_COST * dy + DIAGONAL_EXTRA * dx
