"""The speed a tracker commands along its path: a carrot a short way ahead, and the velocity
feed-forward that goes with it.

A setpoint far ahead (a cell centre up to tens of metres away) makes the autopilot decide the
speed and cut corners; one at every cell centre makes it stop at each. Instead the companion
sends a point a tenth of a second of travel along its polyline from where the vehicle is
(``carrot``), with a velocity feed-forward along the path at the mission's tracker speed,
reduced near the end of the path so that it meets its goal at the goal's own speed within the
acceleration limit (``feed_forward_mps``). An autopilot's position controller flies the
feed-forward plus a pull toward the position, so the speed is the feed-forward's. The goal is the target or a virtual target, both moving at the target's
speed: the end of a plan is a meeting, not a stop, as in the lockstep world (docs/architecture.md
§4.4). A short lookahead keeps the straight line to the carrot close to the planned polyline:
at a right-angle corner it passes within lookahead / (2·√2) of the corner, and path corners
are cell centres, half a cell from any obstacle.

PURE: points in cells, speeds in m/s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from companion.core.geometry import Point

if TYPE_CHECKING:
    from companion.core.mission import Mission

#: ``pursuers.acceleration_mps2`` when the mission leaves it out: PX4's ``MPC_ACC_HOR`` default.
DEFAULT_ACCELERATION_MPS2 = 3.0
#: How far ahead along the path the carrot is, in seconds of travel at the tracker's speed:
#: about the age of the position it is computed from (telemetry at 10 Hz) plus the setpoint's
#: when the autopilot acts on it (15 Hz stream), so the vehicle is near the carrot then and the
#: position controller's pull toward it adds little to the feed-forward (measured in-process:
#: 10.1 m/s for a 10 m/s feed-forward).
LOOKAHEAD_S = 0.1


def mission_acceleration_mps2(mission: Mission) -> float | None:
    """The trackers' acceleration limit the mission asks for; None = ``"unlimited"``."""
    value = mission.pursuers.acceleration_mps2
    if value == "unlimited":
        return None
    return DEFAULT_ACCELERATION_MPS2 if value is None else float(value)


@dataclass(frozen=True, slots=True)
class Pace:
    """How a tracker is to fly its path.

    Attributes:
        speed_mps: its cruise speed (the mission's tracker speed).
        meet_speed_mps: the speed it keeps at the end of its path (its goal's speed).
        acceleration_mps2: its acceleration limit; None = unlimited (no braking before the end).
        lookahead_cells: how far ahead the carrot is.
    """

    speed_mps: float
    meet_speed_mps: float
    acceleration_mps2: float | None
    lookahead_cells: float

    @classmethod
    def of_mission(cls, mission: Mission) -> Pace:
        """The pace the mission's trackers fly at."""
        cells_to_mps = mission.map.cell_m / mission.mission.tick_s
        target = mission.target.speed_cells_per_step * cells_to_mps
        speed = mission.pursuers.speed_ratio * target
        lookahead = speed * LOOKAHEAD_S / mission.map.cell_m
        return cls(speed, min(target, speed), mission_acceleration_mps2(mission), lookahead)

    def lookahead_cells_for(self, lead_s: float) -> float:
        """The carrot's distance for a lead of ``lead_s`` seconds of travel (``lookahead_cells``
        is ``LOOKAHEAD_S``'s worth; ``companion.core.link_delay`` says how much a delayed link
        needs)."""
        return self.lookahead_cells * lead_s / LOOKAHEAD_S


@dataclass(frozen=True, slots=True)
class Carrot:
    """Where to point the vehicle now.

    Attributes:
        point: the carrot, in cells.
        direction: the unit direction of the path at the carrot (East, North), None if the
            path has no length.
        remaining_cells: the path's length from the vehicle to its end.
    """

    point: Point
    direction: Point | None
    remaining_cells: float


def carrot(own: Point, waypoints: Sequence[Point], lookahead_cells: float) -> Carrot:
    """The point ``lookahead_cells`` along the polyline from ``own`` through ``waypoints``
    (its end if the polyline is shorter)."""
    here = own
    travelled = 0.0
    point: Point = own
    direction: Point | None = None
    total = 0.0
    placed = False
    for nxt in waypoints:
        dx, dy = nxt[0] - here[0], nxt[1] - here[1]
        leg = math.hypot(dx, dy)
        if leg > 0:
            unit = (dx / leg, dy / leg)
            if not placed:
                direction = unit
                if travelled + leg >= lookahead_cells:
                    f = lookahead_cells - travelled
                    point = (here[0] + unit[0] * f, here[1] + unit[1] * f)
                    placed = True
                else:
                    point = nxt
                travelled += leg
            total += leg
        here = nxt
    return Carrot(point, direction, total)


def feed_forward_mps(pace: Pace, remaining_m: float) -> float:
    """The speed to command with ``remaining_m`` of path left: the cruise speed, down to the
    meeting speed at the end along the braking curve of the acceleration limit."""
    if pace.acceleration_mps2 is None:
        return pace.speed_mps
    braking = math.sqrt(pace.meet_speed_mps**2 + 2 * pace.acceleration_mps2 * max(0.0, remaining_m))
    return min(pace.speed_mps, braking)
