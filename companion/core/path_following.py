"""From a path of cells to the polyline a vehicle flies, and the path kept between plans.

A planner's path is a chain of cells; vehicles fly straight between waypoints. ``PathFollower``
remembers the last complete path so that a tick whose planner has not finished (or failed, or
lost the target) keeps flying it, cut before any move the belief no longer allows, and turns a
path into the next few waypoints.

How a path is flown (``planners.path_following``):

* ``any_angle`` (default): from the current point, jump to the furthest of the next path cells
  whose centre is in sight, and repeat. In sight means that every cell within
  ``SHORTCUT_CLEARANCE_CELLS`` of the segment is *known* free (``companion.core.known_free``):
  the belief's unsensed cells are free for planning, never for cutting a corner through them.
  With nothing in sight the next cell centre is flown to, as a cell-by-cell flight would, but
  only when that move, too, touches known-free cells alone: any-angle flight never enters a
  cell its tracker has not seen (or been told is) free. Where its knowledge ends it stops, just
  short of the first cell it has not seen, so that its sensor sees into it on the next tick.
* ``cell_centres``: a grid planner's path is flown cell centre to cell centre (the paper's
  planners move on the grid), whether or not its tracker has seen those cells. Straight's line
  stands for a straight segment, so it is flown with the same shortcuts in both modes.
"""

from __future__ import annotations

import math
from typing import get_args

from companion.core.geometry import Point, cell_centre
from companion.core.grid import Cell, Grid
from companion.core.known_free import KnownFree
from companion.core.mission_sections import PathFollowing

__all__ = ["PATH_FOLLOWING_MODES", "PathFollower", "from_where_it_sensed", "hold_point"]

PATH_FOLLOWING_MODES: tuple[PathFollowing, ...] = get_args(PathFollowing)

#: How far ahead (in path cells) a shortcut may look.
_SHORTCUT_LOOKAHEAD_CELLS = 40
#: Where any-angle flight reaches a cell it has not seen, it stops this far short of it (cells):
#: close enough for the shortest sensor to see into that cell on the next tick.
_EDGE_MARGIN_CELLS = 0.05
#: Bisection steps that find the edge of the known-free cells along a leg.
_EDGE_BISECTIONS = 24
#: The waypoints returned cover at least this many cells of travel (the next tick replans).
_MIN_HORIZON_CELLS = 4.0
#: ... and at least this many steps of travel at the vehicle's speed.
_HORIZON_STEPS = 3.0


class PathFollower:
    """The path being flown by one tracker, on its belief grid.

    Args:
        belief: the pursuer's belief grid (shared, updated by sensing).
        known_free: the pursuer's known-free record over that belief.
        speed_cells_per_step: the vehicle's speed, which sets how far ahead waypoints reach.
        mode: ``"any_angle"`` or ``"cell_centres"`` (module docstring).

    Raises:
        ValueError: an unknown mode.
    """

    def __init__(
        self,
        belief: Grid,
        known_free: KnownFree,
        speed_cells_per_step: float,
        mode: PathFollowing = "any_angle",
    ) -> None:
        if mode not in PATH_FOLLOWING_MODES:
            raise ValueError(
                f"unknown path following {mode!r}, expected one of {PATH_FOLLOWING_MODES}"
            )
        self._belief = belief
        self._known_free = known_free
        self.mode = mode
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
        self, path: tuple[Cell, ...], own_cell: Cell, own: Point, *, straight_line: bool
    ) -> tuple[Point, ...]:
        """The polyline to fly along ``path``: its next few ticks of travel.

        Args:
            path: the path, starting at the cell planned from.
            own_cell: the cell the vehicle is in.
            own: the vehicle's position.
            straight_line: the path is Straight's line (shortcuts in every mode).

        Only the first few ticks of travel are returned: the next tick replans anyway.
        """
        any_angle = self.mode == "any_angle"
        lookahead = _SHORTCUT_LOOKAHEAD_CELLS if straight_line or any_angle else 0
        known = self._known_free
        centres = [cell_centre(c) for c in path[1:]]
        out: list[Point] = []
        here = own
        if path[0] != own_cell:  # displaced off the path's start (e.g. own cell blocked)
            here = cell_centre(path[0])
            out.append(here)
        if not centres:  # already in the goal cell: settle on its centre
            return (out[0],) if out else (cell_centre(path[-1]),)
        flown = math.hypot(here[0] - own[0], here[1] - own[1])
        i = 0
        while i < len(centres) and flown < self._horizon_cells:
            best = self._furthest_in_sight(here, path, centres, i, lookahead)
            if best is None:
                # the next centre, a legal move on the belief; any-angle flight takes it only
                # through cells known free, and otherwise flies up to where its knowledge ends
                if any_angle and not known.corridor_clear(here, centres[i], 0.0):
                    edge = self._edge_of_knowledge(here, centres[i])
                    if edge is not None:
                        out.append(edge)
                    break
                best = i
            point = centres[best]
            out.append(point)
            flown += math.hypot(point[0] - here[0], point[1] - here[1])
            here = point
            i = best + 1
        if not out:  # at the edge of what it knows already: hold until the sensor sees on
            return (own,)
        return tuple(out)

    def _edge_of_knowledge(self, here: Point, target: Point) -> Point | None:
        """The furthest point toward ``target`` that keeps the leg from ``here`` on known-free
        cells, ``_EDGE_MARGIN_CELLS`` short of the first cell that is not; None when that is
        not beyond ``here``. A prefix of a clear leg is clear, so bisection finds it."""
        known = self._known_free
        length = math.hypot(target[0] - here[0], target[1] - here[1])
        lo, hi = 0.0, 1.0
        for _ in range(_EDGE_BISECTIONS):
            mid = (lo + hi) / 2
            point = (here[0] + mid * (target[0] - here[0]), here[1] + mid * (target[1] - here[1]))
            if known.corridor_clear(here, point, 0.0):
                lo = mid
            else:
                hi = mid
        stop = lo - _EDGE_MARGIN_CELLS / length
        if stop <= 0.0:
            return None
        return (here[0] + stop * (target[0] - here[0]), here[1] + stop * (target[1] - here[1]))

    def _furthest_in_sight(
        self, here: Point, path: tuple[Cell, ...], centres: list[Point], i: int, lookahead: int
    ) -> int | None:
        """Index of the furthest centre after ``i`` (up to ``lookahead`` on) in sight of
        ``here``, None when none is."""
        known = self._known_free
        for j in range(min(len(centres) - 1, i + lookahead), i, -1):
            # a centre in a cell not known free cannot be in sight: skip the corridor test
            if known.is_known_free(path[j + 1]) and known.corridor_clear(here, centres[j]):
                return j
        return None


def from_where_it_sensed(own: Point, waypoints: tuple[Point, ...]) -> tuple[Point, ...]:
    """The waypoints a live vehicle is given: first back toward ``own``, where it was when it
    sensed and the decision was made, then the decision's waypoints.

    Every leg was checked from ``own``, but a real vehicle has flown on by the time the setpoint
    arrives (a tick's latency, more on a loaded machine), and a straight line from where it is
    now may cut a corner the checked leg did not. The waypoint follower passes ``own`` as soon
    as the vehicle is within its acceptance radius of it, so with a small lag this costs
    nothing, and with a large one the vehicle flies back over ground it has just covered
    instead of into a cell nobody checked. (The lockstep's vehicles are exactly at ``own``.)
    """
    if not waypoints or waypoints[0] == own:
        return waypoints
    return (own, *waypoints)


def hold_point(x: float, y: float, width: int, height: int) -> Point:
    """Where to hold: the own position, moved onto the map (never an off-map setpoint)."""
    return (
        min(max(x, 0.0), math.nextafter(float(width), 0.0)),
        min(max(y, 0.0), math.nextafter(float(height), 0.0)),
    )
