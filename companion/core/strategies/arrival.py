"""When a tracker could be at a point: geodesic arrival times on its belief grid, in steps.

A tracker flies any-angle lines through cells it believes free, so where the straight segment
to a point is clear its arrival time is the segment's length over its speed. Where it is not,
the time comes from a grid distance field (8-connected Dijkstra, ``companion.core.distance``)
from the tracker's cell, computed once and only when a blocked line needs it. An 8-connected
path is never shorter than the any-angle one (up to ~8 % longer on a straight stretch, some
more round a corner), so a blocked-line time errs on the late side: an aim chosen with it is
reached in time or early.
"""

from __future__ import annotations

import math

from companion.core.distance import distance_field
from companion.core.geometry import Point, cell_centre
from companion.core.grid import INFINITE_COST, STRAIGHT_COST, Cell, Grid, find_free_cell
from companion.core.line_of_sight import segment_clear

__all__ = ["ArrivalTimes"]


class ArrivalTimes:
    """One tracker's arrival times, in steps, to points of the map.

    Args:
        belief: the tracker's belief grid (read only; do not change it while this lives).
        position: the tracker's position in cells.
        speed_cells_per_step: its speed (> 0).
    """

    def __init__(self, belief: Grid, position: Point, speed_cells_per_step: float) -> None:
        if not (math.isfinite(speed_cells_per_step) and speed_cells_per_step > 0):
            raise ValueError(f"speed must be positive, got {speed_cells_per_step}")
        self.belief = belief
        self.position = position
        self.speed_cells_per_step = speed_cells_per_step
        self._field: list[int] | None = None
        self._start: Point = position

    def steps_to(self, point: Point) -> float:
        """Steps to fly to ``point``; ``math.inf`` when the belief has no way there."""
        if not (0.0 <= point[0] < self.belief.width and 0.0 <= point[1] < self.belief.height):
            return math.inf
        if segment_clear(self.belief, self.position, point):
            return math.dist(self.position, point) / self.speed_cells_per_step
        cell = (math.floor(point[0]), math.floor(point[1]))
        if self.belief.is_blocked(cell):
            return math.inf
        field = self._distance_field()
        cost = field[self.belief.index(*cell)]
        if cost >= INFINITE_COST:
            return math.inf
        # The field runs between cell centres: add the legs from the position to its start
        # cell's centre and from the point's cell centre to the point.
        legs = math.dist(self.position, self._start) + math.dist(cell_centre(cell), point)
        return (cost / STRAIGHT_COST + legs) / self.speed_cells_per_step

    def _distance_field(self) -> list[int]:
        if self._field is None:
            own = (math.floor(self.position[0]), math.floor(self.position[1]))
            own = (
                min(max(own[0], 0), self.belief.width - 1),
                min(max(own[1], 0), self.belief.height - 1),
            )
            start: Cell | None = (
                own if self.belief.is_free(own) else find_free_cell(self.belief, own)
            )
            if start is None:
                self._field = [INFINITE_COST] * len(self.belief.blocked)
            else:
                self._start = cell_centre(start)
                self._field = distance_field(self.belief, start)
        return self._field
