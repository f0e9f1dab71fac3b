"""Where the world vehicle flies in each behaviour: the endpoint's horizontal guidance.

Each control step the navigator turns the autopilot's ``horizontal`` behaviour into world
waypoints (``World.set_waypoints``): the last position setpoint, a point moved by the commanded
velocity (so the vehicle flies at that velocity, bounded by its speed), the hold point (where it
stopped, or a DO_REPOSITION target), home, the current mission item, the next point of an orbit,
or the follow-target position (ArduPilot stops when no velocity target arrived for
``GUID_TIMEOUT``). It also owns the commands that need the map: DO_REPOSITION,
DO_ORBIT, MISSION_START and DO_SET_MISSION_CURRENT, and the FOLLOW_TARGET input.

Mission items flown: NAV_WAYPOINT (reached within its acceptance radius, else ``NAV_ACC_RAD`` /
``WPNAV_RADIUS``), NAV_TAKEOFF, NAV_LAND, NAV_RETURN_TO_LAUNCH; other items (DO_CHANGE_SPEED,
camera, ...) are passed over. PX4 takes off by itself when the mission starts on the ground;
ArduPilot's item 0 is home and is not flown, and on the ground it needs a NAV_TAKEOFF item.
After the last item the vehicle holds (PX4: AUTO.LOITER).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from companion.core.geometry import GlobalPosition, GridFrame
from sitl_mock.autopilot import Autopilot
from sitl_mock.effects import CommandOutcome, Effect, StatusText
from sitl_mock.mav_numbers import (
    MAV_CMD_DO_ORBIT,
    MAV_CMD_DO_REPOSITION,
    MAV_CMD_DO_SET_MISSION_CURRENT,
    MAV_CMD_MISSION_START,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    MAV_MISSION_TYPE_MISSION,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_FAILED,
    MAV_SEVERITY_INFO,
    Flavour,
    LandedState,
)
from sitl_mock.mission_protocol import MissionItem, MissionProtocol
from sitl_mock.modes import MISSION_MODE, PX4_HOLD, PX4_ORBIT, RTL_MODE, Behaviour
from sitl_mock.world import Point, World

#: The mission items the mock flies; the others are passed over.
FLOWN_ITEMS = frozenset(
    {MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_TAKEOFF, MAV_CMD_NAV_LAND, MAV_CMD_NAV_RETURN_TO_LAUNCH}
)
#: PX4's Orbit defaults when DO_ORBIT leaves radius or speed NaN.
DEFAULT_ORBIT_RADIUS_M = 10.0
DEFAULT_ORBIT_SPEED_MPS = 1.0
#: A waypoint's height counts as reached within this.
ALTITUDE_ACCEPT_M = 1.0
#: PX4's Follow Target never flies lower than this above home.
FOLLOW_MIN_ALTITUDE_M = 1.0
#: Below this ground speed the heading of the last real motion is kept.
HEADING_MIN_SPEED_MPS = 0.05
#: A target moving slower than this keeps its last course.
FOLLOW_MIN_SPEED_MPS = 0.1
_DEG_E7 = 1e7
#: Keeps points strictly inside the map's half-open extent.
_EDGE_CELLS = 1e-6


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


@dataclass(frozen=True, slots=True)
class MissionEvent:
    """What the endpoint should tell: a new current item and/or an item reached."""

    current: int | None = None
    reached: int | None = None


class Navigator:
    """The horizontal guidance of one vehicle (see the module docstring)."""

    def __init__(
        self,
        *,
        world: World,
        sysid: int,
        frame: GridFrame,
        autopilot: Autopilot,
        home_cells: Point,
        mission: MissionProtocol,
        on_effects: Callable[[Iterable[Effect]], None],
        on_mission: Callable[[MissionEvent], None],
    ) -> None:
        self._world = world
        self._sysid = sysid
        self._frame = frame
        self._ap = autopilot
        self.home_cells = home_cells
        self.mission = mission
        self._on_effects = on_effects
        self._on_mission = on_mission
        self.setpoint_cells: Point | None = None
        self.setpoint_seq = 0
        self.velocity_ned: tuple[float, float, float] | None = None
        self.hold_cells: Point | None = None
        self._hold_seq = 0
        self.orbit: Orbit | None = None
        self.follow: FollowTarget | None = None
        self._follow_course_rad = 0.0
        self.mission_current = 0
        self.mission_started = False
        self._mission_version = -1
        self._applied: tuple[object, ...] | None = None
        self._last_s: float | None = None

    # -- inputs --------------------------------------------------------------------------------

    def set_position(self, cells: Point) -> None:
        self.setpoint_cells = cells
        self.velocity_ned = None
        self.setpoint_seq += 1

    def set_velocity(self, velocity_ned: tuple[float, float, float]) -> None:
        self.velocity_ned = velocity_ned

    def on_follow_target(
        self, lat_e7: int, lon_e7: int, alt_m: float, vn: float, ve: float
    ) -> None:
        position = GlobalPosition(lat_e7 / _DEG_E7, lon_e7 / _DEG_E7, alt_m)
        ned = self._frame.global_to_ned(position)
        cells = self._clamp(self._frame.ned_to_point(ned))
        if math.isfinite(vn) and math.isfinite(ve) and math.hypot(vn, ve) > FOLLOW_MIN_SPEED_MPS:
            self._follow_course_rad = math.atan2(ve, vn)
        elif self.follow is not None:
            dx, dy = cells[0] - self.follow.cells[0], cells[1] - self.follow.cells[1]
            if math.hypot(dx, dy) * self._frame.cell_m > FOLLOW_MIN_SPEED_MPS:
                self._follow_course_rad = math.atan2(dx, dy)
        self.follow = FollowTarget(cells, alt_m, (vn, ve))

    def reset_applied(self) -> None:
        self._applied = None

    # -- geometry ------------------------------------------------------------------------------

    def _clamp(self, p: Point) -> Point:
        grid = self._world.grid
        return (
            min(max(p[0], 0.0), grid.width - _EDGE_CELLS),
            min(max(p[1], 0.0), grid.height - _EDGE_CELLS),
        )

    def _global_point(self, lat_deg: float, lon_deg: float) -> Point | None:
        ned = self._frame.global_to_ned(GlobalPosition(lat_deg, lon_deg, self._frame.origin.alt_m))
        point = self._frame.ned_to_point(ned)
        grid = self._world.grid
        if not (0 <= point[0] < grid.width and 0 <= point[1] < grid.height):
            return None
        return point

    def _lat_lon(self, p: tuple[float, ...], frame: int | None) -> tuple[float, float]:
        scale = 1.0 if frame is None else _DEG_E7  # COMMAND_INT carries degE7
        return p[4] / scale, p[5] / scale

    def _item_point(self, item: MissionItem) -> Point | None:
        if item.x == 0 and item.y == 0:
            return None
        return self._global_point(item.x / _DEG_E7, item.y / _DEG_E7)

    def _item_altitude(self, item: MissionItem) -> float | None:
        if not math.isfinite(item.z):
            return None
        if item.frame in (MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            return item.z
        return item.z - self._ap.home_alt_amsl_m

    def _max_speed_mps(self) -> float:
        v = self._world.vehicles[self._sysid]
        speed = v.speed_cells_per_step * self._frame.cell_m / self._world.tick_s
        limit = (
            self._ap.params["MPC_XY_VEL_MAX"]
            if self._ap.flavour is Flavour.PX4
            else self._ap.params["WPNAV_SPEED"] / 100.0
        )
        return max(0.0, min(speed, limit))

    # -- commands ------------------------------------------------------------------------------

    def reposition(self, p: tuple[float, ...], frame: int | None) -> CommandOutcome:
        ap = self._ap
        if not ap.in_air:
            return CommandOutcome(MAV_RESULT_DENIED)
        lat, lon = self._lat_lon(p, frame)
        point = self._global_point(lat, lon) if math.isfinite(lat) and math.isfinite(lon) else None
        if point is None:
            return CommandOutcome(MAV_RESULT_DENIED)
        altitude = p[6] - ap.home_alt_amsl_m if math.isfinite(p[6]) else ap.altitude_m
        if ap.flavour is Flavour.ARDUPILOT:
            if ap.mode.behaviour is not Behaviour.SETPOINT:
                effects = ap.enter_mode(ap.modes_by_name["GUIDED"])
            else:
                effects = []
            self.set_position(point)
            ap.setpoint_altitude_m = max(0.0, altitude)
            ap.set_altitude_goal(altitude)
            return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(effects))
        effects = ap.enter_mode(ap.modes_by_name[PX4_HOLD])
        self.hold_cells = point
        self._hold_seq += 1
        ap.set_altitude_goal(altitude)
        return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(effects))

    def do_orbit(self, p: tuple[float, ...], frame: int | None) -> CommandOutcome:
        ap = self._ap
        if ap.flavour is not Flavour.PX4 or not ap.in_air:
            return CommandOutcome(MAV_RESULT_DENIED)
        v = self._world.vehicles[self._sysid]
        lat, lon = self._lat_lon(p, frame)
        if math.isfinite(lat) and math.isfinite(lon) and (lat, lon) != (0.0, 0.0):
            centre = self._global_point(lat, lon)
            if centre is None:
                return CommandOutcome(MAV_RESULT_DENIED)
        else:
            centre = (v.x, v.y)
        radius = p[0] if math.isfinite(p[0]) and p[0] != 0 else DEFAULT_ORBIT_RADIUS_M
        speed = abs(p[1]) if math.isfinite(p[1]) and p[1] != 0 else DEFAULT_ORBIT_SPEED_MPS
        self.orbit = Orbit(centre, abs(radius) / self._frame.cell_m, speed, radius > 0)
        effects = ap.enter_mode(ap.modes_by_name[PX4_ORBIT])
        if math.isfinite(p[6]):
            ap.set_altitude_goal(p[6] - ap.home_alt_amsl_m)
        return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(effects))

    def mission_start(self, p: tuple[float, ...], frame: int | None) -> CommandOutcome:
        if not self.mission.plans[MAV_MISSION_TYPE_MISSION]:
            return CommandOutcome(
                MAV_RESULT_DENIED,
                (StatusText(MAV_SEVERITY_INFO, "Mission start denied: no mission"),),
            )
        first = p[0]
        if math.isfinite(first) and first >= 0 and first == int(first):
            self._set_current(int(first))
        ap = self._ap
        effects = ap.enter_mode(ap.modes_by_name[MISSION_MODE[ap.flavour]])
        self.mission_started = True
        return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(effects))

    def set_mission_current(self, p: tuple[float, ...], frame: int | None) -> CommandOutcome:
        seq = p[0]
        if not (math.isfinite(seq) and seq == int(seq)) or not self.set_current(int(seq)):
            return CommandOutcome(MAV_RESULT_FAILED)
        return CommandOutcome(MAV_RESULT_ACCEPTED)

    def rules(self) -> dict[int, Callable[[tuple[float, ...], int | None], CommandOutcome]]:
        return {
            MAV_CMD_DO_REPOSITION: self.reposition,
            MAV_CMD_DO_ORBIT: self.do_orbit,
            MAV_CMD_MISSION_START: self.mission_start,
            MAV_CMD_DO_SET_MISSION_CURRENT: self.set_mission_current,
        }

    # -- mission -------------------------------------------------------------------------------

    def _plan(self) -> list[MissionItem]:
        return self.mission.plans[MAV_MISSION_TYPE_MISSION]

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT: False if the plan has no such item."""
        if not 0 <= seq < len(self._plan()):
            return False
        self._set_current(seq)
        return True

    def _set_current(self, seq: int) -> None:
        self.mission_current = seq
        self._on_mission(MissionEvent(current=seq))

    def _sync_plan(self) -> None:
        version = self.mission.versions[MAV_MISSION_TYPE_MISSION]
        if version != self._mission_version:
            self._mission_version = version
            self.mission_started = False
            self._ap.mission_ready = bool(self._plan())
            start = 1 if self._ap.flavour is Flavour.ARDUPILOT and len(self._plan()) > 1 else 0
            self._set_current(start)

    def _advance(self) -> None:
        reached = self.mission_current
        nxt = reached + 1
        self._on_mission(MissionEvent(reached=reached))
        if nxt < len(self._plan()):
            self._set_current(nxt)
        else:
            self.mission_current = nxt  # past the end: done
            self.mission_started = False
            ap = self._ap
            hold = PX4_HOLD if ap.flavour is Flavour.PX4 else "LOITER"
            self._on_effects(ap.enter_mode(ap.modes_by_name[hold]))

    def _fly_mission(self) -> Point | None:
        """Run the mission's current item; the point to fly to (None: hold where it is)."""
        ap = self._ap
        plan = self._plan()
        v = self._world.vehicles[self._sysid]
        if ap.flavour is Flavour.ARDUPILOT and self.mission_current == 0 and len(plan) > 1:
            self._set_current(1)  # ArduPilot's item 0 is home: a mission starts at 1
        for _ in range(len(plan) + 1):
            if self.mission_current >= len(plan):
                return None
            item = plan[self.mission_current]
            if item.command not in FLOWN_ITEMS:
                self._advance()  # a DO_* or unsupported item: passed over
                continue
            point = self._item_point(item)
            altitude = self._item_altitude(item)
            if item.command == MAV_CMD_NAV_TAKEOFF or (
                not ap.in_air and ap.flavour is Flavour.PX4 and item.command == MAV_CMD_NAV_WAYPOINT
            ):
                if not ap.armed:
                    return None
                goal = (
                    altitude if altitude and altitude > 0 else ap.params.get("MIS_TAKEOFF_ALT", 2.5)
                )
                if not ap.in_air:
                    ap.begin_takeoff(goal)
                    return None
                if item.command != MAV_CMD_NAV_TAKEOFF:
                    pass  # an automatic PX4 take-off is over: fly the waypoint
                elif (
                    ap.landed_state is LandedState.IN_AIR
                    and ap.altitude_m >= goal - ALTITUDE_ACCEPT_M
                ):
                    self._advance()
                    continue
                else:
                    ap.set_altitude_goal(goal)
                    return None
            if not ap.in_air or ap.landed_state is not LandedState.IN_AIR:
                return None
            if item.command == MAV_CMD_NAV_WAYPOINT:
                if altitude is not None:
                    ap.set_altitude_goal(altitude)
                target = point if point is not None else (v.x, v.y)
                radius_m = (
                    item.param2
                    if math.isfinite(item.param2) and item.param2 > 0
                    else (
                        ap.params["NAV_ACC_RAD"]
                        if ap.flavour is Flavour.PX4
                        else ap.params["WPNAV_RADIUS"] / 100.0
                    )
                )
                distance_m = math.dist(target, (v.x, v.y)) * self._frame.cell_m
                height_ok = altitude is None or abs(ap.altitude_m - altitude) <= ALTITUDE_ACCEPT_M
                if distance_m <= min(radius_m, self._frame.cell_m) and height_ok:
                    self._advance()
                    continue
                return target
            if item.command == MAV_CMD_NAV_LAND:
                if point is not None and math.dist(point, (v.x, v.y)) * self._frame.cell_m > 0.5:
                    return point
                self._on_mission(MissionEvent(reached=self.mission_current))
                self.mission_current = len(plan)
                ap.begin_landing()
                return None
            if item.command == MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self._on_mission(MissionEvent(reached=self.mission_current))
                self.mission_current = len(plan)
                self.mission_started = False
                self._on_effects(ap.enter_mode(ap.modes_by_name[RTL_MODE[ap.flavour]]))
                return None
        return None

    # -- the control step ----------------------------------------------------------------------

    def steer(self, now_s: float) -> None:
        """Keep the world vehicle's activity and waypoints in line with the autopilot."""
        dt = 0.0 if self._last_s is None else max(0.0, now_s - self._last_s)
        self._last_s = now_s
        self._sync_plan()
        ap = self._ap
        vehicle = self._world.vehicles[self._sysid]
        if ap.mode.behaviour is Behaviour.MISSION and not vehicle.crashed:
            if not self.mission_started and self.mission_current < len(self._plan()):
                self.mission_started = True
            mission_point = self._fly_mission()
        else:
            mission_point = None
        behaviour = ap.horizontal
        vehicle.active = behaviour is not None and not vehicle.crashed
        here = (vehicle.x, vehicle.y)
        points: list[Point] | None = None
        key: tuple[object, ...]
        if behaviour is Behaviour.SETPOINT and self.velocity_ned is not None:
            vn, ve, _ = self.velocity_ned
            last = ap.last_setpoint_s
            if (
                ap.flavour is Flavour.ARDUPILOT
                and last is not None
                and now_s - last > ap.params["GUID_TIMEOUT"]
            ):
                vn = ve = 0.0  # ArduCopter stops when velocity commands stop for GUID_TIMEOUT
            speed = math.hypot(vn, ve)
            cap = self._max_speed_mps()
            if speed > cap > 0:
                vn, ve = vn * cap / speed, ve * cap / speed
            step = dt / self._frame.cell_m
            points = [self._clamp((here[0] + ve * step, here[1] + vn * step))]
            key = ("velocity", points[0])
        elif behaviour is Behaviour.ORBIT and self.orbit is not None:
            o = self.orbit
            angle = math.atan2(here[1] - o.centre[1], here[0] - o.centre[0])
            omega = o.speed_mps / (o.radius_cells * self._frame.cell_m)
            angle += -omega * dt if o.clockwise else omega * dt
            target = (
                o.centre[0] + o.radius_cells * math.cos(angle),
                o.centre[1] + o.radius_cells * math.sin(angle),
            )
            points = [self._clamp(target)]
            key = ("orbit", points[0])
        elif behaviour is Behaviour.FOLLOW and self.follow is not None:
            points = [self._follow_point()]
            key = ("follow", points[0])
        elif behaviour is Behaviour.MISSION:
            key = ("mission", self.mission_current, mission_point is None)
            if mission_point is not None:
                points = [mission_point]
        else:
            key = (behaviour, self.setpoint_seq if behaviour is Behaviour.SETPOINT else 0)
            if behaviour is Behaviour.HOLD:
                key = (behaviour, self._hold_seq)
        if key == self._applied:
            return
        self._applied = key
        if points is not None:
            self._world.set_waypoints(self._sysid, points)
        elif behaviour is Behaviour.SETPOINT and self.setpoint_cells is not None:
            self._world.set_waypoints(self._sysid, [self.setpoint_cells])
        elif behaviour is Behaviour.RTL:
            self._world.set_waypoints(self._sysid, [self.home_cells])
        elif behaviour is Behaviour.HOLD and self.hold_cells is not None:
            self._world.set_waypoints(self._sysid, [self.hold_cells])
        else:
            # Hold (and on the ground): stay exactly where it is now.
            self._world.set_waypoints(self._sysid, [here])
        if behaviour is not Behaviour.HOLD:
            self.hold_cells = None

    def _follow_point(self) -> Point:
        ap = self._ap
        target = self.follow
        assert target is not None
        if ap.flavour is Flavour.PX4:
            bearing = self._follow_course_rad + math.radians(ap.params["FLW_TGT_FA"])
            distance_cells = ap.params["FLW_TGT_DST"] / self._frame.cell_m
            offset = (math.sin(bearing) * distance_cells, math.cos(bearing) * distance_cells)
            if int(ap.params["FLW_TGT_ALT_M"]) == 2:
                height = target.alt_amsl_m + ap.params["FLW_TGT_HT"] - ap.home_alt_amsl_m
            else:
                height = ap.params["FLW_TGT_HT"]
        else:
            north, east = ap.params["FOLL_OFS_X"], ap.params["FOLL_OFS_Y"]
            offset = (east / self._frame.cell_m, north / self._frame.cell_m)
            height = target.alt_amsl_m - ap.home_alt_amsl_m - ap.params["FOLL_OFS_Z"]
        ap.set_altitude_goal(max(FOLLOW_MIN_ALTITUDE_M, height))
        return self._clamp((target.cells[0] + offset[0], target.cells[1] + offset[1]))
