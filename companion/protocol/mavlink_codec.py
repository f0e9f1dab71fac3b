"""Sans-I/O MAVLink codec: bytes ↔ pymavlink messages ↔ core-level facts (DESIGN §6).

Nothing here touches a socket or a clock: the adapter feeds bytes and the receive time in, and
gets messages, a folded ``VehicleState`` and sensed facts (obstacle cells, target sightings) out.
The decoder never raises on bad input; it counts every dropped packet by reason instead, because
a companion that crashes on one corrupt datagram is worse than one that ignores it.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from enum import Enum, IntEnum
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.core.grid import Cell
from companion.core.sensing import cells_from_rays
from companion.core.signing import install_signing
from companion.errors import ProtocolError

MAVLinkMessage = Any  # pymavlink's generated classes are untyped

#: The companion's component id (MAV_COMP_ID_ONBOARD_COMPUTER).
COMPANION_COMPID = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER
#: The autopilot's component id (MAV_COMP_ID_AUTOPILOT1).
AUTOPILOT_COMPID = mavlink.MAV_COMP_ID_AUTOPILOT1
#: Position-only SET_POSITION_TARGET_LOCAL_NED mask: ignore velocity, acceleration, yaw, yaw rate.
POSITION_ONLY_TYPE_MASK = 0x0DF8
UINT16_MAX = 0xFFFF
#: Heartbeat silence (1 Hz heartbeats) that counts as a link outage: longer than PX4's default
#: COM_OF_LOSS_T (1 s), so the vehicle may have left OFFBOARD meanwhile.
HEARTBEAT_OUTAGE_S = 1.25
#: Accepted unsigned on a signed link: a SiK radio's RADIO_STATUS (radios cannot sign).
UNSIGNED_OK_IDS = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS})
UNKNOWN_HEADING_CDEG = 0xFFFF
#: STATUSTEXT severities up to this one (EMERGENCY 0, ALERT 1, CRITICAL 2) mean the vehicle is in trouble.
MAV_SEVERITY_CRITICAL: int = mavlink.MAV_SEVERITY_CRITICAL


class Flavour(Enum):
    """Which autopilot firmware is on the other end (from HEARTBEAT.autopilot)."""

    UNKNOWN = "unknown"
    PX4 = "px4"
    ARDUPILOT = "ardupilot"


class LandedState(IntEnum):
    """MAV_LANDED_STATE, as EXTENDED_SYS_STATE reports it."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


class FlightMode(Enum):
    """The few modes the companion asks for, mapped per flavour by ``set_mode_command``."""

    OFFBOARD = "offboard"  # PX4 OFFBOARD, ArduPilot GUIDED
    HOLD = "hold"  # PX4 AUTO.LOITER, ArduPilot LOITER
    LAND = "land"
    RTL = "rtl"


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's ``custom_mode`` encoding: ``main << 16 | sub << 24``."""
    return (main << 16) | (sub << 24)


PX4_MODE_NAMES: dict[int, str] = {
    px4_custom_mode(1): "MANUAL",
    px4_custom_mode(2): "ALTCTL",
    px4_custom_mode(3): "POSCTL",
    px4_custom_mode(4, 1): "AUTO.READY",
    px4_custom_mode(4, 2): "AUTO.TAKEOFF",
    px4_custom_mode(4, 3): "AUTO.LOITER",
    px4_custom_mode(4, 4): "AUTO.MISSION",
    px4_custom_mode(4, 5): "AUTO.RTL",
    px4_custom_mode(4, 6): "AUTO.LAND",
    px4_custom_mode(4, 8): "AUTO.FOLLOW_TARGET",
    px4_custom_mode(5): "ACRO",
    px4_custom_mode(6): "OFFBOARD",
    px4_custom_mode(7): "STABILIZED",
}
ARDUCOPTER_MODE_NAMES: dict[int, str] = {
    0: "STABILIZE",
    1: "ACRO",
    2: "ALT_HOLD",
    3: "AUTO",
    4: "GUIDED",
    5: "LOITER",
    6: "RTL",
    7: "CIRCLE",
    9: "LAND",
    16: "POSHOLD",
    17: "BRAKE",
    20: "GUIDED_NOGPS",
    21: "SMART_RTL",
    22: "FLOWHOLD",
    23: "FOLLOW",
    27: "AUTO_RTL",
}
#: (main, sub) for PX4, mode number for ArduCopter.
_PX4_MODES: dict[FlightMode, tuple[int, int]] = {
    FlightMode.OFFBOARD: (6, 0),
    FlightMode.HOLD: (4, 3),
    FlightMode.LAND: (4, 6),
    FlightMode.RTL: (4, 5),
}
_ARDUPILOT_MODES: dict[FlightMode, int] = {
    FlightMode.OFFBOARD: 4,
    FlightMode.HOLD: 5,
    FlightMode.LAND: 9,
    FlightMode.RTL: 6,
}


def flavour_of(autopilot: int) -> Flavour:
    """Map HEARTBEAT.autopilot (MAV_AUTOPILOT) to a flavour."""
    if autopilot == mavlink.MAV_AUTOPILOT_PX4:
        return Flavour.PX4
    if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return Flavour.ARDUPILOT
    return Flavour.UNKNOWN


def mode_name(flavour: Flavour, custom_mode: int) -> str:
    """Human name of a HEARTBEAT ``custom_mode`` for the flavour, e.g. ``"OFFBOARD"``."""
    table = PX4_MODE_NAMES if flavour is Flavour.PX4 else ARDUCOPTER_MODE_NAMES
    if flavour is Flavour.UNKNOWN:
        return f"CUSTOM({custom_mode})"
    return table.get(custom_mode, f"CUSTOM({custom_mode})")


def custom_mode_for(flavour: Flavour, mode: FlightMode) -> int:
    """The HEARTBEAT ``custom_mode`` the vehicle shows once in ``mode``."""
    if flavour is Flavour.PX4:
        return px4_custom_mode(*_PX4_MODES[mode])
    if flavour is Flavour.ARDUPILOT:
        return _ARDUPILOT_MODES[mode]
    raise ValueError(f"no mode table for flavour {flavour.value}")


# -- commands ---------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class CommandSpec:
    """A COMMAND_LONG to send: the MAV_CMD id and its seven parameters."""

    command: int
    params: tuple[float, float, float, float, float, float, float]


def _unused(flavour: Flavour) -> float:
    # MAVSDK sends NaN for unused params to PX4 and 0.0 to ArduPilot (ref §1.2); copy it.
    return math.nan if flavour is Flavour.PX4 else 0.0


def _params(
    flavour: Flavour, *given: float
) -> tuple[float, float, float, float, float, float, float]:
    filler = _unused(flavour)
    values = [*given, *([filler] * (7 - len(given)))]
    return (values[0], values[1], values[2], values[3], values[4], values[5], values[6])


def set_mode_command(flavour: Flavour, mode: FlightMode, armed: bool) -> CommandSpec:
    """MAV_CMD_DO_SET_MODE for ``mode`` (p1 = custom-mode flag, plus the armed flag if armed)."""
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
        mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
    )
    if flavour is Flavour.PX4:
        main, sub = _PX4_MODES[mode]
        return CommandSpec(mavlink.MAV_CMD_DO_SET_MODE, _params(flavour, base, main, sub))
    if flavour is Flavour.ARDUPILOT:
        number = _ARDUPILOT_MODES[mode]
        return CommandSpec(mavlink.MAV_CMD_DO_SET_MODE, _params(flavour, base, number, 0))
    raise ValueError(f"no mode table for flavour {flavour.value}")


def arm_command(flavour: Flavour, arm: bool = True) -> CommandSpec:
    """MAV_CMD_COMPONENT_ARM_DISARM."""
    return CommandSpec(
        mavlink.MAV_CMD_COMPONENT_ARM_DISARM, _params(flavour, 1.0 if arm else 0.0, 0.0)
    )


def takeoff_command(
    flavour: Flavour, altitude_m: float, home_alt_amsl_m: float | None = None
) -> CommandSpec:
    """MAV_CMD_NAV_TAKEOFF to ``altitude_m`` above home.

    PX4 reads p7 as AMSL (NaN = its MIS_TAKEOFF_ALT), ArduPilot as metres above home.
    """
    if not math.isfinite(altitude_m) or altitude_m <= 0:
        raise ValueError(f"takeoff altitude must be finite and > 0, got {altitude_m}")
    if flavour is Flavour.PX4:
        p7 = math.nan if home_alt_amsl_m is None else home_alt_amsl_m + altitude_m
        f = _unused(flavour)
        return CommandSpec(mavlink.MAV_CMD_NAV_TAKEOFF, (f, f, f, f, f, f, p7))
    return CommandSpec(mavlink.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, altitude_m))


def land_command(flavour: Flavour) -> CommandSpec:
    """MAV_CMD_NAV_LAND at the current position."""
    return CommandSpec(mavlink.MAV_CMD_NAV_LAND, _params(flavour))


def message_interval_command(msgid: int, rate_hz: float) -> CommandSpec:
    """MAV_CMD_SET_MESSAGE_INTERVAL; ``rate_hz <= 0`` disables the message (interval -1)."""
    if not math.isfinite(rate_hz):
        raise ValueError(f"rate must be finite, got {rate_hz}")
    interval_us = -1.0 if rate_hz <= 0 else 1e6 / rate_hz
    return CommandSpec(
        mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (float(msgid), interval_us, 0, 0, 0, 0, 0)
    )


def request_message_command(msgid: int) -> CommandSpec:
    """MAV_CMD_REQUEST_MESSAGE (e.g. HOME_POSITION once)."""
    return CommandSpec(mavlink.MAV_CMD_REQUEST_MESSAGE, (float(msgid), 0, 0, 0, 0, 0, 0))


def result_name(result: int) -> str:
    """MAV_RESULT name, e.g. ``"MAV_RESULT_DENIED"``."""
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_RESULT({result})"


# -- the vehicle state fold ---------------------------------------------------------------------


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
    position_ned: LocalNED | None = None
    velocity_ned: VelocityNED | None = None
    #: LOCAL_POSITION_NED.time_boot_ms of ``position_ned`` (the autopilot's clock).
    position_time_ms: int | None = None
    global_position: GlobalPosition | None = None
    relative_alt_m: float | None = None
    heading_deg: float | None = None
    home: GlobalPosition | None = None
    home_ned: LocalNED | None = None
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
        if msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            return state  # a GCS or peripheral reusing compid 1: not the autopilot
        flavour = flavour_of(msg.autopilot)
        gap_s = 0.0 if state.last_heartbeat_s is None else max(0.0, now_s - state.last_heartbeat_s)
        outage = gap_s > HEARTBEAT_OUTAGE_S
        return replace(
            state,
            flavour=flavour,
            armed=bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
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
        return replace(
            state,
            position_ned=LocalNED(msg.x, msg.y, msg.z),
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
        return replace(
            state,
            home=GlobalPosition(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0),
            home_ned=LocalNED(msg.x, msg.y, msg.z),
        )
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


# -- bytes -> messages ------------------------------------------------------------------------

#: Float fields the fold and the sensing conversions read; a non-finite one poisons the message.
_REQUIRED_FINITE: dict[str, tuple[str, ...]] = {
    "LOCAL_POSITION_NED": ("x", "y", "z", "vx", "vy", "vz"),
    "ATTITUDE": ("yaw",),
    "HOME_POSITION": ("x", "y", "z"),
    "OBSTACLE_DISTANCE": ("increment_f", "angle_offset"),
}


def _bad_data_reason(msg: MAVLinkMessage) -> str:
    reason = str(getattr(msg, "reason", "")).lower()
    if "signature" in reason:
        data = bytes(getattr(msg, "data", b"") or b"")
        signed = len(data) > 2 and data[0] == mavlink.PROTOCOL_MARKER_V2 and data[2] & 1
        return "bad_signature" if signed else "unsigned"
    if "crc" in reason:
        return "bad_crc"
    if "prefix" in reason:
        return "bad_prefix"
    if "unknown" in reason:
        return "unknown_message"
    return "bad_data"


@dataclass
class MavlinkDecoder:
    """Turns received bytes into validated messages from one vehicle, counting what it drops.

    Args:
        vehicle_sysid: the only system id accepted.
        vehicle_compid: the only component id accepted (the autopilot's).

    Attributes:
        drops: dropped packets/messages by reason (``bad_crc``, ``wrong_sysid``, ``non_finite`` ...).
        accepted: messages passed on.
    """

    vehicle_sysid: int
    vehicle_compid: int = AUTOPILOT_COMPID
    drops: Counter[str] = field(default_factory=Counter)
    accepted: int = 0
    #: with a key, only packets signed with it pass (``unsigned`` / ``bad_signature`` drops)
    signing_key: bytes | None = None
    #: the signing clock starts from this UNIX time (the caller's wall clock)
    unix_s: float = 0.0

    def __post_init__(self) -> None:
        self._mav = mavlink.MAVLink(None, srcSystem=0, srcComponent=0)
        # robust parsing turns corrupt packets into BAD_DATA objects instead of exceptions
        self._mav.robust_parsing = True
        if self.signing_key is not None:
            install_signing(
                self._mav,
                self.signing_key,
                unix_s=self.unix_s,
                sign_outgoing=False,
                allow_unsigned_ids=UNSIGNED_OK_IDS,
            )

    def feed(self, data: bytes, *, datagram: bool = False) -> list[MAVLinkMessage]:
        """Parse bytes; return the messages that pass validation, in order.

        Args:
            data: raw bytes from the transport.
            datagram: True for UDP, where a packet never spans two datagrams, so leftover bytes
                are a truncated packet (dropped) rather than the start of the next read.
        """
        return [msg for msg, reason in self.feed_all(data, datagram=datagram) if reason is None]

    def feed_all(
        self, data: bytes, *, datagram: bool = False
    ) -> list[tuple[MAVLinkMessage, str | None]]:
        """Like ``feed`` but also returns the dropped messages with their drop reason.

        The tlog wants every well-formed packet on the wire, accepted or not.
        """
        try:
            parsed = self._mav.parse_buffer(data) or []
        except Exception:  # a pymavlink parser bug must not kill the link; count and resync
            self.drops["parser_error"] += 1
            self._reset()
            return []
        if datagram and self._mav.buf_len() > 0:
            self.drops["truncated"] += 1
            self._reset()
        out: list[tuple[MAVLinkMessage, str | None]] = []
        for msg in parsed:
            reason = self.validate(msg)
            if reason is None:
                self.accepted += 1
            else:
                self.drops[reason] += 1
            out.append((msg, reason))
        return out

    def validate(self, msg: MAVLinkMessage) -> str | None:
        """Why a parsed message must be dropped, or None if it is good."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return _bad_data_reason(msg)
        if kind.startswith("UNKNOWN"):
            return "unknown_message"
        if msg.get_srcSystem() != self.vehicle_sysid:
            return "wrong_sysid"
        if msg.get_srcComponent() != self.vehicle_compid:
            return "wrong_component"
        for name in _REQUIRED_FINITE.get(kind, ()):
            if not math.isfinite(getattr(msg, name)):
                return "non_finite"
        return None

    def _reset(self) -> None:
        # pymavlink has no public reset; these are the three fields its __init__ sets
        self._mav.buf = bytearray()
        self._mav.buf_index = 0
        self._mav.expected_length = mavlink.HEADER_LEN_V1 + 2


# -- messages -> bytes ------------------------------------------------------------------------


class _Sink:
    """A file-like object pymavlink writes a packed packet into."""

    def __init__(self) -> None:
        self.data = bytearray()

    def write(self, data: bytes) -> None:
        self.data += data

    def take(self) -> bytes:
        out = bytes(self.data)
        self.data.clear()
        return out


class MavlinkEncoder:
    """Packs the companion's outgoing messages (MAVLink 2, with sequence numbers).

    Args:
        sysid: our system id (the vehicle's, S).
        compid: our component id (191).
    """

    def __init__(
        self,
        sysid: int,
        compid: int = COMPANION_COMPID,
        *,
        signing_key: bytes | None = None,
        unix_s: float = 0.0,
        link_id: int = 0,
    ) -> None:
        self._sink = _Sink()
        self._mav = mavlink.MAVLink(self._sink, srcSystem=sysid, srcComponent=compid)
        if signing_key is not None:
            install_signing(
                self._mav, signing_key, unix_s=unix_s, sign_outgoing=True, link_id=link_id
            )
        self.sysid = sysid
        self.compid = compid

    def _pack(self, msg: MAVLinkMessage) -> bytes:
        self._mav.send(msg)
        return self._sink.take()

    def heartbeat(self) -> bytes:
        """Our 1 Hz HEARTBEAT: an onboard controller, not an autopilot."""
        return self._pack(
            self._mav.heartbeat_encode(
                mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                mavlink.MAV_AUTOPILOT_INVALID,
                0,
                0,
                mavlink.MAV_STATE_ACTIVE,
            )
        )

    def command_long(
        self,
        target_system: int,
        target_component: int,
        command: int,
        confirmation: int,
        params: Sequence[float],
    ) -> bytes:
        """COMMAND_LONG with exactly seven params."""
        if len(params) != 7:
            raise ValueError(f"COMMAND_LONG takes 7 params, got {len(params)}")
        return self._pack(
            self._mav.command_long_encode(
                target_system, target_component, command, confirmation & 0xFF, *params
            )
        )

    def position_target_local_ned(
        self, time_boot_ms: int, target_system: int, target_component: int, position: LocalNED
    ) -> bytes:
        """Position-only SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED.

        Raises:
            ValueError: a coordinate is not finite (never put NaN on the wire).
        """
        coords = (position.north_m, position.east_m, position.down_m)
        if not all(math.isfinite(c) for c in coords):
            raise ValueError(f"non-finite setpoint {position}")
        return self._pack(
            self._mav.set_position_target_local_ned_encode(
                time_boot_ms & 0xFFFFFFFF,
                target_system,
                target_component,
                mavlink.MAV_FRAME_LOCAL_NED,
                POSITION_ONLY_TYPE_MASK,
                *coords,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            )
        )


# -- sensing ----------------------------------------------------------------------------------


class UnusableMessage(ProtocolError):
    """A well-formed message that cannot be turned into a fact (e.g. no position yet).

    Attributes:
        reason: short counter key, e.g. ``"no_position"``.
    """

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(reason)


@dataclass(frozen=True, slots=True)
class ObstacleScan:
    """Obstacle cells implied by one OBSTACLE_DISTANCE, from where the vehicle was.

    Attributes:
        cells: obstacle cells on the map.
        origin_cells: the vehicle's continuous cell position ``(x, y)`` the rays start from.
        free_rays: rays that reported "no obstacle" (max_distance + 1).
        unknown_rays: rays that reported nothing usable (UINT16_MAX or below min_distance).
        time_s: receive time on the adapter's monotonic clock.
    """

    cells: frozenset[Cell]
    origin_cells: tuple[float, float]
    free_rays: int
    unknown_rays: int
    time_s: float


#: A scan stamped further than this from the last position sample is not corrected.
MAX_SCAN_POSITION_GAP_S = 1.0


def scan_position(state: VehicleState, scan_time_usec: int) -> LocalNED:
    """Where the vehicle was when a scan was taken.

    Rays are measured from the vehicle; a position sample a message period older or newer than
    the scan shifts every hit by the distance flown meanwhile (0.1–0.2 cells at pursuit speed),
    which puts hits near a cell edge into the free neighbour. Both messages carry the
    autopilot's boot clock, so the last sample is moved along its velocity to the scan's time.
    """
    position = state.position_ned
    assert position is not None
    v = state.velocity_ned
    if scan_time_usec <= 0 or state.position_time_ms is None or v is None:
        return position
    gap_s = scan_time_usec / 1e6 - state.position_time_ms / 1e3
    if not abs(gap_s) <= MAX_SCAN_POSITION_GAP_S or not all(
        math.isfinite(c) for c in (v.north_m_s, v.east_m_s, v.down_m_s)
    ):
        return position
    return LocalNED(
        position.north_m + v.north_m_s * gap_s,
        position.east_m + v.east_m_s * gap_s,
        position.down_m + v.down_m_s * gap_s,
    )


def obstacle_scan(
    msg: MAVLinkMessage, state: VehicleState, frame: GridFrame, now_s: float
) -> ObstacleScan:
    """Convert OBSTACLE_DISTANCE into obstacle cells around the vehicle's current position.

    Bearings are ``angle_offset + i * increment`` clockwise from North for ``frame``
    MAV_FRAME_GLOBAL/LOCAL_NED, and from the vehicle's heading for MAV_FRAME_BODY_FRD.
    ``increment_f`` (float degrees) wins over ``increment`` when non-zero.

    Raises:
        UnusableMessage: no position (or no heading for a body frame), no increment, or an
            unsupported frame.
    """
    if state.position_ned is None:
        raise UnusableMessage("no_position")
    increment_deg = msg.increment_f if msg.increment_f > 0 else float(msg.increment)
    if increment_deg <= 0:
        raise UnusableMessage("no_increment")
    offset_deg = float(msg.angle_offset)
    if msg.frame == mavlink.MAV_FRAME_BODY_FRD:
        if state.heading_deg is None:
            raise UnusableMessage("no_heading")
        offset_deg += state.heading_deg
    elif msg.frame not in (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_LOCAL_NED):
        raise UnusableMessage("unsupported_frame")
    cm_per_cell = frame.cell_m * 100.0
    distances: list[float | None] = []
    free = unknown = 0
    for d_cm in msg.distances:
        if d_cm == UINT16_MAX or d_cm < msg.min_distance:
            distances.append(None)
            unknown += 1
        elif d_cm > msg.max_distance:
            distances.append(None)  # max_distance + 1 is the wire's "nothing there"
            free += 1
        else:
            distances.append(d_cm / cm_per_cell)
    x, y = frame.ned_to_point(scan_position(state, msg.time_usec))
    cells = cells_from_rays(
        x,
        y,
        distances,
        increment_deg=increment_deg,
        angle_offset_deg=offset_deg,
        width=frame.width,
        height=frame.height,
    )
    return ObstacleScan(frozenset(cells), (x, y), free, unknown, now_s)


@dataclass(frozen=True, slots=True)
class TargetSighting:
    """The target as an ADS-B receiver reported it.

    Attributes:
        icao_address: the transponder id.
        callsign: as sent, NULs stripped.
        cell: the grid cell it is over (may be off the map: the target can escape).
        position_cells: continuous ``(x, y)`` grid position.
        position_ned: local NED position.
        velocity_ned: NED velocity, None if the message had no valid heading/velocity.
        time_s: when it was observed on the adapter's clock (receive time minus ``tslc``).
    """

    icao_address: int
    callsign: str
    cell: Cell
    position_cells: tuple[float, float]
    position_ned: LocalNED
    velocity_ned: VelocityNED | None
    time_s: float


def target_sighting(msg: MAVLinkMessage, frame: GridFrame, now_s: float) -> TargetSighting:
    """Convert ADSB_VEHICLE into a sighting in grid/NED terms.

    Raises:
        UnusableMessage: the coordinates are flagged invalid.
    """
    flags = msg.flags
    if not flags & mavlink.ADSB_FLAGS_VALID_COORDS:
        raise UnusableMessage("no_coords")
    alt_m = (
        msg.altitude / 1000.0 if flags & mavlink.ADSB_FLAGS_VALID_ALTITUDE else frame.origin.alt_m
    )
    ned = frame.global_to_ned(GlobalPosition(msg.lat / 1e7, msg.lon / 1e7, alt_m))
    velocity: VelocityNED | None = None
    if flags & mavlink.ADSB_FLAGS_VALID_HEADING and flags & mavlink.ADSB_FLAGS_VALID_VELOCITY:
        speed_m_s = msg.hor_velocity / 100.0
        heading = math.radians(msg.heading / 100.0)
        velocity = VelocityNED(
            speed_m_s * math.cos(heading), speed_m_s * math.sin(heading), -msg.ver_velocity / 100.0
        )
    callsign = (
        msg.callsign
        if isinstance(msg.callsign, str)
        else bytes(msg.callsign).decode("ascii", "replace")
    )
    point = frame.ned_to_point(ned)
    return TargetSighting(
        icao_address=msg.ICAO_address,
        callsign=callsign.rstrip("\x00 "),
        cell=frame.ned_to_cell(ned),
        position_cells=point,
        position_ned=ned,
        velocity_ned=velocity,
        time_s=now_s - msg.tslc,
    )
