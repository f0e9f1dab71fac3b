"""Sans-I/O MAVLink codec: bytes to validated pymavlink messages, and the companion's messages
to bytes.

Nothing here touches a socket or a clock. The decoder never raises on bad input; it counts every
dropped packet by reason instead, because a companion that crashes on one corrupt datagram is
worse than one that ignores it.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion.core.geometry import LocalNED
from companion.core.signing import install_signing
from companion.mavlink_facts import (
    MAV_AUTOPILOT_INVALID,
    MAV_COMP_ID_AUTOPILOT1,
    MAV_COMP_ID_ONBOARD_COMPUTER,
    MAV_FRAME_LOCAL_NED,
    MAV_STATE_ACTIVE,
    MAV_TYPE_ONBOARD_CONTROLLER,
    MSG_ID_RADIO_STATUS,
    POSITION_ONLY_TYPE_MASK,
    POSITION_VELOCITY_TYPE_MASK,
)

MAVLinkMessage = Any  # pymavlink's generated classes are untyped

#: The companion's component id.
COMPANION_COMPID = MAV_COMP_ID_ONBOARD_COMPUTER
#: The autopilot's component id.
AUTOPILOT_COMPID = MAV_COMP_ID_AUTOPILOT1
#: Accepted unsigned on a signed link: a SiK radio's RADIO_STATUS (radios cannot sign).
UNSIGNED_OK_IDS = frozenset({MSG_ID_RADIO_STATUS})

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
        vehicle_sysid: the only system id accepted; None leaves who sent what to the caller
            (``MavlinkSession`` applies its lock-on rules, ``protocol.source_lock``).
        vehicle_compid: the only component id accepted (the autopilot's) when
            ``vehicle_sysid`` is given.

    Attributes:
        drops: dropped packets/messages by reason (``bad_crc``, ``wrong_sysid``,
            ``foreign_component``, ``non_finite`` ...).
        accepted: messages passed on.
    """

    vehicle_sysid: int | None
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
        if self.vehicle_sysid is not None:
            if msg.get_srcSystem() != self.vehicle_sysid:
                return "wrong_sysid"
            if msg.get_srcComponent() != self.vehicle_compid:
                return "foreign_component"
        for name in _REQUIRED_FINITE.get(kind, ()):
            if not math.isfinite(getattr(msg, name)):
                return "non_finite"
        return None

    def _reset(self) -> None:
        # pymavlink has no public reset; these are the three fields its __init__ sets
        self._mav.buf = bytearray()
        self._mav.buf_index = 0
        self._mav.expected_length = mavlink.HEADER_LEN_V1 + 2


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
                MAV_TYPE_ONBOARD_CONTROLLER,
                MAV_AUTOPILOT_INVALID,
                0,
                0,
                MAV_STATE_ACTIVE,
            )
        )

    def timesync_request(self, ts1_ns: int) -> bytes:
        """A TIMESYNC request (``tc1`` = 0): the autopilot answers with ``ts1`` echoed."""
        return self._pack(self._mav.timesync_encode(0, ts1_ns))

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
        self,
        time_boot_ms: int,
        target_system: int,
        target_component: int,
        position: LocalNED,
        velocity_ned: tuple[float, float, float] | None = None,
    ) -> bytes:
        """SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED: the position, with the velocity
        as feed-forward when given (m/s, north-east-down).

        Raises:
            ValueError: a coordinate is not finite (never put NaN on the wire).
        """
        coords = (position.north_m, position.east_m, position.down_m)
        velocity = velocity_ned or (0.0, 0.0, 0.0)
        if not all(math.isfinite(c) for c in (*coords, *velocity)):
            raise ValueError(f"non-finite setpoint {position} {velocity_ned}")
        mask = POSITION_ONLY_TYPE_MASK if velocity_ned is None else POSITION_VELOCITY_TYPE_MASK
        return self._pack(
            self._mav.set_position_target_local_ned_encode(
                time_boot_ms & 0xFFFFFFFF,
                target_system,
                target_component,
                MAV_FRAME_LOCAL_NED,
                mask,
                *coords,
                *velocity,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            )
        )
