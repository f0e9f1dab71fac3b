"""Where the world vehicle flies in each behaviour: the endpoint's horizontal guidance.

Each control step the navigator turns the autopilot's ``horizontal`` behaviour into world
waypoints (``World.set_waypoints``): the last position setpoint, a point moved by the commanded
velocity (so the vehicle flies at that velocity, bounded by its speed; ArduPilot stops when no
velocity target arrived for ``GUID_TIMEOUT``), the hold point (where it stopped, or a
DO_REPOSITION target), home, the current mission item (``sitl_mock.mission_flight``), the next
point of an orbit, or the follow-target position. It also owns the commands that need the map:
DO_REPOSITION, DO_ORBIT, MISSION_START, DO_SET_MISSION_CURRENT and DO_CHANGE_SPEED, and the
FOLLOW_TARGET input. Each step it puts the autopilot's speed and acceleration limits
(``sitl_mock.speed_limits``) on the world vehicle; a Hold brakes to its stopping point.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

from companion.core.geometry import GlobalPosition, GridFrame, Point
from companion.mavlink_facts import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_DO_ORBIT,
    MAV_CMD_DO_REPOSITION,
    MAV_CMD_DO_SET_MISSION_CURRENT,
    MAV_CMD_MISSION_START,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_FAILED,
    MAV_RESULT_UNSUPPORTED,
    MAV_SEVERITY_INFO,
    Flavour,
)
from sitl_mock.autopilot import Autopilot
from sitl_mock.change_speed import change_speed
from sitl_mock.dynamics import stopping_point
from sitl_mock.effects import CommandOutcome, Effect, StatusText
from sitl_mock.mission_flight import MissionEvent, MissionFlight, map_point
from sitl_mock.mission_protocol import MissionProtocol
from sitl_mock.modes import MISSION_MODE, PX4_HOLD, PX4_ORBIT, Behaviour
from sitl_mock.orbit_follow import (
    DEFAULT_ORBIT_RADIUS_M,
    DEFAULT_ORBIT_SPEED_MPS,
    FollowTarget,
    Orbit,
    follow_course_rad,
    follow_offset,
    on_circle,
    orbit_aim,
)
from sitl_mock.speed_limits import commanded_velocity, limits, max_speed_mps, seed_acceleration
from sitl_mock.world import World

#: Below this ground speed the heading of the last real motion is kept.
HEADING_MIN_SPEED_MPS = 0.05
_DEG_E7 = 1e7
#: A velocity setpoint is flown toward a point this far ahead (s), passed at its speed.
VELOCITY_LOOKAHEAD_S = 1.0
#: Keeps points strictly inside the map's half-open extent.
_EDGE_CELLS = 1e-6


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
        self.flight = MissionFlight(
            world=world,
            sysid=sysid,
            frame=frame,
            autopilot=autopilot,
            protocol=mission,
            on_effects=on_effects,
            on_mission=on_mission,
        )
        self._on_effects = on_effects
        self._on_mission = on_mission
        self.setpoint_cells: Point | None = None
        self.setpoint_seq = 0
        self.velocity_ned: tuple[float, float, float] | None = None
        #: the last position setpoint's velocity feed-forward (NED m/s) and its horizontal
        #: speed, None without one
        self.feed_forward_ned: tuple[float, float, float] | None = None
        self.feed_forward_mps: float | None = None
        #: the speed a DO_CHANGE_SPEED asked for (m/s), None = the flavour's default
        self.commanded_speed_mps: float | None = None
        self._unlimited = world.mission.pursuers.acceleration_mps2 == "unlimited"
        seed_acceleration(autopilot, world.mission)
        self.hold_cells: Point | None = None
        self._hold_seq = 0
        self.orbit: Orbit | None = None
        self.follow: FollowTarget | None = None
        self._follow_course_rad = 0.0
        self._applied: tuple[object, ...] | None = None
        self._last_s: float | None = None

    # -- inputs --------------------------------------------------------------------------------

    def set_position(
        self, cells: Point, feed_forward_ned: tuple[float, float, float] | None = None
    ) -> None:
        """A position setpoint, with the velocity feed-forward that came with it (if any)."""
        self.setpoint_cells = cells
        self.velocity_ned = None
        self.feed_forward_ned = feed_forward_ned
        self.feed_forward_mps = (
            None
            if feed_forward_ned is None
            else math.hypot(feed_forward_ned[0], feed_forward_ned[1])
        )
        self.setpoint_seq += 1

    def set_velocity(self, velocity_ned: tuple[float, float, float]) -> None:
        self.velocity_ned = velocity_ned

    def on_follow_target(
        self, lat_e7: int, lon_e7: int, alt_m: float, vn: float, ve: float
    ) -> None:
        position = GlobalPosition(lat_e7 / _DEG_E7, lon_e7 / _DEG_E7, alt_m)
        ned = self._frame.global_to_ned(position)
        cells = self._clamp(self._frame.ned_to_point(ned))
        self._follow_course_rad = follow_course_rad(
            self.follow, cells, (vn, ve), self._follow_course_rad, self._frame.cell_m
        )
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
        return map_point(self._world, self._frame, lat_deg, lon_deg)

    def _lat_lon(self, p: tuple[float, ...], frame: int | None) -> tuple[float, float]:
        scale = 1.0 if frame is None else _DEG_E7  # COMMAND_INT carries degE7
        return p[4] / scale, p[5] / scale

    def _max_speed_mps(self) -> float:
        return max_speed_mps(self._ap.flavour, self._ap.params)

    def _commanded_velocity(self, now_s: float, here: Point) -> tuple[float, float] | None:
        return commanded_velocity(
            self._ap,
            now_s,
            here,
            velocity_ned=self.velocity_ned,
            feed_forward_ned=self.feed_forward_ned,
            setpoint_cells=self.setpoint_cells,
            cell_m=self._frame.cell_m,
        )

    def _apply_limits(self, behaviour: Behaviour | None, velocity_mps: float | None) -> float:
        """Put the autopilot's speed and acceleration limits on the world vehicle; returns the
        end speed (cells per step) its waypoints are to be passed at."""
        feed_forward = velocity_mps if behaviour is Behaviour.SETPOINT else None
        passing: float | None = None
        if behaviour is Behaviour.ORBIT and self.orbit is not None:
            o, v = self.orbit, self._world.vehicles[self._sysid]
            if on_circle(o, (v.x, v.y), self._frame.cell_m):
                feed_forward = o.speed_mps  # on the circle: its speed
            else:
                passing = o.speed_mps  # on the way to it: the cruise speed
        elif behaviour is Behaviour.FOLLOW and self.follow is not None:
            passing = math.hypot(*self.follow.velocity_ne_mps)
        found = limits(
            self._ap.flavour,
            self._ap.params,
            behaviour or Behaviour.HOLD,
            commanded_mps=self.commanded_speed_mps,
            feed_forward_mps=feed_forward,
            unlimited=self._unlimited,
            pass_mps=passing,
        )
        cells_per_mps = self._world.tick_s / self._frame.cell_m
        v = self._world.vehicles[self._sysid]
        v.speed_cells_per_step = found.speed_mps * cells_per_mps
        v.accel_cells_per_step2 = (
            None
            if found.acceleration_mps2 is None
            else found.acceleration_mps2 * self._world.tick_s * cells_per_mps
        )
        return found.end_speed_mps * cells_per_mps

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
        if ap.flavour is not Flavour.PX4:
            return CommandOutcome(MAV_RESULT_UNSUPPORTED)  # ArduCopter has no DO_ORBIT
        if not ap.in_air:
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
        if not self.flight.plan:
            return CommandOutcome(
                MAV_RESULT_DENIED,
                (StatusText(MAV_SEVERITY_INFO, "Mission start denied: no mission"),),
            )
        first = p[0]
        if math.isfinite(first) and first >= 0 and first == int(first):
            self.flight.set_current(int(first))
        ap = self._ap
        effects = ap.enter_mode(ap.modes_by_name[MISSION_MODE[ap.flavour]])
        return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(effects))

    def set_mission_current(self, p: tuple[float, ...], frame: int | None) -> CommandOutcome:
        seq = p[0]
        if not (math.isfinite(seq) and seq == int(seq)) or not self.set_current(int(seq)):
            return CommandOutcome(MAV_RESULT_FAILED)
        return CommandOutcome(MAV_RESULT_ACCEPTED)

    def change_speed(self, p: tuple[float, ...], frame: int | None) -> CommandOutcome:
        """MAV_CMD_DO_CHANGE_SPEED (``sitl_mock.change_speed``)."""
        ap = self._ap
        change = change_speed(ap.flavour, ap.mode.behaviour, p, self._max_speed_mps())
        if change.changes:
            self.commanded_speed_mps = change.speed_mps
        return CommandOutcome(change.result)

    def rules(self) -> dict[int, Callable[[tuple[float, ...], int | None], CommandOutcome]]:
        return {
            MAV_CMD_DO_CHANGE_SPEED: self.change_speed,
            MAV_CMD_DO_REPOSITION: self.reposition,
            MAV_CMD_DO_ORBIT: self.do_orbit,
            MAV_CMD_MISSION_START: self.mission_start,
            MAV_CMD_DO_SET_MISSION_CURRENT: self.set_mission_current,
        }

    # -- mission -------------------------------------------------------------------------------

    @property
    def mission_current(self) -> int:
        return self.flight.current

    @property
    def mission_started(self) -> bool:
        return self.flight.started

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT: False if the plan has no such item."""
        return self.flight.set_current(seq)

    # -- the control step ----------------------------------------------------------------------

    def steer(self, now_s: float) -> None:
        """Keep the world vehicle's activity and waypoints in line with the autopilot."""
        dt = 0.0 if self._last_s is None else max(0.0, now_s - self._last_s)
        self._last_s = now_s
        self.flight.sync()
        ap = self._ap
        vehicle = self._world.vehicles[self._sysid]
        if ap.mode.behaviour is Behaviour.MISSION and not vehicle.crashed:
            mission_point = self.flight.fly()
        else:
            mission_point = None
        behaviour = ap.horizontal
        vehicle.active = behaviour is not None and not vehicle.crashed
        here = (vehicle.x, vehicle.y)
        velocity_mps: float | None = None
        points: list[Point] | None = None
        key: tuple[object, ...]
        commanded = (
            self._commanded_velocity(now_s, here) if behaviour is Behaviour.SETPOINT else None
        )
        if commanded is not None:
            vn, ve = commanded
            velocity_mps = math.hypot(vn, ve)
            # a point a second ahead, passed at the commanded speed: the velocity is flown
            step = max(dt, VELOCITY_LOOKAHEAD_S) / self._frame.cell_m
            ahead = (here[0] + ve * step, here[1] + vn * step)
            if velocity_mps <= HEADING_MIN_SPEED_MPS:
                ahead = stopping_point(vehicle)
            points = [self._clamp(ahead)]
            key = ("velocity", points[0])
        elif behaviour is Behaviour.ORBIT and self.orbit is not None:
            target = orbit_aim(self.orbit, here, dt, self._frame.cell_m)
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
        end_speed = self._apply_limits(behaviour, velocity_mps)
        if key == self._applied:
            return
        self._applied = key
        world, sysid = self._world, self._sysid
        if points is not None:
            world.set_waypoints(sysid, points, end_speed_cells_per_step=end_speed)
        elif behaviour is Behaviour.SETPOINT and self.setpoint_cells is not None:
            world.set_waypoints(sysid, [self.setpoint_cells], end_speed_cells_per_step=end_speed)
        elif behaviour is Behaviour.RTL:
            world.set_waypoints(sysid, [self.home_cells])
        elif behaviour is Behaviour.HOLD and self.hold_cells is not None:
            world.set_waypoints(sysid, [self.hold_cells])
        else:
            # Hold (and on the ground): brake to a stop and stay there.
            world.set_waypoints(sysid, [self._clamp(stopping_point(vehicle))])
        if behaviour is not Behaviour.HOLD:
            self.hold_cells = None

    def _follow_point(self) -> Point:
        target = self.follow
        assert target is not None
        point, height_m = follow_offset(
            self._ap, target, self._follow_course_rad, self._frame.cell_m
        )
        self._ap.set_altitude_goal(height_m)
        return self._clamp(point)
