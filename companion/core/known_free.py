"""The cells one tracker knows to be free, and the corridor test its shortcuts must pass.

A tracker's belief grid treats every cell it has not sensed as free: right for planning (paper
§5.1, optimistic D* Lite), wrong for flying a straight line through it. A shortcut may only cross
cells the tracker *knows* are free:

* **the prior map**: the cells of open and known areas outside the known obstacles (open areas
  have no obstacles, a known area's are all given; see ``companion.core.mission_maps``);
* **its own sensor**: the cells a range ray crossed before its hit, or within range without one
  (``companion.core.sensing.free_cells_from_rays``). A cell no ray crossed stays unknown,
  however close it is: the record holds what was seen, never what lies between two rays.

A cell later sensed or reported blocked leaves the record, and a cell blocked in the belief never
counts as free, whatever the record says.

The record is a padded ``bytearray`` laid out like the belief grid's (``Grid.index``), so the
corridor test reads both with one index and no bounds check.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np

from companion.core.grid import Cell, Grid

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from companion.core.geometry import Point

__all__ = ["SHORTCUT_CLEARANCE_CELLS", "KnownFree"]

#: How far a shortcut keeps from every cell not known free, in cells. Zero would already keep
#: the line off unseen cells in the lockstep (it flies the segment exactly); the margin covers
#: live flight, where a vehicle turns for its next waypoint once within the setpoint follower's
#: acceptance radius (0.35 cells, ``companion.protocol.setpoint``) and so flies up to that far
#: from the planned polyline. It stays under half a cell, so a line through the centres of a
#: corridor one cell wide is still allowed.
SHORTCUT_CLEARANCE_CELLS = 0.35
#: Extra width on the corridor so that touching a cell's edge or corner counts as entering it
#: (the world's collision test counts a corner touch as entering the cells around it).
_TOUCH_CELLS = 1e-9


class KnownFree:
    """One tracker's record of known-free cells, on top of its belief grid.

    Args:
        belief: the tracker's belief grid (read, never written).
        prior_free: ``(height, width)`` bool indexed ``[y, x]``, the cells the prior map says
            are free; None when the tracker has no map (the OPP baseline).

    Raises:
        ValueError: ``prior_free`` has the wrong shape.
    """

    __slots__ = ("_belief", "_free")

    def __init__(self, belief: Grid, prior_free: NDArray[np.bool_] | None = None) -> None:
        self._belief = belief
        padded = np.zeros((belief.height + 2, belief.stride), dtype=np.uint8)
        if prior_free is not None:
            prior = np.asarray(prior_free, dtype=bool)
            if prior.shape != (belief.height, belief.width):
                raise ValueError(
                    f"prior_free has shape {prior.shape}, expected (height, width) = "
                    f"{(belief.height, belief.width)}"
                )
            padded[1:-1, 1:-1] = prior
        self._free = bytearray(padded.tobytes())

    def mark_seen_free(self, cells: Iterable[Cell]) -> None:
        """Our own sensor saw these cells free (cells off the map are ignored)."""
        belief, free = self._belief, self._free
        # Bounds and padded ids inlined: a lockstep tick marks every cell of 72 rays.
        width, height, stride = belief.width, belief.height, belief.stride
        for x, y in cells:
            if 0 <= x < width and 0 <= y < height:
                free[(y + 1) * stride + x + 1] = 1

    def forget(self, cells: Iterable[Cell]) -> None:
        """These cells were sensed or reported blocked: no longer known free."""
        belief, free = self._belief, self._free
        for cell in cells:
            if belief.in_bounds(cell):
                free[belief.index(*cell)] = 0

    def is_known_free(self, cell: Cell) -> bool:
        """Whether the cell is on the map, in the record and not blocked in the belief."""
        belief = self._belief
        if not belief.in_bounds(cell):
            return False
        i = belief.index(*cell)
        return bool(self._free[i]) and not belief.blocked[i]

    def to_array(self) -> NDArray[np.bool_]:
        """The known-free cells as a ``(height, width)`` bool array indexed ``[y, x]``."""
        belief = self._belief
        free = np.frombuffer(bytes(self._free), dtype=np.uint8).reshape(-1, belief.stride)
        blocked = np.frombuffer(bytes(belief.blocked), dtype=np.uint8).reshape(-1, belief.stride)
        known: NDArray[np.bool_] = ((free == 1) & (blocked == 0))[1:-1, 1:-1]
        return known

    def corridor_clear(
        self, a: Point, b: Point, clearance_cells: float = SHORTCUT_CLEARANCE_CELLS
    ) -> bool:
        """Whether every cell within ``clearance_cells`` of the closed segment a–b is known free.

        A cell counts when its closed square comes within the clearance (touching it at an edge
        or a corner counts). Column by column, the candidates are the cells meeting the y-range
        of the segment's points whose x lies within the clearance of the column (the segment
        swept by a square, which holds the round corridor); a candidate not known free is then
        measured exactly, so only cells really within the clearance refuse the segment.
        """
        (x0, y0), (x1, y1) = (a, b) if a[0] <= b[0] else (b, a)
        c = clearance_cells + _TOUCH_CELLS
        belief, free = self._belief, self._free
        blocked, stride = belief.blocked, belief.stride
        first_col, last_col = math.floor(x0 - c), math.floor(x1 + c)
        dx, dy = x1 - x0, y1 - y0
        for cx in range(first_col, last_col + 1):
            if dx <= 1e-12:
                lo, hi = min(y0, y1), max(y0, y1)
            else:
                xa = max(x0, cx - c)
                xb = min(x1, cx + 1 + c)
                ya = y0 + (xa - x0) * dy / dx
                yb = y0 + (xb - x0) * dy / dx
                lo, hi = min(ya, yb), max(ya, yb)
            for cy in range(math.floor(lo - c), math.floor(hi + c) + 1):
                on_map = 0 <= cx < belief.width and 0 <= cy < belief.height
                i = (cy + 1) * stride + cx + 1
                if on_map and free[i] and not blocked[i]:
                    continue
                if _segment_square_distance(x0, y0, x1, y1, cx, cy) <= c:
                    return False
        return True


def _segment_square_distance(x0: float, y0: float, x1: float, y1: float, cx: int, cy: int) -> float:
    """Euclidean distance between the segment and cell (cx, cy)'s closed unit square."""
    if _segment_meets_square(x0, y0, x1, y1, cx, cy):
        return 0.0
    # Disjoint convex sets: the closest pair has an endpoint of the segment or a square corner.
    best = min(_point_square_distance(x0, y0, cx, cy), _point_square_distance(x1, y1, cx, cy))
    for px, py in ((cx, cy), (cx + 1, cy), (cx, cy + 1), (cx + 1, cy + 1)):
        best = min(best, _point_segment_distance(px, py, x0, y0, x1, y1))
    return best


def _segment_meets_square(x0: float, y0: float, x1: float, y1: float, cx: int, cy: int) -> bool:
    """Liang–Barsky: whether some point of the segment lies in the closed square."""
    t0, t1 = 0.0, 1.0
    dx, dy = x1 - x0, y1 - y0
    for p, q in ((-dx, x0 - cx), (dx, cx + 1 - x0), (-dy, y0 - cy), (dy, cy + 1 - y0)):
        if p == 0.0:
            if q < 0.0:
                return False
            continue
        t = q / p
        if p < 0.0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return False
    return True


def _point_square_distance(x: float, y: float, cx: int, cy: int) -> float:
    ex = max(cx - x, 0.0, x - (cx + 1))
    ey = max(cy - y, 0.0, y - (cy + 1))
    return math.hypot(ex, ey)


def _point_segment_distance(
    px: float, py: float, x0: float, y0: float, x1: float, y1: float
) -> float:
    dx, dy = x1 - x0, y1 - y0
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0.0 else min(1.0, max(0.0, ((px - x0) * dx + (py - y0) * dy) / length2))
    return math.hypot(px - (x0 + t * dx), py - (y0 + t * dy))
