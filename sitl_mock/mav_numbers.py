"""The mock's own view of MAVLink: which modes each flavour it imitates flies, by number.

The numbers themselves (commands, results, states, frames, PX4 custom-mode packing, the mode
tables) are facts, written once in ``companion.mavlink_facts`` and pinned there against
pymavlink; this module only picks the modes the mock implements and adds the one PX4 mode
pymavlink's map lacks.
"""

from __future__ import annotations

from companion.mavlink_facts import (
    ARDUCOPTER_MODES,
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_AUTOPILOT_PX4,
    PX4_MODES,
    Flavour,
    px4_custom_mode,
)

#: The flavours the mock imitates (a vehicle is never of unknown firmware).
MOCK_FLAVOURS: tuple[Flavour, ...] = (Flavour.PX4, Flavour.ARDUPILOT)

#: What a heartbeat says the firmware is, per flavour.
MAV_AUTOPILOT_BY_FLAVOUR: dict[Flavour, int] = {
    Flavour.PX4: MAV_AUTOPILOT_PX4,
    Flavour.ARDUPILOT: MAV_AUTOPILOT_ARDUPILOTMEGA,
}

_PX4_FLOWN = (
    "MANUAL", "ALTCTL", "POSCTL", "AUTO.READY", "AUTO.TAKEOFF", "AUTO.LOITER", "AUTO.RTL",
    "AUTO.LAND", "ACRO", "AUTO.MISSION", "AUTO.FOLLOW_TARGET", "OFFBOARD", "STABILIZED",
)  # fmt: skip
_ARDUCOPTER_FLOWN = (
    "STABILIZE", "ACRO", "ALT_HOLD", "AUTO", "GUIDED", "LOITER", "RTL", "LAND", "POSHOLD",
    "BRAKE", "FOLLOW",
)  # fmt: skip

#: PX4 custom_mode by mode name, for the modes the mock flies. Orbit is POSCTL's sub-mode 1
#: (PX4's ``PX4_CUSTOM_SUB_MODE_POSCTL_ORBIT``), which pymavlink's PX4 map does not have.
PX4_CUSTOM_MODES: dict[str, int] = {
    **{name: px4_custom_mode(*PX4_MODES[name]) for name in _PX4_FLOWN},
    "POSCTL.ORBIT": px4_custom_mode(3, 1),
}

#: ArduCopter custom_mode by mode name, for the modes the mock flies.
ARDUCOPTER_CUSTOM_MODES: dict[str, int] = {
    name: ARDUCOPTER_MODES[name] for name in _ARDUCOPTER_FLOWN
}
