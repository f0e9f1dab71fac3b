"""Whom the companion believes on its autopilot link: the lock-on rules, sans I/O.

Without signing, anyone who can put a datagram on the link can claim to be the autopilot. The
companion therefore locks onto the autopilot it first heard: the vehicle's own ids (sysid S,
compid 1) and, where the transport can tell (UDP), the address that first spoke with them. From
then on a packet from anywhere else is counted by reason and never obeyed: its HEARTBEAT does
not change the mode the flight sees, its COMMAND_ACK finishes no command, its telemetry moves
nothing, and a listening socket keeps replying to the locked address. With signing the same
rules apply on top of the signature check.

Steering traffic addressed to our vehicle (setpoints, commands, mode changes, stick input) from
anyone but the autopilot is a second pilot on the link, e.g. a ground station on a shared radio:
it is counted and reported once per sender, so the flight can say so.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

MAVLinkMessage = Any  # pymavlink's generated classes are untyped

#: Where a packet came from on the wire: a UDP sender's (host, port). None stands for a link
#: with one peer by construction (TCP, serial, the in-memory pair), which has nothing to lock.
WireAddress = tuple[str, int]

#: Messages that steer a vehicle, with the field naming the system they are addressed to.
STEERING_TARGET_FIELD: dict[str, str] = {
    "SET_POSITION_TARGET_LOCAL_NED": "target_system",
    "SET_POSITION_TARGET_GLOBAL_INT": "target_system",
    "SET_ATTITUDE_TARGET": "target_system",
    "COMMAND_LONG": "target_system",
    "COMMAND_INT": "target_system",
    "SET_MODE": "target_system",
    "RC_CHANNELS_OVERRIDE": "target_system",
    "MANUAL_CONTROL": "target",
}

#: At most this many foreign steering senders are reported one by one; later ones are counted.
MAX_REPORTED_SOURCES = 32


@dataclass(frozen=True, slots=True)
class ForeignSetpoint:
    """Event: someone other than this companion steers our vehicle on the link.

    Reported once per sender (sysid, compid); ``drops["foreign_setpoint"]`` counts every packet.

    Attributes:
        sysid, compid: the sender's MAVLink ids.
        kind: the first message type seen from it (e.g. ``SET_POSITION_TARGET_LOCAL_NED``).
        address: its UDP address, None on a link without addresses.
        time_s: when it was first seen.
    """

    sysid: int
    compid: int
    kind: str
    address: WireAddress | None
    time_s: float

    def describe(self) -> str:
        """The line the flight logs, e.g. ``another setpoint source: sysid 255 compid 190``."""
        where = f" from {self.address[0]}:{self.address[1]}" if self.address else ""
        return (
            f"another setpoint source: sysid {self.sysid} compid {self.compid}{where} ({self.kind})"
        )


@dataclass(frozen=True, slots=True)
class Admission:
    """The verdict on one well-formed packet.

    Attributes:
        drop: the drop reason, None when the packet is the autopilot's and is obeyed.
        report: a new foreign steering sender to report (only with ``drop="foreign_setpoint"``).
    """

    drop: str | None
    report: ForeignSetpoint | None = None


ADMITTED = Admission(None)


@dataclass
class SourceLock:
    """The lock-on rules for the autopilot link of vehicle ``sysid``.

    Args:
        sysid: the vehicle's system id S.
        autopilot_compid: the autopilot's component id.

    Attributes:
        address: the locked UDP address, None until the autopilot's first packet with one.
        foreign_senders: packets of steering traffic per foreign sender (sysid, compid),
            for the first ``MAX_REPORTED_SOURCES`` senders.
    """

    sysid: int
    autopilot_compid: int
    address: WireAddress | None = None
    foreign_senders: dict[tuple[int, int], int] = field(default_factory=dict)

    def release(self) -> None:
        """Forget the address (the transport was reopened: a new conversation, a new lock)."""
        self.address = None

    def admit(self, msg: MAVLinkMessage, source: WireAddress | None, now_s: float) -> Admission:
        """Whether to obey ``msg``, which came from ``source``, and if not why.

        Drop reasons: ``foreign_source`` (the autopilot's ids from another address than the
        locked one), ``foreign_setpoint`` (steering traffic for our vehicle from anyone else),
        ``wrong_sysid`` (another system), ``foreign_component`` (another component of ours).
        """
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        if sender == (self.sysid, self.autopilot_compid):
            if source is None:
                return ADMITTED
            if self.address is None:
                self.address = source
            return ADMITTED if source == self.address else Admission("foreign_source")
        if self._steers_us(msg):
            return Admission("foreign_setpoint", self._note_steering(msg, sender, source, now_s))
        if sender[0] != self.sysid:
            return Admission("wrong_sysid")
        return Admission("foreign_component")

    def _steers_us(self, msg: MAVLinkMessage) -> bool:
        target_field = STEERING_TARGET_FIELD.get(msg.get_type())
        # 0 is a broadcast: it steers every vehicle that hears it, ours included
        return target_field is not None and getattr(msg, target_field) in (0, self.sysid)

    def _note_steering(
        self,
        msg: MAVLinkMessage,
        sender: tuple[int, int],
        source: WireAddress | None,
        now_s: float,
    ) -> ForeignSetpoint | None:
        seen = self.foreign_senders.get(sender)
        if seen is not None:
            self.foreign_senders[sender] = seen + 1
            return None
        if len(self.foreign_senders) >= MAX_REPORTED_SOURCES:
            return None
        self.foreign_senders[sender] = 1
        return ForeignSetpoint(sender[0], sender[1], msg.get_type(), source, now_s)
