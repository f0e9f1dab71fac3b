"""MAVLink facts shared by the companion and the mock autopilot, written once.

Flight modes per firmware, PX4's custom-mode packing and the few MAVLink numbers (common dialect)
both sides speak. Pure: no pymavlink, no I/O, so ``sitl_mock`` may import it without pulling in
the companion's protocol or adapters. ``tests/test_mavlink_facts.py`` pins every value here
against pymavlink's own dialect and mode tables.
"""

from __future__ import annotations

from enum import Enum, IntEnum, StrEnum

# -- components, vehicle types, autopilots ----------------------------------------------------

MAV_COMP_ID_AUTOPILOT1 = 1
MAV_COMP_ID_ONBOARD_COMPUTER = 191

MAV_TYPE_QUADROTOR = 2
MAV_TYPE_ONBOARD_CONTROLLER = 18

MAV_AUTOPILOT_GENERIC = 0
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_PX4 = 12

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128

MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5

# -- commands and their results ---------------------------------------------------------------

MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_INJECT_FAILURE = 420
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512

FAILURE_UNIT_SYSTEM_MOTOR = 101
FAILURE_TYPE_OFF = 1

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4
MAV_RESULT_IN_PROGRESS = 5

# -- STATUSTEXT severities --------------------------------------------------------------------

MAV_SEVERITY_EMERGENCY = 0
MAV_SEVERITY_ALERT = 1
#: Severities up to this one (EMERGENCY, ALERT, CRITICAL) mean the vehicle is in trouble.
MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_ERROR = 3
MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_NOTICE = 5
MAV_SEVERITY_INFO = 6
MAV_SEVERITY_DEBUG = 7

# -- frames, setpoint masks, sensors ----------------------------------------------------------

MAV_FRAME_GLOBAL = 0
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_LOCAL_OFFSET_NED = 7
MAV_FRAME_BODY_FRD = 12

POSITION_TARGET_TYPEMASK_X_IGNORE = 1
POSITION_TARGET_TYPEMASK_Y_IGNORE = 2
POSITION_TARGET_TYPEMASK_Z_IGNORE = 4
POSITION_TARGET_TYPEMASK_VX_IGNORE = 8
POSITION_TARGET_TYPEMASK_VY_IGNORE = 16
POSITION_TARGET_TYPEMASK_VZ_IGNORE = 32
POSITION_TARGET_TYPEMASK_AX_IGNORE = 64
POSITION_TARGET_TYPEMASK_AY_IGNORE = 128
POSITION_TARGET_TYPEMASK_AZ_IGNORE = 256
POSITION_TARGET_TYPEMASK_FORCE_SET = 512
POSITION_TARGET_TYPEMASK_YAW_IGNORE = 1024
POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE = 2048
#: Position-only SET_POSITION_TARGET_LOCAL_NED (0x0DF8): velocity, acceleration, yaw and yaw
#: rate ignored.
POSITION_ONLY_TYPE_MASK = (
    POSITION_TARGET_TYPEMASK_VX_IGNORE
    | POSITION_TARGET_TYPEMASK_VY_IGNORE
    | POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | POSITION_TARGET_TYPEMASK_AX_IGNORE
    | POSITION_TARGET_TYPEMASK_AY_IGNORE
    | POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
#: Position with velocity feed-forward (0x0DC0): acceleration, yaw and yaw rate ignored.
POSITION_VELOCITY_TYPE_MASK = (
    POSITION_TARGET_TYPEMASK_AX_IGNORE
    | POSITION_TARGET_TYPEMASK_AY_IGNORE
    | POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)

MAV_PARAM_TYPE_REAL32 = 9
MAV_DISTANCE_SENSOR_LASER = 0

ADSB_ALTITUDE_TYPE_GEOMETRIC = 1
ADSB_EMITTER_TYPE_UAV = 14
ADSB_FLAGS_VALID_COORDS = 1
ADSB_FLAGS_VALID_ALTITUDE = 2
ADSB_FLAGS_VALID_HEADING = 4
ADSB_FLAGS_VALID_VELOCITY = 8
ADSB_FLAGS_VALID_CALLSIGN = 16

MAV_SYS_STATUS_SENSOR_3D_GYRO = 1
MAV_SYS_STATUS_SENSOR_3D_ACCEL = 2
MAV_SYS_STATUS_SENSOR_3D_MAG = 4
MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE = 8
MAV_SYS_STATUS_SENSOR_GPS = 32
MAV_SYS_STATUS_SENSOR_RC_RECEIVER = 65536
MAV_SYS_STATUS_PREARM_CHECK = 268435456

# -- message ids (SET_MESSAGE_INTERVAL, REQUEST_MESSAGE, stream tables) -------------------------

MSG_ID_HEARTBEAT = 0
MSG_ID_SYS_STATUS = 1
MSG_ID_ATTITUDE = 30
MSG_ID_LOCAL_POSITION_NED = 32
MSG_ID_GLOBAL_POSITION_INT = 33
MSG_ID_GPS_GLOBAL_ORIGIN = 49
MSG_ID_COMMAND_LONG = 76
MSG_ID_COMMAND_ACK = 77
MSG_ID_SET_POSITION_TARGET_LOCAL_NED = 84
MSG_ID_RADIO_STATUS = 109
MSG_ID_HOME_POSITION = 242
MSG_ID_EXTENDED_SYS_STATE = 245
MSG_ID_ADSB_VEHICLE = 246
MSG_ID_STATUSTEXT = 253
MSG_ID_OBSTACLE_DISTANCE = 330


class LandedState(IntEnum):
    """MAV_LANDED_STATE, as EXTENDED_SYS_STATE reports it."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


# -- flavours and flight modes ----------------------------------------------------------------

# What the mock autopilot implements on top (pinned against the dialect by the same test).

# commands the mock autopilot carries out (MAV_CMD)
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_DO_ORBIT = 34
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_REPOSITION = 192
MAV_CMD_DO_SET_MISSION_CURRENT = 224
MAV_CMD_MISSION_START = 300
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520

# failure injection (FAILURE_UNIT, FAILURE_TYPE)
FAILURE_UNIT_SENSOR_GPS = 4
FAILURE_TYPE_OK = 0

# parameter types (MAV_PARAM_TYPE)
MAV_PARAM_TYPE_INT8 = 2
MAV_PARAM_TYPE_INT16 = 4
MAV_PARAM_TYPE_INT32 = 6

# the mission protocol (MAV_MISSION_TYPE, MAV_MISSION_RESULT, MISSION_STATE)
MAV_MISSION_TYPE_MISSION = 0
MAV_MISSION_TYPE_FENCE = 1
MAV_MISSION_TYPE_RALLY = 2
MAV_MISSION_TYPE_ALL = 255
MAV_MISSION_ACCEPTED = 0
MAV_MISSION_ERROR = 1
MAV_MISSION_UNSUPPORTED = 3
MAV_MISSION_NO_SPACE = 4
MAV_MISSION_INVALID_SEQUENCE = 13
MAV_MISSION_DENIED = 14
MAV_MISSION_OPERATION_CANCELLED = 15
MISSION_STATE_NO_MISSION = 1
MISSION_STATE_NOT_STARTED = 2
MISSION_STATE_ACTIVE = 3
MISSION_STATE_COMPLETE = 5

# more frames (MAV_FRAME)
MAV_FRAME_MISSION = 2
MAV_FRAME_BODY_NED = 8
MAV_FRAME_BODY_OFFSET_NED = 9

# GPS fix types (GPS_FIX_TYPE)
GPS_FIX_TYPE_NO_FIX = 1
GPS_FIX_TYPE_3D_FIX = 3

#: PX4's (and ArduPilot's) force-disarm magic number, param 2 of COMPONENT_ARM_DISARM
#: (PX4 ``commander``: 21196).
FORCE_DISARM_MAGIC = 21196


class Flavour(StrEnum):
    """Which autopilot firmware is on the other end (from HEARTBEAT.autopilot)."""

    UNKNOWN = "unknown"
    PX4 = "px4"
    ARDUPILOT = "ardupilot"


class FlightMode(Enum):
    """The few modes the companion asks for; each flavour names its own mode for them."""

    OFFBOARD = "offboard"  # PX4 OFFBOARD, ArduPilot GUIDED
    HOLD = "hold"  # PX4 AUTO.LOITER, ArduPilot LOITER
    LAND = "land"
    RTL = "rtl"


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's ``custom_mode`` encoding: ``main << 16 | sub << 24``."""
    return (main << 16) | (sub << 24)


def px4_main_sub(custom_mode: int) -> tuple[int, int]:
    """The (main mode, sub mode) packed in a PX4 ``custom_mode``."""
    return ((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)


#: PX4 modes by name (as MAVSDK and QGroundControl spell them): (main mode, sub mode).
PX4_MODES: dict[str, tuple[int, int]] = {
    "MANUAL": (1, 0),
    "ALTCTL": (2, 0),
    "POSCTL": (3, 0),
    "AUTO.READY": (4, 1),
    "AUTO.TAKEOFF": (4, 2),
    "AUTO.LOITER": (4, 3),
    "AUTO.MISSION": (4, 4),
    "AUTO.RTL": (4, 5),
    "AUTO.LAND": (4, 6),
    "AUTO.FOLLOW_TARGET": (4, 8),
    "ACRO": (5, 0),
    "OFFBOARD": (6, 0),
    "STABILIZED": (7, 0),
}
PX4_MODE_NAMES: dict[int, str] = {
    px4_custom_mode(main, sub): name for name, (main, sub) in PX4_MODES.items()
}
#: ArduCopter modes by name: the HEARTBEAT ``custom_mode`` number.
ARDUCOPTER_MODES: dict[str, int] = {
    "STABILIZE": 0,
    "ACRO": 1,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "LOITER": 5,
    "RTL": 6,
    "CIRCLE": 7,
    "LAND": 9,
    "POSHOLD": 16,
    "BRAKE": 17,
    "GUIDED_NOGPS": 20,
    "SMART_RTL": 21,
    "FLOWHOLD": 22,
    "FOLLOW": 23,
    "AUTO_RTL": 27,
}
ARDUCOPTER_MODE_NAMES: dict[int, str] = {number: name for name, number in ARDUCOPTER_MODES.items()}

#: The flavour's own mode name for each mode the companion asks for.
FLIGHT_MODE_NAMES: dict[Flavour, dict[FlightMode, str]] = {
    Flavour.PX4: {
        FlightMode.OFFBOARD: "OFFBOARD",
        FlightMode.HOLD: "AUTO.LOITER",
        FlightMode.LAND: "AUTO.LAND",
        FlightMode.RTL: "AUTO.RTL",
    },
    Flavour.ARDUPILOT: {
        FlightMode.OFFBOARD: "GUIDED",
        FlightMode.HOLD: "LOITER",
        FlightMode.LAND: "LAND",
        FlightMode.RTL: "RTL",
    },
}


def flavour_of(autopilot: int) -> Flavour:
    """Map HEARTBEAT.autopilot (MAV_AUTOPILOT) to a flavour."""
    if autopilot == MAV_AUTOPILOT_PX4:
        return Flavour.PX4
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return Flavour.ARDUPILOT
    return Flavour.UNKNOWN


def mode_name(flavour: Flavour, custom_mode: int) -> str:
    """Human name of a HEARTBEAT ``custom_mode`` for the flavour, e.g. ``"OFFBOARD"``."""
    if flavour is Flavour.PX4:
        return PX4_MODE_NAMES.get(custom_mode, f"CUSTOM({custom_mode})")
    if flavour is Flavour.ARDUPILOT:
        return ARDUCOPTER_MODE_NAMES.get(custom_mode, f"CUSTOM({custom_mode})")
    return f"CUSTOM({custom_mode})"


def custom_mode_named(flavour: Flavour, name: str) -> int:
    """The HEARTBEAT ``custom_mode`` of the flavour's mode ``name``.

    Raises:
        KeyError: the flavour has no such mode.
        ValueError: the flavour is unknown.
    """
    if flavour is Flavour.PX4:
        return px4_custom_mode(*PX4_MODES[name])
    if flavour is Flavour.ARDUPILOT:
        return ARDUCOPTER_MODES[name]
    raise ValueError(f"no mode table for flavour {flavour.value}")


def custom_mode_for(flavour: Flavour, mode: FlightMode) -> int:
    """The HEARTBEAT ``custom_mode`` the vehicle shows once in ``mode``.

    Raises:
        ValueError: the flavour is unknown.
    """
    if flavour is Flavour.UNKNOWN:
        raise ValueError(f"no mode table for flavour {flavour.value}")
    return custom_mode_named(flavour, FLIGHT_MODE_NAMES[flavour][mode])
