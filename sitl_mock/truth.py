"""The world's state, as plain records: its events, the target and each tracker.

Shared by the world and the kinematics that move them (``sitl_mock/kinematics.py``), so
neither has to import the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from companion.core.geometry import Point
from companion.core.grid import Cell

EventKind = Literal[
    "caught",
    "escaped",
    "collision",
    "failure",
    "obstacle_appeared",
    "obstacle_cleared",
    "near_miss",
    "uav_collision",
    "fence_breach",
]


@dataclass(frozen=True, slots=True)
class WorldEvent:
    """Something that ended a chase or a vehicle, or changed the map.

    Attributes:
        step: the step during which it happened: step ``k`` covers times ``(k-1, k]`` (an event at
            exactly time 0 is step 0), so a lockstep ``advance(1.0)`` from step k-1 reports k.
        time_s: simulated seconds since the world started.
        kind: ``caught`` (sysid = the catcher), ``escaped`` (sysid None), ``collision``,
            ``failure`` (the autopilot brought the vehicle down, e.g. an injected motor failure),
            or ``obstacle_appeared`` / ``obstacle_cleared`` (``[map.changes]``: the cell at x, y
            became blocked / free; sysid None), or from ``sitl_mock.proximity``: ``near_miss`` and
            ``uav_collision`` (two trackers closer than the separation / touching: sysid and
            other) and ``fence_breach`` (a tracker left the fence).
        sysid: the tracker involved, if any.
        x: position in cells, East (the target's for caught/escaped, the vehicle's for a collision,
            the cell's centre for an obstacle change).
        y: position in cells, North.
        other: the second tracker of a pair event, else None.
    """

    step: int
    time_s: float
    kind: EventKind
    sysid: int | None
    x: float
    y: float
    other: int | None = None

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
        accel_cells_per_step2: its acceleration limit; None = it changes speed at once (the
            idealised grid move). With a limit it flies as ``sitl_mock.dynamics`` says.
        end_speed_cells_per_step: the speed it keeps through its last waypoint (0 = it stops
            there; > 0 = it passes it at that speed, then brakes along its course). With a
            limit only.
        passed_last: it passed its last waypoint with an end speed and is braking beyond it.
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
    accel_cells_per_step2: float | None = None
    end_speed_cells_per_step: float = 0.0
    passed_last: bool = False

    @property
    def cell(self) -> Cell:
        return (math.floor(self.x), math.floor(self.y))
