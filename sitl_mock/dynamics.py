"""A vehicle with an acceleration limit flying its waypoints: speed along the path over time.

The model (used when ``VehicleTruth.accel_cells_per_step2`` is set; without it the vehicle
changes speed at once, the idealised grid move of ``sitl_mock.kinematics``):

* The vehicle stays on the polyline from where it is through its waypoints (no overshoot, no
  corner cutting, so a collision can only happen where the idealised model has one too).
* Along it, its speed changes by at most the acceleration limit: it accelerates to its speed
  limit, cruises, and brakes so as to arrive at the last waypoint with the end speed (0 = stop
  there and hold; > 0 = a moving point, as a feed-forward setpoint: it flies on through it along
  the last leg at that speed). A trapezoidal profile, integrated in sub-steps of at most
  ``SUB_STEP_S`` simulated seconds, each of constant acceleration.
* A change of direction (at a waypoint, or new waypoints that point elsewhere) keeps only the
  velocity's component along the new direction: the perpendicular part is lost at once, a
  90-degree turn starts from rest. Real multicopters round the corner instead.
* A last waypoint closer than the stopping distance is still stopped at: the braking there is
  harder than the limit (no overshoot is modelled).

PURE: no I/O, no clock. The track's breakpoints are where each sub-step ends, with the speed
there, so crashes and captures are found along it as for the idealised motion.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from companion.core.pace import mission_acceleration_mps2
from sitl_mock.tracks import EPS_CELLS, Track

if TYPE_CHECKING:
    from companion.core.geometry import Point
    from companion.core.grid import Grid
    from companion.core.mission import Mission
    from sitl_mock.truth import VehicleTruth

#: The longest sub-step of constant acceleration, in simulated seconds.
SUB_STEP_S = 0.05
#: ``sitl_mock.kinematics.first_blocked``: where a segment first enters a blocked cell.
BlockedTest = Callable[["Grid", float, float, float, float], float | None]


@dataclass(slots=True)
class Flight:
    """What one advance of an accelerated vehicle produced.

    Attributes:
        track: breakpoints (s, x, y).
        reached: waypoints reached at each breakpoint.
        speeds: along-path speed (cells per step) at each breakpoint.
        directions: unit direction of travel at each breakpoint.
        crash_s: fraction of the advance at which it entered a blocked cell, or None.
        coasting: at the end it is past its last waypoint, still braking.
        passed: it has passed its last waypoint at its end speed (which is then spent: with no
            newer waypoints it comes back to hold there).
    """

    track: Track
    reached: list[int]
    speeds: list[float]
    directions: list[Point]
    crash_s: float | None = None
    coasting: bool = False
    passed: bool = False


def to_cells_per_step2(accel_mps2: float, cell_m: float, tick_s: float) -> float:
    """An acceleration in m/s² in the world's units (cells per step²)."""
    return accel_mps2 * tick_s * tick_s / cell_m


def mission_acceleration_cells(mission: Mission) -> float | None:
    """``mission_acceleration_mps2`` in cells per step² (None = unlimited)."""
    accel = mission_acceleration_mps2(mission)
    if accel is None:
        return None
    return to_cells_per_step2(accel, mission.map.cell_m, mission.mission.tick_s)


def rendezvous_speed_cells(mission: Mission) -> float:
    """The speed a tracker keeps through the end of its planned polyline (cells per step).

    A tracker's goal is the target or a virtual target, both moving at the target's speed, so
    the end of its path is a meeting with a moving point, not a place to stop: braking to a
    stop there would leave it trailing the target by its braking distance for ever.
    """
    pursuers, target = mission.pursuers, mission.target
    return min(target.speed_cells_per_step, pursuers.speed_ratio * target.speed_cells_per_step)


def along_speed(v: VehicleTruth, direction: Point) -> float:
    """The part of the vehicle's velocity along ``direction`` (never negative)."""
    return max(0.0, v.vx_cells_per_step * direction[0] + v.vy_cells_per_step * direction[1])


def stopping_point(v: VehicleTruth) -> Point:
    """Where the vehicle comes to rest if it brakes now at its acceleration limit."""
    speed = math.hypot(v.vx_cells_per_step, v.vy_cells_per_step)
    accel = v.accel_cells_per_step2
    if accel is None or accel <= 0 or speed <= EPS_CELLS:
        return (v.x, v.y)
    distance = speed * speed / (2 * accel)
    return (
        v.x + v.vx_cells_per_step / speed * distance,
        v.y + v.vy_cells_per_step / speed * distance,
    )


def _unit(dx: float, dy: float) -> Point | None:
    d = math.hypot(dx, dy)
    return None if d <= EPS_CELLS else (dx / d, dy / d)


def _next_speed(u: float, vmax: float, accel: float, h: float, d_rem: float, v_end: float) -> float:
    """Speed at the end of a sub-step of ``h`` steps: up toward ``vmax`` unless that would leave
    too little room to brake to ``v_end`` within ``d_rem``; then down along the braking curve,
    never faster than the limit allows."""
    up = max(u - accel * h, vmax) if u > vmax else min(vmax, u + accel * h)
    ds_up = (u + up) / 2 * h
    if up * up <= v_end * v_end + 2 * accel * (d_rem - ds_up) and d_rem - ds_up > 0:
        return up
    # on the braking curve at the sub-step's end: u1^2 = v_end^2 + 2a(d_rem - (u + u1) h / 2)
    b = accel * h
    c = accel * h * u - v_end * v_end - 2 * accel * d_rem
    disc = b * b - 4 * c
    on_curve = (-b + math.sqrt(disc)) / 2 if disc >= 0 else 0.0
    return min(max(on_curve, u - accel * h, 0.0), u + accel * h, max(vmax, u))


def _time_to_cover(u: float, a: float, distance: float, h: float) -> float:
    """Time within a sub-step (speed ``u``, constant acceleration ``a``) to fly ``distance``."""
    if abs(a) <= 1e-12:
        return h if u <= 0 else min(h, distance / u)
    disc = u * u + 2 * a * distance
    if disc <= 0:
        return h
    return min(h, max(0.0, (-u + math.sqrt(disc)) / a))


def fly_accelerated(
    v: VehicleTruth,
    grid: Grid,
    dt_steps: float,
    tick_s: float,
    first_blocked: BlockedTest,
) -> Flight:
    """Fly ``v`` through its waypoints for ``dt_steps`` steps under its limits (module docstring)."""
    accel = v.accel_cells_per_step2 or 0.0
    vmax = max(0.0, v.speed_cells_per_step)
    v_end = min(max(0.0, v.end_speed_cells_per_step), vmax)
    max_h = max(SUB_STEP_S / tick_s, 1e-6)
    points = list(v.waypoints)
    x, y = v.x, v.y
    i = 0
    while i < len(points) and math.hypot(points[i][0] - x, points[i][1] - y) <= EPS_CELLS:
        i += 1
    # Past its last waypoint with an end speed, the vehicle brakes along its course.
    coasting = v.passed_last or (i >= len(points) and v_end > 0)
    if coasting:
        i = len(points)
        direction = _unit(v.vx_cells_per_step, v.vy_cells_per_step)
    else:
        direction = _unit(points[i][0] - x, points[i][1] - y) if i < len(points) else None
    u = along_speed(v, direction) if direction is not None else 0.0
    flight = Flight([(0.0, x, y)], [i], [u], [direction or (0.0, 0.0)])
    if direction is None or (coasting and u <= EPS_CELLS):
        flight.speeds[0] = 0.0
        flight.track.append((1.0, x, y))
        flight.reached.append(i)
        flight.speeds.append(0.0)
        flight.directions.append(direction or (0.0, 0.0))
        return flight
    t = 0.0
    while t < dt_steps - 1e-12:
        h = min(max_h, dt_steps - t)
        used = h
        if coasting:
            u1 = max(0.0, u - accel * h)
            if u1 == 0.0 and accel > 0:
                used = min(h, u / accel)
            ds = (u + u1) / 2 * used
            nx, ny = x + direction[0] * ds, y + direction[1] * ds
        else:
            wx, wy = points[i]
            leg = math.hypot(wx - x, wy - y)
            d_rem = leg + sum(
                math.hypot(points[k + 1][0] - points[k][0], points[k + 1][1] - points[k][1])
                for k in range(i, len(points) - 1)
            )
            u1 = _next_speed(u, vmax, accel, h, d_rem, v_end)
            ds = (u + u1) / 2 * h
            if ds >= leg - EPS_CELLS:
                a_sub = (u1 - u) / h
                used = _time_to_cover(u, a_sub, leg, h)
                u1 = max(0.0, u + a_sub * used)
                if i == len(points) - 1:
                    u1 = v_end
                nx, ny = wx, wy
            else:
                nx, ny = x + direction[0] * ds, y + direction[1] * ds
        hit = first_blocked(grid, x, y, nx, ny)
        if hit is not None:
            s_hit = (t + used * hit) / dt_steps
            flight.track.append((s_hit, x + (nx - x) * hit, y + (ny - y) * hit))
            flight.reached.append(i)
            flight.speeds.append(0.0)
            flight.directions.append(direction)
            flight.crash_s = s_hit
            return flight
        x, y = nx, ny
        t += used
        if not coasting and (x, y) == points[i]:
            i += 1
            if i >= len(points):
                coasting = u1 > 0
            else:
                turn = _unit(points[i][0] - x, points[i][1] - y)
                if turn is not None:
                    u1 *= max(0.0, turn[0] * direction[0] + turn[1] * direction[1])
                    direction = turn
        u = u1
        flight.track.append((min(1.0, t / dt_steps), x, y))
        flight.reached.append(i)
        flight.speeds.append(u)
        flight.directions.append(direction)
        if i >= len(points) and u <= 0.0:
            break
    flight.coasting = coasting and u > 0
    flight.passed = coasting
    if flight.track[-1][0] < 1.0:
        # at rest since its last breakpoint, or a rounding short of the advance's end
        flight.track.append((1.0, x, y))
        flight.reached.append(i)
        flight.speeds.append(u)
        flight.directions.append(direction)
    return flight
