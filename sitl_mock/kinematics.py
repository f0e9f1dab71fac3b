"""How the bodies move over one advance: the target along its route, a vehicle through its
waypoints until it enters a blocked cell of the true map.

A vehicle flies straight toward its first waypoint at up to its speed, then the next, and holds
at the last one. Without an acceleration limit it flies at its full speed from the first instant
(the idealised grid move of the paper); with one, its speed along the same polyline changes as
``sitl_mock.dynamics`` says. Entering a blocked cell is a collision: the vehicle stops on the
cell boundary and is marked crashed. The crossing is found by exact grid traversal, so a fast
vehicle cannot tunnel through an obstacle between two ticks.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from companion.core.grid import Grid
from sitl_mock.dynamics import Flight, fly_accelerated
from sitl_mock.tracks import EPS_CELLS, Track, at, index_at, length, velocity_at

if TYPE_CHECKING:
    from companion.core.geometry import Point
    from sitl_mock.truth import TargetTruth, VehicleTruth


def track_target(t: TargetTruth, dt_steps: float) -> tuple[Track, list[int], float | None]:
    """The target's breakpoints over this advance, its next route index after each, and
    the fraction at which it reaches the end of its route (None if it does not)."""
    track: Track = [(0.0, t.x, t.y)]
    legs = [t.leg]
    total = t.speed_cells_per_step * dt_steps
    budget = total
    x, y = t.x, t.y
    leg = t.leg
    while leg < len(t.route):
        nx, ny = t.route[leg]
        d = math.hypot(nx - x, ny - y)
        if d > budget:
            f = budget / d
            track.append((1.0, x + (nx - x) * f, y + (ny - y) * f))
            legs.append(leg)
            return track, legs, None
        budget -= d
        x, y = nx, ny
        leg += 1
        track.append(((total - budget) / total, x, y))
        legs.append(leg)
    return track, legs, (total - budget) / total


def track_vehicle(v: VehicleTruth, grid: Grid, dt_steps: float, tick_s: float = 1.0) -> Flight:
    """A vehicle's flight over this advance: its breakpoints, how many waypoints it has reached
    at each, and the fraction at which it crashes (None if it does not)."""
    if v.accel_cells_per_step2 is not None:
        return fly_accelerated(v, grid, dt_steps, tick_s, first_blocked)
    track, reached, crash_s = _track_ideal(v, grid, dt_steps)
    return Flight(track, reached, [], [], crash_s)


def _track_ideal(
    v: VehicleTruth, grid: Grid, dt_steps: float
) -> tuple[Track, list[int], float | None]:
    track: Track = [(0.0, v.x, v.y)]
    reached = [0]
    total = v.speed_cells_per_step * dt_steps
    budget = total
    x, y = v.x, v.y
    for i, (wx, wy) in enumerate(v.waypoints):
        d = math.hypot(wx - x, wy - y)
        if d <= EPS_CELLS:
            reached[-1] = i + 1
            continue
        frac = 1.0 if d <= budget else budget / d
        ex, ey = x + (wx - x) * frac, y + (wy - y) * frac
        hit = first_blocked(grid, x, y, ex, ey)
        if hit is not None:
            hx, hy = x + (ex - x) * hit, y + (ey - y) * hit
            used = math.hypot(hx - x, hy - y)
            s = (total - budget + used) / total
            track.append((s, hx, hy))
            reached.append(i)
            return track, reached, s
        budget -= d * frac
        x, y = ex, ey
        track.append(((total - budget) / total, x, y))
        reached.append(i + 1 if frac >= 1.0 else i)
        if frac < 1.0 or budget <= EPS_CELLS:
            break
    return track, reached, None


def fly(v: VehicleTruth, flight: Flight, stop_s: float, dt_steps: float, crashed: bool) -> Point:
    """Move a vehicle along its track to ``stop_s``; a crash stops it for good."""
    track = flight.track
    x, y = at(track, stop_s)
    # Waypoints reached by stop_s are done; the last one stays (it is held).
    k = index_at(track, stop_s)
    done = flight.reached[k]
    del v.waypoints[: min(done, len(v.waypoints) - 1)]
    v.path_length_cells += length(track, stop_s)
    if flight.speeds:
        v.vx_cells_per_step, v.vy_cells_per_step = _velocity(flight, k, stop_s)
        v.passed_last = flight.coasting and stop_s >= 1.0
        if flight.passed:
            v.end_speed_cells_per_step = 0.0
    else:
        v.vx_cells_per_step, v.vy_cells_per_step = velocity_at(track, stop_s, dt_steps)
    v.x, v.y = x, y
    if crashed:
        v.vx_cells_per_step = v.vy_cells_per_step = 0.0
        v.crashed = True
        v.collisions += 1
        v.waypoints = []
    return (x, y)


def _velocity(flight: Flight, k: int, stop_s: float) -> Point:
    """The accelerated vehicle's velocity at ``stop_s``: its speed is linear in time within a
    sub-step, its direction that of the piece being flown."""
    track, speeds = flight.track, flight.speeds
    if k + 1 < len(track) and track[k + 1][0] > track[k][0]:
        f = (stop_s - track[k][0]) / (track[k + 1][0] - track[k][0])
        speed = speeds[k] + (speeds[k + 1] - speeds[k]) * f
        direction = flight.directions[k + 1]
    else:
        speed, direction = speeds[k], flight.directions[k]
    return (speed * direction[0], speed * direction[1])


def first_blocked(grid: Grid, x0: float, y0: float, x1: float, y1: float) -> float | None:
    """Fraction of the segment at which it first enters a blocked cell, or None.

    Exact grid traversal (Amanatides & Woo). Passing exactly through a cell corner counts as
    touching all three cells around it, so a segment cannot slip diagonally between two blocked
    cells (the same no-corner-cutting rule as the planners' 8-connected moves).
    """
    cx, cy = math.floor(x0), math.floor(y0)
    if grid.is_blocked((cx, cy)):
        return 0.0
    dx, dy = x1 - x0, y1 - y0
    if abs(dx) <= EPS_CELLS and abs(dy) <= EPS_CELLS:
        return None
    step_x = 1 if dx > 0 else -1
    step_y = 1 if dy > 0 else -1
    inf = math.inf
    t_max_x = ((cx + (step_x > 0)) - x0) / dx if abs(dx) > EPS_CELLS else inf
    t_max_y = ((cy + (step_y > 0)) - y0) / dy if abs(dy) > EPS_CELLS else inf
    t_delta_x = abs(1.0 / dx) if abs(dx) > EPS_CELLS else inf
    t_delta_y = abs(1.0 / dy) if abs(dy) > EPS_CELLS else inf
    while True:
        t = min(t_max_x, t_max_y)
        if t > 1.0:
            return None
        if abs(t_max_x - t_max_y) <= 1e-12:
            if (
                grid.is_blocked((cx + step_x, cy))
                or grid.is_blocked((cx, cy + step_y))
                or grid.is_blocked((cx + step_x, cy + step_y))
            ):
                return max(0.0, t)
            cx += step_x
            cy += step_y
            t_max_x += t_delta_x
            t_max_y += t_delta_y
            continue
        if t_max_x < t_max_y:
            cx += step_x
            t_max_x += t_delta_x
        else:
            cy += step_y
            t_max_y += t_delta_y
        if grid.is_blocked((cx, cy)):
            return max(0.0, t)
