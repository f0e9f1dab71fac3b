"""The world's truth: map, target motion, vehicle kinematics, collisions, capture and sensing.

PURE (DESIGN §3): no I/O and no clock reads. Time advances only through ``World.advance(dt_steps)``
in units of mission steps (one step = ``mission.tick_s`` simulated seconds), so the live mock
(many small fractional advances per tick) and the lockstep simulator (``advance(1.0)`` per tick)
share one kinematic model and stay deterministic.

Coordinates are continuous grid coordinates in cells (DESIGN §4): ``x`` grows East, ``y`` North,
a cell ``(x, y)`` covers ``[x, x+1) x [y, y+1)`` and its centre is ``(x + 0.5, y + 0.5)``.

Kinematics: a vehicle flies straight toward its first waypoint at up to its speed, then the
next, and holds at the last one. Entering a blocked cell of the true map is a collision: the
vehicle stops on the cell boundary and is marked crashed. A capture happens when the closest
approach of a tracker and the target during an advance, both moving piecewise linearly, is within
``capture_radius_cells``; the target escapes when it reaches the end of its route. The advance is
evaluated exactly in continuous time, so a fast tracker cannot tunnel through an obstacle or fly
past the target between two ticks unnoticed.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

from companion.core.geometry import Point as Point
from companion.core.grid import Cell, Grid
from companion.core.mission import ConfigError, Mission, MissionMaps, build_maps
from companion.core.outcome import Outcome
from companion.core.sensing import cast_rays

EventKind = Literal["caught", "escaped", "collision", "failure"]
#: The world ends a chase by capture or escape, or runs out of steps; it never aborts one.
WorldOutcome = Literal[Outcome.CAUGHT, Outcome.ESCAPED, Outcome.TIMEOUT]

#: Distances below this (in cells) count as "already there"; far below any cell size.
_EPS = 1e-9


@dataclass(frozen=True, slots=True)
class WorldEvent:
    """Something that ended a chase or a vehicle.

    Attributes:
        step: the step during which it happened: step ``k`` covers times ``(k-1, k]`` (an event at
            exactly time 0 is step 0), so a lockstep ``advance(1.0)`` from step k-1 reports k.
        time_s: simulated seconds since the world started.
        kind: ``caught`` (sysid = the catcher), ``escaped`` (sysid None), ``collision``, or
            ``failure`` (the autopilot brought the vehicle down, e.g. an injected motor failure).
        sysid: the tracker involved, if any.
        x: position in cells, East (the target's for caught/escaped, the vehicle's for a collision).
        y: position in cells, North.
    """

    step: int
    time_s: float
    kind: EventKind
    sysid: int | None
    x: float
    y: float

    @property
    def position(self) -> Point:
        return (self.x, self.y)


@dataclass(slots=True)
class TargetTruth:
    """The target UAV. ``x``/``y`` are continuous cells; its cell is ``(floor(x), floor(y))``.

    Attributes:
        route: the polyline it follows, starting at its start cell's centre.
        leg: index in ``route`` of the next point it flies toward.
        finished: it reached the end of its route (escaped).
        vx_cells_per_step, vy_cells_per_step: velocity at the end of the last advance.
        heading_deg: course over ground, clockwise from North (kept while it stands still).
    """

    x: float
    y: float
    speed_cells_per_step: float
    route: list[Point]
    leg: int = 1
    finished: bool = False
    vx_cells_per_step: float = 0.0
    vy_cells_per_step: float = 0.0
    heading_deg: float = 90.0

    @property
    def cell(self) -> Cell:
        return (math.floor(self.x), math.floor(self.y))


@dataclass(slots=True)
class VehicleTruth:
    """One tracker as the world sees it.

    Attributes:
        sysid: MAVLink system id.
        x, y: continuous position in cells.
        speed_cells_per_step: ``pursuers.speed_ratio * target.speed_cells_per_step``.
        waypoints: points still to fly to; the last one is held.
        crashed: it hit an obstacle (it never moves again).
        active: only active vehicles move and can capture (the mock: while in the air).
        vx_cells_per_step, vy_cells_per_step: velocity at the end of the last advance.
        path_length_cells: distance flown so far.
        collisions: number of collisions (0 or 1: a crashed vehicle stays crashed).
    """

    sysid: int
    x: float
    y: float
    speed_cells_per_step: float
    waypoints: list[Point] = field(default_factory=list)
    crashed: bool = False
    active: bool = False
    vx_cells_per_step: float = 0.0
    vy_cells_per_step: float = 0.0
    path_length_cells: float = 0.0
    collisions: int = 0

    @property
    def cell(self) -> Cell:
        return (math.floor(self.x), math.floor(self.y))


# A trajectory over one advance: breakpoints (s, x, y) with s in [0, 1] the fraction of dt.
_Track = list[tuple[float, float, float]]


class World:
    """Truth of one mission run. See the module docstring for the model.

    Attributes:
        mission: the mission (with the seed override applied).
        maps: its map layers (truth, known mask, area kinds).
        grid: the true occupancy as a planning ``Grid``.
        target: the target's state.
        vehicles: trackers by sysid (iteration in ascending sysid order).
        time_steps: simulated time in steps (fractional).
        step_index: whole steps elapsed (once the chase has ended: the step it ended in).
        events: every event so far, in time order.
    """

    def __init__(self, mission: Mission, *, seed: int | None = None) -> None:
        if seed is not None and seed != mission.mission.seed:
            mission = mission.with_overrides(mission={"seed": seed})
        self.mission = mission
        self.maps: MissionMaps = build_maps(mission)
        self.grid: Grid = self.maps.truth_grid()
        self.tick_s = mission.mission.tick_s
        self.capture_radius_cells = mission.mission.capture_radius_cells
        self.time_steps = 0.0
        self.step_index = 0
        self.events: list[WorldEvent] = []
        t = mission.target
        start = _centre(t.start)
        self.target = TargetTruth(
            x=start[0],
            y=start[1],
            speed_cells_per_step=t.speed_cells_per_step,
            route=self._target_route(),
        )
        speed = mission.pursuers.speed_ratio * t.speed_cells_per_step
        self.vehicles: dict[int, VehicleTruth] = {}
        for sysid, cell in sorted(
            zip(mission.pursuers.sysid_list(), mission.pursuers.starts, strict=True)
        ):
            cx, cy = _centre(cell)
            self.vehicles[sysid] = VehicleTruth(
                sysid=sysid, x=cx, y=cy, speed_cells_per_step=speed, waypoints=[]
            )
        self._outcome: Literal[Outcome.CAUGHT, Outcome.ESCAPED] | None = None

    # -- set-up -------------------------------------------------------------------------------

    def _target_route(self) -> list[Point]:
        t = self.mission.target
        start = (int(t.start[0]), int(t.start[1]))
        if t.route.kind == "waypoints":
            points = [_centre(start)] + [_centre(w) for w in t.route.waypoints]
            route: list[Point] = []
            for p in points:  # a repeated point would be a zero-length leg
                if not route or route[-1] != p:
                    route.append(p)
            return route
        # A planned route flies shortest paths on the true map through the waypoints (if any),
        # in order, and then to the exit cell: the target avoids obstacles as a real UAV would.
        goal = self._exit_cell(start)
        stops = [start, *[(int(w[0]), int(w[1])) for w in t.route.waypoints], goal]
        cells: list[Cell] = [start]
        for a, b in itertools.pairwise(stops):
            if self.grid.is_blocked(b):
                raise ConfigError(
                    self.mission.mission.name,
                    "target.route.waypoints",
                    f"waypoint {list(b)} is an obstacle on the true map",
                )
            leg = _shortest_path(self.grid, a, b)
            if leg is None:
                raise ConfigError(
                    self.mission.mission.name,
                    "target.route",
                    f"no path on the true map from {list(a)} to {list(b)}",
                )
            cells.extend(leg[1:])
        return [_centre(c) for c in cells]

    def _exit_cell(self, start: Cell) -> Cell:
        width, height = self.grid.width, self.grid.height
        exit_y = self.mission.target.route.exit_y
        y0 = start[1] if exit_y is None else exit_y
        x = width - 1
        # Nearest free cell in the last column; ties go south first (deterministic).
        for dy in range(height):
            for y in (y0 - dy, y0 + dy):
                if 0 <= y < height and not self.grid.is_blocked((x, y)):
                    return (x, y)
        raise ConfigError(
            self.mission.mission.name, "target.route", f"the exit column x={x} is fully blocked"
        )

    # -- commands -----------------------------------------------------------------------------

    def set_waypoints(self, sysid: int, points: Sequence[Point]) -> None:
        """Make a vehicle fly through ``points`` in order and hold at the last one.

        An empty list makes it hold where it is.

        Raises:
            KeyError: unknown sysid.
            ValueError: a point is non-finite or off the map (the waypoints are left unchanged).
        """
        vehicle = self.vehicles[sysid]
        checked: list[Point] = []
        for px, py in points:
            x, y = float(px), float(py)
            if not (math.isfinite(x) and math.isfinite(y)):
                raise ValueError(f"waypoint ({px}, {py}) is not finite")
            if not (0.0 <= x < self.grid.width and 0.0 <= y < self.grid.height):
                raise ValueError(
                    f"waypoint ({x:.3f}, {y:.3f}) is off the {self.grid.width}x{self.grid.height} map"
                )
            checked.append((x, y))
        vehicle.waypoints = checked

    # -- queries ------------------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return self.time_steps * self.tick_s

    @property
    def outcome(self) -> WorldOutcome | None:
        """``caught``/``escaped`` once it happened, ``timeout`` at ``max_steps``, else None."""
        if self._outcome is not None:
            return self._outcome
        if self.step_index >= self.mission.mission.max_steps:
            return Outcome.TIMEOUT
        return None

    @property
    def finished(self) -> bool:
        return self.outcome is not None

    def vehicle_down(self, sysid: int) -> WorldEvent:
        """A vehicle fell without a collision (an injected failure): it stops where it is."""
        v = self.vehicles[sysid]
        v.crashed = True
        v.active = False
        v.vx_cells_per_step = v.vy_cells_per_step = 0.0
        v.waypoints = []
        event = WorldEvent(self.step_index, self.time_s, "failure", sysid, v.x, v.y)
        self.events.append(event)
        return event

    def obstacle_distances(self, sysid: int) -> list[float | None]:
        """The range sensor of a vehicle: 72 ray distances in cells (None = nothing in range)."""
        v = self.vehicles[sysid]
        return cast_rays(self.grid, v.x, v.y, self.mission.pursuers.sensor_range_cells)

    def distance_to_target(self, sysid: int) -> float:
        v = self.vehicles[sysid]
        return math.hypot(v.x - self.target.x, v.y - self.target.y)

    def target_visible_to(self, sysid: int) -> bool:
        """Whether the vehicle's ADS-B receiver hears the target (range None = always)."""
        detection = self.mission.target.detection_range_cells
        return detection is None or self.distance_to_target(sysid) <= detection

    def snapshot(self) -> dict[str, Any]:
        """A plain, JSON-ready record of the current state and of this step's events."""
        t = self.target
        return {
            "step": self.step_index,
            "time_s": round(self.time_s, 6),
            "target": {
                "x": round(t.x, 6),
                "y": round(t.y, 6),
                "cell": list(t.cell),
                "finished": t.finished,
            },
            "vehicles": {
                str(s): {
                    "x": round(v.x, 6),
                    "y": round(v.y, 6),
                    "cell": list(v.cell),
                    "crashed": v.crashed,
                    "active": v.active,
                }
                for s, v in self.vehicles.items()
            },
            "events": [asdict(e) for e in self.events if e.step == self.step_index],
            "outcome": self.outcome,
        }

    # -- time ---------------------------------------------------------------------------------

    def advance(self, dt_steps: float) -> list[WorldEvent]:
        """Move the target and the active vehicles for ``dt_steps`` steps; return new events.

        Once the chase is over (caught, escaped or timed out) the clock and the target stop
        (a caught target is at rest), but the vehicles still fly to their setpoints: a
        companion must be able to see the end for itself, hold and land, as a real one would.
        """
        if not math.isfinite(dt_steps) or dt_steps < 0:
            raise ValueError(f"dt_steps must be finite and >= 0, got {dt_steps}")
        if dt_steps == 0:
            return []
        if self.finished:
            return self.fly_vehicles(dt_steps)
        t0 = self.time_steps
        target_track, target_legs, escape_s = self._target_track(dt_steps)
        tracks: dict[int, _Track] = {}
        reached: dict[int, list[int]] = {}
        crash_s: dict[int, float] = {}
        for sysid, v in self.vehicles.items():
            if v.active and not v.crashed:
                track, reached[sysid], crashed_at = self._vehicle_track(v, dt_steps)
                tracks[sysid] = track
                if crashed_at is not None:
                    crash_s[sysid] = crashed_at
        # The earliest capture decides; ties go to the lowest sysid (dict order is sorted).
        capture: tuple[float, int] | None = None
        for sysid, track in tracks.items():
            limit = min(crash_s.get(sysid, 1.0), escape_s if escape_s is not None else 1.0)
            s = _first_within(track, target_track, self.capture_radius_cells, limit)
            if s is not None and (capture is None or s < capture[0]):
                capture = (s, sysid)
        end_s = 1.0
        if capture is not None:
            end_s = capture[0]
        elif escape_s is not None:
            end_s = escape_s
        new_events: list[WorldEvent] = []

        def event(s: float, kind: EventKind, sysid: int | None, p: Point) -> None:
            t_steps = t0 + s * dt_steps
            step = max(0, math.ceil(t_steps - 1e-9))
            new_events.append(
                WorldEvent(step, t_steps * self.tick_s, kind, sysid, float(p[0]), float(p[1]))
            )

        # Vehicles: move to where they are at end_s; a crash before end_s sticks.
        for sysid, track in tracks.items():
            v = self.vehicles[sysid]
            stop_s = min(end_s, crash_s.get(sysid, math.inf))
            crashed = sysid in crash_s and crash_s[sysid] <= end_s
            x, y = _fly(v, track, reached[sysid], stop_s, dt_steps, crashed)
            if crashed:
                event(crash_s[sysid], "collision", sysid, (x, y))
        for v in self.vehicles.values():
            if v.sysid not in tracks:
                v.vx_cells_per_step = v.vy_cells_per_step = 0.0
        # Target.
        t = self.target
        tx, ty = _at(target_track, end_s)
        t.vx_cells_per_step, t.vy_cells_per_step = _velocity_at(target_track, end_s, dt_steps)
        if math.hypot(t.vx_cells_per_step, t.vy_cells_per_step) > _EPS:
            t.heading_deg = math.degrees(math.atan2(t.vx_cells_per_step, t.vy_cells_per_step)) % 360
        t.x, t.y = tx, ty
        t.leg = target_legs[_index_at(target_track, end_s)]
        if capture is not None:
            self._outcome = Outcome.CAUGHT
            t.vx_cells_per_step = t.vy_cells_per_step = 0.0
            event(capture[0], "caught", capture[1], (tx, ty))
        elif escape_s is not None:
            t.finished = True
            t.vx_cells_per_step = t.vy_cells_per_step = 0.0
            self._outcome = Outcome.ESCAPED
            event(escape_s, "escaped", None, (tx, ty))
        # Time: a terminal event freezes the clock at its moment.
        self.time_steps = t0 + end_s * dt_steps
        self.step_index = math.floor(self.time_steps + 1e-9)
        if self._outcome is not None:
            # The chase ended during step k (times (k-1, k]): it is reported as step k, which is
            # also the step its event carries.
            self.step_index = max(0, math.ceil(self.time_steps - 1e-9))
        new_events.sort(key=lambda e: e.time_s)
        self.events.extend(new_events)
        return new_events

    def fly_vehicles(self, dt_steps: float) -> list[WorldEvent]:
        """Move only the vehicles (collisions still count); the clock and the target stay.

        For the time outside the chase: before it starts (the mock waits for a tracker at
        altitude) and after it ended.
        """
        if not math.isfinite(dt_steps) or dt_steps < 0:
            raise ValueError(f"dt_steps must be finite and >= 0, got {dt_steps}")
        events: list[WorldEvent] = []
        for sysid, v in self.vehicles.items():
            if not v.active or v.crashed:
                v.vx_cells_per_step = v.vy_cells_per_step = 0.0
                continue
            track, reached, crashed_at = self._vehicle_track(v, dt_steps)
            stop_s = 1.0 if crashed_at is None else crashed_at
            x, y = _fly(v, track, reached, stop_s, dt_steps, crashed_at is not None)
            if crashed_at is not None:
                events.append(WorldEvent(self.step_index, self.time_s, "collision", sysid, x, y))
        self.events.extend(events)
        return events

    def _target_track(self, dt_steps: float) -> tuple[_Track, list[int], float | None]:
        """The target's breakpoints over this advance, its next route index after each, and
        the fraction at which it reaches the end of its route (None if it does not)."""
        t = self.target
        track: _Track = [(0.0, t.x, t.y)]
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

    def _vehicle_track(
        self, v: VehicleTruth, dt_steps: float
    ) -> tuple[_Track, list[int], float | None]:
        """A vehicle's breakpoints over this advance, how many waypoints it has reached at
        each, and the fraction at which it crashes (None if it does not)."""
        track: _Track = [(0.0, v.x, v.y)]
        reached = [0]
        total = v.speed_cells_per_step * dt_steps
        budget = total
        x, y = v.x, v.y
        for i, (wx, wy) in enumerate(v.waypoints):
            d = math.hypot(wx - x, wy - y)
            if d <= _EPS:
                reached[-1] = i + 1
                continue
            frac = 1.0 if d <= budget else budget / d
            ex, ey = x + (wx - x) * frac, y + (wy - y) * frac
            hit = _first_blocked(self.grid, x, y, ex, ey)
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
            if frac < 1.0 or budget <= _EPS:
                break
        return track, reached, None


# -- geometry helpers -------------------------------------------------------------------------


def _fly(
    v: VehicleTruth,
    track: _Track,
    reached: list[int],
    stop_s: float,
    dt_steps: float,
    crashed: bool,
) -> Point:
    """Move a vehicle along its track to ``stop_s``; a crash stops it for good."""
    x, y = _at(track, stop_s)
    # Waypoints reached by stop_s are done; the last one stays (it is held).
    done = reached[_index_at(track, stop_s)]
    del v.waypoints[: min(done, len(v.waypoints) - 1)]
    v.path_length_cells += _length(track, stop_s)
    v.vx_cells_per_step, v.vy_cells_per_step = _velocity_at(track, stop_s, dt_steps)
    v.x, v.y = x, y
    if crashed:
        v.vx_cells_per_step = v.vy_cells_per_step = 0.0
        v.crashed = True
        v.collisions += 1
        v.waypoints = []
    return (x, y)


def _centre(cell: Sequence[int]) -> Point:
    return (cell[0] + 0.5, cell[1] + 0.5)


def _at(track: _Track, s: float) -> Point:
    """Position on a piecewise-linear track at fraction s (held after its last breakpoint)."""
    prev = track[0]
    for cur in track[1:]:
        if s <= cur[0]:
            span = cur[0] - prev[0]
            f = 0.0 if span <= 0 else (s - prev[0]) / span
            return (prev[1] + (cur[1] - prev[1]) * f, prev[2] + (cur[2] - prev[2]) * f)
        prev = cur
    return (prev[1], prev[2])


def _length(track: _Track, s: float) -> float:
    """Distance flown along a track up to fraction s."""
    total = 0.0
    prev = track[0]
    for cur in track[1:]:
        if s <= cur[0]:
            px, py = _at(track, s)
            return total + math.hypot(px - prev[1], py - prev[2])
        total += math.hypot(cur[1] - prev[1], cur[2] - prev[2])
        prev = cur
    return total


def _velocity_at(track: _Track, s: float, dt_steps: float) -> Point:
    """Velocity (cells per step) on the track piece that is flown at fraction s; 0 after its end."""
    for (s0, x0, y0), (s1, x1, y1) in itertools.pairwise(track):
        if s0 <= s <= s1 and s1 > s0:
            span = (s1 - s0) * dt_steps
            return ((x1 - x0) / span, (y1 - y0) / span)
    return (0.0, 0.0)


def _index_at(track: _Track, s: float) -> int:
    """Index of the last breakpoint at or before fraction s."""
    i = 0
    for j, (bs, _, _) in enumerate(track):
        if bs <= s:
            i = j
    return i


def _first_within(a: _Track, b: _Track, radius: float, limit_s: float) -> float | None:
    """Earliest fraction in ``[0, limit_s]`` at which two tracks come within ``radius``."""
    times = sorted({s for s, _, _ in a} | {s for s, _, _ in b} | {limit_s})
    times = [s for s in times if s <= limit_s]
    r2 = radius * radius
    for s0, s1 in zip(times, times[1:] or times, strict=False):
        ax0, ay0 = _at(a, s0)
        bx0, by0 = _at(b, s0)
        dx0, dy0 = bx0 - ax0, by0 - ay0
        if dx0 * dx0 + dy0 * dy0 <= r2:
            return s0
        if s1 <= s0:
            continue
        ax1, ay1 = _at(a, s1)
        bx1, by1 = _at(b, s1)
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


def _first_blocked(grid: Grid, x0: float, y0: float, x1: float, y1: float) -> float | None:
    """Fraction of the segment at which it first enters a blocked cell, or None.

    Exact grid traversal (Amanatides & Woo). Passing exactly through a cell corner counts as
    touching all three cells around it, so a segment cannot slip diagonally between two blocked
    cells (the same no-corner-cutting rule as the planners' 8-connected moves).
    """
    cx, cy = math.floor(x0), math.floor(y0)
    if grid.is_blocked((cx, cy)):
        return 0.0
    dx, dy = x1 - x0, y1 - y0
    if abs(dx) <= _EPS and abs(dy) <= _EPS:
        return None
    step_x = 1 if dx > 0 else -1
    step_y = 1 if dy > 0 else -1
    inf = math.inf
    t_max_x = ((cx + (step_x > 0)) - x0) / dx if abs(dx) > _EPS else inf
    t_max_y = ((cy + (step_y > 0)) - y0) / dy if abs(dy) > _EPS else inf
    t_delta_x = abs(1.0 / dx) if abs(dx) > _EPS else inf
    t_delta_y = abs(1.0 / dy) if abs(dy) > _EPS else inf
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


def _shortest_path(grid: Grid, start: Cell, goal: Cell) -> list[Cell] | None:
    """A* on the 8-connected grid (no corner cutting, octile costs); None if unreachable."""
    s, g = grid.index(*start), grid.index(*goal)
    if grid.blocked[s] or grid.blocked[g]:
        return None
    best: dict[int, int] = {s: 0}
    parent: dict[int, int] = {}
    # (f, h, counter): ties broken toward the goal, then by insertion order (deterministic).
    counter = 0
    heap: list[tuple[int, int, int, int]] = [(grid.heuristic(s, g), 0, counter, s)]
    closed: set[int] = set()
    while heap:
        _, _, _, node = heapq.heappop(heap)
        if node in closed:
            continue
        if node == g:
            path = [node]
            while path[-1] != s:
                path.append(parent[path[-1]])
            return [grid.cell(i) for i in reversed(path)]
        closed.add(node)
        base = best[node]
        for nxt, cost in grid.neighbours(node):
            new = base + cost
            if new < best.get(nxt, 1 << 62):
                best[nxt] = new
                parent[nxt] = node
                counter += 1
                h = grid.heuristic(nxt, g)
                heapq.heappush(heap, (new + h, h, counter, nxt))
    return None
