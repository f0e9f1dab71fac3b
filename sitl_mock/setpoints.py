"""Position setpoints from the wire: which ones the mock accepts, and where they point.

A setpoint that is non-finite, has an unsupported type_mask or frame, or lies off the map or
below ground is refused with a reason (``SetpointRejected.reason``, counted per reason by the
endpoint); the vehicle then keeps its last valid setpoint.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mavlink

from companion.core.geometry import GlobalPosition, GridFrame, LocalNED

if TYPE_CHECKING:
    from sitl_mock.world import Point

#: The type_mask bits that say which of position, velocity and acceleration are used.
_CORE_MASK = 0x1FF
#: Position only (0x0DF8, 0x09F8): velocity and acceleration ignored.
MASK_POSITION: int = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
)
#: Position + velocity feed-forward (the velocity is checked but ignored).
MASK_POSITION_VELOCITY: int = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
)
_YAW_IGNORE: int = mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
_YAW_RATE_IGNORE: int = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE

LOCAL_FRAMES: tuple[int, ...] = (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_OFFSET_NED)
GLOBAL_AMSL_FRAMES: tuple[int, ...] = (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT)
GLOBAL_RELATIVE_FRAMES: tuple[int, ...] = (
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
)
#: Setpoints this far below ground are refused (a little slack for rounding on the wire).
BELOW_GROUND_SLACK_M = 0.01
_DEG_E7 = 1e7


class SetpointRejected(Exception):
    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True, slots=True)
class Setpoint:
    """An accepted setpoint: where to fly (cells) and at what height above home."""

    cells: Point
    altitude_m: float


def check_type_mask(msg: Any) -> None:
    """Accept position-only or position+velocity masks whose used fields are all finite.

    Raises:
        SetpointRejected: ``unsupported_type_mask`` or ``non_finite``.
    """
    mask = int(msg.type_mask)
    core = mask & _CORE_MASK
    if core not in (MASK_POSITION, MASK_POSITION_VELOCITY):
        raise SetpointRejected("unsupported_type_mask")
    used = ["x", "y", "z"] if hasattr(msg, "x") else ["alt"]
    if core == MASK_POSITION_VELOCITY:
        used += ["vx", "vy", "vz"]
    if not mask & _YAW_IGNORE:
        used.append("yaw")
    if not mask & _YAW_RATE_IGNORE:
        used.append("yaw_rate")
    if not all(math.isfinite(float(getattr(msg, f))) for f in used):
        raise SetpointRejected("non_finite")


def local_setpoint_ned(msg: Any, here: Callable[[], LocalNED]) -> LocalNED:
    """SET_POSITION_TARGET_LOCAL_NED as a local NED point (offsets are from ``here()``).

    Raises:
        SetpointRejected: a bad type_mask, non-finite fields or an unknown frame.
    """
    check_type_mask(msg)
    frame = msg.coordinate_frame
    if frame not in LOCAL_FRAMES:
        raise SetpointRejected("unknown_frame")
    north, east, down = float(msg.x), float(msg.y), float(msg.z)
    if frame == mavlink.MAV_FRAME_LOCAL_OFFSET_NED:
        now = here()
        north, east, down = north + now.north_m, east + now.east_m, down + now.down_m
    return LocalNED(north, east, down)


def global_setpoint_ned(msg: Any, frame: GridFrame) -> LocalNED:
    """SET_POSITION_TARGET_GLOBAL_INT as a local NED point of the mission frame.

    Raises:
        SetpointRejected: a bad type_mask, non-finite fields or an unknown frame.
    """
    check_type_mask(msg)
    coordinate_frame = msg.coordinate_frame
    alt = float(msg.alt)
    if coordinate_frame in GLOBAL_RELATIVE_FRAMES:
        alt += frame.origin.alt_m  # home is on the ground at the origin's altitude
    elif coordinate_frame not in GLOBAL_AMSL_FRAMES:
        raise SetpointRejected("unknown_frame")
    position = GlobalPosition(msg.lat_int / _DEG_E7, msg.lon_int / _DEG_E7, alt)
    return frame.global_to_ned(position)


def to_setpoint(ned: LocalNED, frame: GridFrame) -> Setpoint:
    """Where a setpoint points on the map, if it is on the map and not below ground.

    Raises:
        SetpointRejected: ``out_of_map``, ``non_finite`` or ``below_ground``.
    """
    if not frame.contains_ned(ned):
        raise SetpointRejected("out_of_map" if math.isfinite(ned.down_m) else "non_finite")
    altitude = -ned.down_m
    if altitude < -BELOW_GROUND_SLACK_M:
        raise SetpointRejected("below_ground")
    return Setpoint(frame.ned_to_point(ned), max(0.0, altitude))
