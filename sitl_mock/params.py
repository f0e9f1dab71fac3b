"""The mock autopilots' parameter tables: names, defaults and the types the firmware declares.

PX4 declares every parameter INT32 or REAL32 and puts an INT32's bits into PARAM_VALUE's float
field unchanged (bytewise encoding); a PARAM_SET whose type is not the declared one is refused
with a STATUSTEXT and no PARAM_VALUE (PX4's ``mavlink_parameters.cpp``). ArduPilot has INT8,
INT16, INT32 and REAL32 parameters, carries every value as a float number (C-cast encoding) and
takes a PARAM_SET of any type, converting it.

Defaults are PX4's and ArduCopter's where the mock does not depend on them; the vertical rates
and ``MIS_TAKEOFF_ALT`` keep the mock's own defaults, which the companion's live tests are timed
against. The horizontal limits are the firmware's (PX4 ``MPC_XY_VEL_MAX`` 12 m/s,
``MPC_XY_CRUISE`` 5 m/s, ``MPC_ACC_HOR`` 3 m/s²; ArduCopter ``WPNAV_SPEED`` 1000 cm/s,
``WPNAV_ACCEL`` 250 cm/s/s: ``sitl_mock.speed_limits``). The companion-loss failsafes are set as a
deployment sets them, not as the firmware ships (PX4 ``COM_OBL_RC_ACT`` 4 = Land, PX4's is 0;
ArduCopter ``FS_GCS_ENABLE`` 5 = Land, ArduCopter's is 0): ``sitl_mock.link_loss`` says why.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass

from companion.mavlink_facts import (
    MAV_PARAM_TYPE_INT8,
    MAV_PARAM_TYPE_INT16,
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    Flavour,
)


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One parameter: its name, default and MAV_PARAM_TYPE."""

    name: str
    default: float
    param_type: int = MAV_PARAM_TYPE_REAL32

    @property
    def is_integer(self) -> bool:
        return self.param_type != MAV_PARAM_TYPE_REAL32


def _int32(name: str, default: int) -> ParamSpec:
    return ParamSpec(name, float(default), MAV_PARAM_TYPE_INT32)


PX4_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("MIS_TAKEOFF_ALT", 2.5),
    ParamSpec("COM_OF_LOSS_T", 1.0),
    ParamSpec("COM_DISARM_PRFLT", 10.0),
    ParamSpec("MPC_Z_VEL_MAX_UP", 2.5),
    ParamSpec("MPC_Z_VEL_MAX_DN", 2.5),
    # PX4 refuses MAV_CMD_INJECT_FAILURE unless this is 1 (as in PX4 SITL)
    _int32("SYS_FAILURE_EN", 0),
    ParamSpec("MPC_XY_VEL_MAX", 12.0),
    ParamSpec("MPC_XY_CRUISE", 5.0),
    ParamSpec("MPC_ACC_HOR", 3.0),
    ParamSpec("MPC_XY_P", 0.95),
    ParamSpec("NAV_ACC_RAD", 10.0),
    # what the vehicle does after losing offboard / the data link (sitl_mock.link_loss)
    _int32("COM_OBL_RC_ACT", 4),
    ParamSpec("COM_FAIL_ACT_T", 5.0),
    _int32("NAV_DLL_ACT", 0),
    _int32("COM_DL_LOSS_T", 10),
    ParamSpec("FLW_TGT_HT", 8.0),
    ParamSpec("FLW_TGT_DST", 8.0),
    ParamSpec("FLW_TGT_FA", 180.0),
    _int32("FLW_TGT_ALT_M", 0),
    ParamSpec("FLW_TGT_MAX_VEL", 5.0),
    ParamSpec("FLW_TGT_RS", 0.1),
)
ARDUPILOT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("GUID_TIMEOUT", 3.0),
    ParamSpec("DISARM_DELAY", 10.0, MAV_PARAM_TYPE_INT16),
    ParamSpec("WPNAV_SPEED_UP", 250.0),  # cm/s, as ArduPilot spells it
    ParamSpec("WPNAV_SPEED_DN", 250.0),
    ParamSpec("WPNAV_SPEED", 1000.0),
    ParamSpec("WPNAV_ACCEL", 250.0),  # cm/s/s
    ParamSpec("WPNAV_RADIUS", 200.0),  # cm
    ParamSpec("PSC_POSXY_P", 1.0),
    # the GCS failsafe (sitl_mock.link_loss); SYSID_MYGCS is the vehicle's own sysid in the mock
    ParamSpec("FS_GCS_ENABLE", 5.0, MAV_PARAM_TYPE_INT8),
    ParamSpec("FS_GCS_TIMEOUT", 5.0),
    ParamSpec("SYSID_MYGCS", 255.0, MAV_PARAM_TYPE_INT16),
    ParamSpec("FOLL_ENABLE", 0.0, MAV_PARAM_TYPE_INT8),
    ParamSpec("FOLL_SYSID", 0.0, MAV_PARAM_TYPE_INT16),
    ParamSpec("FOLL_DIST_MAX", 100.0),
    ParamSpec("FOLL_OFS_X", 0.0),
    ParamSpec("FOLL_OFS_Y", 0.0),
    ParamSpec("FOLL_OFS_Z", 0.0),
    ParamSpec("FOLL_OFS_TYPE", 0.0, MAV_PARAM_TYPE_INT8),
    ParamSpec("FOLL_ALT_TYPE", 1.0, MAV_PARAM_TYPE_INT8),
)
PARAMS: dict[Flavour, tuple[ParamSpec, ...]] = {
    Flavour.PX4: PX4_PARAMS,
    Flavour.ARDUPILOT: ARDUPILOT_PARAMS,
}
SPECS: dict[Flavour, dict[str, ParamSpec]] = {f: {p.name: p for p in t} for f, t in PARAMS.items()}
#: The pre-flight auto-disarm delay of each flavour.
DISARM_DELAY_PARAM = {Flavour.PX4: "COM_DISARM_PRFLT", Flavour.ARDUPILOT: "DISARM_DELAY"}


def initial_params(
    flavour: Flavour, overrides: Mapping[str, float] | None = None
) -> dict[str, float]:
    """The flavour's defaults with ``overrides`` applied, in PARAM index order.

    Integer parameters hold whole numbers (an override is rounded).

    Raises:
        KeyError: an override names a parameter the flavour does not have.
    """
    params: dict[str, float] = {p.name: p.default for p in PARAMS[flavour]}
    specs = SPECS[flavour]
    for name, value in (overrides or {}).items():
        if name not in params:
            raise KeyError(f"unknown {flavour} parameter {name!r}")
        params[name] = float(round(value)) if specs[name].is_integer else float(value)
    return params


def encode_value(flavour: Flavour, spec: ParamSpec, value: float) -> float:
    """PARAM_VALUE's float field for ``value``: PX4 puts an INT32's bits in it."""
    if flavour is Flavour.PX4 and spec.param_type == MAV_PARAM_TYPE_INT32:
        unpacked: float = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        return unpacked
    return float(value)


def decode_set(
    flavour: Flavour, spec: ParamSpec, wire_value: float, wire_type: int
) -> float | None:
    """The value a PARAM_SET asks for, or None if the firmware refuses it (wrong type, NaN)."""
    if flavour is Flavour.PX4:
        if wire_type != spec.param_type:
            return None
        if spec.param_type == MAV_PARAM_TYPE_INT32:
            bits: int = struct.unpack("<i", struct.pack("<f", wire_value))[0]
            return float(bits)
    if not math.isfinite(wire_value):
        return None
    return float(round(wire_value)) if spec.is_integer else float(wire_value)
