"""COMMAND_LONG builders: what the companion asks of its autopilot, per flavour.

Each builder returns a ``CommandSpec`` (the MAV_CMD id and its seven parameters); sending it and
waiting for COMMAND_ACK is ``command_state``'s and the session's job.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from companion.mavlink_facts import (
    FLIGHT_MODE_NAMES,
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_DO_SET_MODE,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_REQUEST_MESSAGE,
    MAV_CMD_SET_MESSAGE_INTERVAL,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    PX4_MODES,
    Flavour,
    FlightMode,
    custom_mode_for,
)

Params = tuple[float, float, float, float, float, float, float]


@dataclass(frozen=True, slots=True)
class CommandSpec:
    """A COMMAND_LONG to send: the MAV_CMD id and its seven parameters."""

    command: int
    params: Params


def _unused(flavour: Flavour) -> float:
    # MAVSDK sends NaN for unused params to PX4 and 0.0 to ArduPilot; copy it.
    return math.nan if flavour is Flavour.PX4 else 0.0


def _params(flavour: Flavour, *given: float) -> Params:
    filler = _unused(flavour)
    values = [*given, *([filler] * (7 - len(given)))]
    return (values[0], values[1], values[2], values[3], values[4], values[5], values[6])


def set_mode_command(flavour: Flavour, mode: FlightMode, armed: bool) -> CommandSpec:
    """MAV_CMD_DO_SET_MODE for ``mode`` (p1 = custom-mode flag, plus the armed flag if armed).

    Raises:
        ValueError: the flavour is unknown.
    """
    base = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    if flavour is Flavour.PX4:
        main, sub = PX4_MODES[FLIGHT_MODE_NAMES[flavour][mode]]
        return CommandSpec(MAV_CMD_DO_SET_MODE, _params(flavour, base, main, sub))
    number = custom_mode_for(flavour, mode)
    return CommandSpec(MAV_CMD_DO_SET_MODE, _params(flavour, base, number, 0))


def arm_command(flavour: Flavour, arm: bool = True) -> CommandSpec:
    """MAV_CMD_COMPONENT_ARM_DISARM."""
    return CommandSpec(MAV_CMD_COMPONENT_ARM_DISARM, _params(flavour, 1.0 if arm else 0.0, 0.0))


def takeoff_command(
    flavour: Flavour, altitude_m: float, home_alt_amsl_m: float | None = None
) -> CommandSpec:
    """MAV_CMD_NAV_TAKEOFF to ``altitude_m`` above home.

    PX4 reads p7 as AMSL (NaN = its MIS_TAKEOFF_ALT), ArduPilot as metres above home.
    """
    if not math.isfinite(altitude_m) or altitude_m <= 0:
        raise ValueError(f"takeoff altitude must be finite and > 0, got {altitude_m}")
    if flavour is Flavour.PX4:
        p7 = math.nan if home_alt_amsl_m is None else home_alt_amsl_m + altitude_m
        f = _unused(flavour)
        return CommandSpec(MAV_CMD_NAV_TAKEOFF, (f, f, f, f, f, f, p7))
    return CommandSpec(MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, altitude_m))


#: DO_CHANGE_SPEED's p1: the speed is a ground speed.
SPEED_TYPE_GROUND = 1.0
#: DO_CHANGE_SPEED's p3: leave the throttle as it is.
THROTTLE_NO_CHANGE = -1.0


def change_speed_command(flavour: Flavour, ground_speed_mps: float) -> CommandSpec:
    """MAV_CMD_DO_CHANGE_SPEED to ``ground_speed_mps`` (p1 ground speed, p3 throttle unchanged).

    Raises:
        ValueError: the speed is not finite and > 0.
    """
    if not (math.isfinite(ground_speed_mps) and ground_speed_mps > 0):
        raise ValueError(f"ground speed must be finite and > 0, got {ground_speed_mps}")
    return CommandSpec(
        MAV_CMD_DO_CHANGE_SPEED,
        _params(flavour, SPEED_TYPE_GROUND, ground_speed_mps, THROTTLE_NO_CHANGE),
    )


def land_command(flavour: Flavour) -> CommandSpec:
    """MAV_CMD_NAV_LAND at the current position."""
    return CommandSpec(MAV_CMD_NAV_LAND, _params(flavour))


def message_interval_command(msgid: int, rate_hz: float) -> CommandSpec:
    """MAV_CMD_SET_MESSAGE_INTERVAL; ``rate_hz <= 0`` disables the message (interval -1)."""
    if not math.isfinite(rate_hz):
        raise ValueError(f"rate must be finite, got {rate_hz}")
    interval_us = -1.0 if rate_hz <= 0 else 1e6 / rate_hz
    return CommandSpec(MAV_CMD_SET_MESSAGE_INTERVAL, (float(msgid), interval_us, 0, 0, 0, 0, 0))


def request_message_command(msgid: int) -> CommandSpec:
    """MAV_CMD_REQUEST_MESSAGE (e.g. HOME_POSITION once)."""
    return CommandSpec(MAV_CMD_REQUEST_MESSAGE, (float(msgid), 0, 0, 0, 0, 0, 0))


def result_name(result: int) -> str:
    """MAV_RESULT name, e.g. ``"MAV_RESULT_DENIED"``."""
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_RESULT({result})"
