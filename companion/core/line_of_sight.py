"""Line of sight on the belief grid: may a vehicle fly straight from one point to another?

Vehicles fly straight lines between waypoints, so a path of cells can be flown as a shorter
polyline when the straight segment between two of its points touches no blocked cell. The test
is conservative: a segment that only grazes a blocked cell's edge or corner counts as blocked,
so a vehicle with a little tracking error still clears the obstacle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from companion.core.geometry import Point, cell_centre
from companion.core.grid import Cell, Grid

#: Margin in cells around the segment; covers float rounding and a little tracking error.
_MARGIN = 1e-6


def segment_clear(grid: Grid, a: Point, b: Point, margin_cells: float = _MARGIN) -> bool:
    """Whether the closed segment a–b (in cells) meets no blocked or off-map cell."""
    (x0, y0), (x1, y1) = (a, b) if a[0] <= b[0] else (b, a)
    first_col = math.floor(x0 - margin_cells)
    last_col = math.floor(x1 + margin_cells)
    dx = x1 - x0
    for cx in range(first_col, last_col + 1):
        if dx <= 1e-12:
            lo, hi = min(y0, y1), max(y0, y1)
        else:
            xa = max(float(cx), x0)
            xb = min(float(cx + 1), x1)
            ya = y0 + (xa - x0) * (y1 - y0) / dx
            yb = y0 + (xb - x0) * (y1 - y0) / dx
            lo, hi = min(ya, yb), max(ya, yb)
        for cy in range(math.floor(lo - margin_cells), math.floor(hi + margin_cells) + 1):
            if grid.is_blocked((cx, cy)):
                return False
    return True


def shortcut(
    grid: Grid, start: Point, path: Sequence[Cell], lookahead_cells: int = 40
) -> list[Point]:
    """Turn a cell path into a polyline of cell centres with line-of-sight shortcuts.

    From the current point, jump to the furthest of the next ``lookahead_cells`` path cells
    whose centre is in sight, and repeat. The first point of ``path`` is the start cell, which
    is skipped. The result never crosses a cell the path did not allow.
    """
    centres = [cell_centre(c) for c in path[1:]]
    if not centres:
        return []
    out: list[Point] = []
    here = start
    i = 0
    while i < len(centres):
        best = i  # the next cell centre is always reachable: it is a legal move away
        for j in range(min(len(centres) - 1, i + lookahead_cells), i, -1):
            if segment_clear(grid, here, centres[j]):
                best = j
                break
        out.append(centres[best])
        here = centres[best]
        i = best + 1
    return out
