"""The evasive target (``target.route.kind = "evasive"``): each step it runs for the safe place
the trackers would reach last.

PURE policy: no I/O, no clock. Once per whole step the world asks ``Evader.steer`` for the
target's path over the next step, from the TRUE map and the trackers' TRUE positions:

1. ``T(c)``: the trackers' arrival time at every cell, a multi-source geodesic Dijkstra from the
   cells of the trackers still flying, divided by their speed (the fastest one's, so the target
   never counts on a slow tracker);
2. ``O(c)``: the target's own arrival time, the same from its cell at its own speed;
3. its safe region is every cell it reaches first (``O(c) < T(c)``: its own time-weighted
   Voronoi cell; its own cell is always in it until it is caught), and the destination is the
   safe cell of largest ``T(c)``: the one the trackers would reach last, so the target's time
   margin over them once there, ``T(c) - O(c)`` plus however long it can then stay, is as large
   as the map allows. (The cell of largest ``T(c) - O(c)`` alone would be useless: against
   faster trackers it is always the target's own cell, by the triangle inequality.)
4. the target flies, at its full speed, the 8-connected shortest path (no corner cutting) from
   its cell towards that destination, one cell centre after the next.

Ties (equal arrival times, equal path lengths) are broken by a seeded random rank per cell,
drawn once from ``mission.seed``: the same mission and seed always flies the same track, and no
direction is preferred by construction. The target never leaves the map and never enters a
blocked cell: its first leg joins its position to a neighbour's centre through free cells only
(see ``_path_to``), every later leg is a legal grid move. With no tracker flying it holds.

An evasive target never escapes: there is no exit, so a chase that does not catch it ends at
``mission.max_steps`` as a timeout. Its track is not known before the run (it depends on the
trackers), so the clairvoyant bound of ``result.json`` is computed over the track it actually
flew: the earliest step a tracker knowing that track in advance could have
caught it, still a lower bound of the capture on that track (``sitl_mock.lockstep``; the
harness's bound is over the truth's track for every target).
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

from companion.core.grid import Cell, Grid
from companion.core.mission import Mission
from companion.core.strategies.geodesic import GeodesicField, geodesic_field

if TYPE_CHECKING:
    from companion.core.geometry import Point
    from sitl_mock.truth import TargetTruth, VehicleTruth

__all__ = ["EVASIVE", "Evader", "is_evasive"]

#: The ``target.route.kind`` of an evasive target.
EVASIVE = "evasive"

#: Arrival times and path lengths closer than this (steps, cells) are ties.
_TIE = 1e-9
_DIAGONAL = math.sqrt(2.0)


def is_evasive(mission: Mission) -> bool:
    """Whether the mission's target evades instead of flying a route."""
    return mission.target.route.kind == EVASIVE


class Evader:
    """The evasive target's policy for one run (see the module docstring).

    Args:
        width: map width in cells.
        height: map height in cells.
        seed: the mission's seed; it orders the tie-breaks.
        speed_cells_per_step: the target's speed.
    """

    def __init__(self, width: int, height: int, seed: int, speed_cells_per_step: float) -> None:
        rng = random.Random(seed)
        self._rank = [rng.random() for _ in range(width * height)]
        self._width = width
        self._speed = speed_cells_per_step

    @classmethod
    def for_mission(cls, mission: Mission) -> Evader:
        return cls(
            mission.map.width,
            mission.map.height,
            mission.mission.seed,
            mission.target.speed_cells_per_step,
        )

    def rank(self, cell: Cell) -> float:
        """The cell's seeded tie-break rank (lower wins)."""
        return self._rank[cell[1] * self._width + cell[0]]

    def destination(
        self, grid: Grid, target: Point, trackers: Sequence[Point], tracker_speed: float
    ) -> Cell | None:
        """The safe cell of largest ``T`` (None with no tracker: nothing to run from)."""
        found = self._destination(grid, target, trackers, tracker_speed)
        return None if found is None else found[0]

    def _destination(
        self, grid: Grid, target: Point, trackers: Sequence[Point], tracker_speed: float
    ) -> tuple[Cell, GeodesicField] | None:
        if not trackers:
            return None
        own_cell = _cell_of(target)
        chasers = geodesic_field(grid, sorted({_cell_of(p) for p in trackers}))
        own = geodesic_field(grid, [own_cell])
        best: tuple[float, float, Cell] | None = None
        own_speed = self._speed
        blocked = grid.blocked
        # padded ids: the border and every unreached cell have an infinite own distance; a
        # blocked own cell ([map.changes]) is no destination, only where the path starts
        for i, (o, c) in enumerate(zip(own.dist, chasers.dist, strict=True)):
            if o == math.inf or blocked[i]:
                continue
            # a cell no tracker can reach is safe with T infinite: as good as it gets
            t = c / tracker_speed
            cell = grid.cell(i)
            if not (o / own_speed < t or cell == own_cell):
                continue
            key = (-t, self.rank(cell), cell)
            if best is None or _before(key, best):
                best = key
        if best is None:
            return own_cell, own
        return best[2], own

    def next_path(
        self, grid: Grid, target: Point, trackers: Sequence[Point], tracker_speed: float
    ) -> list[Point]:
        """The polyline to fly this step, from ``target`` (at least the target itself: hold).

        It holds enough cell centres for a full step at the target's speed; the world flies
        only the first ``speed`` cells of it.
        """
        found = self._destination(grid, target, trackers, tracker_speed)
        if found is None:
            return [target]
        goal, own = found
        cells = self._path_to(grid, goal, own)[: math.ceil(self._speed) + 2]
        # Off its cell's centre the target heads straight for the next cell's (see _path_to).
        ahead = cells[1:] if len(cells) > 1 else cells
        return [target, *((c[0] + 0.5, c[1] + 0.5) for c in ahead)]

    def steer(self, target: TargetTruth, vehicles: Iterable[VehicleTruth], grid: Grid) -> None:
        """Give the world's target its path for the next step, from the trackers flying."""
        flying = [v for v in vehicles if v.active and not v.crashed]
        speed = max((v.speed_cells_per_step for v in flying), default=1.0)
        target.route = self.next_path(
            grid, (target.x, target.y), [(v.x, v.y) for v in flying], speed
        )
        target.leg = 1

    def _path_to(self, grid: Grid, goal: Cell, own: GeodesicField) -> list[Cell]:
        """A shortest path of legal moves from the target's cell (distance 0 in ``own``) to
        ``goal``, found backwards from the goal: each cell's predecessor is a neighbour on a
        shortest path to it, the lowest rank among equals.

        A target anywhere in cell c reaches the centre of c's neighbour n through c, n and, for
        a diagonal n, the two side cells, which a legal move needs free: so no leg ever crosses
        a blocked cell. (Only an obstacle that appears on the target itself, ``[map.changes]``,
        puts it in one: it then leaves by the shortest way, as ``geodesic_field`` spreads from
        a blocked source.)
        """
        blocked = grid.blocked
        path = [goal]
        here = grid.index(*goal)
        while own.dist[here] > _TIE:
            best: tuple[float, float, Cell] | None = None
            for delta, _cost, corner_a, corner_b in grid.moves:
                # the move prev -> here the Dijkstra made: a diagonal needs both side cells free
                if corner_a and (blocked[here + corner_a] or blocked[here + corner_b]):
                    continue
                prev = here + delta
                d_prev = own.dist[prev]  # infinite for the border and every unreached cell
                if d_prev == math.inf:
                    continue
                cell = grid.cell(prev)
                key = (d_prev + (_DIAGONAL if corner_a else 1.0), self.rank(cell), cell)
                if best is None or _before(key, best):
                    best = key
            assert best is not None  # the Dijkstra reached ``here`` from one of them
            path.append(best[2])
            here = grid.index(*best[2])
        path.reverse()
        return path


def _before(a: tuple[float, float, Cell], b: tuple[float, float, Cell]) -> bool:
    """``a`` wins over ``b``: a smaller first value beyond the tie tolerance, else the rank."""
    if a[0] < b[0] - _TIE:
        return True
    if a[0] > b[0] + _TIE:
        return False
    return (a[1], a[2]) < (b[1], b[2])


def _cell_of(p: Point) -> Cell:
    return (math.floor(p[0]), math.floor(p[1]))
