"""The mock autopilots' parameter tables (all REAL32) and their validation."""

from __future__ import annotations

from collections.abc import Mapping

from sitl_mock.mav_numbers import Flavour

#: Parameters: (name, default). The rates are the mock's own vertical model.
PX4_PARAMS: tuple[tuple[str, float], ...] = (
    ("MIS_TAKEOFF_ALT", 2.5),
    ("COM_OF_LOSS_T", 1.0),
    ("COM_DISARM_PRFLT", 10.0),
    ("MPC_Z_VEL_MAX_UP", 2.5),
    ("MPC_Z_VEL_MAX_DN", 2.5),
    # PX4 refuses MAV_CMD_INJECT_FAILURE unless this is 1 (as in PX4 SITL)
    ("SYS_FAILURE_EN", 0.0),
)
ARDUPILOT_PARAMS: tuple[tuple[str, float], ...] = (
    ("GUID_TIMEOUT", 3.0),
    ("DISARM_DELAY", 10.0),
    ("WPNAV_SPEED_UP", 250.0),  # cm/s, as ArduPilot spells it
    ("WPNAV_SPEED_DN", 250.0),
)
PARAMS: dict[Flavour, tuple[tuple[str, float], ...]] = {
    Flavour.PX4: PX4_PARAMS,
    Flavour.ARDUPILOT: ARDUPILOT_PARAMS,
}
#: The pre-flight auto-disarm delay of each flavour.
DISARM_DELAY_PARAM = {Flavour.PX4: "COM_DISARM_PRFLT", Flavour.ARDUPILOT: "DISARM_DELAY"}


def initial_params(
    flavour: Flavour, overrides: Mapping[str, float] | None = None
) -> dict[str, float]:
    """The flavour's defaults with ``overrides`` applied, in PARAM index order.

    Raises:
        KeyError: an override names a parameter the flavour does not have.
    """
    params: dict[str, float] = dict(PARAMS[flavour])
    for name, value in (overrides or {}).items():
        if name not in params:
            raise KeyError(f"unknown {flavour} parameter {name!r}")
        params[name] = float(value)
    return params
