"""The geometry of PX4's Orbit and of Follow Target (PX4 and ArduCopter) in the mock.

Pure: the navigator (``sitl_mock.navigator``) keeps the state and the commands, this module says
where on the circle to aim, whether the vehicle is on it yet, which course a followed target is
holding and where the follower should be relative to it (each flavour's offset parameters).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.core.geometry import Point
from companion.mavlink_facts import Flavour
from sitl_mock.autopilot import Autopilot

#: PX4's Orbit defaults when DO_ORBIT leaves radius or speed NaN.
DEFAULT_ORBIT_RADIUS_M = 10.0
DEFAULT_ORBIT_SPEED_MPS = 1.0
#: PX4's Follow Target never flies lower than this above home.
FOLLOW_MIN_ALTITUDE_M = 1.0
#: A target moving slower than this keeps its last course.
FOLLOW_MIN_SPEED_MPS = 0.1
#: An orbit is flown toward the point this far ahead on the circle (s).
ORBIT_LOOKAHEAD_S = 0.5
#: Within this of its circle (m) a vehicle flies the orbit at the orbit's speed.
ORBIT_JOIN_M = 2.0


@dataclass(frozen=True, slots=True)
class Orbit:
    centre: Point
    radius_cells: float
    speed_mps: float
    clockwise: bool


@dataclass(frozen=True, slots=True)
class FollowTarget:
    cells: Point
    alt_amsl_m: float
    velocity_ne_mps: tuple[float, float]


def orbit_aim(orbit: Orbit, here: Point, dt_s: float, cell_m: float) -> Point:
    """The point ``ORBIT_LOOKAHEAD_S`` (or ``dt_s``, if longer) ahead of ``here`` on the circle."""
    angle = math.atan2(here[1] - orbit.centre[1], here[0] - orbit.centre[0])
    omega = orbit.speed_mps / (orbit.radius_cells * cell_m)
    lead_s = max(dt_s, ORBIT_LOOKAHEAD_S)
    angle += -omega * lead_s if orbit.clockwise else omega * lead_s
    return (
        orbit.centre[0] + orbit.radius_cells * math.cos(angle),
        orbit.centre[1] + orbit.radius_cells * math.sin(angle),
    )


def on_circle(orbit: Orbit, here: Point, cell_m: float) -> bool:
    """Whether ``here`` is within ``ORBIT_JOIN_M`` of the orbit's circle."""
    off_circle = abs(math.hypot(here[0] - orbit.centre[0], here[1] - orbit.centre[1]))
    return abs(off_circle - orbit.radius_cells) * cell_m <= ORBIT_JOIN_M


def follow_course_rad(
    previous: FollowTarget | None,
    cells: Point,
    velocity_ne_mps: tuple[float, float],
    course_rad: float,
    cell_m: float,
) -> float:
    """The followed target's course: its reported velocity's, else the way it moved since the
    last report, else ``course_rad`` (a target standing still keeps its last course)."""
    vn, ve = velocity_ne_mps
    if math.isfinite(vn) and math.isfinite(ve) and math.hypot(vn, ve) > FOLLOW_MIN_SPEED_MPS:
        return math.atan2(ve, vn)
    if previous is not None:
        dx, dy = cells[0] - previous.cells[0], cells[1] - previous.cells[1]
        if math.hypot(dx, dy) * cell_m > FOLLOW_MIN_SPEED_MPS:
            return math.atan2(dx, dy)
    return course_rad


def follow_offset(
    ap: Autopilot, target: FollowTarget, course_rad: float, cell_m: float
) -> tuple[Point, float]:
    """Where the follower flies (unclamped, in cells) and its height above home (m).

    PX4 keeps ``FLW_TGT_DST`` at ``FLW_TGT_FA`` from the target's course, at ``FLW_TGT_HT``
    (above home, or above the target with ``FLW_TGT_ALT_M`` = 2); ArduCopter flies the
    ``FOLL_OFS_*`` offsets north, east and down of the target.
    """
    if ap.flavour is Flavour.PX4:
        bearing = course_rad + math.radians(ap.params["FLW_TGT_FA"])
        distance_cells = ap.params["FLW_TGT_DST"] / cell_m
        offset = (math.sin(bearing) * distance_cells, math.cos(bearing) * distance_cells)
        if int(ap.params["FLW_TGT_ALT_M"]) == 2:
            height = target.alt_amsl_m + ap.params["FLW_TGT_HT"] - ap.home_alt_amsl_m
        else:
            height = ap.params["FLW_TGT_HT"]
    else:
        north, east = ap.params["FOLL_OFS_X"], ap.params["FOLL_OFS_Y"]
        offset = (east / cell_m, north / cell_m)
        height = target.alt_amsl_m - ap.home_alt_amsl_m - ap.params["FOLL_OFS_Z"]
    point = (target.cells[0] + offset[0], target.cells[1] + offset[1])
    return point, max(FOLLOW_MIN_ALTITUDE_M, height)
