"""The telemetry a mock vehicle sends, one encoder per message, from the world's truth.

Time stamps in messages (``time_boot_ms``, ``time_usec``) are simulated time; positions and
velocities come from the world vehicle (horizontal) and the autopilot (vertical).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mavlink

from companion.core.geometry import LocalNED
from companion.mavlink_facts import GPS_FIX_TYPE_3D_FIX, GPS_FIX_TYPE_NO_FIX, Flavour
from sitl_mock.decoys import AdsbReport, DecoyTraffic, target_identity
from sitl_mock.mav_numbers import MAV_AUTOPILOT_BY_FLAVOUR
from sitl_mock.streams import LOCAL_POSITION_ID, StreamSchedule

if TYPE_CHECKING:
    from companion.core.geometry import Point
    from sitl_mock.autopilot import Autopilot
    from sitl_mock.clock import Clock
    from sitl_mock.world import World

ADSB_FLAGS: int = (
    mavlink.ADSB_FLAGS_VALID_COORDS
    | mavlink.ADSB_FLAGS_VALID_ALTITUDE
    | mavlink.ADSB_FLAGS_VALID_HEADING
    | mavlink.ADSB_FLAGS_VALID_VELOCITY
    | mavlink.ADSB_FLAGS_VALID_CALLSIGN
)

#: The heartbeat's MAVLink protocol version field.
MAVLINK_VERSION = 3
#: SYS_STATUS sensor bits MAVSDK turns into health: gyro, accel, mag, baro, GPS, RC, pre-arm.
SENSORS: int = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)
PREARM: int = mavlink.MAV_SYS_STATUS_PREARM_CHECK
#: SYS_STATUS's load (per mille), battery voltage (mV), current (-1 = unknown), remaining (%).
LOAD_PERMILLE = 200
BATTERY_MV = 12600
BATTERY_CURRENT_UNKNOWN = -1
BATTERY_REMAINING_PCT = 100
#: AUTOPILOT_VERSION's capabilities and flight software version ("1.14.0").
CAPABILITIES: int = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
#: How each firmware encodes integer parameters in PARAM_VALUE (see sitl_mock.params).
PARAM_ENCODING: dict[Flavour, int] = {
    Flavour.PX4: mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
    Flavour.ARDUPILOT: mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST,
}
#: GPS_RAW_INT's accuracy figures for a healthy fix: HDOP/VDOP (x100), satellites.
GPS_DOP_X100 = 80
GPS_SATELLITES = 12
FLIGHT_SW_VERSION = 0x010E0000
#: OBSTACLE_DISTANCE: one ray every this many degrees (72 rays), its largest encodable range.
RAY_INCREMENT_DEG = 5
MAX_DISTANCE_CM = 65533
#: Below this ground speed the heading of the last real motion is kept.
HEADING_MIN_SPEED_MPS = 0.05
#: An unrotated attitude quaternion (w, x, y, z).
IDENTITY_QUATERNION = [1.0, 0.0, 0.0, 0.0]

_DEG_E7 = 1e7
_MM_PER_M = 1000
_CM_PER_M = 100
_CDEG_PER_DEG = 100
_CDEG_FULL_TURN = 36000
_UINT16_MAX = 0xFFFF


def clamp_i16(value: float) -> int:
    return max(-32768, min(32767, round(value)))


class Telemetry:
    """The encoders of one vehicle; ``senders`` maps each message id to its encoder."""

    def __init__(
        self,
        *,
        world: World,
        sysid: int,
        autopilot: Autopilot,
        clock: Clock,
        mav: Any,
        send: Callable[[Any], None],
        streams: StreamSchedule,
        home_cells: Point,
        local_origin: LocalNED | None = None,
    ) -> None:
        self._world = world
        self._sysid = sysid
        self._autopilot = autopilot
        self._clock = clock
        self._mav = mav
        self._send = send
        self._streams = streams
        self._home_cells = home_cells
        #: where LOCAL_POSITION_NED's origin is, in the mission frame (the map's SW corner: 0)
        self.local_origin = local_origin or LocalNED(0.0, 0.0, 0.0)
        self._frame = world.mission.frame()
        self._decoys = DecoyTraffic(world.mission)
        self._last_altitude_m = 0.0
        self._last_sim_s = clock.sim_s
        self._local_position_sent_sim_s: float | None = None
        self._vz_mps = 0.0
        self._heading_deg = 0.0
        #: the vehicle's yaw (rad, clockwise from North), kept by the endpoint
        self.yaw_rad = 0.0
        self.senders: dict[int, Callable[[], None]] = {
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self.send_heartbeat,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self.send_sys_status,
            mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.send_extended_sys_state,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.send_global_position,
            LOCAL_POSITION_ID: self.send_local_position,
            mavlink.MAVLINK_MSG_ID_OBSTACLE_DISTANCE: self.send_obstacle_distance,
            mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE: self.send_adsb_target,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: self.send_home_position,
            mavlink.MAVLINK_MSG_ID_ATTITUDE: self.send_attitude,
            mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: self.send_gps_global_origin,
            mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: self.send_gps_raw,
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.send_autopilot_version,
        }

    def note_time(self) -> None:
        """After a world advance: update the vertical speed from the altitude change."""
        now = self._clock.sim_s
        dt = now - self._last_sim_s
        if dt > 0:
            self._vz_mps = -(self._autopilot.altitude_m - self._last_altitude_m) / dt
            self._last_altitude_m = self._autopilot.altitude_m
            self._last_sim_s = now

    def ned_now(self) -> LocalNED:
        """Where the vehicle is in the mission frame (origin: the map's south-west corner)."""
        v = self._world.vehicles[self._sysid]
        return self._frame.point_to_ned(v.x, v.y, self._autopilot.altitude_m)

    def to_local(self, ned: LocalNED) -> LocalNED:
        """A mission-frame point in the vehicle's local frame (LOCAL_POSITION_NED's)."""
        o = self.local_origin
        return LocalNED(ned.north_m - o.north_m, ned.east_m - o.east_m, ned.down_m - o.down_m)

    def _time_boot_ms(self) -> int:
        return int(self._clock.sim_s * 1000) & 0xFFFFFFFF

    def _time_usec(self) -> int:
        return int(self._clock.sim_s * 1e6)

    def velocity_ned_mps(self) -> tuple[float, float, float]:
        v = self._world.vehicles[self._sysid]
        scale = self._frame.cell_m / self._world.tick_s
        return (v.vy_cells_per_step * scale, v.vx_cells_per_step * scale, self._vz_mps)

    def send_heartbeat(self) -> None:
        ap = self._autopilot
        self._send(
            self._mav.heartbeat_encode(
                mavlink.MAV_TYPE_QUADROTOR,
                MAV_AUTOPILOT_BY_FLAVOUR[ap.flavour],
                ap.base_mode,
                ap.custom_mode,
                ap.system_status,
                MAVLINK_VERSION,
            )
        )

    def send_sys_status(self) -> None:
        health = SENSORS if not self._autopilot.crashed else SENSORS & ~PREARM
        self._send(
            self._mav.sys_status_encode(
                SENSORS,
                SENSORS,
                health,
                LOAD_PERMILLE,
                BATTERY_MV,
                BATTERY_CURRENT_UNKNOWN,
                BATTERY_REMAINING_PCT,
                0,
                0,
                0,
                0,
                0,
                0,
            )
        )

    def send_extended_sys_state(self) -> None:
        vtol_state = mavlink.MAV_VTOL_STATE_UNDEFINED
        self._send(
            self._mav.extended_sys_state_encode(vtol_state, int(self._autopilot.landed_state))
        )

    def send_global_position(self) -> None:
        ned = self.ned_now()
        pos = self._frame.ned_to_global(ned)
        vn, ve, vd = self.velocity_ned_mps()
        if math.hypot(vn, ve) > HEADING_MIN_SPEED_MPS:
            self._heading_deg = math.degrees(math.atan2(ve, vn)) % 360
        self._send(
            self._mav.global_position_int_encode(
                self._time_boot_ms(),
                round(pos.lat_deg * _DEG_E7),
                round(pos.lon_deg * _DEG_E7),
                round(pos.alt_m * _MM_PER_M),
                round(self._autopilot.altitude_m * _MM_PER_M),
                clamp_i16(vn * _CM_PER_M),
                clamp_i16(ve * _CM_PER_M),
                clamp_i16(vd * _CM_PER_M),
                # hdg is the vehicle's heading (yaw), as ATTITUDE reports it; GPS_RAW_INT's
                # cog is the course
                round(math.degrees(self.yaw_rad) * _CDEG_PER_DEG) % _CDEG_FULL_TURN,
            )
        )

    def send_local_position(self) -> None:
        self._local_position_sent_sim_s = self._clock.sim_s
        ned = self.to_local(self.ned_now())
        vn, ve, vd = self.velocity_ned_mps()
        self._send(
            self._mav.local_position_ned_encode(
                self._time_boot_ms(), ned.north_m, ned.east_m, ned.down_m, vn, ve, vd
            )
        )

    def send_home_position(self) -> None:
        home = self._frame.point_to_ned(self._home_cells[0], self._home_cells[1], 0.0)
        pos = self._frame.ned_to_global(home)
        local = self.to_local(home)
        self._send(
            self._mav.home_position_encode(
                round(pos.lat_deg * _DEG_E7),
                round(pos.lon_deg * _DEG_E7),
                round(pos.alt_m * _MM_PER_M),
                local.north_m,
                local.east_m,
                local.down_m,
                IDENTITY_QUATERNION,
                0.0,
                0.0,
                0.0,
                self._time_usec(),
            )
        )

    def send_gps_global_origin(self) -> None:
        """The global position of the local frame's origin (on request, as PX4 answers it)."""
        pos = self._frame.ned_to_global(self.local_origin)
        self._send(
            self._mav.gps_global_origin_encode(
                round(pos.lat_deg * _DEG_E7),
                round(pos.lon_deg * _DEG_E7),
                round(pos.alt_m * _MM_PER_M),
                self._time_usec(),
            )
        )

    def send_attitude(self) -> None:
        # Level flight: the mock has no attitude dynamics, only a heading.
        yaw = math.remainder(self.yaw_rad, 2 * math.pi)
        self._send(self._mav.attitude_encode(self._time_boot_ms(), 0.0, 0.0, yaw, 0.0, 0.0, 0.0))

    def send_gps_raw(self) -> None:
        pos = self._frame.ned_to_global(self.ned_now())
        vn, ve, _ = self.velocity_ned_mps()
        failed = self._autopilot.gps_failed
        course_cdeg = round(self._heading_deg * _CDEG_PER_DEG) % _CDEG_FULL_TURN
        self._send(
            self._mav.gps_raw_int_encode(
                self._time_usec(),
                GPS_FIX_TYPE_NO_FIX if failed else GPS_FIX_TYPE_3D_FIX,
                0 if failed else round(pos.lat_deg * _DEG_E7),
                0 if failed else round(pos.lon_deg * _DEG_E7),
                0 if failed else round(pos.alt_m * _MM_PER_M),
                _UINT16_MAX if failed else GPS_DOP_X100,
                _UINT16_MAX if failed else GPS_DOP_X100,
                min(_UINT16_MAX - 1, round(math.hypot(vn, ve) * _CM_PER_M)),
                course_cdeg,
                0 if failed else GPS_SATELLITES,
            )
        )

    def send_autopilot_version(self) -> None:
        self._send(
            self._mav.autopilot_version_encode(
                CAPABILITIES | PARAM_ENCODING[self._autopilot.flavour],
                FLIGHT_SW_VERSION,
                0,
                0,
                0,
                [0] * 8,
                [0] * 8,
                [0] * 8,
                0,
                0,
                self._sysid,
            )
        )

    def obstacle_distances_cm(self) -> tuple[list[int], int, int]:
        """OBSTACLE_DISTANCE's (distances, min_distance, max_distance) in centimetres."""
        cm_per_cell = self._frame.cell_m * _CM_PER_M
        sensor_range_cells = self._world.mission.pursuers.sensor_range_cells
        max_cm = min(MAX_DISTANCE_CM, round(sensor_range_cells * cm_per_cell))
        distances = [
            max_cm + 1 if d is None else min(max_cm, round(d * cm_per_cell))
            for d in self._world.obstacle_distances(self._sysid)
        ]
        return distances, 0, max_cm

    def send_obstacle_distance(self) -> None:
        # A scan is only as good as the position it is placed at. Between two position samples
        # the vehicle may start, stop or turn (it flies setpoint to setpoint), so a companion
        # extrapolating the last sample can be off by a tenth of a cell, enough to put a hit on
        # a wall's free side. A sample of the same instant right before the scan removes that.
        stream_on = self._streams.is_on(LOCAL_POSITION_ID)
        if stream_on and self._local_position_sent_sim_s != self._clock.sim_s:
            self.send_local_position()
        distances, min_cm, max_cm = self.obstacle_distances_cm()
        self._send(
            self._mav.obstacle_distance_encode(
                self._time_usec(),
                mavlink.MAV_DISTANCE_SENSOR_LASER,
                distances,
                RAY_INCREMENT_DEG,
                min_cm,
                max_cm,
                float(RAY_INCREMENT_DEG),
                0.0,
                mavlink.MAV_FRAME_LOCAL_NED,
            )
        )

    def send_adsb_target(self) -> None:
        """The ADS-B traffic this vehicle's receiver hears: the target with the mission's
        address (``target.icao_address``), then any decoys (``sitl_mock.decoys``)."""
        world = self._world
        target = world.target
        detection = world.mission.target.detection_range_cells
        me = world.vehicles[self._sysid]
        if not target.finished and world.target_visible_to(self._sysid):
            icao, callsign = target_identity(world.mission)
            v = (target.vx_cells_per_step, target.vy_cells_per_step)
            self._send_adsb(AdsbReport(icao, callsign, target.x, target.y, *v), target.heading_deg)
        for decoy in self._decoys.reports(target, world.time_steps):
            if detection is None or math.hypot(decoy.x - me.x, decoy.y - me.y) <= detection:
                self._send_adsb(decoy, math.degrees(math.atan2(decoy.vx, decoy.vy)) % 360)

    def _send_adsb(self, report: AdsbReport, heading_deg: float) -> None:
        altitude = self._world.mission.map.altitude_m
        pos = self._frame.ned_to_global(self._frame.point_to_ned(report.x, report.y, altitude))
        speed_cms = (
            math.hypot(report.vx, report.vy) * self._frame.cell_m / self._world.tick_s * _CM_PER_M
        )
        self._send(
            self._mav.adsb_vehicle_encode(
                report.icao_address,
                round(pos.lat_deg * _DEG_E7),
                round(pos.lon_deg * _DEG_E7),
                mavlink.ADSB_ALTITUDE_TYPE_GEOMETRIC,
                round(pos.alt_m * _MM_PER_M),
                round(heading_deg * _CDEG_PER_DEG) % _CDEG_FULL_TURN,
                min(_UINT16_MAX, round(speed_cms)),
                0,
                report.callsign.encode("ascii"),
                mavlink.ADSB_EMITTER_TYPE_UAV,
                0,
                ADSB_FLAGS,
                0,
            )
        )
