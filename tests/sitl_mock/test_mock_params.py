"""Parameter types and encodings as PX4 and ArduPilot put them on the wire."""

from __future__ import annotations

import math
import struct

import pytest

from companion.mavlink_facts import (
    MAV_PARAM_TYPE_INT16,
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    Flavour,
)
from sitl_mock.params import PX4_PARAMS, SPECS, decode_set, encode_value, initial_params

PX4 = Flavour.PX4
APM = Flavour.ARDUPILOT


def _bits(value: int) -> float:
    as_float: float = struct.unpack("<f", struct.pack("<i", value))[0]
    return as_float


@pytest.mark.parametrize(
    ("name", "param_type"),
    [
        pytest.param("SYS_FAILURE_EN", MAV_PARAM_TYPE_INT32, id="sys-failure-en"),
        pytest.param("COM_OBL_RC_ACT", MAV_PARAM_TYPE_INT32, id="com-obl-rc-act"),
        pytest.param("NAV_DLL_ACT", MAV_PARAM_TYPE_INT32, id="nav-dll-act"),
        pytest.param("COM_DL_LOSS_T", MAV_PARAM_TYPE_INT32, id="com-dl-loss-t"),
        pytest.param("FLW_TGT_ALT_M", MAV_PARAM_TYPE_INT32, id="flw-tgt-alt-m"),
        pytest.param("COM_OF_LOSS_T", MAV_PARAM_TYPE_REAL32, id="com-of-loss-t"),
        pytest.param("MPC_XY_VEL_MAX", MAV_PARAM_TYPE_REAL32, id="mpc-xy-vel-max"),
        pytest.param("FLW_TGT_HT", MAV_PARAM_TYPE_REAL32, id="flw-tgt-ht"),
    ],
)
def test_px4_types_as_px4_declares_them(name: str, param_type: int) -> None:
    assert SPECS[PX4][name].param_type == param_type


def test_ardupilot_disarm_delay_is_int16() -> None:
    assert SPECS[APM]["DISARM_DELAY"].param_type == MAV_PARAM_TYPE_INT16


def test_px4_integers_are_sent_bytewise_and_floats_as_they_are() -> None:
    spec = SPECS[PX4]["SYS_FAILURE_EN"]
    assert encode_value(PX4, spec, 1.0) == _bits(1)
    assert encode_value(PX4, SPECS[PX4]["COM_OF_LOSS_T"], 1.5) == 1.5


def test_ardupilot_integers_are_sent_as_numbers() -> None:
    assert encode_value(APM, SPECS[APM]["DISARM_DELAY"], 10.0) == 10.0


@pytest.mark.parametrize(
    ("flavour", "name", "wire_value", "wire_type", "expected"),
    [
        pytest.param(PX4, "SYS_FAILURE_EN", _bits(1), MAV_PARAM_TYPE_INT32, 1.0, id="px4-int"),
        pytest.param(PX4, "SYS_FAILURE_EN", 1.0, MAV_PARAM_TYPE_REAL32, None, id="px4-wrong"),
        pytest.param(PX4, "COM_OF_LOSS_T", 2.0, MAV_PARAM_TYPE_INT32, None, id="px4-int-for-float"),
        pytest.param(PX4, "COM_OF_LOSS_T", math.nan, MAV_PARAM_TYPE_REAL32, None, id="px4-nan"),
        pytest.param(APM, "DISARM_DELAY", 4.0, MAV_PARAM_TYPE_REAL32, 4.0, id="apm-any-type"),
        pytest.param(APM, "DISARM_DELAY", 4.4, MAV_PARAM_TYPE_INT16, 4.0, id="apm-rounded"),
    ],
)
def test_param_set_decoding(
    flavour: Flavour, name: str, wire_value: float, wire_type: int, expected: float | None
) -> None:
    assert decode_set(flavour, SPECS[flavour][name], wire_value, wire_type) == expected


def test_integer_overrides_are_rounded() -> None:
    assert initial_params(PX4, {"NAV_DLL_ACT": 2.4})["NAV_DLL_ACT"] == 2.0
    assert list(initial_params(PX4)) == [p.name for p in PX4_PARAMS]
