"""The MAVLink facts the mock autopilot reasons with: flavours, modes, enums, command ids.

PURE: plain numbers (common dialect values, PX4 and ArduCopter mode numbers) with no pymavlink
import, so the autopilot state machine stays free of the codec. This is the only place in
``sitl_mock`` where these numbers are typed; ``tests/sitl_mock/test_mock_mav_numbers.py`` pins
every one of them against pymavlink's dialect and ``mavutil`` mode maps.
"""

from __future__ import annotations

from enum import IntEnum, StrEnum


class Flavour(StrEnum):
    """Which autopilot firmware a vehicle imitates."""

    PX4 = "px4"
    ARDUPILOT = "ardupilot"


class LandedState(IntEnum):
    """MAV_LANDED_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


# MAV_RESULT
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4

# MAV_CMD
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_ORBIT = 34
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_REPOSITION = 192
MAV_CMD_DO_SET_MISSION_CURRENT = 224
MAV_CMD_MISSION_START = 300
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_INJECT_FAILURE = 420
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520

# FAILURE_UNIT / FAILURE_TYPE (the parameters of MAV_CMD_INJECT_FAILURE)
FAILURE_UNIT_SENSOR_GPS = 4
FAILURE_UNIT_SYSTEM_MOTOR = 101
FAILURE_TYPE_OK = 0
FAILURE_TYPE_OFF = 1

# MAV_PARAM_TYPE
MAV_PARAM_TYPE_INT8 = 2
MAV_PARAM_TYPE_INT16 = 4
MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9

# MAV_MISSION_TYPE and MAV_MISSION_RESULT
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

# MISSION_STATE (MISSION_CURRENT.mission_state)
MISSION_STATE_NO_MISSION = 1
MISSION_STATE_NOT_STARTED = 2
MISSION_STATE_ACTIVE = 3
MISSION_STATE_COMPLETE = 5

# MAV_FRAME (the ones the mock's setpoints and mission items use)
MAV_FRAME_GLOBAL = 0
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_LOCAL_OFFSET_NED = 7
MAV_FRAME_BODY_NED = 8
MAV_FRAME_BODY_OFFSET_NED = 9

# GPS_FIX_TYPE
GPS_FIX_TYPE_NO_FIX = 1
GPS_FIX_TYPE_3D_FIX = 3

# MAV_MODE_FLAG
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128

# MAV_STATE
MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5

# MAV_SEVERITY
MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_NOTICE = 5
MAV_SEVERITY_INFO = 6

# MAV_AUTOPILOT: what a heartbeat says the firmware is, per flavour.
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_AUTOPILOT_BY_FLAVOUR: dict[Flavour, int] = {
    Flavour.PX4: MAV_AUTOPILOT_PX4,
    Flavour.ARDUPILOT: MAV_AUTOPILOT_ARDUPILOTMEGA,
}

#: PX4's force-disarm magic number (param 2 of COMPONENT_ARM_DISARM).
FORCE_DISARM_MAGIC = 21196


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's ``custom_mode`` packing: ``main << 16 | sub << 24``."""
    return (main << 16) | (sub << 24)


#: PX4 custom_mode by mode name (main modes, and AUTO.* sub-modes of main mode 4).
PX4_CUSTOM_MODES: dict[str, int] = {
    "MANUAL": px4_custom_mode(1),
    "ALTCTL": px4_custom_mode(2),
    "POSCTL": px4_custom_mode(3),
    # PX4's Orbit is POSCTL's sub-mode 1 (PX4_CUSTOM_SUB_MODE_POSCTL_ORBIT)
    "POSCTL.ORBIT": px4_custom_mode(3, 1),
    "AUTO.READY": px4_custom_mode(4, 1),
    "AUTO.TAKEOFF": px4_custom_mode(4, 2),
    "AUTO.LOITER": px4_custom_mode(4, 3),
    "AUTO.RTL": px4_custom_mode(4, 5),
    "AUTO.LAND": px4_custom_mode(4, 6),
    "ACRO": px4_custom_mode(5),
    "AUTO.MISSION": px4_custom_mode(4, 4),
    "AUTO.FOLLOW_TARGET": px4_custom_mode(4, 8),
    "OFFBOARD": px4_custom_mode(6),
    "STABILIZED": px4_custom_mode(7),
}

#: ArduCopter custom_mode by mode name.
ARDUCOPTER_CUSTOM_MODES: dict[str, int] = {
    "STABILIZE": 0,
    "ACRO": 1,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "LOITER": 5,
    "RTL": 6,
    "LAND": 9,
    "POSHOLD": 16,
    "BRAKE": 17,
    "FOLLOW": 23,
}
