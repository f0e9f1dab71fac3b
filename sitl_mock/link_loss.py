"""What a mock vehicle does when the companion or the ground station goes silent.

PX4
    * **Offboard loss**: no setpoint for ``COM_OF_LOSS_T`` (1 s) in OFFBOARD. ``COM_OBL_RC_ACT``
      says what follows: 0 Position, 1 Altitude, 2 Stabilized (manual modes: the mock has no RC,
      so these fall back to Hold, where a real PX4 without RC stays too), 3 Return, 4 Land,
      5 Hold, 6 Terminate, 7 Disarm (both bring a vehicle in the air down: a crash). Return and
      Land come after ``COM_FAIL_ACT_T`` (5 s) in Hold, PX4's delay "for the user to realize";
      setpoints flowing again within it clear the failsafe, so a companion that was only
      starved (a radio outage, a stalled process) takes OFFBOARD back as before.
    * **Data link loss**: no HEARTBEAT from a ground station (``MAV_TYPE_GCS``) for
      ``COM_DL_LOSS_T`` (10 s) in the air; ``NAV_DLL_ACT`` 0 disabled (PX4's default), 1 Hold,
      2 Return, 3 Land, 5 Terminate, 6 Disarm. The companion's heartbeat is an onboard
      controller's (``MAV_TYPE_ONBOARD_CONTROLLER``): PX4 tracks it apart and it never counts.
ArduPilot (copter)
    * GUIDED position targets persist: nothing times out when the companion stops.
    * **GCS failsafe**: ``FS_GCS_ENABLE`` (0 disabled, ArduCopter's default; 1 RTL, 2 RTL or
      continue the mission, 3 SmartRTL or RTL, 4 SmartRTL or Land, 5 Land, 6 auto DO_LAND_START
      or RTL, 7 Brake or Land) after ``FS_GCS_TIMEOUT`` (5 s) without a HEARTBEAT from system
      ``SYSID_MYGCS`` (255), once one has been heard, in the air.

The mock's defaults are a deployment's, not the firmware's, so that a vehicle whose companion
died lands instead of hovering until its battery is flat: PX4 ``COM_OBL_RC_ACT`` = 4 (Land; PX4's
default 0 leaves it in Hold for ever), ArduPilot ``FS_GCS_ENABLE`` = 5 (Land) with ``SYSID_MYGCS``
= the vehicle's own system id, which the companion shares (docs/architecture.md §6.6).

PURE: called by the autopilot's timed rules with ``now_s``.
"""

from __future__ import annotations

from typing import Protocol

from companion.mavlink_facts import Flavour
from sitl_mock.effects import Effect
from sitl_mock.modes import LAND_MODE, PX4_HOLD, RTL_MODE, Behaviour, ModeSpec


class LinkWatched(Protocol):
    """What the link-loss rules read and set on an autopilot (``sitl_mock.autopilot``'s
    ``Autopilot``, which calls them): the rules stay out of the state machine's file, and the
    state machine is the only one that knows both."""

    flavour: Flavour
    params: dict[str, float]
    mode: ModeSpec
    last_setpoint_s: float | None
    last_link_s: float
    last_gcs_heartbeat_s: float | None
    gcs_failsafe_active: bool
    offboard_loss_hold_s: float | None

    @property
    def in_air(self) -> bool:
        """Taking off, flying or landing."""
        ...

    def stream_ok(self, now_s: float) -> bool:
        """Whether the offboard setpoint stream is alive."""
        ...

    def crash(self, now_s: float, where: str, cause: str = "Collision") -> list[Effect]:
        """The vehicle goes down."""
        ...

    def failsafe(self, what: str, mode_name: str) -> list[Effect]:
        """Switch to ``mode_name`` as a failsafe, saying why."""
        ...


#: MAV_TYPE_GCS: a ground station's HEARTBEAT.
MAV_TYPE_GCS = 6
#: COM_OBL_RC_ACT values.
OBL_RETURN, OBL_LAND, OBL_HOLD, OBL_TERMINATE, OBL_DISARM = 3, 4, 5, 6, 7
#: NAV_DLL_ACT values.
DLL_HOLD, DLL_RETURN, DLL_LAND, DLL_TERMINATE, DLL_DISARM = 1, 2, 3, 5, 6
#: FS_GCS_ENABLE values that land (the others return).
FS_GCS_LAND = (4, 5, 7)


def counts_as_gcs(ap: LinkWatched, src_sysid: int, mav_type: int) -> bool:
    """Whether a HEARTBEAT keeps the flavour's ground-station link alive."""
    if ap.flavour is Flavour.PX4:
        return mav_type == MAV_TYPE_GCS
    return src_sysid == int(ap.params["SYSID_MYGCS"])


def _terminate(ap: LinkWatched, now_s: float, what: str) -> list[Effect]:
    return ap.crash(now_s, "", f"Failsafe: {what}, flight terminated")


def offboard_loss(ap: LinkWatched, now_s: float) -> list[Effect]:
    """PX4's offboard-loss failsafe (module docstring)."""
    if ap.flavour is not Flavour.PX4:
        return []
    if ap.mode.behaviour is Behaviour.SETPOINT:
        last = ap.last_setpoint_s
        if last is not None and now_s - last <= ap.params["COM_OF_LOSS_T"]:
            return []
        action = int(ap.params["COM_OBL_RC_ACT"])
        if action in (OBL_TERMINATE, OBL_DISARM) and ap.in_air:
            return _terminate(ap, now_s, "offboard signal lost")
        ap.offboard_loss_hold_s = now_s if action in (OBL_RETURN, OBL_LAND) else None
        return ap.failsafe("offboard signal lost", PX4_HOLD)
    started = ap.offboard_loss_hold_s
    if started is None:
        return []
    if ap.mode.name != PX4_HOLD or not ap.in_air or ap.stream_ok(now_s):
        # someone changed the mode, it is down, or the setpoints are back: PX4 clears the
        # failsafe once its condition clears
        ap.offboard_loss_hold_s = None
        return []
    if now_s - started < ap.params["COM_FAIL_ACT_T"]:
        return []
    ap.offboard_loss_hold_s = None
    action = int(ap.params["COM_OBL_RC_ACT"])
    target = RTL_MODE[ap.flavour] if action == OBL_RETURN else LAND_MODE[ap.flavour]
    return ap.failsafe("offboard signal lost", target)


def data_link_loss(ap: LinkWatched, now_s: float) -> list[Effect]:
    """PX4's NAV_DLL_ACT and ArduPilot's FS_GCS_ENABLE (module docstring)."""
    if not ap.in_air:
        return []
    if ap.flavour is Flavour.PX4:
        action, timeout_s = int(ap.params["NAV_DLL_ACT"]), ap.params["COM_DL_LOSS_T"]
        targets = {DLL_HOLD: PX4_HOLD, DLL_RETURN: RTL_MODE[ap.flavour]}
        targets[DLL_LAND] = LAND_MODE[ap.flavour]
        terminal = action in (DLL_TERMINATE, DLL_DISARM)
        last = ap.last_link_s
    else:
        action, timeout_s = int(ap.params["FS_GCS_ENABLE"]), ap.params["FS_GCS_TIMEOUT"]
        land = LAND_MODE[ap.flavour]
        targets = {a: (land if a in FS_GCS_LAND else RTL_MODE[ap.flavour]) for a in range(1, 8)}
        terminal = False
        if ap.last_gcs_heartbeat_s is None:
            return []  # ArduPilot's failsafe waits for a GCS to have been heard once
        last = ap.last_gcs_heartbeat_s
    if action not in targets and not terminal:
        return []
    if now_s - last <= timeout_s or ap.gcs_failsafe_active:
        return []
    ap.gcs_failsafe_active = True
    what = "data link lost" if ap.flavour is Flavour.PX4 else "GCS heartbeat lost"
    if terminal:
        return _terminate(ap, now_s, what)
    target = targets[action]
    if ap.mode.name == target or ap.mode.behaviour is Behaviour.LAND:
        return []
    return ap.failsafe(what, target)


def note_heartbeat(ap: LinkWatched, now_s: float, src_sysid: int, mav_type: int) -> None:
    """A HEARTBEAT arrived: a ground station's keeps the link alive and ends its failsafe."""
    if not counts_as_gcs(ap, src_sysid, mav_type):
        return
    ap.last_gcs_heartbeat_s = now_s
    if ap.flavour is Flavour.PX4:
        ap.last_link_s = now_s
    ap.gcs_failsafe_active = False
