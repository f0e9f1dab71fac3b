"""A PX4- or ArduPilot-flavoured flight-mode, arming and command state machine.

PURE: no I/O and no clock reads. Every call takes ``now_s``, simulated seconds already scaled by
the harness's ``--speed``, so every timeout here (offboard loss, pre-flight auto-disarm) scales
with it. The autopilot owns the vertical axis (a constant climb/descent rate); horizontal motion
is the world's job: the endpoint asks ``horizontal`` what the vehicle should do (follow the
setpoint, hold, fly home) and drives ``World.set_waypoints`` accordingly.

The rules copied from the real autopilots (ref/mavlink-and-mqtt.md §1.3, §2, §3):

PX4
    * OFFBOARD (``custom_mode`` 393216) is accepted only after more than 1 s of setpoint stream
      whose last setpoint is less than 0.5 s old; arming in OFFBOARD needs the same.
    * Leaves OFFBOARD for Hold (AUTO.LOITER) when no setpoint arrived for ``COM_OF_LOSS_T``.
    * Disarms ``COM_DISARM_PRFLT`` seconds after arming if it has not taken off.
    * NAV_TAKEOFF: AUTO.TAKEOFF, climb to p7 (AMSL) or, when p7 is NaN as MAVSDK sends it, to
      ``MIS_TAKEOFF_ALT``, then AUTO.LOITER (landed_state 3 → 2); refused in the air. Armed in
      OFFBOARD on the ground with a setpoint above ground, it climbs straight to the setpoint.
ArduPilot (copter)
    * NAV_TAKEOFF only in GUIDED and armed, to p7 metres; stays in GUIDED.
    * GUIDED position targets persist: no stream is needed, no offboard-loss failsafe.
    * Disarms ``DISARM_DELAY`` seconds after arming without a takeoff.
Both
    * NAV_LAND (or a land mode) descends in place, then lands and disarms.
    * NAV_RETURN_TO_LAUNCH flies home (``horizontal == RTL``), then lands like NAV_LAND once the
      endpoint reports ``home_reached``.
    * A collision (``crash``) leaves the vehicle landed, disarmed and unable to arm again.

Modes are a table per flavour (``PX4_MODES``, ``ARDUPILOT_MODES``) of ``ModeSpec`` rows; the
behaviour column says what the vehicle does in that mode, so adding a mode is one row.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import IntEnum, StrEnum

# MAVLink enum values used here (common dialect), spelled out to keep this module pure.
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_TEMPORARILY_REJECTED = 1
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_RESULT_FAILED = 4

MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_INJECT_FAILURE = 420
FAILURE_UNIT_SYSTEM_MOTOR = 101
FAILURE_TYPE_OFF = 1

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5

MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_NOTICE = 5
MAV_SEVERITY_INFO = 6

#: PX4's force-disarm magic number (param 2 of COMPONENT_ARM_DISARM).
FORCE_MAGIC = 21196
#: A setpoint stream with a gap longer than this has stopped (PX4 wants > 2 Hz).
STREAM_GAP_S = 0.5
#: PX4 ≥ 1.14 wants the stream running for more than this before OFFBOARD.
STREAM_PROOF_S = 1.0
#: Altitudes within this of their target count as reached.
ALTITUDE_TOLERANCE_M = 0.01
#: Climbing through this height ends a PX4 offboard takeoff (landed_state 3 → 2).
OFFBOARD_LIFTOFF_M = 1.0


class Flavour(StrEnum):
    PX4 = "px4"
    ARDUPILOT = "ardupilot"


class LandedState(IntEnum):
    """MAV_LANDED_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class Behaviour(StrEnum):
    """What the vehicle does in a mode."""

    SETPOINT = "setpoint"  # follows position setpoints (PX4 OFFBOARD, ArduPilot GUIDED)
    HOLD = "hold"  # holds position and altitude
    TAKEOFF = "takeoff"  # climbs vertically to the takeoff altitude
    LAND = "land"  # descends in place, lands, disarms
    RTL = "rtl"  # flies home, then lands


@dataclass(frozen=True, slots=True)
class ModeSpec:
    """One row of a flavour's mode table."""

    name: str
    custom_mode: int
    behaviour: Behaviour
    can_arm: bool = True


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's encoding: ``main << 16 | sub << 24``."""
    return (main << 16) | (sub << 24)


PX4_MODES: tuple[ModeSpec, ...] = (
    ModeSpec("MANUAL", px4_custom_mode(1), Behaviour.HOLD),
    ModeSpec("ALTCTL", px4_custom_mode(2), Behaviour.HOLD),
    ModeSpec("POSCTL", px4_custom_mode(3), Behaviour.HOLD),
    ModeSpec("AUTO.READY", px4_custom_mode(4, 1), Behaviour.HOLD),
    ModeSpec("AUTO.TAKEOFF", px4_custom_mode(4, 2), Behaviour.TAKEOFF),
    ModeSpec("AUTO.LOITER", px4_custom_mode(4, 3), Behaviour.HOLD),
    ModeSpec("AUTO.RTL", px4_custom_mode(4, 5), Behaviour.RTL, can_arm=False),
    ModeSpec("AUTO.LAND", px4_custom_mode(4, 6), Behaviour.LAND, can_arm=False),
    ModeSpec("ACRO", px4_custom_mode(5), Behaviour.HOLD),
    ModeSpec("OFFBOARD", px4_custom_mode(6), Behaviour.SETPOINT),
    ModeSpec("STABILIZED", px4_custom_mode(7), Behaviour.HOLD),
)

ARDUPILOT_MODES: tuple[ModeSpec, ...] = (
    ModeSpec("STABILIZE", 0, Behaviour.HOLD),
    ModeSpec("ACRO", 1, Behaviour.HOLD),
    ModeSpec("ALT_HOLD", 2, Behaviour.HOLD),
    ModeSpec("GUIDED", 4, Behaviour.SETPOINT),
    ModeSpec("LOITER", 5, Behaviour.HOLD),
    ModeSpec("RTL", 6, Behaviour.RTL, can_arm=False),
    ModeSpec("LAND", 9, Behaviour.LAND, can_arm=False),
    ModeSpec("POSHOLD", 16, Behaviour.HOLD),
    ModeSpec("BRAKE", 17, Behaviour.HOLD, can_arm=False),
)

#: Mode at boot: PX4 SITL with a position fix sits in Hold; ArduCopter boots in STABILIZE.
BOOT_MODE = {Flavour.PX4: "AUTO.LOITER", Flavour.ARDUPILOT: "STABILIZE"}
#: Mode after a NAV_TAKEOFF climb completes (ArduPilot stays in GUIDED).
PX4_HOLD = "AUTO.LOITER"

#: Parameters (all REAL32): (name, default). Rates are the mock's own vertical model.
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


@dataclass(frozen=True, slots=True)
class StatusText:
    """A STATUSTEXT the vehicle should send."""

    severity: int
    text: str


@dataclass(frozen=True, slots=True)
class ModeChanged:
    old: str
    new: str


@dataclass(frozen=True, slots=True)
class ArmedChanged:
    armed: bool
    reason: str


@dataclass(frozen=True, slots=True)
class VehicleDown:
    """The vehicle fell out of the sky (a collision or an injected failure) and stays down."""

    cause: str


Effect = StatusText | ModeChanged | ArmedChanged | VehicleDown


@dataclass(frozen=True, slots=True)
class CommandOutcome:
    """The COMMAND_ACK result and what happened."""

    result: int
    effects: tuple[Effect, ...] = ()


def _finite_or(value: float, default: float) -> float:
    return value if math.isfinite(value) else default


class Autopilot:
    """One vehicle's autopilot logic. See the module docstring for the rules.

    Attributes:
        flavour: PX4 or ArduPilot.
        mode: the current mode row.
        armed: motors armed.
        landed_state: MAV_LANDED_STATE.
        altitude_m: height above home.
        altitude_target_m: where the vertical axis is heading.
        crashed: a collision happened; it cannot arm again.
        params: parameter values by name (insertion order = PARAM index order).
    """

    def __init__(
        self,
        flavour: Flavour | str = Flavour.PX4,
        *,
        params: dict[str, float] | None = None,
        now_s: float = 0.0,
        home_alt_amsl_m: float = 0.0,
    ) -> None:
        self.flavour = Flavour(flavour)
        self.home_alt_amsl_m = home_alt_amsl_m
        table = PX4_MODES if self.flavour is Flavour.PX4 else ARDUPILOT_MODES
        self.modes_by_number: dict[int, ModeSpec] = {m.custom_mode: m for m in table}
        self.modes_by_name: dict[str, ModeSpec] = {m.name: m for m in table}
        self.mode = self.modes_by_name[BOOT_MODE[self.flavour]]
        defaults = PX4_PARAMS if self.flavour is Flavour.PX4 else ARDUPILOT_PARAMS
        self.params: dict[str, float] = dict(defaults)
        for name, value in (params or {}).items():
            if name not in self.params:
                raise KeyError(f"unknown {self.flavour} parameter {name!r}")
            self.params[name] = float(value)
        self.armed = False
        self.armed_at_s = 0.0
        self.landed_state = LandedState.ON_GROUND
        self.altitude_m = 0.0
        self.altitude_target_m = 0.0
        self.crashed = False
        self.setpoint_altitude_m: float | None = None
        self.stream_start_s: float | None = None
        self.last_setpoint_s: float | None = None
        self._last_update_s = now_s
        self._offboard_takeoff = False
        self._rtl_landing = False
        self._commands: dict[int, Callable[[Sequence[float], float], CommandOutcome]] = {
            MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            MAV_CMD_NAV_TAKEOFF: self._cmd_takeoff,
            MAV_CMD_NAV_LAND: self._cmd_land,
            MAV_CMD_NAV_RETURN_TO_LAUNCH: self._cmd_rtl,
            MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
        }
        if self.flavour is Flavour.PX4:  # ArduPilot has no MAV_CMD_INJECT_FAILURE handler
            self._commands[MAV_CMD_INJECT_FAILURE] = self._cmd_inject_failure

    # -- what the heartbeat and the sys state say ---------------------------------------------

    @property
    def custom_mode(self) -> int:
        return self.mode.custom_mode

    @property
    def base_mode(self) -> int:
        return MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)

    @property
    def system_status(self) -> int:
        if self.crashed:
            return MAV_STATE_CRITICAL
        return MAV_STATE_ACTIVE if self.armed else MAV_STATE_STANDBY

    @property
    def in_air(self) -> bool:
        return self.landed_state in (LandedState.TAKEOFF, LandedState.IN_AIR, LandedState.LANDING)

    @property
    def horizontal(self) -> Behaviour | None:
        """What the horizontal axis does now; None = on the ground (the world must not move it).

        Only ``SETPOINT`` (fly to the last setpoint), ``HOLD`` (stay) and ``RTL`` (fly home)
        are returned; take-off and landing hold position.
        """
        if not self.in_air or self.crashed:
            return None
        if self.landed_state is not LandedState.IN_AIR or self._rtl_landing:
            return Behaviour.HOLD
        behaviour = self.mode.behaviour
        if behaviour in (Behaviour.SETPOINT, Behaviour.RTL):
            return behaviour
        return Behaviour.HOLD

    def stream_ok(self, now_s: float) -> bool:
        """PX4's proof of life: a setpoint stream for > 1 s, the last one < 0.5 s old."""
        if self.stream_start_s is None or self.last_setpoint_s is None:
            return False
        return (
            now_s - self.last_setpoint_s < STREAM_GAP_S
            and self.last_setpoint_s - self.stream_start_s > STREAM_PROOF_S
        )

    # -- parameters ---------------------------------------------------------------------------

    def set_param(self, name: str, value: float) -> bool:
        """Set a known parameter to a finite value; False (unchanged) otherwise."""
        if name not in self.params or not math.isfinite(value):
            return False
        self.params[name] = float(value)
        return True

    def _climb_rate_mps(self) -> float:
        if self.flavour is Flavour.PX4:
            return max(0.1, self.params["MPC_Z_VEL_MAX_UP"])
        return max(0.1, self.params["WPNAV_SPEED_UP"] / 100.0)

    def _descent_rate_mps(self) -> float:
        if self.flavour is Flavour.PX4:
            return max(0.1, self.params["MPC_Z_VEL_MAX_DN"])
        return max(0.1, self.params["WPNAV_SPEED_DN"] / 100.0)

    # -- inputs -------------------------------------------------------------------------------

    def note_setpoint(self, now_s: float, altitude_m: float) -> None:
        """A valid position setpoint arrived (whatever the mode: PX4 counts the stream anyway)."""
        if self.last_setpoint_s is None or now_s - self.last_setpoint_s >= STREAM_GAP_S:
            self.stream_start_s = now_s
        self.last_setpoint_s = now_s
        self.setpoint_altitude_m = max(0.0, altitude_m)
        if self.mode.behaviour is Behaviour.SETPOINT and (
            self.landed_state is LandedState.IN_AIR or self._offboard_takeoff
        ):
            self.altitude_target_m = self.setpoint_altitude_m

    def handle_command(self, command: int, params: Sequence[float], now_s: float) -> CommandOutcome:
        """Run a COMMAND_LONG/COMMAND_INT (params p1..p7); unknown commands are UNSUPPORTED."""
        handler = self._commands.get(command)
        if handler is None:
            return CommandOutcome(MAV_RESULT_UNSUPPORTED)
        padded = [float(p) for p in params[:7]] + [math.nan] * (7 - min(7, len(params)))
        effects = self.update(now_s)
        outcome = handler(padded, now_s)
        return CommandOutcome(outcome.result, (*effects, *outcome.effects))

    def crash(self, now_s: float, where: str, cause: str = "Collision") -> list[Effect]:
        """A collision (or another way down): the vehicle is down, disarmed and stays so."""
        self._last_update_s = now_s
        effects: list[Effect] = [
            StatusText(MAV_SEVERITY_CRITICAL, f"{cause}: crashed {where}".rstrip()),
            VehicleDown(cause.lower()),
        ]
        self.crashed = True
        if self.armed:
            self.armed = False
            effects.append(ArmedChanged(False, "crash"))
        self.landed_state = LandedState.ON_GROUND
        self.altitude_m = self.altitude_target_m = 0.0
        self._offboard_takeoff = self._rtl_landing = False
        return effects

    def home_reached(self, now_s: float) -> list[Effect]:
        """RTL arrived over home: descend and land there."""
        effects = self.update(now_s)
        if self.mode.behaviour is Behaviour.RTL and self.in_air and not self._rtl_landing:
            self._rtl_landing = True
            self.landed_state = LandedState.LANDING
            self.altitude_target_m = 0.0
            effects.append(StatusText(MAV_SEVERITY_INFO, "RTL: landing at home"))
        return effects

    # -- time ---------------------------------------------------------------------------------

    def update(self, now_s: float) -> list[Effect]:
        """Advance the vertical axis to ``now_s`` and apply the timed rules."""
        dt = max(0.0, now_s - self._last_update_s)
        self._last_update_s = max(self._last_update_s, now_s)
        effects: list[Effect] = []
        if self.crashed:
            return effects
        # PX4 takes off from the ground in OFFBOARD when armed with a setpoint above ground.
        if (
            self.flavour is Flavour.PX4
            and self.armed
            and self.landed_state is LandedState.ON_GROUND
            and self.mode.behaviour is Behaviour.SETPOINT
            and self.setpoint_altitude_m is not None
            and self.setpoint_altitude_m > OFFBOARD_LIFTOFF_M / 10
        ):
            self._offboard_takeoff = True
            self.landed_state = LandedState.TAKEOFF
            self.altitude_target_m = self.setpoint_altitude_m
        if self.in_air and dt > 0:
            delta = self.altitude_target_m - self.altitude_m
            rate = self._climb_rate_mps() if delta > 0 else self._descent_rate_mps()
            step = min(abs(delta), rate * dt)
            self.altitude_m += math.copysign(step, delta)
        effects += self._timed_transitions(now_s)
        return effects

    def _timed_transitions(self, now_s: float) -> list[Effect]:
        effects: list[Effect] = []
        reached = abs(self.altitude_target_m - self.altitude_m) <= ALTITUDE_TOLERANCE_M
        if self.landed_state is LandedState.TAKEOFF:
            if self._offboard_takeoff:
                if self.altitude_m >= min(OFFBOARD_LIFTOFF_M, self.altitude_target_m) - 1e-9:
                    self._offboard_takeoff = False
                    self.landed_state = LandedState.IN_AIR
            elif reached:
                self.landed_state = LandedState.IN_AIR
                effects.append(StatusText(MAV_SEVERITY_INFO, "Takeoff complete"))
                if self.flavour is Flavour.PX4 and self.mode.behaviour is Behaviour.TAKEOFF:
                    effects += self._enter(self.modes_by_name[PX4_HOLD])
        elif self.landed_state is LandedState.LANDING and self.altitude_m <= ALTITUDE_TOLERANCE_M:
            self.altitude_m = 0.0
            self.landed_state = LandedState.ON_GROUND
            self._rtl_landing = False
            effects.append(StatusText(MAV_SEVERITY_INFO, "Landing complete"))
            effects += self._disarm("landed")
        # Offboard loss (PX4 only: ArduPilot's GUIDED position targets persist).
        if (
            self.flavour is Flavour.PX4
            and self.mode.behaviour is Behaviour.SETPOINT
            and (
                self.last_setpoint_s is None
                or now_s - self.last_setpoint_s > self.params["COM_OF_LOSS_T"]
            )
        ):
            effects.append(
                StatusText(
                    MAV_SEVERITY_WARNING, "Failsafe: offboard signal lost, switching to Hold"
                )
            )
            effects += self._enter(self.modes_by_name[PX4_HOLD])
        # Pre-flight auto-disarm.
        delay = self.params["COM_DISARM_PRFLT" if self.flavour is Flavour.PX4 else "DISARM_DELAY"]
        if (
            self.armed
            and self.landed_state is LandedState.ON_GROUND
            and delay > 0
            and now_s - self.armed_at_s > delay
        ):
            effects.append(
                StatusText(MAV_SEVERITY_NOTICE, f"Disarmed: no takeoff within {delay:g} s")
            )
            effects += self._disarm("preflight timeout")
        return effects

    # -- transitions --------------------------------------------------------------------------

    def _disarm(self, reason: str) -> list[Effect]:
        if not self.armed:
            return []
        self.armed = False
        return [ArmedChanged(False, reason)]

    def _enter(self, mode: ModeSpec) -> list[Effect]:
        """Switch mode and set the vertical goal of its behaviour."""
        old = self.mode
        self.mode = mode
        self._rtl_landing = False
        behaviour = mode.behaviour
        if self.in_air:
            if behaviour is Behaviour.LAND:
                self.landed_state = LandedState.LANDING
                self.altitude_target_m = 0.0
            elif self.landed_state is LandedState.LANDING:
                # Aborting a landing: hold the height reached.
                self.landed_state = LandedState.IN_AIR
                self.altitude_target_m = self.altitude_m
            elif self.landed_state is LandedState.IN_AIR:
                if behaviour is Behaviour.SETPOINT and self.setpoint_altitude_m is not None:
                    self.altitude_target_m = self.setpoint_altitude_m
                else:
                    self.altitude_target_m = self.altitude_m
        if old.name == mode.name:
            return []
        return [ModeChanged(old.name, mode.name)]

    def _begin_takeoff(self, altitude_m: float) -> None:
        self.landed_state = LandedState.TAKEOFF
        self.altitude_target_m = altitude_m
        self._offboard_takeoff = False

    # -- commands (the table in __init__) -----------------------------------------------------

    def _cmd_arm_disarm(self, p: Sequence[float], now_s: float) -> CommandOutcome:
        arm = _finite_or(p[0], 0.0) >= 0.5
        if arm:
            if self.armed:
                return CommandOutcome(MAV_RESULT_ACCEPTED)
            if self.crashed:
                return CommandOutcome(
                    MAV_RESULT_DENIED,
                    (StatusText(MAV_SEVERITY_CRITICAL, "Arming denied: crashed"),),
                )
            if not self.mode.can_arm:
                return CommandOutcome(
                    MAV_RESULT_DENIED,
                    (StatusText(MAV_SEVERITY_WARNING, f"Arming denied in {self.mode.name}"),),
                )
            if (
                self.flavour is Flavour.PX4
                and self.mode.behaviour is Behaviour.SETPOINT
                and not self.stream_ok(now_s)
            ):
                return CommandOutcome(
                    MAV_RESULT_DENIED,
                    (StatusText(MAV_SEVERITY_WARNING, "Arming denied: no offboard signal"),),
                )
            self.armed = True
            self.armed_at_s = now_s
            effects: list[Effect] = [ArmedChanged(True, "command")]
            if self.mode.behaviour is Behaviour.TAKEOFF:
                self._begin_takeoff(self.params.get("MIS_TAKEOFF_ALT", 2.5))
            return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(effects))
        if not self.armed:
            return CommandOutcome(MAV_RESULT_ACCEPTED)
        forced = _finite_or(p[1], 0.0) == FORCE_MAGIC
        if self.in_air and not forced:
            return CommandOutcome(
                MAV_RESULT_DENIED, (StatusText(MAV_SEVERITY_WARNING, "Disarming denied: in air"),)
            )
        self.landed_state = LandedState.ON_GROUND
        self.altitude_m = self.altitude_target_m = 0.0
        return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(self._disarm("command")))

    def _cmd_takeoff(self, p: Sequence[float], now_s: float) -> CommandOutcome:
        if not self.armed or self.crashed:
            # PX4 and ArduPilot both refuse a disarmed takeoff (MAVSDK maps it to DENIED).
            return CommandOutcome(MAV_RESULT_TEMPORARILY_REJECTED)
        if self.in_air:
            return CommandOutcome(MAV_RESULT_DENIED)
        if self.flavour is Flavour.PX4:
            # PX4's p7 is an AMSL altitude; NaN (what MAVSDK sends) means MIS_TAKEOFF_ALT.
            altitude = p[6] - self.home_alt_amsl_m
            if not (math.isfinite(altitude) and altitude > 0):
                altitude = self.params["MIS_TAKEOFF_ALT"]
            effects = self._enter(self.modes_by_name["AUTO.TAKEOFF"])
            self._begin_takeoff(altitude)
            return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(effects))
        if self.mode.behaviour is not Behaviour.SETPOINT:
            return CommandOutcome(
                MAV_RESULT_FAILED,
                (StatusText(MAV_SEVERITY_WARNING, "Takeoff needs GUIDED mode"),),
            )
        altitude = p[6]
        if not math.isfinite(altitude) or altitude <= 0:
            return CommandOutcome(MAV_RESULT_DENIED)
        self._begin_takeoff(altitude)
        return CommandOutcome(MAV_RESULT_ACCEPTED)

    def _land_mode(self) -> ModeSpec:
        return self.modes_by_name["AUTO.LAND" if self.flavour is Flavour.PX4 else "LAND"]

    def _cmd_land(self, p: Sequence[float], now_s: float) -> CommandOutcome:
        effects = self._enter(self._land_mode())
        if not self.in_air:
            effects += self._disarm("land on ground")
        return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(effects))

    def _cmd_inject_failure(self, p: Sequence[float], now_s: float) -> CommandOutcome:
        # PX4's failure injection (p1 failure_unit, p2 failure_type): only "all motors off" is
        # modelled; in the air that brings the vehicle down like a collision does.
        if self.params["SYS_FAILURE_EN"] < 0.5:
            return CommandOutcome(
                MAV_RESULT_DENIED,
                (StatusText(MAV_SEVERITY_WARNING, "Failure injection disabled"),),
            )
        if p[0] != FAILURE_UNIT_SYSTEM_MOTOR or p[1] != FAILURE_TYPE_OFF:
            return CommandOutcome(MAV_RESULT_UNSUPPORTED)
        if self.crashed:
            return CommandOutcome(MAV_RESULT_DENIED)
        if not self.in_air:
            return CommandOutcome(MAV_RESULT_TEMPORARILY_REJECTED)
        return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(self.crash(now_s, "", "Motor failure")))

    def _cmd_rtl(self, p: Sequence[float], now_s: float) -> CommandOutcome:
        if not self.in_air:
            return CommandOutcome(MAV_RESULT_DENIED)
        mode = self.modes_by_name["AUTO.RTL" if self.flavour is Flavour.PX4 else "RTL"]
        return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(self._enter(mode)))

    def _decode_mode(self, p: Sequence[float]) -> ModeSpec | None:
        base = _finite_or(p[0], 0.0)
        if not int(base) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return None
        main = _finite_or(p[1], -1.0)
        if main < 0 or main != int(main):
            return None
        if self.flavour is Flavour.PX4:
            sub = _finite_or(p[2], 0.0)
            if sub < 0 or sub != int(sub):
                return None
            return self.modes_by_number.get(px4_custom_mode(int(main), int(sub)))
        return self.modes_by_number.get(int(main))

    def _cmd_set_mode(self, p: Sequence[float], now_s: float) -> CommandOutcome:
        mode = self._decode_mode(p)
        if mode is None:
            return CommandOutcome(MAV_RESULT_DENIED)
        b = mode.behaviour
        if b is Behaviour.SETPOINT and self.flavour is Flavour.PX4 and not self.stream_ok(now_s):
            return CommandOutcome(
                MAV_RESULT_DENIED,
                (
                    StatusText(
                        MAV_SEVERITY_WARNING, "Switching to Offboard denied: no setpoint stream"
                    ),
                ),
            )
        if b is Behaviour.RTL and not self.in_air:
            return CommandOutcome(MAV_RESULT_DENIED)
        if b is Behaviour.TAKEOFF and self.in_air:
            return CommandOutcome(MAV_RESULT_DENIED)
        effects = self._enter(mode)
        if b is Behaviour.TAKEOFF and self.armed:
            self._begin_takeoff(self.params.get("MIS_TAKEOFF_ALT", 2.5))
        if b is Behaviour.LAND and not self.in_air:
            effects += self._disarm("land on ground")
        return CommandOutcome(MAV_RESULT_ACCEPTED, tuple(effects))
