"""Voronoi-partition pursuit (``pursuers.strategy = "voronoi"``): every tracker moves to shrink
the target's Voronoi cell.

After Z. Zhou, W. Zhang, J. Ding, H. Huang, D. M. Stipanović and C. J. Tomlin, "Cooperative
pursuit with Voronoi partitions", Automatica 72 (2016) 64-72 (docs/citations.txt), on the
tracker's belief grid with geodesic (obstacle-aware) distances instead of straight lines
(``companion.core.strategies.geodesic``):

- the target's cell is every grid cell it reaches strictly before every tracker, arrival times
  being geodesic distance over speed (at equal speeds, the paper's nearest-point partition);
  each other cell belongs to the tracker nearest to it;
- a tracker shares a boundary with the target's cell where one of its own cells is a 4-neighbour
  of one of the target's; it heads for the centroid of that shared boundary (the mean of the
  midpoints of those neighbour pairs), that is, to the target-side boundary cell whose midpoint
  is nearest the centroid (a geodesic cell's centroid can lie in an obstacle or in another's
  cell; the nearest boundary cell is on the boundary);
- a tracker that shares no boundary with it heads for the target itself, as in the paper;
- a tracker one step from capture (geodesic distance within its speed plus the capture radius)
  also heads for the target: the grid is discrete, and the last step must close the gap.

The trackers are the tracker itself and the peers of the observation. Deterministic: sources in
sysid order, ties between equal midpoints to the lowest cell ``(x, y)``. Roles: ``main`` while
heading for the target, ``support`` while heading for a boundary (its cell is the notes'
``virtual_target``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from companion.core.decision import GoalChoice, GoalNotes
from companion.core.geometry import Point
from companion.core.grid import Cell, Grid, clamp_cell, find_free_cell
from companion.core.mission import Mission
from companion.core.observation import Observation
from companion.core.strategies.geodesic import GeodesicField, geodesic_field

__all__ = ["BoundaryShare", "VoronoiPursuit", "evader_cell", "shared_boundary"]

#: The four straight neighbours: a shared boundary is a set of cell edges.
_EDGES: tuple[Cell, ...] = ((1, 0), (-1, 0), (0, 1), (0, -1))


def evader_cell(
    grid: Grid,
    target: Cell,
    trackers: Sequence[Cell],
    target_speed_cells_per_step: float,
    tracker_speed_cells_per_step: float,
) -> tuple[set[Cell], dict[Cell, int]]:
    """The target's Voronoi cell, and the owner (index in ``trackers``) of every other cell.

    Cells neither the target nor any tracker can reach are in neither.
    """
    return _partition(
        geodesic_field(grid, [target]),
        trackers,
        target_speed_cells_per_step,
        tracker_speed_cells_per_step,
    )


def _partition(
    own: GeodesicField,
    trackers: Sequence[Cell],
    target_speed_cells_per_step: float,
    tracker_speed_cells_per_step: float,
) -> tuple[set[Cell], dict[Cell, int]]:
    grid = own.grid
    chasers = geodesic_field(grid, list(trackers))
    region: set[Cell] = set()
    owners: dict[Cell, int] = {}
    # padded ids: the border and the cells nobody reaches are infinite for both
    for i, (d_target, d_tracker) in enumerate(zip(own.dist, chasers.dist, strict=True)):
        t_target = d_target / target_speed_cells_per_step
        t_tracker = d_tracker / tracker_speed_cells_per_step
        if t_target < t_tracker:
            region.add(grid.cell(i))
        elif t_tracker < math.inf:
            owners[grid.cell(i)] = chasers.owner[i]
    return region, owners


@dataclass(frozen=True, slots=True)
class BoundaryShare:
    """Where one tracker's cells touch the target's cell.

    Attributes:
        pairs: the neighbour pairs ``(target-side cell, tracker-side cell)``, sorted.
        centroid: the mean of the pairs' midpoints (cell coordinates).
        goal: the target-side cell whose midpoint is nearest the centroid.
    """

    pairs: tuple[tuple[Cell, Cell], ...]
    centroid: Point
    goal: Cell


def shared_boundary(
    region: set[Cell], owners: dict[Cell, int], tracker: int
) -> BoundaryShare | None:
    """The boundary ``tracker`` shares with the target's cell ``region``; None if none."""
    pairs = sorted(
        (inside, outside)
        for inside in region
        for dx, dy in _EDGES
        if owners.get(outside := (inside[0] + dx, inside[1] + dy)) == tracker
    )
    if not pairs:
        return None
    mids = [((a[0] + b[0]) / 2 + 0.5, (a[1] + b[1]) / 2 + 0.5) for a, b in pairs]
    cx = sum(m[0] for m in mids) / len(mids)
    cy = sum(m[1] for m in mids) / len(mids)
    _, goal = min(
        (math.hypot(m[0] - cx, m[1] - cy), pair[0]) for m, pair in zip(mids, pairs, strict=True)
    )
    return BoundaryShare(tuple(pairs), (cx, cy), goal)


class VoronoiPursuit:
    """The Voronoi-partition goal source of one tracker (see the module docstring).

    Args:
        mission: the validated mission (speeds, capture radius).
        sysid: this tracker's sysid.
        belief: the pursuer's belief grid (read only).
    """

    def __init__(self, mission: Mission, sysid: int, belief: Grid) -> None:
        self._sysid = sysid
        self._belief = belief
        self._target_speed = mission.target.speed_cells_per_step
        self._speed = mission.pursuers.speed_ratio * self._target_speed
        self._closing_cells = self._speed + mission.mission.capture_radius_cells

    def choose_goal(self, observation: Observation) -> GoalChoice:
        """Head for the shared boundary's centroid, or for the target.

        Raises:
            ValueError: the observation has no target.
        """
        target = observation.target
        if target is None:
            raise ValueError("no target to select a goal for")
        grid = self._belief
        target_cell = clamp_cell(grid, (math.floor(target.x), math.floor(target.y)))
        own = observation.own
        positions = {own.sysid: (own.x, own.y)}
        for peer in observation.peers:
            positions.setdefault(peer.sysid, (peer.x, peer.y))
        sysids = sorted(positions)
        cells = [
            clamp_cell(grid, (math.floor(positions[s][0]), math.floor(positions[s][1])))
            for s in sysids
        ]
        me = sysids.index(own.sysid)
        from_target = geodesic_field(grid, [target_cell])
        if from_target.distance(cells[me]) > self._closing_cells:
            region, owners = _partition(from_target, cells, self._target_speed, self._speed)
            share = shared_boundary(region, owners, me)
            if share is not None:
                return GoalChoice(
                    goal=self._free(share.goal),
                    role="support",
                    notes=GoalNotes(virtual_target=share.goal),
                )
        return GoalChoice(goal=self._free(target_cell), role="main")

    def _free(self, cell: Cell) -> Cell:
        found = find_free_cell(self._belief, cell)
        return found if found is not None else cell
