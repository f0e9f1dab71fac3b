"""The autopilot's COMMAND_LONG/COMMAND_INT rules, one function per MAV_CMD.

PURE like the state machine they drive: each takes the ``Autopilot``, the seven parameters
(NaN-padded) and ``now_s``, and returns the COMMAND_ACK result with the effects.

PX4
    * NAV_TAKEOFF: AUTO.TAKEOFF, climb to p7 (AMSL) or, when p7 is NaN as MAVSDK sends it, to
      ``MIS_TAKEOFF_ALT``; refused in the air.
    * DO_SET_MODE to OFFBOARD and arming in OFFBOARD need the setpoint stream's proof of life.
    * INJECT_FAILURE needs ``SYS_FAILURE_EN``: motors off in the air is a crash; GPS off
      (or back OK) only changes GPS_RAW_INT's fix (the mock's position does not degrade).
ArduPilot (copter)
    * NAV_TAKEOFF only in GUIDED and armed, to p7 metres; stays in GUIDED.
    * FOLLOW needs ``FOLL_ENABLE``.
Both
    * NAV_LAND (or a land mode) descends in place, then lands and disarms; on the ground it
      disarms at once.
    * NAV_RETURN_TO_LAUNCH (or an RTL mode) only in the air.
    * Disarming in the air needs PX4's force magic in p2.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

from companion.mavlink_facts import (
    FAILURE_TYPE_OFF,
    FAILURE_TYPE_OK,
    FAILURE_UNIT_SENSOR_GPS,
    FAILURE_UNIT_SYSTEM_MOTOR,
    FORCE_DISARM_MAGIC,
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_SET_MODE,
    MAV_CMD_INJECT_FAILURE,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_FAILED,
    MAV_RESULT_TEMPORARILY_REJECTED,
    MAV_RESULT_UNSUPPORTED,
    MAV_SEVERITY_CRITICAL,
    MAV_SEVERITY_WARNING,
    Flavour,
    LandedState,
    px4_custom_mode,
)
from sitl_mock.autopilot import Autopilot
from sitl_mock.effects import ArmedChanged, CommandOutcome, Effect, StatusText
from sitl_mock.modes import LAND_MODE, RTL_MODE, Behaviour, ModeSpec

CommandRule = Callable[["Autopilot", Sequence[float], float], CommandOutcome]

#: Takeoff height when ``MIS_TAKEOFF_ALT`` is not a parameter of the flavour.
DEFAULT_TAKEOFF_ALT_M = 2.5


def _finite_or(value: float, default: float) -> float:
    return value if math.isfinite(value) else default


def _denied(severity: int, text: str) -> CommandOutcome:
    return CommandOutcome(MAV_RESULT_DENIED, (StatusText(severity, text),))


def arm_disarm(ap: Autopilot, p: Sequence[float], now_s: float) -> CommandOutcome:
    arm = _finite_or(p[0], 0.0) >= 0.5
    if arm:
        if ap.armed:
            return CommandOutcome(MAV_RESULT_ACCEPTED)
        if ap.crashed:
            return _denied(MAV_SEVERITY_CRITICAL, "Arming denied: crashed")
        if not ap.mode.can_arm:
            return _denied(MAV_SEVERITY_WARNING, f"Arming denied in {ap.mode.name}")
        if (
            ap.flavour is Flavour.PX4
            and ap.mode.behaviour is Behaviour.SETPOINT
            and not ap.stream_ok(now_s)
        ):
            return _denied(MAV_SEVERITY_WARNING, "Arming denied: no offboard signal")
        ap.armed = True
        ap.armed_at_s = now_s
        effects: list[Effect] = [ArmedChanged(True, "command")]
        if ap.mode.behaviour is Behaviour.TAKEOFF:
            ap.begin_takeoff(ap.params.get("MIS_TAKEOFF_ALT", DEFAULT_TAKEOFF_ALT_M))
        return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(effects))
    if not ap.armed:
        return CommandOutcome(MAV_RESULT_ACCEPTED)
    forced = _finite_or(p[1], 0.0) == FORCE_DISARM_MAGIC
    if ap.in_air and not forced:
        return _denied(MAV_SEVERITY_WARNING, "Disarming denied: in air")
    if ap.in_air:
        # A multicopter whose motors are stopped in the air falls: it does not land.
        return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(ap.crash(now_s, "", "Forced disarm")))
    ap.landed_state = LandedState.ON_GROUND
    ap.altitude_m = ap.altitude_target_m = 0.0
    return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(ap.disarm("command")))


def takeoff(ap: Autopilot, p: Sequence[float], now_s: float) -> CommandOutcome:
    if not ap.armed or ap.crashed:
        # PX4 and ArduPilot both refuse a disarmed takeoff (MAVSDK maps it to DENIED).
        return CommandOutcome(MAV_RESULT_TEMPORARILY_REJECTED)
    if ap.in_air:
        return CommandOutcome(MAV_RESULT_DENIED)
    if ap.flavour is Flavour.PX4:
        # PX4's p7 is an AMSL altitude; NaN (what MAVSDK sends) means MIS_TAKEOFF_ALT.
        altitude = p[6] - ap.home_alt_amsl_m
        if not (math.isfinite(altitude) and altitude > 0):
            altitude = ap.params["MIS_TAKEOFF_ALT"]
        effects = ap.enter_mode(ap.modes_by_name["AUTO.TAKEOFF"])
        ap.begin_takeoff(altitude)
        return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(effects))
    if ap.mode.behaviour is not Behaviour.SETPOINT:
        return CommandOutcome(
            MAV_RESULT_FAILED,
            (StatusText(MAV_SEVERITY_WARNING, "Takeoff needs GUIDED mode"),),
        )
    altitude = p[6]
    if not math.isfinite(altitude) or altitude <= 0:
        return CommandOutcome(MAV_RESULT_DENIED)
    ap.begin_takeoff(altitude)
    return CommandOutcome(MAV_RESULT_ACCEPTED)


def land(ap: Autopilot, p: Sequence[float], now_s: float) -> CommandOutcome:
    effects = ap.enter_mode(ap.modes_by_name[LAND_MODE[ap.flavour]])
    if not ap.in_air:
        effects += ap.disarm("land on ground")
    return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(effects))


def inject_failure(ap: Autopilot, p: Sequence[float], now_s: float) -> CommandOutcome:
    # PX4's failure injection (p1 failure_unit, p2 failure_type): only "all motors off" is
    # modelled; in the air that brings the vehicle down like a collision does.
    if ap.params["SYS_FAILURE_EN"] < 0.5:
        return _denied(MAV_SEVERITY_WARNING, "Failure injection disabled")
    if p[0] == FAILURE_UNIT_SENSOR_GPS and p[1] in (FAILURE_TYPE_OFF, FAILURE_TYPE_OK):
        ap.gps_failed = p[1] == FAILURE_TYPE_OFF
        text = "GPS failure injected" if ap.gps_failed else "GPS failure cleared"
        return CommandOutcome(MAV_RESULT_ACCEPTED, (StatusText(MAV_SEVERITY_WARNING, text),))
    if p[0] != FAILURE_UNIT_SYSTEM_MOTOR or p[1] != FAILURE_TYPE_OFF:
        return CommandOutcome(MAV_RESULT_UNSUPPORTED)
    if ap.crashed:
        return CommandOutcome(MAV_RESULT_DENIED)
    if not ap.in_air:
        return CommandOutcome(MAV_RESULT_TEMPORARILY_REJECTED)
    return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(ap.crash(now_s, "", "Motor failure")))


def return_to_launch(ap: Autopilot, p: Sequence[float], now_s: float) -> CommandOutcome:
    if not ap.in_air:
        return CommandOutcome(MAV_RESULT_DENIED)
    mode = ap.modes_by_name[RTL_MODE[ap.flavour]]
    return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(ap.enter_mode(mode)))


def decode_mode(ap: Autopilot, p: Sequence[float]) -> ModeSpec | None:
    """The mode DO_SET_MODE's (base_mode, custom main mode, custom sub mode) names, if any."""
    base = _finite_or(p[0], 0.0)
    if not int(base) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return None
    main = _finite_or(p[1], -1.0)
    if main < 0 or main != int(main):
        return None
    if ap.flavour is Flavour.PX4:
        sub = _finite_or(p[2], 0.0)
        if sub < 0 or sub != int(sub):
            return None
        return ap.modes_by_number.get(px4_custom_mode(int(main), int(sub)))
    return ap.modes_by_number.get(int(main))


def set_mode(ap: Autopilot, p: Sequence[float], now_s: float) -> CommandOutcome:
    mode = decode_mode(ap, p)
    if mode is None:
        return CommandOutcome(MAV_RESULT_DENIED)
    b = mode.behaviour
    if b is Behaviour.SETPOINT and ap.flavour is Flavour.PX4 and not ap.stream_ok(now_s):
        return _denied(MAV_SEVERITY_WARNING, "Switching to Offboard denied: no setpoint stream")
    if b is Behaviour.MISSION and not ap.mission_ready:
        return _denied(MAV_SEVERITY_WARNING, "Mission mode denied: no mission")
    if b in (Behaviour.RTL, Behaviour.ORBIT) and not ap.in_air:
        return CommandOutcome(MAV_RESULT_DENIED)
    if b is Behaviour.FOLLOW and ap.flavour is Flavour.ARDUPILOT and ap.params["FOLL_ENABLE"] < 1:
        return _denied(MAV_SEVERITY_WARNING, "FOLLOW needs FOLL_ENABLE=1")
    if b is Behaviour.TAKEOFF and ap.in_air:
        return CommandOutcome(MAV_RESULT_DENIED)
    effects = ap.enter_mode(mode)
    if b is Behaviour.TAKEOFF and ap.armed:
        ap.begin_takeoff(ap.params.get("MIS_TAKEOFF_ALT", DEFAULT_TAKEOFF_ALT_M))
    if b is Behaviour.LAND and not ap.in_air:
        effects += ap.disarm("land on ground")
    return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(effects))


def command_rules(flavour: Flavour) -> dict[int, CommandRule]:
    """The commands a flavour handles; the rest are UNSUPPORTED."""
    rules: dict[int, CommandRule] = {
        MAV_CMD_COMPONENT_ARM_DISARM: arm_disarm,
        MAV_CMD_NAV_TAKEOFF: takeoff,
        MAV_CMD_NAV_LAND: land,
        MAV_CMD_NAV_RETURN_TO_LAUNCH: return_to_launch,
        MAV_CMD_DO_SET_MODE: set_mode,
    }
    if flavour is Flavour.PX4:  # ArduPilot has no MAV_CMD_INJECT_FAILURE handler
        rules[MAV_CMD_INJECT_FAILURE] = inject_failure
    return rules


_RULES: dict[Flavour, dict[int, CommandRule]] = {}


def handle_command(
    ap: Autopilot, command: int, params: Sequence[float], now_s: float
) -> CommandOutcome:
    """Run a COMMAND_LONG/COMMAND_INT (params p1..p7) on ``ap``; unknown commands are
    UNSUPPORTED."""
    rules = _RULES.get(ap.flavour)
    if rules is None:
        rules = _RULES[ap.flavour] = command_rules(ap.flavour)
    handler = rules.get(command)
    if handler is None:
        return CommandOutcome(MAV_RESULT_UNSUPPORTED)
    padded = [float(p) for p in params[:7]] + [math.nan] * (7 - min(7, len(params)))
    effects = ap.update(now_s)
    outcome = handler(ap, padded, now_s)
    return CommandOutcome(outcome.result, (*effects, *outcome.effects))
