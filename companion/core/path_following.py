"""From a path of cells to the polyline a vehicle flies, and the path kept between plans.

A planner's path is a chain of cells; vehicles fly straight between waypoints. ``PathFollower``
remembers the last complete path so that a tick whose planner has not finished (or failed, or
lost the target) keeps flying it, cut before any move the belief no longer allows, and turns a
path into the next few waypoints, with line-of-sight shortcuts where they are allowed.
"""

from __future__ import annotations

import math

from companion.core.geometry import Point, cell_centre
from companion.core.grid import Cell, Grid
from companion.core.line_of_sight import shortcut

__all__ = ["PathFollower", "hold_point"]

#: How far ahead (in path cells) a shortcut may look, when shortcuts are allowed.
_SHORTCUT_LOOKAHEAD_CELLS = 40
#: The waypoints returned cover at least this many cells of travel (the next tick replans).
_MIN_HORIZON_CELLS = 4.0
#: ... and at least this many steps of travel at the vehicle's speed.
_HORIZON_STEPS = 3.0


class PathFollower:
    """The path being flown by one tracker, on its belief grid.

    Args:
        belief: the pursuer's belief grid (shared, updated by sensing).
        speed_cells_per_step: the vehicle's speed, which sets how far ahead waypoints reach.
    """

    def __init__(self, belief: Grid, speed_cells_per_step: float) -> None:
        self._belief = belief
        self._horizon_cells = max(_MIN_HORIZON_CELLS, _HORIZON_STEPS * speed_cells_per_step)
        self._last_path: tuple[Cell, ...] = ()

    def follow(self, path: tuple[Cell, ...]) -> None:
        """Fly a new path from now on (``()`` forgets the last one)."""
        self._last_path = path

    def remaining(self, own_cell: Cell) -> tuple[Cell, ...]:
        """The rest of the last path from the current cell, or () if we are not on it.

        The rest is cut before the first move the belief no longer allows: an obstacle sensed
        since the path was planned must not be flown into while the planner catches up.
        """
        try:
            index = self._last_path.index(own_cell)
        except ValueError:
            return ()
        rest = [own_cell]
        for cell in self._last_path[index + 1 :]:
            if self._belief.step_cost(rest[-1], cell) is None:
                break
            rest.append(cell)
        return tuple(rest) if len(rest) > 1 else ()

    def waypoints(
        self, path: tuple[Cell, ...], own_cell: Cell, own: Point, *, shortcut_allowed: bool
    ) -> tuple[Point, ...]:
        """The polyline to fly: path cell centres, optionally with line-of-sight shortcuts.

        Vehicles fly straight between waypoints. Straight's cell line stands for a straight
        segment, so it is flown as one (the shortcuts, on the belief grid, never cut a known or
        sensed obstacle); a grid planner's path is flown cell centre to cell centre, as in the
        paper, unless ``planners.shortcut_paths`` is on. Only the first few ticks of travel are
        returned: the next tick replans anyway.
        """
        lookahead = _SHORTCUT_LOOKAHEAD_CELLS if shortcut_allowed else 0
        if path[0] == own_cell:
            points = shortcut(self._belief, own, path, lookahead)
        else:  # displaced off the path's start (e.g. own cell blocked): go there first
            first = cell_centre(path[0])
            points = [first, *shortcut(self._belief, first, path, lookahead)]
        if not points:  # already in the goal cell: settle on its centre
            return (cell_centre(path[-1]),)
        out: list[Point] = []
        here, flown = own, 0.0
        for point in points:
            out.append(point)
            flown += math.hypot(point[0] - here[0], point[1] - here[1])
            here = point
            if flown >= self._horizon_cells:
                break
        return tuple(out)


def hold_point(x: float, y: float, width: int, height: int) -> Point:
    """Where to hold: the own position, moved onto the map (never an off-map setpoint)."""
    return (
        min(max(x, 0.0), math.nextafter(float(width), 0.0)),
        min(max(y, 0.0), math.nextafter(float(height), 0.0)),
    )
