"""Piecewise-linear tracks over one world advance: where, how far, how fast, how close.

A track is a list of breakpoints ``(s, x, y)`` with ``s`` in [0, 1] the fraction of the advance
and ``x``/``y`` in cells; between breakpoints the body moves in a straight line at a constant
speed. PURE arithmetic, shared by the target and the vehicles.
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from companion.core.geometry import Point

#: Distances below this (in cells) count as "already there"; far below any cell size.
EPS_CELLS = 1e-9

Track = list[tuple[float, float, float]]


def at(track: Track, s: float) -> Point:
    """Position on a piecewise-linear track at fraction s (held after its last breakpoint)."""
    prev = track[0]
    for cur in track[1:]:
        if s <= cur[0]:
            span = cur[0] - prev[0]
            f = 0.0 if span <= 0 else (s - prev[0]) / span
            return (prev[1] + (cur[1] - prev[1]) * f, prev[2] + (cur[2] - prev[2]) * f)
        prev = cur
    return (prev[1], prev[2])


def length(track: Track, s: float) -> float:
    """Distance flown along a track up to fraction s."""
    total = 0.0
    prev = track[0]
    for cur in track[1:]:
        if s <= cur[0]:
            px, py = at(track, s)
            return total + math.hypot(px - prev[1], py - prev[2])
        total += math.hypot(cur[1] - prev[1], cur[2] - prev[2])
        prev = cur
    return total


def velocity_at(track: Track, s: float, dt_steps: float) -> Point:
    """Velocity (cells per step) on the track piece that is flown at fraction s; 0 after its end."""
    for (s0, x0, y0), (s1, x1, y1) in itertools.pairwise(track):
        if s0 <= s <= s1 and s1 > s0:
            span = (s1 - s0) * dt_steps
            return ((x1 - x0) / span, (y1 - y0) / span)
    return (0.0, 0.0)


def index_at(track: Track, s: float) -> int:
    """Index of the last breakpoint at or before fraction s."""
    i = 0
    for j, (bs, _, _) in enumerate(track):
        if bs <= s:
            i = j
    return i


def first_within(a: Track, b: Track, radius: float, limit_s: float) -> float | None:
    """Earliest fraction in ``[0, limit_s]`` at which two tracks come within ``radius``."""
    times = sorted({s for s, _, _ in a} | {s for s, _, _ in b} | {limit_s})
    times = [s for s in times if s <= limit_s]
    r2 = radius * radius
    for s0, s1 in zip(times, times[1:] or times, strict=False):
        ax0, ay0 = at(a, s0)
        bx0, by0 = at(b, s0)
        dx0, dy0 = bx0 - ax0, by0 - ay0
        if dx0 * dx0 + dy0 * dy0 <= r2:
            return s0
        if s1 <= s0:
            continue
        ax1, ay1 = at(a, s1)
        bx1, by1 = at(b, s1)
        ddx, ddy = (bx1 - ax1) - dx0, (by1 - ay1) - dy0
        # |d0 + u*dd|^2 = r^2 for u in [0, 1]: the first root is the capture moment.
        qa = ddx * ddx + ddy * ddy
        qb = 2 * (dx0 * ddx + dy0 * ddy)
        qc = dx0 * dx0 + dy0 * dy0 - r2
        if qa <= 0:
            continue
        disc = qb * qb - 4 * qa * qc
        if disc < 0:
            continue
        u = (-qb - math.sqrt(disc)) / (2 * qa)
        if 0.0 <= u <= 1.0:
            return s0 + u * (s1 - s0)
    return None
