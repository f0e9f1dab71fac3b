"""One vehicle link's framing: datagrams to MAVLink messages, signing, and the link counters.

Framing is done here rather than with pymavlink's streaming parser so a truncated or garbage
datagram cannot leave state behind that corrupts the next one: a datagram decodes whole or is
rejected whole.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion.core.signing import install_signing

Address = tuple[str, int]

#: The mock vehicle's one component: its autopilot.
COMPONENT_ID: int = mavlink.MAV_COMP_ID_AUTOPILOT1

#: Messages accepted unsigned on a signed link: RADIO_STATUS comes from radios that cannot sign.
UNSIGNED_OK_IDS = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS})
#: A MAVLink packet is its header, its payload and a two-byte checksum.
_CRC_LEN = 2


class BadDatagram(Exception):
    """A datagram that is not a whole number of valid MAVLink packets (the text says why)."""


@dataclass
class EndpointStats:
    """Counters of one vehicle link. ``datagrams == parsed + bad_datagrams`` always."""

    datagrams: int = 0
    bytes: int = 0
    parsed: int = 0
    bad_datagrams: int = 0
    #: of the bad datagrams, those refused by signing (unsigned, forged, replayed, MAVLink 1)
    signature_rejected: int = 0
    messages: int = 0
    ignored_other_sysid: int = 0
    unhandled_messages: int = 0
    handler_errors: int = 0
    commands: int = 0
    accepted_setpoints: int = 0
    send_errors: int = 0
    rejected_setpoints_by_reason: Counter[str] = field(default_factory=Counter)
    received_by_type: Counter[str] = field(default_factory=Counter)
    sent_by_type: Counter[str] = field(default_factory=Counter)

    @property
    def rejected_setpoints(self) -> int:
        return sum(self.rejected_setpoints_by_reason.values())

    def as_dict(self) -> dict[str, Any]:
        return {
            "datagrams": self.datagrams,
            "bytes": self.bytes,
            "parsed": self.parsed,
            "bad_datagrams": self.bad_datagrams,
            "signature_rejected": self.signature_rejected,
            "messages": self.messages,
            "ignored_other_sysid": self.ignored_other_sysid,
            "unhandled_messages": self.unhandled_messages,
            "handler_errors": self.handler_errors,
            "commands": self.commands,
            "accepted_setpoints": self.accepted_setpoints,
            "rejected_setpoints": self.rejected_setpoints,
            "rejected_setpoints_by_reason": dict(self.rejected_setpoints_by_reason),
            "send_errors": self.send_errors,
            "received_by_type": dict(self.received_by_type),
            "sent_by_type": dict(self.sent_by_type),
        }


def decode_datagram(mav: Any, data: bytes) -> list[Any]:
    """Decode every MAVLink packet of one datagram; any defect rejects the whole datagram.

    Raises:
        BadDatagram: garbage, a truncated packet, bad CRC or signature, unknown message id,
            bad flags.
    """
    out: list[Any] = []
    i, n = 0, len(data)
    if n == 0:
        raise BadDatagram("empty")
    while i < n:
        magic = data[i]
        if magic == mavlink.PROTOCOL_MARKER_V2:
            if i + 3 > n:
                raise BadDatagram("truncated header")
            flags = data[i + 2]
            if flags & ~mavlink.MAVLINK_IFLAG_SIGNED:
                raise BadDatagram("unknown incompat flags")
            size = mavlink.HEADER_LEN_V2 + _CRC_LEN + data[i + 1]
            if flags & mavlink.MAVLINK_IFLAG_SIGNED:
                size += mavlink.MAVLINK_SIGNATURE_BLOCK_LEN
        elif magic == mavlink.PROTOCOL_MARKER_V1:
            if i + 2 > n:
                raise BadDatagram("truncated header")
            size = mavlink.HEADER_LEN_V1 + _CRC_LEN + data[i + 1]
        else:
            raise BadDatagram("bad magic")
        if i + size > n:
            raise BadDatagram("truncated packet")
        try:
            msg = mav.decode(bytearray(data[i : i + size]))
        except Exception as exc:  # pymavlink raises MAVError, struct.error, ...
            raise BadDatagram(str(exc)) from None
        if isinstance(msg, mavlink.MAVLink_unknown):
            raise BadDatagram("unknown message id")
        out.append(msg)
        i += size
    return out


def for_other_component(msg: Any) -> bool:
    """Whether a message names a target component other than the autopilot (0 = any)."""
    return getattr(msg, "target_component", 0) not in (0, COMPONENT_ID)


def is_signature_rejection(exc: BadDatagram) -> bool:
    """Whether signing (not the framing) refused the datagram."""
    return "signature" in str(exc)


def install_link_signing(tx: Any, rx: Any, key: bytes) -> None:
    """Sign everything ``tx`` sends; make ``rx`` refuse what is not signed with ``key``.

    Signing clocks are wall time by definition (10 µs since 2015-01-01), unlike the rest of the
    mock, which runs on simulated time.
    """
    install_signing(tx, key, unix_s=time.time(), sign_outgoing=True)
    install_signing(
        rx, key, unix_s=time.time(), sign_outgoing=False, allow_unsigned_ids=UNSIGNED_OK_IDS
    )
