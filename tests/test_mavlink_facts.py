"""The shared MAVLink facts, pinned against pymavlink's dialect and mode tables.

``companion.mavlink_facts`` retypes numbers so the mock can stay free of the companion's
protocol layer; these tests make any retyping mistake (or one changed entry) fail.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from companion import mavlink_facts as facts
from companion.mavlink_facts import (
    ARDUCOPTER_MODE_NAMES,
    ARDUCOPTER_MODES,
    FLIGHT_MODE_NAMES,
    PX4_MODE_NAMES,
    PX4_MODES,
    Flavour,
    FlightMode,
    LandedState,
    custom_mode_for,
    custom_mode_named,
    flavour_of,
    mode_name,
    px4_custom_mode,
    px4_main_sub,
)

#: Module constants named as in pymavlink's common dialect.
_DIALECT_PREFIXES = (
    "MAV_",
    "ADSB_",
    "FAILURE_",
    "POSITION_TARGET_TYPEMASK_",
    "MISSION_STATE_",
    "GPS_FIX_TYPE_",
)
DIALECT_NAMES = sorted(
    name
    for name, value in vars(facts).items()
    if name.startswith(_DIALECT_PREFIXES) and isinstance(value, int)
)
MSG_ID_NAMES = sorted(name for name in vars(facts) if name.startswith("MSG_ID_"))


def test_the_pins_cover_the_module() -> None:
    # a renamed prefix would silently drop constants from the parametrised pins below
    assert len(DIALECT_NAMES) >= 60
    assert len(MSG_ID_NAMES) >= 14


@pytest.mark.parametrize("name", DIALECT_NAMES)
def test_constant_matches_the_dialect(name: str) -> None:
    assert getattr(facts, name) == getattr(mavlink, name)


@pytest.mark.parametrize("name", MSG_ID_NAMES)
def test_message_id_matches_the_dialect(name: str) -> None:
    kind = name.removeprefix("MSG_ID_")
    assert getattr(facts, name) == getattr(mavlink, f"MAVLINK_MSG_ID_{kind}")
    assert mavlink.mavlink_map[getattr(facts, name)].msgname == kind


def test_position_only_mask_is_the_documented_one() -> None:
    assert facts.POSITION_ONLY_TYPE_MASK == 0x0DF8


@pytest.mark.parametrize("state", list(LandedState), ids=lambda s: s.name)
def test_landed_states_match_the_dialect(state: LandedState) -> None:
    assert state.value == getattr(mavlink, f"MAV_LANDED_STATE_{state.name}")


def _pymavlink_px4_constants(name: str) -> tuple[int, int]:
    # "AUTO.LOITER" -> main AUTO, sub AUTO_LOITER; "OFFBOARD" -> main OFFBOARD, sub 0
    main, _, sub = name.partition(".")
    main_value = getattr(mavutil, f"PX4_CUSTOM_MAIN_MODE_{main}")
    sub_value = getattr(mavutil, f"PX4_CUSTOM_SUB_MODE_AUTO_{sub}") if sub else 0
    return (main_value, sub_value)


@pytest.mark.parametrize("name", sorted(PX4_MODES))
def test_px4_mode_matches_pymavlink(name: str) -> None:
    assert PX4_MODES[name] == _pymavlink_px4_constants(name)
    custom_mode = px4_custom_mode(*PX4_MODES[name])
    pymavlink_name = mavutil.interpret_px4_mode(0, custom_mode)
    if pymavlink_name != "UNKNOWN":  # pymavlink's decoder has no name for AUTO.READY
        _base, main, sub = mavutil.px4_map[pymavlink_name]
        assert px4_main_sub(custom_mode) == (main, sub)
    assert PX4_MODE_NAMES[custom_mode] == name


@pytest.mark.parametrize("name", sorted(ARDUCOPTER_MODES))
def test_arducopter_mode_matches_pymavlink(name: str) -> None:
    number = ARDUCOPTER_MODES[name]
    assert mavutil.mode_mapping_acm[number] == name
    assert mavutil.mode_string_acm(number) == name
    assert ARDUCOPTER_MODE_NAMES[number] == name


def test_mode_tables_have_no_duplicates() -> None:
    assert len(PX4_MODE_NAMES) == len(PX4_MODES)
    assert len(ARDUCOPTER_MODE_NAMES) == len(ARDUCOPTER_MODES)


@pytest.mark.parametrize(
    ("main", "sub", "custom_mode"),
    [
        pytest.param(6, 0, 393216, id="offboard"),
        pytest.param(4, 3, 50593792, id="auto-loiter"),
        pytest.param(4, 6, 100925440, id="auto-land"),
    ],
)
def test_px4_packing_round_trips(main: int, sub: int, custom_mode: int) -> None:
    assert px4_custom_mode(main, sub) == custom_mode
    assert px4_main_sub(custom_mode) == (main, sub)


@pytest.mark.parametrize(
    ("flavour", "mode", "pymavlink_name"),
    [
        pytest.param(Flavour.PX4, FlightMode.OFFBOARD, "OFFBOARD", id="px4-offboard"),
        pytest.param(Flavour.PX4, FlightMode.HOLD, "LOITER", id="px4-hold"),
        pytest.param(Flavour.PX4, FlightMode.LAND, "LAND", id="px4-land"),
        pytest.param(Flavour.PX4, FlightMode.RTL, "RTL", id="px4-rtl"),
        pytest.param(Flavour.ARDUPILOT, FlightMode.OFFBOARD, "GUIDED", id="apm-guided"),
        pytest.param(Flavour.ARDUPILOT, FlightMode.HOLD, "LOITER", id="apm-hold"),
        pytest.param(Flavour.ARDUPILOT, FlightMode.LAND, "LAND", id="apm-land"),
        pytest.param(Flavour.ARDUPILOT, FlightMode.RTL, "RTL", id="apm-rtl"),
    ],
)
def test_flight_modes_map_to_the_firmware_mode(
    flavour: Flavour, mode: FlightMode, pymavlink_name: str
) -> None:
    custom_mode = custom_mode_for(flavour, mode)
    if flavour is Flavour.PX4:
        assert mavutil.interpret_px4_mode(0, custom_mode) == pymavlink_name
    else:
        assert mavutil.mode_mapping_acm[custom_mode] == pymavlink_name
    assert mode_name(flavour, custom_mode) == FLIGHT_MODE_NAMES[flavour][mode]
    assert custom_mode_named(flavour, FLIGHT_MODE_NAMES[flavour][mode]) == custom_mode


@pytest.mark.parametrize(
    ("autopilot", "flavour"),
    [
        pytest.param(mavlink.MAV_AUTOPILOT_PX4, Flavour.PX4, id="px4"),
        pytest.param(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, Flavour.ARDUPILOT, id="ardupilot"),
        pytest.param(mavlink.MAV_AUTOPILOT_GENERIC, Flavour.UNKNOWN, id="generic"),
        pytest.param(mavlink.MAV_AUTOPILOT_INVALID, Flavour.UNKNOWN, id="invalid"),
    ],
)
def test_flavour_of(autopilot: int, flavour: Flavour) -> None:
    assert flavour_of(autopilot) is flavour


def test_unknown_flavour_has_no_modes() -> None:
    assert mode_name(Flavour.UNKNOWN, 4) == "CUSTOM(4)"
    assert mode_name(Flavour.PX4, 12345) == "CUSTOM(12345)"
    with pytest.raises(ValueError, match="unknown"):
        custom_mode_for(Flavour.UNKNOWN, FlightMode.OFFBOARD)
    with pytest.raises(KeyError):
        custom_mode_named(Flavour.ARDUPILOT, "OFFBOARD")


def test_the_module_stays_pure() -> None:
    # sitl_mock imports it: it must not drag pymavlink, I/O or the companion's layers along
    tree = ast.parse(Path(facts.__file__).read_text(encoding="utf-8"))
    imported = {
        alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import)
        for alias in node.names
    } | {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
    assert imported <= {"__future__", "enum"}
