"""What a ``MavlinkSession`` hands its adapter: events to deliver and packets to send or log.

The adapter (``adapters.mavlink_link``) carries them out in order: a ``Transmit`` goes on the
wire and in the tlog, a ``Heard`` only in the tlog, a ``CommandDone`` wakes the command's
caller, and every ``LinkEvent`` goes to the flight's event stream.
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.protocol.command_state import CommandDone
from companion.protocol.sensing import ObstacleScan, TargetSighting
from companion.protocol.source_lock import ForeignSetpoint

__all__ = ["Heard", "LinkEvent", "LinkStatusChanged", "SessionOutput", "StatusText", "Transmit"]


@dataclass(frozen=True, slots=True)
class LinkStatusChanged:
    """Event: the autopilot's heartbeat came back (``alive``) or timed out."""

    alive: bool
    time_s: float


@dataclass(frozen=True, slots=True)
class StatusText:
    """Event: a STATUSTEXT from the autopilot."""

    severity: int
    text: str
    time_s: float


LinkEvent = ObstacleScan | TargetSighting | LinkStatusChanged | StatusText | ForeignSetpoint


@dataclass(frozen=True, slots=True)
class Transmit:
    """Action: put this packet on the wire (and in the tlog, direction "to vehicle")."""

    packet: bytes
    kind: str


@dataclass(frozen=True, slots=True)
class Heard:
    """A well-formed packet from the wire, accepted or not: the tlog records every one."""

    packet: bytes


SessionOutput = Transmit | Heard | CommandDone | LinkEvent
