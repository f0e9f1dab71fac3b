"""Setpoints from the wire: which ones the mock accepts, and what they ask for.

Accepted type masks (the position/velocity/acceleration bits): position only, velocity only,
and position with velocity feed-forward (the position is flown at the feed-forward's speed and
passed at it: ``sitl_mock.speed_limits``).
Frames: LOCAL_NED, LOCAL_OFFSET_NED (position offset from the vehicle), BODY_NED and
BODY_OFFSET_NED (velocity, and position offset, in the vehicle's heading frame: x forward,
y right, as PX4 reads them), and the global frames of SET_POSITION_TARGET_GLOBAL_INT.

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
    from companion.core.geometry import Point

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
#: Position + velocity feed-forward (the velocity sets the speed the position is flown at).
MASK_POSITION_VELOCITY: int = (
    mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
)
#: Velocity only (0x0DC7, 0x05C7): position and acceleration ignored.
MASK_VELOCITY: int = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
    | MASK_POSITION_VELOCITY
)
_YAW_IGNORE: int = mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
_YAW_RATE_IGNORE: int = mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE

LOCAL_FRAMES: tuple[int, ...] = (
    mavlink.MAV_FRAME_LOCAL_NED,
    mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
    mavlink.MAV_FRAME_BODY_NED,
    mavlink.MAV_FRAME_BODY_OFFSET_NED,
)
BODY_FRAMES: tuple[int, ...] = (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED)
OFFSET_FRAMES: tuple[int, ...] = (mavlink.MAV_FRAME_LOCAL_OFFSET_NED, *BODY_FRAMES)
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


@dataclass(frozen=True, slots=True)
class SetpointCommand:
    """What one accepted message asks for: a position (local NED), a velocity (NED, m/s), or
    both (then the position is flown), and optionally a yaw (rad) or a yaw rate (rad/s)."""

    position: LocalNED | None
    velocity_ned: tuple[float, float, float] | None
    yaw_rad: float | None = None
    yaw_rate_rps: float | None = None


def check_type_mask(msg: Any) -> int:
    """Accept position, velocity or position+velocity masks whose used fields are all finite.

    Returns the mask's position/velocity/acceleration bits.

    Raises:
        SetpointRejected: ``unsupported_type_mask`` or ``non_finite``.
    """
    mask = int(msg.type_mask)
    core = mask & _CORE_MASK
    if core not in (MASK_POSITION, MASK_POSITION_VELOCITY, MASK_VELOCITY):
        raise SetpointRejected("unsupported_type_mask")
    used = [] if core == MASK_VELOCITY else ["x", "y", "z"] if hasattr(msg, "x") else ["alt"]
    if core != MASK_POSITION:
        used += ["vx", "vy", "vz"]
    if not mask & _YAW_IGNORE:
        used.append("yaw")
    if not mask & _YAW_RATE_IGNORE:
        used.append("yaw_rate")
    if not all(math.isfinite(float(getattr(msg, f))) for f in used):
        raise SetpointRejected("non_finite")
    return core


def _yaw(msg: Any) -> tuple[float | None, float | None]:
    mask = int(msg.type_mask)
    yaw = None if mask & _YAW_IGNORE else float(msg.yaw)
    yaw_rate = None if mask & _YAW_RATE_IGNORE else float(msg.yaw_rate)
    return yaw, yaw_rate


def _velocity(msg: Any, core: int) -> tuple[float, float, float] | None:
    if core == MASK_POSITION:
        return None
    return (float(msg.vx), float(msg.vy), float(msg.vz))


def _rotate(forward: float, right: float, yaw_rad: float) -> tuple[float, float]:
    """A body-frame (forward, right) vector in (north, east) at heading ``yaw_rad``."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return (forward * c - right * s, forward * s + right * c)


def local_setpoint(
    msg: Any,
    here: Callable[[], LocalNED],
    yaw_rad: float,
    origin: LocalNED | None = None,
) -> SetpointCommand:
    """SET_POSITION_TARGET_LOCAL_NED as a command in the mission frame (LOCAL_NED positions are
    from the vehicle's local ``origin``, in the mission frame; offsets are from ``here()``;
    body frames are rotated by the vehicle's heading ``yaw_rad``).

    Raises:
        SetpointRejected: a bad type_mask, non-finite fields or an unknown frame.
    """
    core = check_type_mask(msg)
    frame = msg.coordinate_frame
    if frame not in LOCAL_FRAMES:
        raise SetpointRejected("unknown_frame")
    yaw, yaw_rate = _yaw(msg)
    velocity = _velocity(msg, core)
    if velocity is not None and frame in BODY_FRAMES:
        vn, ve = _rotate(velocity[0], velocity[1], yaw_rad)
        velocity = (vn, ve, velocity[2])
    if core == MASK_VELOCITY:
        return SetpointCommand(None, velocity, yaw, yaw_rate)
    north, east, down = float(msg.x), float(msg.y), float(msg.z)
    if frame in BODY_FRAMES:
        north, east = _rotate(north, east, yaw_rad)
    base = here() if frame in OFFSET_FRAMES else origin
    if base is not None:
        north, east, down = north + base.north_m, east + base.east_m, down + base.down_m
    return SetpointCommand(LocalNED(north, east, down), velocity, yaw, yaw_rate)


def local_setpoint_ned(msg: Any, here: Callable[[], LocalNED]) -> LocalNED:
    """The position of a position setpoint in a local (non-body) frame.

    Raises:
        SetpointRejected: a bad type_mask, non-finite fields, an unknown frame, or no position.
    """
    command = local_setpoint(msg, here, 0.0)
    if command.position is None:
        raise SetpointRejected("unsupported_type_mask")
    return command.position


def global_setpoint(msg: Any, frame: GridFrame) -> SetpointCommand:
    """SET_POSITION_TARGET_GLOBAL_INT as a command in the mission frame.

    Raises:
        SetpointRejected: a bad type_mask, non-finite fields or an unknown frame.
    """
    core = check_type_mask(msg)
    yaw, yaw_rate = _yaw(msg)
    velocity = _velocity(msg, core)
    if core == MASK_VELOCITY:
        return SetpointCommand(None, velocity, yaw, yaw_rate)
    return SetpointCommand(global_setpoint_ned(msg, frame), velocity, yaw, yaw_rate)


def global_setpoint_ned(msg: Any, frame: GridFrame) -> LocalNED:
    """The position of SET_POSITION_TARGET_GLOBAL_INT as a local NED point of the mission frame.

    Raises:
        SetpointRejected: a bad type_mask, non-finite fields or an unknown frame.
    """
    if check_type_mask(msg) == MASK_VELOCITY:
        raise SetpointRejected("unsupported_type_mask")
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
