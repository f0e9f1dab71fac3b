"""``MavlinkSession``: the companion's side of one autopilot link, sans I/O.

Bytes go in with their receive time; what they mean comes out: the folded ``VehicleState``,
link and sensing events, finished commands, and the packets to put on the wire. Nothing here
owns a socket, a task or a clock, so the whole MAVLink conversation (heartbeats, COMMAND_LONG
retries, link loss and recovery, signing, whom to believe) is testable by calling methods with
made-up times and made-up sender addresses.
The adapter (``adapters.mavlink_link``) moves the bytes and carries out the outputs in order.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Sequence

from companion.core.geometry import GridFrame, LocalNED
from companion.core.local_frame import LocalFrame
from companion.errors import LinkLost
from companion.mavlink_facts import MAV_AUTOPILOT_INVALID
from companion.protocol.command_state import CommandKey, CommandTracker, SendCommand
from companion.protocol.mavlink_codec import (
    AUTOPILOT_COMPID,
    COMPANION_COMPID,
    MavlinkDecoder,
    MavlinkEncoder,
    MAVLinkMessage,
)
from companion.protocol.sensing import (
    TargetSighting,
    UnusableMessage,
    obstacle_scan,
    target_sighting,
)
from companion.protocol.session_outputs import (
    Heard,
    LinkEvent,
    LinkStatusChanged,
    SessionOutput,
    StatusText,
    Transmit,
)
from companion.protocol.source_lock import SourceLock, WireAddress
from companion.protocol.timesync import TimesyncProbe
from companion.protocol.vehicle_state import (
    VehicleState,
    check_link,
    fold,
    reframe,
    reported_frame,
)

__all__ = [
    "Heard",
    "LinkEvent",
    "LinkStatusChanged",
    "MavlinkSession",
    "SessionOutput",
    "StatusText",
    "Transmit",
]

log = logging.getLogger(__name__)


class MavlinkSession:
    """The MAVLink conversation with one autopilot (sysid S, compid 1) as S/191.

    Only the autopilot it first heard is obeyed (``protocol.source_lock``): S/1 and, on UDP,
    the address S/1 first spoke from, until the transport is reopened. Everything else is
    counted in ``drops`` by reason, and steering traffic for our vehicle from anyone else comes
    out as one ``ForeignSetpoint`` event per sender.

    Positions cross the link in the vehicle's local frame and are used in the mission's map
    frame: the session converts both ways, in this one place, with the ``local_frame`` learned
    at start (``set_local_frame``; until then the two frames are taken to be one).

    Args:
        sysid: the vehicle's system id S.
        frame: the mission frame; without it OBSTACLE_DISTANCE and ADSB_VEHICLE are only
            counted, and setpoints are not checked against the map.
        link_timeout_s: autopilot heartbeat silence after which the link counts as lost.
        signing_key: a 32-byte MAVLink 2 key: outgoing packets are signed and only packets
            signed with it are accepted.
        unix_s: the wall clock (UNIX seconds) the signing timestamps start from.
        now_s: the caller's monotonic time at creation (our ``time_boot_ms`` counts from it).
        learn_frame: adopt the vehicle's local frame the moment the vehicle reports it
            (GPS_GLOBAL_ORIGIN; HOME_POSITION with its local position until an origin comes),
            and make nothing of OBSTACLE_DISTANCE before that (``obstacle_before_frame``): a
            scan placed in the wrong frame would mark cells free or blocked that the vehicle
            never saw. Deciding on the packet, not on when the flight gets round to it, makes a
            replay of the tlog convert exactly as the flight did. The flight still checks the
            frame (``companion/flight/local_origin.py``) and refuses a bad one.

    Attributes:
        state: the latest folded vehicle state.
        latest_sighting: the most recent ADS-B target sighting.
        closed_reason: why the transport is gone, None while it is up.
        other_autopilots: HEARTBEATs from autopilots of other sysids, by sysid (a companion
            started with the wrong ``--sysid`` hears only those).
    """

    def __init__(
        self,
        sysid: int,
        *,
        frame: GridFrame | None = None,
        link_timeout_s: float = 3.0,
        signing_key: bytes | None = None,
        unix_s: float = 0.0,
        now_s: float = 0.0,
        learn_frame: bool = False,
    ) -> None:
        if not 1 <= sysid <= 254:
            raise ValueError(f"sysid must be 1..254, got {sysid}")
        self.sysid = sysid
        self.frame = frame
        self.learn_frame = learn_frame
        self.link_timeout_s = link_timeout_s
        self.signing = signing_key is not None
        # the decoder checks the wire format and signatures; whom to believe is the lock's call
        self._decoder = MavlinkDecoder(None, signing_key=signing_key, unix_s=unix_s)
        self._lock = SourceLock(sysid, AUTOPILOT_COMPID)
        self._accepted = 0
        self._encoder = MavlinkEncoder(
            sysid, COMPANION_COMPID, signing_key=signing_key, unix_s=unix_s
        )
        self._tracker = CommandTracker()
        self.state = VehicleState(sysid=sysid)
        self.latest_sighting: TargetSighting | None = None
        self.closed_reason: str | None = None
        self.other_autopilots: Counter[int] = Counter()
        self._start_s = now_s
        self._timesync = TimesyncProbe()
        #: the radio's round trip, from TIMESYNC replies
        self.round_trip = self._timesync.round_trip
        #: when the latest LOCAL_POSITION_NED arrived (the caller's clock), None before one
        self.position_received_s: float | None = None

    @property
    def local_frame(self) -> LocalFrame:
        """Where the vehicle's local origin lies in the map frame (the state's ``frame``)."""
        return self.state.frame

    def set_local_frame(self, frame: LocalFrame) -> None:
        """From now on convert with ``frame``; the positions already known are converted too."""
        self.state = reframe(self.state, frame)

    @property
    def drops(self) -> Counter[str]:
        """Everything dropped, by reason (the adapter adds its send failures here too)."""
        return self._decoder.drops

    @property
    def accepted(self) -> int:
        """Messages from the vehicle that passed validation and the lock so far."""
        return self._accepted

    @property
    def locked_address(self) -> WireAddress | None:
        """The UDP address the autopilot is locked onto, None before it spoke (or off UDP)."""
        return self._lock.address

    @property
    def foreign_senders(self) -> dict[tuple[int, int], int]:
        """Steering packets for our vehicle seen per foreign (sysid, compid)."""
        return self._lock.foreign_senders

    def open(self, now_s: float) -> None:
        """The transport is (re)opened: our boot clock restarts, nothing is closed, and the
        address lock is released (a new socket, a new conversation)."""
        self.closed_reason = None
        self._start_s = now_s
        self._lock.release()

    def close(self, reason: str = "link closed") -> None:
        """The adapter closed the link: ``lost_error`` reports ``reason`` from now on."""
        self.closed_reason = reason

    def elapsed_ms(self, now_s: float) -> int:
        """Milliseconds since ``open`` (our ``time_boot_ms``)."""
        return int((now_s - self._start_s) * 1000)

    # -- receive ---------------------------------------------------------------------------

    def _adopt_reported_frame(self) -> None:
        if self.frame is None:
            return
        frame = reported_frame(self.state, self.frame)
        if frame is not None and frame != self.state.frame:
            self.set_local_frame(frame)

    def receive(
        self,
        data: bytes,
        now_s: float,
        *,
        datagram: bool,
        source: WireAddress | None = None,
    ) -> list[SessionOutput]:
        """Bytes from the transport, received at ``now_s``.

        Args:
            data: a datagram or a chunk of a byte stream.
            now_s: receive time on the caller's monotonic clock.
            datagram: whether a packet never spans two reads (UDP, the in-memory pair).
            source: the sender's UDP address; None on a transport with one peer.
        """
        out: list[SessionOutput] = []
        for msg, reason in self._decoder.feed_all(data, datagram=datagram):
            if msg.get_type() != "BAD_DATA":
                out.append(Heard(msg.get_msgbuf()))
            if reason is not None:
                continue
            admission = self._lock.admit(msg, source, now_s)
            if admission.drop is not None:
                self.drops[admission.drop] += 1
                if admission.drop == "wrong_sysid":
                    self._note_other_autopilot(msg)
                if admission.report is not None:
                    out.append(admission.report)  # the flight says it, once per sender
                continue
            self._accepted += 1
            try:
                out.extend(self._dispatch(msg, now_s))
            except Exception:  # a bug in one handler must not take the receive path down
                log.exception("sysid %d: failed to handle %s", self.sysid, msg.get_type())
                self.drops["handler_error"] += 1
        return out

    def _note_other_autopilot(self, msg: MAVLinkMessage) -> None:
        if msg.get_type() == "HEARTBEAT" and msg.autopilot != MAV_AUTOPILOT_INVALID:
            self.other_autopilots[msg.get_srcSystem()] += 1

    def _dispatch(self, msg: MAVLinkMessage, now_s: float) -> list[SessionOutput]:
        kind = msg.get_type()
        if kind == "COMMAND_ACK":
            return self._on_ack(msg, now_s)
        if kind == "OBSTACLE_DISTANCE":
            if self.frame is None:
                return []
            if self.learn_frame and self.state.frame.source == "map":
                self.drops["obstacle_before_frame"] += 1
                return []
            try:
                return [obstacle_scan(msg, self.state, self.frame, now_s)]
            except UnusableMessage as exc:
                self.drops[f"obstacle_{exc.reason}"] += 1
                return []
        if kind == "ADSB_VEHICLE":
            if self.frame is None:
                return []
            try:
                sighting = target_sighting(msg, self.frame, now_s)
            except UnusableMessage as exc:
                self.drops[f"adsb_{exc.reason}"] += 1
                return []
            self.latest_sighting = sighting
            return [sighting]
        if kind == "TIMESYNC":
            self._timesync.on_timesync(msg, now_s)
            return []
        if kind == "LOCAL_POSITION_NED":
            self.position_received_s = now_s
        was_alive = self.state.link_alive
        self.state = new = fold(self.state, msg, now_s)
        if self.learn_frame and kind in ("GPS_GLOBAL_ORIGIN", "HOME_POSITION"):
            self._adopt_reported_frame()
            new = self.state
        if kind == "HEARTBEAT" and new.link_alive and not was_alive:
            return [LinkStatusChanged(True, now_s)]
        if kind == "STATUSTEXT" and new.last_statustext is not None:
            return [StatusText(msg.severity, new.last_statustext, now_s)]
        return []

    def _on_ack(self, msg: MAVLinkMessage, now_s: float) -> list[SessionOutput]:
        # target_* are MAVLink 2 extensions: 0 from senders that leave them out
        if msg.target_system not in (0, self.sysid) or msg.target_component not in (
            0,
            COMPANION_COMPID,
        ):
            self.drops["ack_for_other"] += 1
            return []
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        done = self._tracker.on_ack(msg.command, msg.result, *source, now_s)
        if done is None:
            if self._tracker.phase((msg.command, *source)) is None:
                self.drops["ack_unmatched"] += 1
            return []
        return [done]

    # -- time and transport ------------------------------------------------------------------

    def poll(self, now_s: float) -> list[SessionOutput]:
        """The link check and the command resends/timeouts due at ``now_s``."""
        out: list[SessionOutput] = []
        before = self.state
        self.state = check_link(before, now_s, self.link_timeout_s)
        if before.link_alive and not self.state.link_alive:
            log.warning("sysid %d: no heartbeat for %.1f s", self.sysid, self.link_timeout_s)
            out.append(LinkStatusChanged(False, now_s))
        if len(self._tracker):
            out.extend(self.poll_commands(now_s))
        return out

    def poll_commands(self, now_s: float) -> list[SessionOutput]:
        """Command resends and timeouts due at ``now_s`` only."""
        return [
            self._command_transmit(action) if isinstance(action, SendCommand) else action
            for action in self._tracker.poll(now_s)
        ]

    def transport_lost(self, reason: str, now_s: float) -> list[SessionOutput]:
        """A byte stream (TCP, serial, the in-memory pair) ended: lost for good, no wait."""
        log.warning("sysid %d: %s", self.sysid, reason)
        self.closed_reason = reason
        self.state = check_link(self.state, math.inf, self.link_timeout_s)
        return [LinkStatusChanged(False, now_s)]

    def lost_error(self) -> LinkLost | None:
        """Why the link counts as lost (transport closed, heartbeat timed out), None if up."""
        if self.closed_reason is not None:
            return LinkLost(self.closed_reason)
        if self.state.heartbeats and not self.state.link_alive:
            return LinkLost(f"no heartbeat for {self.link_timeout_s} s")
        return None

    # -- send --------------------------------------------------------------------------------

    def heartbeat(self) -> Transmit:
        """Our HEARTBEAT: an onboard controller, not an autopilot."""
        return Transmit(self._encoder.heartbeat(), "HEARTBEAT")

    def timesync_request(self, now_s: float) -> Transmit:
        """A TIMESYNC request stamped ``now_s``: its reply measures the round trip."""
        stamp_ns = self._timesync.stamp(now_s)
        return Transmit(self._encoder.timesync_request(stamp_ns), "TIMESYNC")

    def position_target(
        self,
        position: LocalNED,
        now_s: float,
        velocity_ned: tuple[float, float, float] | None = None,
    ) -> Transmit | None:
        """A SET_POSITION_TARGET_LOCAL_NED (with the velocity feed-forward, if given), or None if
        refused (and counted).

        The last line of defence: a non-finite position, or one off the map when the session
        has a frame, never reaches the wire (``drops["setpoint_refused"]``). ``position`` is in
        the map frame; it goes out in the vehicle's local frame.
        """
        if self.frame is not None and not self.frame.contains_ned(position):
            self.drops["setpoint_refused"] += 1
            return None
        try:
            packet = self._encoder.position_target_local_ned(
                self.elapsed_ms(now_s),
                self.sysid,
                AUTOPILOT_COMPID,
                self.state.frame.to_vehicle(position),
                velocity_ned,
            )
        except ValueError:
            self.drops["setpoint_refused"] += 1
            return None
        return Transmit(packet, "SET_POSITION_TARGET_LOCAL_NED")

    def start_command(
        self,
        command: int,
        params: Sequence[float],
        now_s: float,
        *,
        timeout_s: float,
        retries: int,
        target_component: int = AUTOPILOT_COMPID,
    ) -> Transmit:
        """Start a COMMAND_LONG (missing params are 0); its outcome comes as a ``CommandDone``.

        Raises:
            ValueError: more than seven params, bad timeout/retries, or the same command is
                already in flight.
        """
        if len(params) > 7:
            raise ValueError(f"COMMAND_LONG takes at most 7 params, got {len(params)}")
        full = tuple(float(p) for p in params) + (0.0,) * (7 - len(params))
        send = self._tracker.start(
            command, full, self.sysid, target_component, now_s, timeout_s, retries
        )
        return self._command_transmit(send)

    def command_key(self, command: int, target_component: int = AUTOPILOT_COMPID) -> CommandKey:
        """The in-flight key of a command to our vehicle."""
        return (command, self.sysid, target_component)

    def command_deadline_s(self, key: CommandKey) -> float | None:
        """When ``poll_commands`` next has something to do for this command."""
        return self._tracker.deadline_s(key)

    def cancel_command(self, key: CommandKey) -> None:
        """Forget a command (its caller gave up); late acks then count as unmatched."""
        self._tracker.cancel(key)

    def _command_transmit(self, send: SendCommand) -> Transmit:
        packet = self._encoder.command_long(
            send.target_system, send.target_component, send.command, send.confirmation, send.params
        )
        return Transmit(packet, "COMMAND_LONG")
