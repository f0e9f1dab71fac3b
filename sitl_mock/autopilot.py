"""A PX4- or ArduPilot-flavoured flight-mode and arming state machine.

PURE: no I/O and no clock reads. Every call takes ``now_s``, simulated seconds already scaled by
the harness's ``--speed``, so every timeout here (offboard loss, pre-flight auto-disarm) scales
with it. The autopilot owns the vertical axis (a constant climb/descent rate); horizontal motion
is the world's job: the endpoint asks ``horizontal`` what the vehicle should do (follow the
setpoint, hold, fly home) and drives ``World.set_waypoints`` accordingly.

The timed rules copied from the real autopilots (the command rules are in
``sitl_mock.autopilot_commands``, the mode tables in ``sitl_mock.modes``):

PX4
    * Offboard is available as soon as a setpoint has arrived and stays available until none
      arrived for ``COM_OF_LOSS_T`` (commander's hysteresis runs only from available to lost):
      DO_SET_MODE OFFBOARD and arming in OFFBOARD need it.
    * Leaves OFFBOARD when no setpoint arrived for ``COM_OF_LOSS_T``, and without a ground
      station's heartbeat for ``COM_DL_LOSS_T`` acts on ``NAV_DLL_ACT``: the rules and the
      parameters are in ``sitl_mock.link_loss``.
    * Disarms ``COM_DISARM_PRFLT`` seconds after arming if it has not taken off.
    * A NAV_TAKEOFF climb ends in AUTO.LOITER (landed_state 3 → 2). Armed in OFFBOARD on the
      ground with a setpoint above ground, it climbs straight to the setpoint.
ArduPilot (copter)
    * GUIDED position targets persist: no stream is needed, no offboard-loss failsafe; the GCS
      failsafe (``FS_GCS_ENABLE``) is in ``sitl_mock.link_loss``.
    * Disarms ``DISARM_DELAY`` seconds after arming without a takeoff.
Both
    * A landing descends in place, then lands and disarms.
    * RTL flies home (``horizontal == RTL``), then lands like NAV_LAND once the endpoint reports
      ``home_reached``.
    * A collision (``crash``) leaves the vehicle landed, disarmed and unable to arm again.
"""

from __future__ import annotations

import math

from companion.mavlink_facts import (
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_SEVERITY_CRITICAL,
    MAV_SEVERITY_INFO,
    MAV_SEVERITY_NOTICE,
    MAV_SEVERITY_WARNING,
    MAV_STATE_ACTIVE,
    MAV_STATE_CRITICAL,
    MAV_STATE_STANDBY,
    Flavour,
    LandedState,
)
from sitl_mock.effects import (
    ArmedChanged,
    Effect,
    ModeChanged,
    StatusText,
    VehicleDown,
)
from sitl_mock.link_loss import data_link_loss, note_heartbeat, offboard_loss
from sitl_mock.modes import (
    BOOT_MODE,
    MODES,
    PX4_HOLD,
    Behaviour,
    ModeSpec,
)
from sitl_mock.params import DISARM_DELAY_PARAM, initial_params

#: Altitudes within this of their target count as reached.
ALTITUDE_TOLERANCE_M = 0.01
#: Climbing through this height ends a PX4 offboard takeoff (landed_state 3 → 2).
OFFBOARD_LIFTOFF_M = 1.0
#: The slowest vertical rate the rate parameters can set.
MIN_VERTICAL_RATE_MPS = 0.1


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
        sysid: int | None = None,
    ) -> None:
        self.flavour = Flavour(flavour)
        self.home_alt_amsl_m = home_alt_amsl_m
        table = MODES[self.flavour]
        self.modes_by_number: dict[int, ModeSpec] = {m.custom_mode: m for m in table}
        self.modes_by_name: dict[str, ModeSpec] = {m.name: m for m in table}
        self.mode = self.modes_by_name[BOOT_MODE[self.flavour]]
        self.params: dict[str, float] = initial_params(self.flavour, params)
        if (
            self.flavour is Flavour.ARDUPILOT
            and sysid is not None
            and "SYSID_MYGCS" not in (params or {})
        ):
            # the companion shares the vehicle's sysid: it is the GCS the failsafe listens to
            self.params["SYSID_MYGCS"] = float(sysid)
        self.armed = False
        self.armed_at_s = 0.0
        self.landed_state = LandedState.ON_GROUND
        self.altitude_m = 0.0
        self.altitude_target_m = 0.0
        self.crashed = False
        self.setpoint_altitude_m: float | None = None
        self.last_setpoint_s: float | None = None
        #: climb rate commanded by a velocity setpoint (None: the setpoint is a position)
        self.climb_command_mps: float | None = None
        #: the last ground-station HEARTBEAT (PX4: boot counts as one, so the timer runs)
        self.last_link_s = now_s
        #: ArduPilot: the last HEARTBEAT from SYSID_MYGCS (None: never heard, no failsafe)
        self.last_gcs_heartbeat_s: float | None = None
        self.gcs_failsafe_active = False
        #: PX4: when the Hold before an offboard-loss Return or Land began
        self.offboard_loss_hold_s: float | None = None
        self.gps_failed = False
        #: a mission is stored (PX4 refuses AUTO.MISSION without one); kept by the navigator
        self.mission_ready = False
        self._last_update_s = now_s
        self._offboard_takeoff = False
        self._rtl_landing = False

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

        The mode's behaviour, except that take-off and landing hold position (``HOLD``). The
        endpoint's navigator turns it into waypoints (setpoint, hold point, home, mission item,
        orbit, follow target).
        """
        if not self.in_air or self.crashed:
            return None
        if self.landed_state is not LandedState.IN_AIR or self._rtl_landing:
            return Behaviour.HOLD
        behaviour = self.mode.behaviour
        if behaviour in (Behaviour.TAKEOFF, Behaviour.LAND):
            return Behaviour.HOLD
        return behaviour

    def stream_ok(self, now_s: float) -> bool:
        """PX4's offboard availability: a setpoint arrived within ``COM_OF_LOSS_T``."""
        if self.last_setpoint_s is None:
            return False
        return now_s - self.last_setpoint_s <= self.params["COM_OF_LOSS_T"]

    # -- parameters ---------------------------------------------------------------------------

    def set_param(self, name: str, value: float) -> bool:
        """Set a known parameter to a finite value; False (unchanged) otherwise."""
        if name not in self.params or not math.isfinite(value):
            return False
        self.params[name] = float(value)
        return True

    def _climb_rate_mps(self) -> float:
        if self.flavour is Flavour.PX4:
            return max(MIN_VERTICAL_RATE_MPS, self.params["MPC_Z_VEL_MAX_UP"])
        return max(MIN_VERTICAL_RATE_MPS, self.params["WPNAV_SPEED_UP"] / 100.0)

    def _descent_rate_mps(self) -> float:
        if self.flavour is Flavour.PX4:
            return max(MIN_VERTICAL_RATE_MPS, self.params["MPC_Z_VEL_MAX_DN"])
        return max(MIN_VERTICAL_RATE_MPS, self.params["WPNAV_SPEED_DN"] / 100.0)

    # -- inputs -------------------------------------------------------------------------------

    def note_setpoint(
        self, now_s: float, altitude_m: float | None, climb_mps: float | None = None
    ) -> None:
        """A valid setpoint arrived (whatever the mode: PX4 counts the stream anyway): a
        position (``altitude_m`` above home) or a velocity (``climb_mps``, up positive)."""
        self.last_setpoint_s = now_s
        self.climb_command_mps = climb_mps if altitude_m is None else None
        if altitude_m is None:
            return
        self.setpoint_altitude_m = max(0.0, altitude_m)
        if self.mode.behaviour is Behaviour.SETPOINT and (
            self.landed_state is LandedState.IN_AIR or self._offboard_takeoff
        ):
            self.altitude_target_m = self.setpoint_altitude_m

    def note_heartbeat(self, now_s: float, src_sysid: int, mav_type: int) -> None:
        """A HEARTBEAT arrived from ``src_sysid``; a ground station's keeps the data link alive
        (``sitl_mock.link_loss``)."""
        note_heartbeat(self, now_s, src_sysid, mav_type)

    def set_altitude_goal(self, altitude_m: float) -> None:
        """Climb or descend to ``altitude_m`` above home (in the air, landings excepted).

        A goal given during the take-off climb replaces the take-off height, as PX4's
        reposition and ArduCopter's guided target do: the take-off completes there (dropping
        it left a goto sent right after ``takeoff()`` holding at the take-off height).
        """
        if (
            self.landed_state in (LandedState.TAKEOFF, LandedState.IN_AIR)
            and not self._offboard_takeoff
            and not self._rtl_landing
        ):
            self.altitude_target_m = max(0.0, altitude_m)

    def begin_landing(self) -> None:
        """Descend in place and land (a mission's NAV_LAND)."""
        if self.in_air:
            self.landed_state = LandedState.LANDING
            self.altitude_target_m = 0.0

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
        # PX4 takes off from the ground in OFFBOARD when armed with a setpoint above ground
        # (or a velocity setpoint that climbs).
        climb = self.climb_command_mps
        velocity_control = climb is not None and self.mode.behaviour is Behaviour.SETPOINT
        if (
            self.flavour is Flavour.PX4
            and self.armed
            and self.landed_state is LandedState.ON_GROUND
            and self.mode.behaviour is Behaviour.SETPOINT
            and (
                (climb is not None and climb > 0)
                or (
                    climb is None
                    and self.setpoint_altitude_m is not None
                    and self.setpoint_altitude_m > OFFBOARD_LIFTOFF_M / 10
                )
            )
        ):
            self._offboard_takeoff = True
            self.landed_state = LandedState.TAKEOFF
            goal = self.setpoint_altitude_m if climb is None else OFFBOARD_LIFTOFF_M
            self.altitude_target_m = goal or 0.0
        if (
            velocity_control
            and climb is not None
            and (self.landed_state is LandedState.IN_AIR or self._offboard_takeoff)
            and dt > 0
        ):
            rate = max(-self._descent_rate_mps(), min(self._climb_rate_mps(), climb))
            if (
                self.flavour is Flavour.ARDUPILOT
                and self.last_setpoint_s is not None
                and now_s - self.last_setpoint_s > self.params["GUID_TIMEOUT"]
            ):
                rate = 0.0
            self.altitude_m = max(0.0, self.altitude_m + rate * dt)
            if self.landed_state is LandedState.IN_AIR:
                self.altitude_target_m = self.altitude_m
        elif self.in_air and dt > 0:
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
                    effects += self.enter_mode(self.modes_by_name[PX4_HOLD])
        elif self.landed_state is LandedState.LANDING and self.altitude_m <= ALTITUDE_TOLERANCE_M:
            self.altitude_m = 0.0
            self.landed_state = LandedState.ON_GROUND
            self._rtl_landing = False
            effects.append(StatusText(MAV_SEVERITY_INFO, "Landing complete"))
            effects += self.disarm("landed")
        # The companion or the ground station gone silent (sitl_mock.link_loss).
        effects += offboard_loss(self, now_s)
        effects += data_link_loss(self, now_s)
        # Pre-flight auto-disarm.
        delay = self.params[DISARM_DELAY_PARAM[self.flavour]]
        if (
            self.armed
            and self.landed_state is LandedState.ON_GROUND
            and delay > 0
            and now_s - self.armed_at_s > delay
        ):
            effects.append(
                StatusText(MAV_SEVERITY_NOTICE, f"Disarmed: no takeoff within {delay:g} s")
            )
            effects += self.disarm("preflight timeout")
        return effects

    def failsafe(self, what: str, mode_name: str) -> list[Effect]:
        """Switch to ``mode_name`` as a failsafe, saying why."""
        mode = self.modes_by_name[mode_name]
        shown = "Hold" if mode_name == PX4_HOLD else mode_name
        effects: list[Effect] = [
            StatusText(MAV_SEVERITY_WARNING, f"Failsafe: {what}, switching to {shown}")
        ]
        return effects + self.enter_mode(mode)

    # -- transitions (also used by the command rules) ------------------------------------------

    def disarm(self, reason: str) -> list[Effect]:
        """Disarm if armed (``reason`` goes into the effect)."""
        if not self.armed:
            return []
        self.armed = False
        return [ArmedChanged(False, reason)]

    def enter_mode(self, mode: ModeSpec) -> list[Effect]:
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

    def begin_takeoff(self, altitude_m: float) -> None:
        """Climb vertically to ``altitude_m`` above home."""
        self.landed_state = LandedState.TAKEOFF
        self.altitude_target_m = altitude_m
        self._offboard_takeoff = False
