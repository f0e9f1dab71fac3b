"""Shortest flyable distances among a grid's obstacles, at any angle.

The flyable region of a map is the plane minus the interiors of its blocked cells (unit squares)
and of everything off the map, minus the *pinch* points where two blocked cells meet only at a
corner: a path may touch an obstacle's edge or corner but not slip between two such cells. Every
flight the simulator allows stays in this region (``sitl_mock.kinematics.first_blocked`` stops a
vehicle entering a blocked cell, and passing exactly through a lattice point counts as touching
all three cells beyond it; it even forbids some grazes allowed here, which only lowers the
distances below). Shortest paths in the region are polylines that bend only at convex
obstacle corners (lattice points with exactly one blocked cell among the four around them), and
every bend is tangent to its obstacle; so Dijkstra over the visibility graph of those corners,
with tangent edges only, gives the exact distances.

Line of sight errs towards "visible", so a distance is never above the true one: an intrusion
into a blocked cell shallower than ``EPS_CELLS`` does not block, nor does a pinch point within
``PINCH_MARGIN_CELLS`` of either end of the segment. A segment that passes within
``PINCH_EPS_CELLS`` of a pinch point, away from its ends, is blocked either way (through the point
or into one of its two cells), so that test is exact.

PURE: numpy arithmetic, no I/O. All points are continuous grid points ``(x, y)`` in cells on the
closed map rectangle ``[0, width] x [0, height]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from companion.core.grid import Grid

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from companion.core.geometry import Point

#: Intrusions into a blocked cell at most this deep (cells) count as grazing: far above float
#: rounding on maps of a few hundred cells, far below anything a flight could gain.
EPS_CELLS = 1e-9
#: A segment passing this close to a pinch point, away from its ends, goes through it.
PINCH_EPS_CELLS = 1e-7
#: A pinch point this close to an end of a segment (along its major axis) does not block it.
PINCH_MARGIN_CELLS = 1e-6
#: Segments tested per numpy batch: bounds the memory of the strip expansion (a segment makes one
#: row of arrays per grid line it crosses along its minor axis).
_BATCH = 20_000


@dataclass(frozen=True, slots=True)
class _Axis:
    """Prefix sums for segments whose x extent is at least their y extent (swap x/y for the
    others: the same arrays of the transposed map)."""

    width: int
    height: int
    #: row_blocked[j + 1, c + 2] - row_blocked[j + 1, c0 + 1]: blocked cells of row j in c0..c
    row_blocked: NDArray[np.int32]
    #: the same for "walls": grid-line edges with blocked cells on both sides, per lattice row
    row_walls: NDArray[np.int32]
    #: pinch points per lattice row: pinch_sum[n, i1 + 1] - pinch_sum[n, i0]
    pinch_sum: NDArray[np.int32]
    pinch: NDArray[np.bool_]


def _axis(padded: NDArray[np.bool_], pinch: NDArray[np.bool_]) -> _Axis:
    height, width = padded.shape[0] - 2, padded.shape[1] - 2
    row_blocked = np.zeros((height + 2, width + 3), dtype=np.int32)
    row_blocked[:, 1:] = np.cumsum(padded, axis=1)
    walls = padded[:-1, :] & padded[1:, :]
    row_walls = np.zeros((height + 1, width + 3), dtype=np.int32)
    row_walls[:, 1:] = np.cumsum(walls, axis=1)
    pinch_sum = np.zeros((height + 1, width + 2), dtype=np.int32)
    pinch_sum[:, 1:] = np.cumsum(pinch, axis=1)
    return _Axis(width, height, row_blocked, row_walls, pinch_sum, pinch)


def _shallow_blocked(
    a: _Axis,
    x0: NDArray[np.float64],
    y0: NDArray[np.float64],
    x1: NDArray[np.float64],
    y1: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """Blocked flags of segments with ``|x1 - x0| >= |y1 - y0|``, one row strip at a time."""
    flip = y0 > y1
    x0, x1 = np.where(flip, x1, x0), np.where(flip, x0, x1)
    y0, y1 = np.where(flip, y1, y0), np.where(flip, y0, y1)
    xlo, xhi = np.minimum(x0, x1), np.maximum(x0, x1)
    blocked = np.zeros(len(x0), dtype=bool)
    j0 = np.floor(y0 + EPS_CELLS).astype(np.int64)
    j1 = np.ceil(y1 - EPS_CELLS).astype(np.int64) - 1
    strips = np.maximum(j1 - j0 + 1, 0)

    # Within EPS of one grid line: blocked by a wall (blocked on both sides) or a pinch on it.
    on_line = np.nonzero(strips == 0)[0]
    if len(on_line):
        line = np.rint((y0[on_line] + y1[on_line]) / 2).astype(np.int64).clip(0, a.height)
        c0 = np.floor(xlo[on_line] + EPS_CELLS).astype(np.int64).clip(-1, a.width)
        c1 = (np.ceil(xhi[on_line] - EPS_CELLS).astype(np.int64) - 1).clip(-1, a.width)
        walls = np.where(c1 >= c0, a.row_walls[line, c1 + 2] - a.row_walls[line, c0 + 1], 0)
        i0 = (np.floor(xlo[on_line] + PINCH_MARGIN_CELLS).astype(np.int64) + 1).clip(0, a.width)
        i1 = (np.ceil(xhi[on_line] - PINCH_MARGIN_CELLS).astype(np.int64) - 1).clip(-1, a.width)
        pinches = np.where(i1 >= i0, a.pinch_sum[line, i1 + 1] - a.pinch_sum[line, i0], 0)
        blocked[on_line] = (walls > 0) | (pinches > 0)

    crossing = np.nonzero(strips > 0)[0]
    if not len(crossing):
        return blocked
    counts = strips[crossing]
    seg = np.repeat(crossing, counts)
    first = np.cumsum(counts) - counts
    j = j0[seg] + (np.arange(int(counts.sum())) - np.repeat(first, counts))
    sx0, sy0, sx1, sy1 = x0[seg], y0[seg], x1[seg], y1[seg]
    rise = sy1 - sy0
    # A level segment has one strip whose ends are its own ends: the slope is never used.
    inv_slope = (sx1 - sx0) / np.where(rise > 0, rise, 1.0)
    at_start = j <= sy0
    at_end = j + 1 >= sy1
    xa = np.where(at_start, sx0, sx0 + (j - sy0) * inv_slope)
    xb = np.where(at_end, sx1, sx0 + (j + 1 - sy0) * inv_slope)
    lo = np.clip(np.minimum(xa, xb), xlo[seg], xhi[seg])
    hi = np.clip(np.maximum(xa, xb), xlo[seg], xhi[seg])
    c0 = np.floor(lo + EPS_CELLS).astype(np.int64).clip(-1, a.width)
    c1 = (np.ceil(hi - EPS_CELLS).astype(np.int64) - 1).clip(-1, a.width)
    row = (j + 1).clip(0, a.height + 1)
    cells = np.where(c1 >= c0, a.row_blocked[row, c1 + 2] - a.row_blocked[row, c0 + 1], 0)
    # The strip's top boundary is crossed at xb when another strip follows: a pinch there?
    lattice_x = np.rint(xb).astype(np.int64)
    pinch = (
        (j < j1[seg])
        & (np.abs(xb - lattice_x) <= PINCH_EPS_CELLS)
        & (xb > xlo[seg] + PINCH_MARGIN_CELLS)
        & (xb < xhi[seg] - PINCH_MARGIN_CELLS)
        & a.pinch[(j + 1).clip(0, a.height), lattice_x.clip(0, a.width)]
    )
    hit = (cells > 0) | pinch
    blocked[seg[hit]] = True
    return blocked


class FlyableMap:
    """Any-angle line of sight and shortest flyable distances on one (true) map.

    Attributes:
        width: map width in cells.
        height: map height in cells.
        corners: ``(n, 2)`` convex obstacle corners ``(x, y)``, the only places a shortest path
            bends.
    """

    def __init__(self, grid: Grid) -> None:
        self.width, self.height = grid.width, grid.height
        padded = np.ones((grid.height + 2, grid.width + 2), dtype=bool)
        padded[1:-1, 1:-1] = grid.to_array()
        # The four cells around lattice point (i, j): SW, SE, NW, NE.
        sw, se = padded[:-1, :-1], padded[:-1, 1:]
        nw, ne = padded[1:, :-1], padded[1:, 1:]
        pinch = (sw & ne & ~se & ~nw) | (se & nw & ~sw & ~ne)
        self._rows = _axis(padded, pinch)
        self._cols = _axis(padded.T.copy(), pinch.T.copy())
        count = sw.astype(np.int8) + se + nw + ne
        jj, ii = np.nonzero(count == 1)
        self.corners: NDArray[np.float64] = np.column_stack([ii, jj]).astype(np.float64)
        # A line through a corner is tangent to its one blocked cell when it does not enter the
        # cell's open quadrant: dx * dy * sign <= 0, sign = +1 for a SW or NE cell, -1 otherwise.
        self._tangent_sign = np.where((sw | ne)[jj, ii], 1.0, -1.0)
        self._edges: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]] | None = None

    # -- line of sight ------------------------------------------------------------------------

    def segments_clear(
        self,
        x0: NDArray[np.float64],
        y0: NDArray[np.float64],
        x1: NDArray[np.float64],
        y1: NDArray[np.float64],
    ) -> NDArray[np.bool_]:
        """Per segment: whether it can be flown (see the module docstring for what errs)."""
        x0, y0, x1, y1 = (np.asarray(v, dtype=np.float64) for v in (x0, y0, x1, y1))
        blocked = np.zeros(len(x0), dtype=bool)
        for start in range(0, len(x0), _BATCH):
            part = slice(start, start + _BATCH)
            a, b, c, d = x0[part], y0[part], x1[part], y1[part]
            shallow = np.abs(c - a) >= np.abs(d - b)
            out = np.zeros(len(a), dtype=bool)
            s, t = np.nonzero(shallow)[0], np.nonzero(~shallow)[0]
            out[s] = _shallow_blocked(self._rows, a[s], b[s], c[s], d[s])
            out[t] = _shallow_blocked(self._cols, b[t], a[t], d[t], c[t])
            blocked[part] = out
        return ~blocked

    def visible_from(self, point: Point, targets: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Per row of ``targets`` (``(n, 2)``): whether the segment from ``point`` is clear."""
        n = len(targets)
        return self.segments_clear(
            np.full(n, point[0]), np.full(n, point[1]), targets[:, 0], targets[:, 1]
        )

    def tangent_towards(self, point: Point) -> NDArray[np.bool_]:
        """Per corner: whether the line from it to ``point`` is tangent to its obstacle."""
        d = self.corners - np.asarray(point, dtype=np.float64)
        return self._tangent_sign * d[:, 0] * d[:, 1] <= EPS_CELLS

    # -- distances ----------------------------------------------------------------------------

    def _graph(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
        """The corners' visibility graph in CSR form (offsets, neighbours, lengths), built once."""
        if self._edges is None:
            n = len(self.corners)
            xs, ys, sign = self.corners[:, 0], self.corners[:, 1], self._tangent_sign
            kept_a: list[NDArray[np.int64]] = []
            kept_b: list[NDArray[np.int64]] = []
            # Pairs a < b, a block of rows at a time, so memory stays linear in n per block.
            block = max(1, _BATCH // max(1, n))
            for lo in range(0, n, block):
                rows = np.arange(lo, min(n, lo + block))
                prod = (xs[None, :] - xs[rows, None]) * (ys[None, :] - ys[rows, None])
                tangent = (sign[rows, None] * prod <= 0) & (sign[None, :] * prod <= 0)
                tangent &= np.arange(n)[None, :] > rows[:, None]
                ia, ib = np.nonzero(tangent)
                a, b = rows[ia], ib
                clear = self.segments_clear(xs[a], ys[a], xs[b], ys[b])
                kept_a.append(a[clear])
                kept_b.append(b[clear])
            a = np.concatenate(kept_a) if kept_a else np.zeros(0, dtype=np.int64)
            b = np.concatenate(kept_b) if kept_b else np.zeros(0, dtype=np.int64)
            src = np.concatenate([a, b])
            dst = np.concatenate([b, a])
            order = np.argsort(src, kind="stable")
            src, dst = src[order], dst[order]
            length = np.hypot(*(self.corners[dst] - self.corners[src]).T)
            offsets = np.zeros(n + 1, dtype=np.int64)
            np.cumsum(np.bincount(src, minlength=n), out=offsets[1:])
            self._edges = (offsets, dst.astype(np.int64), length)
        return self._edges

    def corner_distances(self, start: Point) -> NDArray[np.float64]:
        """Shortest flyable distance from ``start`` to every corner (``inf`` where unreachable)."""
        n = len(self.corners)
        dist = np.full(n, math.inf)
        if n == 0:
            return dist
        first = self.visible_from(start, self.corners) & self.tangent_towards(start)
        dist[first] = np.hypot(*(self.corners[first] - np.asarray(start)).T)
        offsets, neighbours, lengths = self._graph()
        done = np.zeros(n, dtype=bool)
        pending = np.where(done, math.inf, dist)
        for _ in range(n):
            u = int(np.argmin(pending))
            du = pending[u]
            if not math.isfinite(du):
                break
            done[u] = True
            pending[u] = math.inf
            lo, hi = offsets[u], offsets[u + 1]
            nb = neighbours[lo:hi]
            better = du + lengths[lo:hi]
            improve = (better < dist[nb]) & ~done[nb]
            nb, better = nb[improve], better[improve]
            dist[nb] = better
            pending[nb] = better
        return dist

    def distance(self, start: Point, corner_dist: NDArray[np.float64], point: Point) -> float:
        """Shortest flyable distance from ``start`` to ``point``, given ``corner_distances(start)``."""
        return self.nearest_via(start, corner_dist, point)

    def nearest_via(
        self,
        start: Point,
        corner_dist: NDArray[np.float64],
        point: Point,
        *,
        limit: float = math.inf,
        sight_radius: float = 0.0,
    ) -> float:
        """The least ``corner_dist[u] + |u - point|`` over the start (distance 0) and the corners
        u tangent towards ``point``, whose segment towards ``point`` is clear up to
        ``sight_radius`` from it (the whole segment when 0; none when u is that close); ``inf``
        if there is none at most ``limit``.

        With ``sight_radius`` 0 this is the shortest flyable distance to ``point``: the last leg
        of a shortest path leaves the start or a corner that sees ``point`` along a tangent.
        Candidates are tried in order of their totals, so the first one in sight is the answer.
        """
        p = np.asarray(point, dtype=np.float64)
        places = np.vstack([self.corners, np.asarray(start, dtype=np.float64)[None, :]])
        offset = places - p
        gap = np.hypot(offset[:, 0], offset[:, 1])
        totals = np.append(corner_dist, 0.0) + gap
        ok = np.append(self.tangent_towards(point), True) & (totals <= limit)
        candidates = np.nonzero(ok)[0]
        candidates = candidates[np.argsort(totals[candidates], kind="stable")]
        batch = 16
        for lo in range(0, len(candidates), batch):
            chosen = candidates[lo : lo + batch]
            here = places[chosen]
            reach = gap[chosen]
            inside = reach <= sight_radius
            scale = sight_radius / np.maximum(reach, EPS_CELLS)
            there = np.where(inside[:, None], here, p + offset[chosen] * scale[:, None])
            clear = self.segments_clear(here[:, 0], here[:, 1], there[:, 0], there[:, 1])
            if clear.any():
                return float(totals[chosen[int(np.argmax(clear))]])
            batch = min(batch * 2, 1024)
        return math.inf
