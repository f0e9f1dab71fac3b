"""Geodesic (obstacle-aware) distances on a ``Grid``: a float multi-source Dijkstra.

Moves are the grid's eight (no corner cutting), costing 1 cell straight and sqrt(2) diagonally,
so a distance is the length of the shortest 8-connected path between cell centres. Every
source starts at 0; each reached cell remembers which source got there first (``owner``),
ties going to the source listed first. A source on a blocked cell is still expanded (a sighting
inside a cell the belief holds blocked must not leave the field empty), but no path enters a
blocked cell.

Used by the Voronoi strategy (``companion.core.strategies.voronoi``) on a tracker's belief and
by the mock's evasive target (``sitl_mock.evasion``) on the true map.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

from companion.core.grid import Cell, Grid

__all__ = ["GeodesicField", "geodesic_field"]

_DIAGONAL_CELLS = math.sqrt(2.0)


@dataclass(frozen=True, slots=True)
class GeodesicField:
    """Distances (cells) from the nearest source to every padded cell id, and its owner.

    Attributes:
        grid: the grid it was computed on (read only).
        dist: per padded cell id, the distance in cells (``math.inf`` where unreached).
        owner: per padded cell id, the index in ``sources`` of the nearest source (-1 unreached).
    """

    grid: Grid
    dist: list[float]
    owner: list[int]

    def distance(self, cell: Cell) -> float:
        """Distance to ``cell`` in cells (``math.inf`` off the map or unreached)."""
        if not self.grid.in_bounds(cell):
            return math.inf
        return self.dist[self.grid.index(*cell)]

    def owner_of(self, cell: Cell) -> int:
        """The nearest source's index for ``cell`` (-1 off the map or unreached)."""
        if not self.grid.in_bounds(cell):
            return -1
        return self.owner[self.grid.index(*cell)]


def geodesic_field(grid: Grid, sources: Sequence[Cell]) -> GeodesicField:
    """Multi-source Dijkstra from ``sources`` (cells on the map) over the whole grid.

    Raises:
        ValueError: a source is off the map.
    """
    size = len(grid.blocked)
    dist = [math.inf] * size
    owner = [-1] * size
    heap: list[tuple[float, int, int]] = []
    for k, cell in enumerate(sources):
        if not grid.in_bounds(cell):
            raise ValueError(f"source {cell} is off the {grid.width}x{grid.height} map")
        i = grid.index(*cell)
        if owner[i] == -1:
            dist[i] = 0.0
            owner[i] = k
            heap.append((0.0, k, i))
    heapq.heapify(heap)
    blocked = grid.blocked
    moves = [
        (delta, _DIAGONAL_CELLS if corner_a else 1.0, corner_a, corner_b)
        for delta, _cost, corner_a, corner_b in grid.moves
    ]
    while heap:
        d, k, u = heapq.heappop(heap)
        if d > dist[u] or owner[u] != k:
            continue
        for delta, cost, corner_a, corner_b in moves:
            v = u + delta
            if blocked[v]:
                continue
            # a diagonal needs both side cells free; a straight move's "corners" are u itself,
            # which may be a blocked source
            if corner_a and (blocked[u + corner_a] or blocked[u + corner_b]):
                continue
            nd = d + cost
            # Strictly shorter wins; an equal distance goes to the lower source index.
            if nd < dist[v] - 1e-12 or (abs(nd - dist[v]) <= 1e-12 and k < owner[v]):
                dist[v] = nd
                owner[v] = k
                heapq.heappush(heap, (nd, k, v))
    return GeodesicField(grid, dist, owner)
