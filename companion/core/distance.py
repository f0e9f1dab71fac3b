"""Whole-map shortest-path distances (Dijkstra) and the clairvoyant capture bound.

Used for analysis, not for flying: the clairvoyant bound is the earliest step at which any
tracker could possibly catch the target if it knew the target's whole route in advance and the
true map. Capture efficiency = caught step / bound.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping, Sequence

from companion.core.grid import INFINITE_COST, STRAIGHT_COST, Cell, Grid

#: The most an 8-connected path can exceed the straight line it follows: at slope 1:2 the octile
#: length is (1 + (√2 - 1) / 2) / cos(atan(1/2)) ≈ 1.0824 times the Euclidean length. Trackers
#: fly continuous lines, so a grid distance divided by this is still a lower bound.
OCTILE_STRETCH = 1.0824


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
) -> float | None:
    """Earliest step k at which some tracker could be within capture range of the target.

    For each step k of the target's known track, a tracker ``i`` could be there in time when
    ``(D_i(k) - capture_radius) / speed_i <= k``, where ``D_i(k)`` is a lower bound of the
    shortest flyable distance from its start to the target's position at step k: the larger of
    the straight-line distance and the true-map grid distance divided by ``OCTILE_STRETCH``
    (trackers fly any-angle lines, not only grid moves). The bound is the smallest such k; None
    if no tracker can make it before the track ends.
    """
    fields = {sysid: distance_field(grid, cell) for sysid, cell in starts.items()}
    for k, (tx, ty) in enumerate(target_track):
        cell = (math.floor(tx), math.floor(ty))
        if not grid.in_bounds(cell):
            continue
        idx = grid.index(*cell)
        for sysid, field in fields.items():
            d = field[idx]
            if d >= INFINITE_COST:
                continue
            sx, sy = starts[sysid]
            straight = math.hypot(tx - (sx + 0.5), ty - (sy + 0.5))
            flyable = max(straight, d / STRAIGHT_COST / OCTILE_STRETCH)
            need = max(0.0, flyable - capture_radius_cells)
            if need / speeds_cells_per_step[sysid] <= k:
                return float(k)
    return None
