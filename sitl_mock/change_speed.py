"""MAV_CMD_DO_CHANGE_SPEED as the two firmwares take it (the speed is applied by
``sitl_mock.speed_limits``).

p1 is the speed type (0 airspeed, 1 ground speed: the same for a copter; climb and descent
speeds are refused), p2 the speed in m/s: -1 leaves it; PX4 takes 0 or -2 as "back to the
default" (``MPC_XY_CRUISE``), ArduCopter refuses them. ArduCopter accepts the command only in
GUIDED and AUTO (``Mode::set_speed_xy``), PX4 in any mode. A speed above the flavour's limit is
cut to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.mavlink_facts import (
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_FAILED,
    Flavour,
)
from sitl_mock.modes import Behaviour

#: p2 values that leave the speed as it is / ask for the default.
NO_CHANGE, DEFAULT = -1.0, -2.0


@dataclass(frozen=True, slots=True)
class SpeedChange:
    """The COMMAND_ACK result, and whether and to what the commanded speed changes."""

    result: int
    changes: bool = False
    speed_mps: float | None = None


def change_speed(
    flavour: Flavour, behaviour: Behaviour, p: tuple[float, ...], limit_mps: float
) -> SpeedChange:
    """What a DO_CHANGE_SPEED with params ``p`` does (module docstring)."""
    kind, speed = p[0], p[1]
    if not (math.isfinite(kind) and int(kind) in (0, 1)) or not math.isfinite(speed):
        return SpeedChange(MAV_RESULT_DENIED)
    if flavour is Flavour.ARDUPILOT and behaviour not in (Behaviour.SETPOINT, Behaviour.MISSION):
        return SpeedChange(MAV_RESULT_FAILED)
    if speed == NO_CHANGE:
        return SpeedChange(MAV_RESULT_ACCEPTED)
    if speed <= 0:
        if flavour is Flavour.ARDUPILOT:
            return SpeedChange(MAV_RESULT_FAILED)
        return SpeedChange(MAV_RESULT_ACCEPTED, True, None)
    return SpeedChange(MAV_RESULT_ACCEPTED, True, min(speed, limit_mps))
