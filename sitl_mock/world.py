"""The world's truth: map, target, vehicles, collisions, capture and sensing, step by step.

PURE: no I/O and no clock reads. Time advances only through ``World.advance(dt_steps)``
in units of mission steps (one step = ``mission.tick_s`` simulated seconds), so the live mock
(many small fractional advances per tick) and the lockstep simulator (``advance(1.0)`` per tick)
share one kinematic model and stay deterministic.

Coordinates are continuous grid coordinates in cells: ``x`` grows East, ``y`` North,
a cell ``(x, y)`` covers ``[x, x+1) x [y, y+1)`` and its centre is ``(x + 0.5, y + 0.5)``.

How the bodies move is ``sitl_mock.kinematics`` (the target's route: ``sitl_mock.target_route``).
A capture happens when the closest approach of a tracker and the target during an advance, both
moving piecewise linearly (``sitl_mock.tracks``), is within ``capture_radius_cells``; the target
escapes when it reaches the end of its route. The advance is evaluated exactly in continuous
time, so a fast tracker cannot tunnel through an obstacle or fly past the target between two
ticks unnoticed.

With ``[map.changes]`` on, obstacles appear and clear on the true grid as the chase reaches
their steps (``companion.core.map_changes``): collisions and sensing see the grid as it is
then. The changes of step k are played at the end of the advance that reaches k, so callers
that advance in pieces ending on whole steps (the lockstep, ``serve``) get them on the step;
each one is an ``obstacle_appeared`` / ``obstacle_cleared`` event.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict
from typing import Any, Literal

from companion.core.geometry import Point
from companion.core.grid import Grid
from companion.core.map_changes import ChangePlayer, ObstacleChange, change_schedule
from companion.core.mission import Mission
from companion.core.mission_maps import MissionMaps, build_maps
from companion.core.outcome import Outcome
from companion.core.sensing import cast_rays
from sitl_mock.dynamics import Flight, mission_acceleration_cells
from sitl_mock.evasion import Evader, is_evasive
from sitl_mock.kinematics import fly, track_target, track_vehicle
from sitl_mock.proximity import ProximityWatch
from sitl_mock.target_route import centre, target_route
from sitl_mock.tracks import EPS_CELLS, Track, at, first_within, index_at, velocity_at
from sitl_mock.truth import EventKind, TargetTruth, VehicleTruth, WorldEvent

#: The world ends a chase by capture or escape, or runs out of steps; it never aborts one.
WorldOutcome = Literal[Outcome.CAUGHT, Outcome.ESCAPED, Outcome.TIMEOUT]


class World:
    """Truth of one mission run. See the module docstring for the model.

    Attributes:
        mission: the mission (with the seed override applied).
        maps: its map layers (truth, known mask, area kinds): the static map.
        grid: the true occupancy now as a planning ``Grid`` (the static map plus the obstacle
            changes in force).
        changes: the mission's schedule of obstacle changes (empty unless ``[map.changes]``).
        target: the target's state.
        vehicles: trackers by sysid (iteration in ascending sysid order).
        time_steps: simulated time in steps (fractional).
        step_index: whole steps elapsed (once the chase has ended: the step it ended in).
        events: every event so far, in time order.
        proximity: the trackers' near misses, collisions and fence breaches so far.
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
        start = centre(t.start)
        self.target = TargetTruth(
            x=start[0],
            y=start[1],
            speed_cells_per_step=t.speed_cells_per_step,
            route=target_route(mission, self.grid),
        )
        speed = mission.pursuers.speed_ratio * t.speed_cells_per_step
        accel = mission_acceleration_cells(mission)
        self.changes: tuple[ObstacleChange, ...] = change_schedule(
            mission, self.maps.truth, self.maps.area_kinds, self.target.route
        )
        self._changes: ChangePlayer | None = None
        if self.changes:
            self._changes = ChangePlayer(
                self.changes, self.grid, mission.pursuers.sensor_range_cells
            )
        self.vehicles: dict[int, VehicleTruth] = {}
        for sysid, cell in sorted(
            zip(mission.pursuers.sysid_list(), mission.pursuers.starts, strict=True)
        ):
            cx, cy = centre(cell)
            self.vehicles[sysid] = VehicleTruth(
                sysid=sysid,
                x=cx,
                y=cy,
                speed_cells_per_step=speed,
                waypoints=[],
                accel_cells_per_step2=accel,
            )
        self._outcome: Literal[Outcome.CAUGHT, Outcome.ESCAPED] | None = None
        # An evasive target picks its path once per whole step (sitl_mock.evasion).
        self._evader = Evader.for_mission(mission) if is_evasive(mission) else None
        self._steered_step = -1
        self.proximity = ProximityWatch.for_mission(mission)

    # -- set-up -------------------------------------------------------------------------------

    # -- commands -----------------------------------------------------------------------------

    def set_waypoints(
        self, sysid: int, points: Sequence[Point], *, end_speed_cells_per_step: float = 0.0
    ) -> None:
        """Make a vehicle fly through ``points`` in order and hold at the last one.

        An empty list makes it hold where it is. ``end_speed_cells_per_step`` > 0: an
        accelerated vehicle flies on through the last point at that speed
        (``sitl_mock.dynamics``).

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
        vehicle.end_speed_cells_per_step = max(0.0, end_speed_cells_per_step)
        vehicle.passed_last = False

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
        if self._evader is not None and self.step_index > self._steered_step:
            self._evader.steer(self.target, self.vehicles.values(), self.grid)
            self._steered_step = self.step_index
        target_track, target_legs, escape_s = track_target(self.target, dt_steps)
        if self._evader is not None:
            escape_s = None  # an evasive target has no exit: it ends uncaught at max_steps
        tracks: dict[int, Track] = {}
        flights: dict[int, Flight] = {}
        crash_s: dict[int, float] = {}
        for sysid, v in self.vehicles.items():
            if v.active and not v.crashed:
                flights[sysid] = flight = track_vehicle(v, self.grid, dt_steps, self.tick_s)
                tracks[sysid] = flight.track
                if flight.crash_s is not None:
                    crash_s[sysid] = flight.crash_s
        for sysid, touch_s in self.proximity.contacts(tracks, crash_s).items():
            crash_s[sysid] = min(crash_s.get(sysid, touch_s), touch_s)  # two trackers touched
        # The earliest capture decides; ties go to the lowest sysid (dict order is sorted).
        capture: tuple[float, int] | None = None
        for sysid, track in tracks.items():
            limit = min(crash_s.get(sysid, 1.0), escape_s if escape_s is not None else 1.0)
            s = first_within(track, target_track, self.capture_radius_cells, limit)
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
        for sysid in tracks:
            v = self.vehicles[sysid]
            stop_s = min(end_s, crash_s.get(sysid, math.inf))
            crashed = sysid in crash_s and crash_s[sysid] <= end_s
            x, y = fly(v, flights[sysid], stop_s, dt_steps, crashed)
            if crashed:
                event(crash_s[sysid], "collision", sysid, (x, y))
        stops = {sysid: min(end_s, crash_s.get(sysid, end_s)) for sysid in tracks}
        new_events += self.proximity.observe(
            tracks, stops, t0_steps=t0, dt_steps=dt_steps, tick_s=self.tick_s
        )
        for v in self.vehicles.values():
            if v.sysid not in tracks:
                v.vx_cells_per_step = v.vy_cells_per_step = 0.0
        # Target.
        t = self.target
        tx, ty = at(target_track, end_s)
        t.vx_cells_per_step, t.vy_cells_per_step = velocity_at(target_track, end_s, dt_steps)
        if math.hypot(t.vx_cells_per_step, t.vy_cells_per_step) > EPS_CELLS:
            t.heading_deg = math.degrees(math.atan2(t.vx_cells_per_step, t.vy_cells_per_step)) % 360
        t.x, t.y = tx, ty
        t.leg = target_legs[index_at(target_track, end_s)]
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
        elif self._changes is not None:
            new_events += self._play_changes()
        new_events.sort(key=lambda e: e.time_s)
        self.events.extend(new_events)
        return new_events

    def _play_changes(self) -> list[WorldEvent]:
        assert self._changes is not None
        trackers = [(v.x, v.y) for v in self.vehicles.values()]
        return [
            WorldEvent(
                k,
                k * self.tick_s,
                "obstacle_appeared" if blocked else "obstacle_cleared",
                None,
                cell[0] + 0.5,
                cell[1] + 0.5,
            )
            for k, cell, blocked in self._changes.play_through(self.step_index, trackers)
        ]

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
            flight = track_vehicle(v, self.grid, dt_steps, self.tick_s)
            crashed_at = flight.crash_s
            stop_s = 1.0 if crashed_at is None else crashed_at
            x, y = fly(v, flight, stop_s, dt_steps, crashed_at is not None)
            if crashed_at is not None:
                events.append(WorldEvent(self.step_index, self.time_s, "collision", sysid, x, y))
        self.events.extend(events)
        return events
