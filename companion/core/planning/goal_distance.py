"""The octile distance to a moving goal, as both incremental planners key their states on it.

Read off ``astar.distance_table`` with the goal's row and column kept less the table's offset,
so a goal move rebuilds nothing and ``h`` costs two list reads.
"""

from __future__ import annotations

from companion.core.grid import DIAGONAL_EXTRA, STRAIGHT_COST, Grid
from companion.core.planning.astar import distance_table


class GoalDistance:
    """``h(s, goal)`` for one grid and the current goal (a base of the planners' states)."""

    def __init__(self, grid: Grid) -> None:
        self.grid = grid
        self._goal = -1
        self._ab, self._ab_offset = distance_table(grid)
        # Goal row and column minus the table offset: |Δ| = self._ab[row - self._goal_row].
        self._goal_row = self._goal_col = 0

    @property
    def goal_id(self) -> int:
        """The target's state id."""
        return self._goal

    def ab_table(self) -> tuple[list[int], int, int]:
        """The distance table and the goal's row and column minus its offset."""
        return self._ab, self._goal_row, self._goal_col

    def h_of(self, s: int) -> int:
        """The octile heuristic from ``s`` to the goal."""
        return self._h(s)

    def _set_goal(self, goal: int) -> None:
        self._goal = goal
        goal_row, goal_col = divmod(goal, self.grid.stride)
        self._goal_row = goal_row - self._ab_offset
        self._goal_col = goal_col - self._ab_offset

    def _h(self, s: int) -> int:
        row, col = divmod(s, self.grid.stride)
        dx, dy = self._ab[col - self._goal_col], self._ab[row - self._goal_row]
        if dx > dy:
            return STRAIGHT_COST * dx + DIAGONAL_EXTRA * dy
        return STRAIGHT_COST * dy + DIAGONAL_EXTRA * dx
