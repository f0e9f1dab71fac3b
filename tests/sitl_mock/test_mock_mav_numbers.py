"""The mock's mode tables and flavours, pinned against pymavlink's own (every other number is
in ``companion.mavlink_facts``, pinned by ``tests/test_mavlink_facts.py``)."""

from __future__ import annotations

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from companion.mavlink_facts import Flavour, px4_custom_mode
from sitl_mock.mav_numbers import (
    ARDUCOPTER_CUSTOM_MODES,
    MAV_AUTOPILOT_BY_FLAVOUR,
    MOCK_FLAVOURS,
    PX4_CUSTOM_MODES,
)
from sitl_mock.modes import ARDUPILOT_MODES, BOOT_MODE, LAND_MODE, MODES, PX4_HOLD, RTL_MODE


def test_heartbeat_autopilot_of_each_flavour() -> None:
    assert MAV_AUTOPILOT_BY_FLAVOUR == {
        Flavour.PX4: mavlink.MAV_AUTOPILOT_PX4,
        Flavour.ARDUPILOT: mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    }


@pytest.mark.parametrize("name", sorted(PX4_CUSTOM_MODES))
def test_px4_mode_matches_mavutil(name: str) -> None:
    main_name, _, sub_name = name.partition(".")
    main = getattr(mavutil, f"PX4_CUSTOM_MAIN_MODE_{main_name}")
    if name == "POSCTL.ORBIT":
        sub = 1  # PX4_CUSTOM_SUB_MODE_POSCTL_ORBIT (mavutil has no POSCTL sub-modes)
    else:
        sub = getattr(mavutil, f"PX4_CUSTOM_SUB_MODE_AUTO_{sub_name}") if sub_name else 0
    assert PX4_CUSTOM_MODES[name] == px4_custom_mode(main, sub)


def test_px4_modes_decode_to_their_names_in_mavutil() -> None:
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    decoded = {name: mavutil.interpret_px4_mode(base, n) for name, n in PX4_CUSTOM_MODES.items()}
    assert decoded["OFFBOARD"] == "OFFBOARD"
    assert decoded["AUTO.LOITER"] == "LOITER"
    assert decoded["AUTO.TAKEOFF"] == "TAKEOFF"
    assert decoded["AUTO.RTL"] == "RTL"
    assert decoded["AUTO.LAND"] == "LAND"


@pytest.mark.parametrize("name", sorted(ARDUCOPTER_CUSTOM_MODES))
def test_arducopter_mode_matches_mavutil(name: str) -> None:
    assert mavutil.mode_mapping_acm[ARDUCOPTER_CUSTOM_MODES[name]] == name


@pytest.mark.parametrize("flavour", MOCK_FLAVOURS)
def test_mode_table_rows_use_the_numbers(flavour: Flavour) -> None:
    numbers = PX4_CUSTOM_MODES if flavour is Flavour.PX4 else ARDUCOPTER_CUSTOM_MODES
    assert {m.name: m.custom_mode for m in MODES[flavour]} == numbers
    names = {m.name for m in MODES[flavour]}
    assert {BOOT_MODE[flavour], LAND_MODE[flavour], RTL_MODE[flavour]} <= names
    assert PX4_HOLD in PX4_CUSTOM_MODES
    assert MODES[Flavour.ARDUPILOT] is ARDUPILOT_MODES
