"""The vehicle state fold: autopilot telemetry folded into one ``VehicleState``, latest wins.

Pure: the caller passes each validated message with its receive time on its own monotonic clock.
The state carries the vehicle's ``LocalFrame`` (``reframe`` sets it): positions are kept as the
vehicle sent them (``*_local``) and, converted here, in the mission's map frame
(``position_ned``, ``home_ned``), the only frame the rest of the companion reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.core.local_frame import (
    MAP_FRAME,
    FrameEvidence,
    LocalFrame,
    frame_from_home,
    frame_from_origin,
)
from companion.mavlink_facts import (
    MAV_AUTOPILOT_INVALID,
    MAV_MODE_FLAG_SAFETY_ARMED,
    Flavour,
    LandedState,
    flavour_of,
    mode_name,
)
from companion.protocol.mavlink_codec import MAVLinkMessage

UINT16_MAX = 0xFFFF
UNKNOWN_HEADING_CDEG = 0xFFFF
#: Heartbeat silence (1 Hz heartbeats) that counts as a link outage: longer than PX4's default
#: COM_OF_LOSS_T (1 s), so the vehicle may have left OFFBOARD meanwhile.
HEARTBEAT_OUTAGE_S = 1.25


@dataclass(frozen=True, slots=True)
class VelocityNED:
    """A velocity in the local NED frame, metres per second."""

    north_m_s: float
    east_m_s: float
    down_m_s: float


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Everything the companion knows about its autopilot, folded from telemetry.

    Times are on the adapter's monotonic clock, seconds. None = not received yet.
    """

    sysid: int
    flavour: Flavour = Flavour.UNKNOWN
    armed: bool = False
    base_mode: int = 0
    custom_mode: int = 0
    mode_name: str = "UNKNOWN"
    system_status: int = 0
    landed_state: LandedState = LandedState.UNDEFINED
    #: LOCAL_POSITION_NED in the mission's map frame (``frame.to_map`` of ``position_local``)
    position_ned: LocalNED | None = None
    #: LOCAL_POSITION_NED as sent, in the vehicle's own local frame
    position_local: LocalNED | None = None
    velocity_ned: VelocityNED | None = None
    #: LOCAL_POSITION_NED.time_boot_ms of ``position_ned`` (the autopilot's clock).
    position_time_ms: int | None = None
    global_position: GlobalPosition | None = None
    relative_alt_m: float | None = None
    heading_deg: float | None = None
    home: GlobalPosition | None = None
    #: HOME_POSITION's x/y/z in the map frame, and as sent
    home_ned: LocalNED | None = None
    home_local: LocalNED | None = None
    #: GPS_GLOBAL_ORIGIN: the global position of the vehicle's local origin
    gps_origin: GlobalPosition | None = None
    #: the frame ``position_ned`` and ``home_ned`` were converted with
    frame: LocalFrame = MAP_FRAME
    battery_voltage_v: float | None = None
    battery_remaining_pct: int | None = None
    last_statustext: str | None = None
    last_heartbeat_s: float | None = None
    #: silence before the latest HEARTBEAT (0 for the first): a long one means the vehicle
    #: heard nothing from us either, if the outage went both ways
    heartbeat_gap_s: float = 0.0
    #: when the last heartbeat silence over ``HEARTBEAT_OUTAGE_S`` ended, and how long it was;
    #: kept until the next one, so a burst of queued heartbeats behind it cannot hide it
    last_outage_end_s: float | None = None
    last_outage_s: float = 0.0
    heartbeats: int = 0
    link_alive: bool = False

    @property
    def in_air(self) -> bool:
        """Whether EXTENDED_SYS_STATE says the vehicle is flying (incl. taking off/landing)."""
        return self.landed_state in (LandedState.IN_AIR, LandedState.TAKEOFF, LandedState.LANDING)

    def frame_evidence(self) -> FrameEvidence:
        """What the vehicle has said about its local frame so far."""
        return FrameEvidence(
            origin=self.gps_origin,
            home=self.home,
            home_local=self.home_local,
            position_local=self.position_local,
            position_global=self.global_position,
        )


def reframe(state: VehicleState, frame: LocalFrame) -> VehicleState:
    """The state with its map-frame positions recomputed in ``frame``; pure."""
    return replace(
        state,
        frame=frame,
        position_ned=None if state.position_local is None else frame.to_map(state.position_local),
        home_ned=None if state.home_local is None else frame.to_map(state.home_local),
    )


def reported_frame(state: VehicleState, map_frame: GridFrame) -> LocalFrame | None:
    """The vehicle's local frame from what it reported: its origin (GPS_GLOBAL_ORIGIN), else
    its home with the home's local position while the frame is still the map's; None when
    neither says anything (the rule ``companion.core.local_frame.resolve_frame`` checks
    against)."""
    evidence = state.frame_evidence()
    if evidence.origin is not None:
        return frame_from_origin(map_frame, evidence.origin)
    if (
        state.frame.source == "map"
        and evidence.home is not None
        and evidence.home_local is not None
    ):
        return frame_from_home(map_frame, evidence.home, evidence.home_local)
    return None


def fold(state: VehicleState, msg: MAVLinkMessage, now_s: float) -> VehicleState:
    """Fold one (already validated) autopilot message into the state; pure.

    Args:
        state: the state before the message.
        msg: a pymavlink message from the vehicle (sysid/compid already checked).
        now_s: receive time on the caller's monotonic clock.

    Returns:
        The new state (``state`` itself when the message carries nothing we track).
    """
    kind = msg.get_type()
    if kind == "HEARTBEAT":
        if msg.autopilot == MAV_AUTOPILOT_INVALID:
            return state  # a GCS or peripheral reusing compid 1: not the autopilot
        flavour = flavour_of(msg.autopilot)
        gap_s = 0.0 if state.last_heartbeat_s is None else max(0.0, now_s - state.last_heartbeat_s)
        outage = gap_s > HEARTBEAT_OUTAGE_S
        return replace(
            state,
            flavour=flavour,
            armed=bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED),
            base_mode=msg.base_mode,
            custom_mode=msg.custom_mode,
            mode_name=mode_name(flavour, msg.custom_mode),
            system_status=msg.system_status,
            last_heartbeat_s=now_s,
            heartbeat_gap_s=gap_s,
            last_outage_end_s=now_s if outage else state.last_outage_end_s,
            last_outage_s=gap_s if outage else state.last_outage_s,
            heartbeats=state.heartbeats + 1,
            link_alive=True,
        )
    if kind == "LOCAL_POSITION_NED":
        local = LocalNED(msg.x, msg.y, msg.z)
        return replace(
            state,
            position_ned=state.frame.to_map(local),
            position_local=local,
            velocity_ned=VelocityNED(msg.vx, msg.vy, msg.vz),
            position_time_ms=msg.time_boot_ms,
        )
    if kind == "GLOBAL_POSITION_INT":
        heading = None if msg.hdg == UNKNOWN_HEADING_CDEG else msg.hdg / 100.0
        return replace(
            state,
            global_position=GlobalPosition(msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0),
            relative_alt_m=msg.relative_alt / 1000.0,
            heading_deg=heading if heading is not None else state.heading_deg,
        )
    if kind == "ATTITUDE":
        return replace(state, heading_deg=math.degrees(msg.yaw) % 360.0)
    if kind == "EXTENDED_SYS_STATE":
        if msg.landed_state == LandedState.UNDEFINED:
            return state  # "undefined" keeps the last value, as MAVSDK does
        try:
            landed = LandedState(msg.landed_state)
        except ValueError:
            return state
        return replace(state, landed_state=landed)
    if kind == "SYS_STATUS":
        voltage = None if msg.voltage_battery == UINT16_MAX else msg.voltage_battery / 1000.0
        remaining = None if msg.battery_remaining < 0 else int(msg.battery_remaining)
        return replace(state, battery_voltage_v=voltage, battery_remaining_pct=remaining)
    if kind == "HOME_POSITION":
        home_local = LocalNED(msg.x, msg.y, msg.z)
        return replace(
            state,
            home=GlobalPosition(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0),
            home_ned=state.frame.to_map(home_local),
            home_local=home_local,
        )
    if kind == "GPS_GLOBAL_ORIGIN":
        origin = GlobalPosition(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
        return replace(state, gps_origin=origin)
    if kind == "STATUSTEXT":
        text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("utf-8", "replace")
        return replace(state, last_statustext=text.rstrip("\x00"))
    return state


def check_link(state: VehicleState, now_s: float, timeout_s: float) -> VehicleState:
    """Mark the link dead when the last heartbeat is older than ``timeout_s``; pure."""
    if not state.link_alive or state.last_heartbeat_s is None:
        return state
    if now_s - state.last_heartbeat_s > timeout_s:
        return replace(state, link_alive=False)
    return state
