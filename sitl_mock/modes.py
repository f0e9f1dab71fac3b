"""What a mock vehicle does in each flight mode of each flavour.

A flavour's mode table is a tuple of ``ModeSpec`` rows; the behaviour column says what the
vehicle does in that mode, so adding a mode is one row (and its number in ``mav_numbers``).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from companion.mavlink_facts import Flavour
from sitl_mock.mav_numbers import ARDUCOPTER_CUSTOM_MODES, PX4_CUSTOM_MODES


class Behaviour(StrEnum):
    """What the vehicle does in a mode."""

    SETPOINT = "setpoint"  # follows position setpoints (PX4 OFFBOARD, ArduPilot GUIDED)
    HOLD = "hold"  # holds position and altitude
    TAKEOFF = "takeoff"  # climbs vertically to the takeoff altitude
    LAND = "land"  # descends in place, lands, disarms
    RTL = "rtl"  # flies home, then lands
    MISSION = "mission"  # flies the uploaded mission (PX4 AUTO.MISSION, ArduPilot AUTO)
    ORBIT = "orbit"  # circles the DO_ORBIT centre (PX4 Orbit)
    FOLLOW = "follow"  # follows the FOLLOW_TARGET position (PX4 Follow Target, ArduPilot FOLLOW)


@dataclass(frozen=True, slots=True)
class ModeSpec:
    """One row of a flavour's mode table."""

    name: str
    custom_mode: int
    behaviour: Behaviour
    can_arm: bool = True


def _px4(name: str, behaviour: Behaviour, *, can_arm: bool = True) -> ModeSpec:
    return ModeSpec(name, PX4_CUSTOM_MODES[name], behaviour, can_arm)


def _copter(name: str, behaviour: Behaviour, *, can_arm: bool = True) -> ModeSpec:
    return ModeSpec(name, ARDUCOPTER_CUSTOM_MODES[name], behaviour, can_arm)


PX4_MODES: tuple[ModeSpec, ...] = (
    _px4("MANUAL", Behaviour.HOLD),
    _px4("ALTCTL", Behaviour.HOLD),
    _px4("POSCTL", Behaviour.HOLD),
    _px4("POSCTL.ORBIT", Behaviour.ORBIT, can_arm=False),
    _px4("AUTO.READY", Behaviour.HOLD),
    _px4("AUTO.TAKEOFF", Behaviour.TAKEOFF),
    _px4("AUTO.LOITER", Behaviour.HOLD),
    _px4("AUTO.MISSION", Behaviour.MISSION),
    _px4("AUTO.FOLLOW_TARGET", Behaviour.FOLLOW),
    _px4("AUTO.RTL", Behaviour.RTL, can_arm=False),
    _px4("AUTO.LAND", Behaviour.LAND, can_arm=False),
    _px4("ACRO", Behaviour.HOLD),
    _px4("OFFBOARD", Behaviour.SETPOINT),
    _px4("STABILIZED", Behaviour.HOLD),
)

ARDUPILOT_MODES: tuple[ModeSpec, ...] = (
    _copter("STABILIZE", Behaviour.HOLD),
    _copter("ACRO", Behaviour.HOLD),
    _copter("ALT_HOLD", Behaviour.HOLD),
    _copter("AUTO", Behaviour.MISSION),
    _copter("GUIDED", Behaviour.SETPOINT),
    _copter("LOITER", Behaviour.HOLD),
    _copter("RTL", Behaviour.RTL, can_arm=False),
    _copter("LAND", Behaviour.LAND, can_arm=False),
    _copter("POSHOLD", Behaviour.HOLD),
    _copter("BRAKE", Behaviour.HOLD, can_arm=False),
    _copter("FOLLOW", Behaviour.FOLLOW),
)

MODES: dict[Flavour, tuple[ModeSpec, ...]] = {
    Flavour.PX4: PX4_MODES,
    Flavour.ARDUPILOT: ARDUPILOT_MODES,
}
#: Mode at boot: PX4 SITL with a position fix sits in Hold; ArduCopter boots in STABILIZE.
BOOT_MODE = {Flavour.PX4: "AUTO.LOITER", Flavour.ARDUPILOT: "STABILIZE"}
#: Mode after a NAV_TAKEOFF climb completes (ArduPilot stays in GUIDED).
PX4_HOLD = "AUTO.LOITER"
#: The mode NAV_LAND switches to.
LAND_MODE = {Flavour.PX4: "AUTO.LAND", Flavour.ARDUPILOT: "LAND"}
#: The mode a mission start (MISSION_START or the mission mode) runs in.
MISSION_MODE = {Flavour.PX4: "AUTO.MISSION", Flavour.ARDUPILOT: "AUTO"}
#: The mode DO_ORBIT switches to (ArduCopter has no DO_ORBIT).
PX4_ORBIT = "POSCTL.ORBIT"
#: The mode NAV_RETURN_TO_LAUNCH switches to.
RTL_MODE = {Flavour.PX4: "AUTO.RTL", Flavour.ARDUPILOT: "RTL"}
