"""Whole-map grid distances (Dijkstra) and the clairvoyant capture bound.

Used for analysis, not for flying: the clairvoyant bound is the earliest step at which any
tracker could possibly catch the target if it knew the target's whole route in advance and the
true map, flying shortest any-angle paths (``companion.core.any_angle``) at full speed. It is a
true lower bound of every capture the simulator can produce, so capture efficiency = caught
step / bound is never below 1.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from companion.core.any_angle import FlyableMap
from companion.core.geometry import Point, cell_centre
from companion.core.grid import INFINITE_COST, Cell, Grid

#: Slack on the time test (cells): float rounding must not push a reachable point past the bound.
_TOLERANCE_CELLS = 1e-7
#: Maps whose visibility graph and corner distances are kept between bounds. A sweep computes
#: the bound of hundreds of runs on a few maps from a few starts, and the corner distances are
#: most of a bound's cost; the kept values are the ones a fresh computation would give.
_FLYABLE_CACHE_SIZE = 16
_flyable_cache: dict[bytes, tuple[FlyableMap, dict[Point, NDArray[np.float64]]]] = {}


def distance_field(grid: Grid, source: Cell) -> list[int]:
    """Cost from ``source`` to every padded cell id (``INFINITE_COST`` where unreachable)."""
    dist = [INFINITE_COST] * len(grid.blocked)
    if grid.is_blocked(source):
        return dist
    start = grid.index(*source)
    dist[start] = 0
    heap = [(0, start)]
    blocked = grid.blocked
    moves = grid.moves
    while heap:
        d, u = heapq.heappop(heap)
        if d != dist[u]:
            continue
        for delta, cost, corner_a, corner_b in moves:
            v = u + delta
            if blocked[v] or blocked[u + corner_a] or blocked[u + corner_b]:
                continue
            nd = d + cost
            if nd < dist[v]:
                dist[v] = nd
                heapq.heappush(heap, (nd, v))
    return dist


def clairvoyant_bound_steps(
    grid: Grid,
    starts: Mapping[int, Cell],
    speeds_cells_per_step: Mapping[int, float],
    target_track: Sequence[tuple[float, float]],
    capture_radius_cells: float,
    *,
    target_speed_cells_per_step: float | None = None,
) -> float | None:
    """Earliest step k at which some tracker could catch the target; None if none can in time.

    ``target_track[k]`` is the target's position at step k (its whole route, known in advance);
    tracker ``i`` starts at its cell's centre and flies at most ``speeds_cells_per_step[i]`` per
    step on ``grid`` (the true map). A capture during step k happens at some time t in (k-1, k]
    with the tracker within ``capture_radius_cells`` r of the target, which is then at most
    ``v_T (k - t)`` from ``target_track[k]`` (v_T: ``target_speed_cells_per_step``, by default
    the longest step of the track). So step k is possible for tracker i only if it can reach
    some point q within ``R = r + v_T`` of ``T = target_track[k]`` having flown at most
    ``v_i k + max(0, v_T - v_i)``, and the bound is the smallest such k >= 1:

    - if no obstacle meets the disk of radius R around T: ``D_i(T) - r``, with ``D_i`` the
      shortest flyable distance (any angle, true obstacles; ``FlyableMap.distance``);
    - otherwise the smaller of: the least ``D_i(u) + |u - T| - r`` over the start and corners u
      whose line towards T is clear up to R from T (the last leg points at T), and the least
      distance to a point of an obstacle edge within R of T (the last leg ends on an obstacle),
      bounded below through the edge's two end points.

    Each case only loosens the need, so the result never exceeds a real capture step.
    """
    if not target_track or not starts:
        return None
    flyable, corner_cache = _flyable_map(grid)
    track = np.asarray(target_track, dtype=np.float64)
    if target_speed_cells_per_step is None:
        steps = np.diff(track, axis=0)
        target_speed_cells_per_step = float(np.hypot(steps[:, 0], steps[:, 1]).max(initial=0.0))
    outer = capture_radius_cells + target_speed_cells_per_step
    trackers = [
        _Tracker(flyable, cell_centre(cell), speeds_cells_per_step[sysid], corner_cache)
        for sysid, cell in sorted(starts.items())
        if grid.is_free(cell)
    ]
    for k in range(1, len(track)):
        point = (float(track[k, 0]), float(track[k, 1]))
        edges: list[_EdgeNearTarget] | None = None
        for tracker in trackers:
            budget = (
                tracker.speed * k
                + max(0.0, target_speed_cells_per_step - tracker.speed)
                + _TOLERANCE_CELLS
            )
            if tracker.closest_bound(point) - outer > budget:
                continue  # nothing within R of the target can be reached: the cheap test
            if edges is None:
                edges = _edges_near(grid, point, outer)
            if tracker.can_reach(point, edges, capture_radius_cells, outer, budget):
                return float(k)
    return None


def _flyable_map(grid: Grid) -> tuple[FlyableMap, dict[Point, NDArray[np.float64]]]:
    """The grid's ``FlyableMap`` and its corner distances by start, kept per occupancy."""
    key = f"{grid.width}x{grid.height}:".encode() + bytes(grid.blocked)
    entry = _flyable_cache.pop(key, None)
    if entry is None:
        entry = (FlyableMap(grid), {})
        if len(_flyable_cache) >= _FLYABLE_CACHE_SIZE:
            del _flyable_cache[next(iter(_flyable_cache))]  # the least recently used
    _flyable_cache[key] = entry
    return entry


@dataclass(frozen=True, slots=True)
class _EdgeNearTarget:
    """An obstacle edge facing free space: its end points and the part of it within R, as
    fractions of the way from ``end_a`` to ``end_b``."""

    end_a: Point
    end_b: Point
    lam_lo: float
    lam_hi: float


def _edges_near(grid: Grid, point: Point, radius: float) -> list[_EdgeNearTarget]:
    """Edges between a blocked (or off-map) cell and a free cell that come within ``radius``."""
    px, py = point
    edges: list[_EdgeNearTarget] = []
    xs = range(math.floor(px - radius) - 1, math.floor(px + radius) + 2)
    ys = range(math.floor(py - radius) - 1, math.floor(py + radius) + 2)
    for cx, cy in itertools.product(xs, ys):
        if not grid.is_blocked((cx, cy)):
            continue
        # The four sides as (fixed coordinate, is_vertical, free neighbour).
        for fixed, vertical, neighbour in (
            (cy, False, (cx, cy - 1)),
            (cy + 1, False, (cx, cy + 1)),
            (cx, True, (cx - 1, cy)),
            (cx + 1, True, (cx + 1, cy)),
        ):
            if grid.is_blocked(neighbour):
                continue
            across = (px - fixed) if vertical else (py - fixed)
            half = radius * radius - across * across
            if half < 0:
                continue
            h = math.sqrt(half)
            along = (py - cy) if vertical else (px - cx)
            lam_lo, lam_hi = max(0.0, along - h), min(1.0, along + h)
            if lam_lo > lam_hi:
                continue
            if vertical:
                a, b = (float(fixed), float(cy)), (float(fixed), float(cy + 1))
            else:
                a, b = (float(cx), float(fixed)), (float(cx + 1), float(fixed))
            edges.append(_EdgeNearTarget(a, b, lam_lo, lam_hi))
    return edges


class _Tracker:
    """One tracker's distances: to every corner once, to lattice points on demand."""

    def __init__(
        self,
        flyable: FlyableMap,
        start: Point,
        speed: float,
        corner_cache: dict[Point, NDArray[np.float64]],
    ) -> None:
        self.flyable = flyable
        self.start = start
        self.speed = speed
        if start not in corner_cache:
            distances = flyable.corner_distances(start)
            distances.setflags(write=False)
            corner_cache[start] = distances
        self.corner_dist = corner_cache[start]
        self._places = np.vstack([flyable.corners, np.asarray(start)[None, :]])
        self._dist = np.append(self.corner_dist, 0.0)
        self._lattice: dict[Point, float] = {}

    def closest_bound(self, point: Point) -> float:
        """A cheap lower bound of the distance to ``point``, line of sight ignored."""
        d = self._places - np.asarray(point)
        return float((self._dist + np.hypot(d[:, 0], d[:, 1])).min())

    def lattice_distance(self, point: Point) -> float:
        if point not in self._lattice:
            self._lattice[point] = self.flyable.distance(self.start, self.corner_dist, point)
        return self._lattice[point]

    def can_reach(
        self,
        point: Point,
        edges: Sequence[_EdgeNearTarget],
        radius: float,
        outer: float,
        budget: float,
    ) -> bool:
        limit = budget + radius
        if not edges:
            return (
                self.flyable.nearest_via(self.start, self.corner_dist, point, limit=limit) <= limit
            )
        towards = self.flyable.nearest_via(
            self.start, self.corner_dist, point, limit=limit, sight_radius=outer
        )
        if towards <= limit:
            return True
        for edge in edges:
            # D(q) >= D(end) - |end - q| along the edge; the least over the part within R.
            da, db = self.lattice_distance(edge.end_a), self.lattice_distance(edge.end_b)
            if not (math.isfinite(da) or math.isfinite(db)):
                continue
            lam = min(max((da - db + 1.0) / 2.0, edge.lam_lo), edge.lam_hi)
            if max(da - lam, db - (1.0 - lam)) <= budget:
                return True
        return False
