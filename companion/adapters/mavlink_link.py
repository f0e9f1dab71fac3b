"""``MavlinkLink``: the companion's MAVLink 2 connection to its autopilot, on asyncio (DESIGN §6).

pymavlink is used only as a codec (``protocol.mavlink_codec``); the bytes move over an asyncio
datagram transport (``udpin:HOST:PORT`` listens, ``udpout:HOST:PORT`` sends) or a stream
(``tcp:HOST:PORT``). The link heartbeats at 1 Hz as an onboard controller, folds telemetry into
a ``VehicleState`` (latest wins), resolves COMMAND_LONG futures on COMMAND_ACK with retries,
turns OBSTACLE_DISTANCE/ADSB_VEHICLE into sensing events, watches the autopilot's heartbeat
(link lost after ``link_timeout_s``) and records both directions to a ``.tlog``.

Typical use by a composition root::

    async with MavlinkLink("udpin:127.0.0.1:14541", sysid=2, frame=mission.frame(),
                           tlog_path=run_dir / "uav2.tlog") as link:
        state = await link.wait_heartbeat(timeout_s=10)
        await link.set_message_interval(LOCAL_POSITION_NED_ID, 10)
        async with SetpointStreamer(link, follower):
            ...
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import re
import time
from collections import Counter
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import AsyncExitStack
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Literal, Self

from companion.adapters.channel import Channel
from companion.adapters.serial_port import SerialPort, termios_speed
from companion.adapters.tasks import cancel_and_wait
from companion.adapters.tlog import Direction, TlogWriter
from companion.core.geometry import GridFrame, LocalNED
from companion.errors import CommandRejected, ConfigError, LinkError, LinkLost, LinkTimeout
from companion.protocol.command_state import (
    CommandDone,
    CommandKey,
    CommandPhase,
    CommandTracker,
    SendCommand,
)
from companion.protocol.mavlink_codec import (
    AUTOPILOT_COMPID,
    COMPANION_COMPID,
    CommandSpec,
    Flavour,
    FlightMode,
    MavlinkDecoder,
    MavlinkEncoder,
    MAVLinkMessage,
    ObstacleScan,
    TargetSighting,
    UnusableMessage,
    VehicleState,
    arm_command,
    check_link,
    custom_mode_for,
    fold,
    land_command,
    message_interval_command,
    obstacle_scan,
    request_message_command,
    result_name,
    set_mode_command,
    takeoff_command,
    target_sighting,
)

log = logging.getLogger(__name__)

_URL_RE = re.compile(r"^(?P<scheme>udpin|udpout|tcp|tcpout|serial):(?://)?(?P<rest>.+)$")


@dataclass(frozen=True, slots=True)
class Endpoint:
    """A parsed connection URL."""

    scheme: Literal["udpin", "udpout", "tcp", "serial"]
    host: str
    port: int
    device: str = ""
    baud: int = 0


def parse_connection_url(url: str) -> Endpoint:
    """Parse ``udpin:HOST:PORT``, ``udpout:HOST:PORT``, ``tcp:HOST:PORT`` or ``serial:DEV:BAUD``.

    The MAVSDK spellings with ``//`` (``udpin://127.0.0.1:14540``, ``serial:///dev/ttyACM0:57600``)
    and ``tcpout``, and MAVProxy's ``/dev/ttyUSB0,57600`` are accepted.

    Raises:
        ConfigError: anything else (source ``connect``, key ``url``).
    """
    device, comma, baud = url.strip().rpartition(",")
    if comma and device.startswith("/") and baud.isdigit():  # MAVProxy's DEVICE,BAUD
        return parse_connection_url(f"serial:{device}:{baud}")
    match = _URL_RE.match(url.strip())
    if match is None:
        raise ConfigError("connect", "url", f"{url!r}: expected udpin:|udpout:|tcp:|serial: URL")
    scheme, rest = match["scheme"], match["rest"]
    head, sep, tail = rest.rpartition(":")
    if not sep or not tail.isdigit():
        raise ConfigError("connect", "url", f"{url!r}: missing :PORT (or :BAUD)")
    number = int(tail)
    if scheme == "serial":
        if not head or number <= 0:
            raise ConfigError("connect", "url", f"{url!r}: expected serial:DEVICE:BAUD")
        return Endpoint("serial", "", 0, device=head, baud=number)
    if not 0 <= number <= 65535:
        raise ConfigError("connect", "url", f"{url!r}: port {number} out of range")
    host = head or "0.0.0.0"
    if scheme in ("tcp", "tcpout"):
        return Endpoint("tcp", host, number)
    return Endpoint("udpin" if scheme == "udpin" else "udpout", host, number)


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


LinkEvent = ObstacleScan | TargetSighting | LinkStatusChanged | StatusText


class _UdpProtocol(asyncio.DatagramProtocol):
    def __init__(self, link: MavlinkLink) -> None:
        self._link = link

    def datagram_received(self, data: bytes, addr: tuple[str | int, ...]) -> None:
        self._link._on_bytes(data, addr, datagram=True)

    def error_received(self, exc: Exception) -> None:
        # ICMP port-unreachable while the autopilot is not up yet: expected, keep going
        self._link.drops["socket_error"] += 1


class MavlinkLink:
    """Async context manager for one autopilot link.

    Args:
        url: connection URL, see ``parse_connection_url``.
        sysid: the vehicle's system id S; we send as S/191 and accept only S/1.
        frame: the mission frame, needed to turn OBSTACLE_DISTANCE and ADSB_VEHICLE into cells
            and to refuse off-map setpoints; without it those messages are only folded/counted.
        tlog_path: where to write the two-direction tlog; None = no tlog.
        heartbeat_period_s: our heartbeat period (1 Hz per the contract).
        link_timeout_s: autopilot heartbeat silence after which the link counts as lost.
        clock: monotonic time source for state times and command deadlines.
        event_queue_size: bound of the sensing-event queue (oldest dropped when full, counted).
        signing_key: a 32-byte MAVLink 2 signing key: everything we send is signed, and only
            packets signed with it are accepted (``unsigned`` / ``bad_signature`` drops).

    Attributes:
        drops: everything dropped, by reason (decoder, sensing conversions, sends, queue).
        sent: packets sent, by message type.
        received_chunks: datagrams (or stream reads) received, good or bad.
    """

    def __init__(
        self,
        url: str,
        sysid: int,
        *,
        frame: GridFrame | None = None,
        tlog_path: str | Path | None = None,
        heartbeat_period_s: float = 1.0,
        link_timeout_s: float = 3.0,
        clock: Callable[[], float] = time.monotonic,
        event_queue_size: int = 4096,
        signing_key: bytes | None = None,
    ) -> None:
        if not 1 <= sysid <= 254:
            raise ConfigError("connect", "sysid", f"must be 1..254, got {sysid}")
        for name, value in (
            ("heartbeat_period_s", heartbeat_period_s),
            ("link_timeout_s", link_timeout_s),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ConfigError("connect", name, f"must be finite and > 0, got {value}")
        self.endpoint = parse_connection_url(url)
        if self.endpoint.scheme == "serial":
            try:
                termios_speed(self.endpoint.baud)
            except (ImportError, ValueError) as exc:
                raise ConfigError("connect", "url", f"{url!r}: {exc}") from None
        self.url = url
        self.sysid = sysid
        self.frame = frame
        self.heartbeat_period_s = heartbeat_period_s
        self.link_timeout_s = link_timeout_s
        self._clock = clock
        self._tlog_path = Path(tlog_path) if tlog_path is not None else None
        # Signing timestamps are wall-clock by definition (10 µs since 2015-01-01).
        self.signing = signing_key is not None
        self._decoder = MavlinkDecoder(
            sysid, AUTOPILOT_COMPID, signing_key=signing_key, unix_s=time.time()
        )
        self._encoder = MavlinkEncoder(
            sysid, COMPANION_COMPID, signing_key=signing_key, unix_s=time.time()
        )
        self._tracker = CommandTracker()
        self._futures: dict[CommandKey, asyncio.Future[CommandDone]] = {}
        self._command_locks: dict[CommandKey, asyncio.Lock] = {}
        self._events: Channel[LinkEvent] = Channel(event_queue_size)
        self._state = VehicleState(sysid=sysid)
        self._state_changed = asyncio.Event()
        self._latest_sighting: TargetSighting | None = None
        self._udp: asyncio.DatagramTransport | None = None
        self._tcp_reader: asyncio.StreamReader | None = None
        self._tcp_writer: asyncio.StreamWriter | None = None
        self._serial: SerialPort | None = None
        self._peer: tuple[str | int, ...] | None = None
        self._stack: AsyncExitStack | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self._tlog: TlogWriter | None = None
        self._start_s = clock()
        self._closed_reason: str | None = None
        self.drops: Counter[str] = self._decoder.drops
        self.sent: Counter[str] = Counter()
        #: datagrams (UDP) or reads (TCP, serial) taken in, whatever became of them
        self.received_chunks = 0

    # -- lifetime ------------------------------------------------------------------------------

    async def __aenter__(self) -> Self:
        if self._stack is not None:
            raise RuntimeError("MavlinkLink is not re-entrant")
        # a closed link may be entered again: start from a clean transport and stream
        self._closed_reason = None
        self._events.reopen()
        self._peer = None
        stack = AsyncExitStack()
        try:
            if self._tlog_path is not None:
                self._tlog = await stack.enter_async_context(TlogWriter(self._tlog_path))
            await self._open_transport(stack)
            self._start_s = self._clock()
            self._tasks = [
                asyncio.create_task(self._heartbeat_loop(), name=f"mav{self.sysid} heartbeat"),
                asyncio.create_task(self._watchdog_loop(), name=f"mav{self.sysid} watchdog"),
            ]
            if self._tcp_reader is not None:
                self._tasks.append(
                    asyncio.create_task(self._tcp_loop(self._tcp_reader), name="mav tcp reader")
                )
        except BaseException:
            await stack.aclose()
            raise
        self._stack = stack
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        tasks, self._tasks = self._tasks, []
        for task in tasks:
            await cancel_and_wait(task)
        for future in self._futures.values():
            if not future.done():
                # the waiter is not being cancelled: tell it why its command cannot finish
                future.set_exception(LinkLost("link closed while waiting for COMMAND_ACK"))
        self._events.close()
        stack, self._stack = self._stack, None
        self._closed_reason = "link closed"
        if stack is not None:
            await stack.aclose()
        self._tlog = None
        self._udp = self._tcp_reader = self._tcp_writer = self._serial = None
        failures = [t.exception() for t in tasks if not t.cancelled() and t.exception()]
        if failures and exc is None:
            raise LinkError("link background task failed") from failures[0]

    async def _open_transport(self, stack: AsyncExitStack) -> None:
        loop = asyncio.get_running_loop()
        ep = self.endpoint
        try:
            if ep.scheme == "udpin":
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _UdpProtocol(self), local_addr=(ep.host, ep.port)
                )
            elif ep.scheme == "serial":
                port = SerialPort(
                    ep.device,
                    ep.baud,
                    lambda data: self._on_bytes(data, None, datagram=False),
                    self._on_stream_lost,
                )
                await port.open()
                self._serial = port
                stack.callback(port.close)
                return
            elif ep.scheme == "udpout":
                transport, _ = await loop.create_datagram_endpoint(
                    lambda: _UdpProtocol(self), remote_addr=(ep.host, ep.port)
                )
                self._peer = (ep.host, ep.port)
            else:
                reader, writer = await asyncio.open_connection(ep.host, ep.port)
                self._tcp_reader, self._tcp_writer = reader, writer
                stack.push_async_callback(self._close_tcp, writer)
                return
        except OSError as exc:
            raise LinkError(f"cannot open {self.url}: {exc}") from exc
        self._udp = transport
        stack.callback(transport.close)

    @staticmethod
    async def _close_tcp(writer: asyncio.StreamWriter) -> None:
        writer.close()
        # the peer may already have reset the connection; nothing is left to close then
        with contextlib.suppress(OSError):
            await writer.wait_closed()

    @property
    def local_address(self) -> tuple[str, int]:
        """The bound local (host, port), e.g. to learn the port of ``udpin:127.0.0.1:0``."""
        if self._udp is not None:
            host, port = self._udp.get_extra_info("sockname")[:2]
            return (str(host), int(port))
        if self._tcp_writer is not None:
            host, port = self._tcp_writer.get_extra_info("sockname")[:2]
            return (str(host), int(port))
        raise RuntimeError("link is not open")

    # -- state and events --------------------------------------------------------------------

    @property
    def state(self) -> VehicleState:
        """The latest folded vehicle state."""
        return self._state

    @property
    def latest_sighting(self) -> TargetSighting | None:
        """The most recent ADSB target sighting (latest wins)."""
        return self._latest_sighting

    @property
    def elapsed_ms(self) -> int:
        """Milliseconds since the link opened (our ``time_boot_ms``)."""
        return int((self._clock() - self._start_s) * 1000)

    def _set_state(self, new: VehicleState) -> None:
        if new is self._state:
            return
        self._state = new
        # wake every waiter, then arm a fresh event for the next change
        self._state_changed.set()
        self._state_changed = asyncio.Event()

    async def wait_for_state(self, predicate: Callable[[VehicleState], bool]) -> VehicleState:
        """Wait until the state satisfies ``predicate`` (wrap in ``asyncio.timeout``)."""
        while not predicate(self._state):
            await self._state_changed.wait()
        return self._state

    async def wait_heartbeat(self, timeout_s: float = 10.0) -> VehicleState:
        """Wait for the autopilot's HEARTBEAT; the state then has its flavour.

        Raises:
            LinkTimeout: none within ``timeout_s``.
        """
        try:
            async with asyncio.timeout(timeout_s):
                return await self.wait_for_state(lambda s: s.heartbeats > 0 and s.link_alive)
        except TimeoutError:
            raise LinkTimeout("HEARTBEAT", timeout_s) from None

    async def wait_for_mode(self, mode: FlightMode, timeout_s: float = 3.0) -> VehicleState:
        """Wait until HEARTBEAT shows ``mode`` for the vehicle's flavour.

        Raises:
            LinkTimeout: the mode did not appear in time.
        """
        wanted = _custom_mode(self._state.flavour, mode)
        try:
            async with asyncio.timeout(timeout_s):
                return await self.wait_for_state(lambda s: s.custom_mode == wanted)
        except TimeoutError:
            raise LinkTimeout(f"mode {mode.value}", timeout_s) from None

    def events(self) -> AsyncIterator[LinkEvent]:
        """Sensing and link events in arrival order (one consumer); ends when the link closes."""
        return self._events

    def _emit(self, event: LinkEvent) -> None:
        if not self._events.send(event):
            self.drops["event_overflow"] += 1

    # -- receive path ------------------------------------------------------------------------

    def _on_bytes(self, data: bytes, addr: tuple[str | int, ...] | None, *, datagram: bool) -> None:
        now = self._clock()
        self.received_chunks += 1
        for msg, reason in self._decoder.feed_all(data, datagram=datagram):
            if self._tlog is not None and msg.get_type() != "BAD_DATA":
                self._tlog.record(msg.get_msgbuf(), Direction.FROM_VEHICLE)
            if reason is not None:
                continue
            if addr is not None and self.endpoint.scheme == "udpin":
                # reply to wherever the vehicle talks from (as pymavlink's udpin does)
                self._peer = addr
            try:
                self._dispatch(msg, now)
            except Exception:  # a bug in one handler must not take the receive path down
                log.exception("sysid %d: failed to handle %s", self.sysid, msg.get_type())
                self.drops["handler_error"] += 1

    def _dispatch(self, msg: MAVLinkMessage, now: float) -> None:
        kind = msg.get_type()
        if kind == "COMMAND_ACK":
            self._on_ack(msg, now)
            return
        if kind == "OBSTACLE_DISTANCE":
            if self.frame is not None:
                try:
                    self._emit(obstacle_scan(msg, self._state, self.frame, now))
                except UnusableMessage as exc:
                    self.drops[f"obstacle_{exc.reason}"] += 1
            return
        if kind == "ADSB_VEHICLE":
            if self.frame is not None:
                try:
                    sighting = target_sighting(msg, self.frame, now)
                except UnusableMessage as exc:
                    self.drops[f"adsb_{exc.reason}"] += 1
                else:
                    self._latest_sighting = sighting
                    self._emit(sighting)
            return
        was_alive = self._state.link_alive
        new = fold(self._state, msg, now)
        self._set_state(new)
        if kind == "HEARTBEAT" and new.link_alive and not was_alive:
            self._emit(LinkStatusChanged(True, now))
        elif kind == "STATUSTEXT" and new.last_statustext is not None:
            self._emit(StatusText(msg.severity, new.last_statustext, now))

    def _on_ack(self, msg: MAVLinkMessage, now: float) -> None:
        # target_* are MAVLink 2 extensions: 0 from senders that leave them out
        if msg.target_system not in (0, self.sysid) or msg.target_component not in (
            0,
            COMPANION_COMPID,
        ):
            self.drops["ack_for_other"] += 1
            return
        done = self._tracker.on_ack(
            msg.command, msg.result, msg.get_srcSystem(), msg.get_srcComponent(), now
        )
        if done is None:
            key = (msg.command, msg.get_srcSystem(), msg.get_srcComponent())
            if self._tracker.phase(key) is None:
                self.drops["ack_unmatched"] += 1
            return
        self._resolve(done)

    def _resolve(self, done: CommandDone) -> None:
        future = self._futures.get(done.key)
        if future is not None and not future.done():
            future.set_result(done)

    async def _tcp_loop(self, reader: asyncio.StreamReader) -> None:
        while True:
            try:
                data = await reader.read(65536)
            except OSError as exc:
                data = b""
                log.warning("sysid %d: tcp read failed: %s", self.sysid, exc)
            if not data:
                self._on_stream_lost("tcp connection closed")
                return
            self._on_bytes(data, None, datagram=False)

    def _on_stream_lost(self, reason: str) -> None:
        """A byte stream (TCP, serial) ended: the link is lost for good, no heartbeat wait."""
        log.warning("sysid %d: %s", self.sysid, reason)
        self._closed_reason = reason
        self._set_state(check_link(self._state, math.inf, self.link_timeout_s))
        self._emit(LinkStatusChanged(False, self._clock()))

    # -- send path ---------------------------------------------------------------------------

    def _write(self, packet: bytes, kind: str) -> bool:
        if self._tcp_writer is not None:
            if self._tcp_writer.is_closing():
                self.drops["send_closed"] += 1
                return False
            self._tcp_writer.write(packet)
        elif self._serial is not None:
            if not self._serial.write(packet):
                self.drops["send_serial_refused"] += 1
                return False
        elif self._udp is not None:
            if self._peer is None:
                self.drops["send_no_peer"] += 1  # udpin: the vehicle has not spoken yet
                return False
            if self.endpoint.scheme == "udpout":
                self._udp.sendto(packet)
            else:
                self._udp.sendto(packet, self._peer)
        else:
            self.drops["send_closed"] += 1
            return False
        if self._tlog is not None:
            self._tlog.record(packet, Direction.TO_VEHICLE)
        self.sent[kind] += 1
        return True

    async def _heartbeat_loop(self) -> None:
        while True:
            self._write(self._encoder.heartbeat(), "HEARTBEAT")
            await asyncio.sleep(self.heartbeat_period_s)

    async def _watchdog_loop(self) -> None:
        period_s = min(0.1, self.link_timeout_s / 10)
        while True:
            await asyncio.sleep(period_s)
            now = self._clock()
            before = self._state
            self._set_state(check_link(before, now, self.link_timeout_s))
            if before.link_alive and not self._state.link_alive:
                log.warning("sysid %d: no heartbeat for %.1f s", self.sysid, self.link_timeout_s)
                self._emit(LinkStatusChanged(False, now))
            if len(self._tracker):
                self._apply(self._tracker.poll(now))

    def send_position_target(self, position: LocalNED) -> bool:
        """Send one position-only SET_POSITION_TARGET_LOCAL_NED to the vehicle.

        The last line of defence: a non-finite position, or one off the map when the link has a
        frame, is counted (``drops["setpoint_refused"]``) and not sent.

        Returns:
            Whether the packet went out.
        """
        if self.frame is not None and not self.frame.contains_ned(position):
            self.drops["setpoint_refused"] += 1
            return False
        try:
            packet = self._encoder.position_target_local_ned(
                self.elapsed_ms, self.sysid, AUTOPILOT_COMPID, position
            )
        except ValueError:
            self.drops["setpoint_refused"] += 1
            return False
        return self._write(packet, "SET_POSITION_TARGET_LOCAL_NED")

    # -- commands ----------------------------------------------------------------------------

    def _apply(self, actions: Sequence[SendCommand | CommandDone]) -> None:
        for action in actions:
            if isinstance(action, SendCommand):
                self._send_command(action)
            else:
                self._resolve(action)

    def _send_command(self, send: SendCommand) -> None:
        packet = self._encoder.command_long(
            send.target_system, send.target_component, send.command, send.confirmation, send.params
        )
        self._write(packet, "COMMAND_LONG")

    async def command_long(
        self,
        command: int,
        params: Sequence[float] = (),
        *,
        timeout_s: float = 0.5,
        retries: int = 3,
        target_component: int = AUTOPILOT_COMPID,
    ) -> CommandDone:
        """Send a COMMAND_LONG and wait for its COMMAND_ACK, resending on silence.

        Args:
            command: MAV_CMD id.
            params: up to seven params (missing ones are 0).
            timeout_s: wait per attempt.
            retries: resends (confirmation 1, 2, ...) after the first attempt.
            target_component: usually the autopilot (1).

        Returns:
            The ACCEPTED outcome (attempts, time waited).

        Raises:
            CommandRejected: the ack carried another MAV_RESULT.
            LinkTimeout: no final ack after all attempts.
            ValueError: bad timeout/retries/params.
        """
        if len(params) > 7:
            raise ValueError(f"COMMAND_LONG takes at most 7 params, got {len(params)}")
        full = tuple(float(p) for p in params) + (0.0,) * (7 - len(params))
        key = (command, self.sysid, target_component)
        lock = self._command_locks.setdefault(key, asyncio.Lock())
        async with lock:  # the command protocol allows one of each command in flight
            future: asyncio.Future[CommandDone] = asyncio.get_running_loop().create_future()
            send = self._tracker.start(
                command, full, self.sysid, target_component, self._clock(), timeout_s, retries
            )
            self._futures[key] = future
            try:
                self._send_command(send)
                while not future.done():
                    deadline = self._tracker.deadline_s(key)
                    delay = 0.0 if deadline is None else max(0.0, deadline - self._clock())
                    await asyncio.wait({future}, timeout=delay)
                    if not future.done():
                        self._apply(self._tracker.poll(self._clock()))
                done = future.result()
            finally:
                self._tracker.cancel(key)
                self._futures.pop(key, None)
        if done.phase is CommandPhase.ACCEPTED:
            return done
        if done.phase is CommandPhase.REJECTED and done.result is not None:
            raise CommandRejected(command, done.result, result_name(done.result))
        raise LinkTimeout(f"COMMAND_LONG {command} ({done.attempts} attempts)", done.waited_s)

    async def run_command(self, spec: CommandSpec, **options: float) -> CommandDone:
        """``command_long`` for a ``CommandSpec`` from the codec's builders."""
        timeout_s = float(options.get("timeout_s", 0.5))
        retries = int(options.get("retries", 3))
        return await self.command_long(
            spec.command, spec.params, timeout_s=timeout_s, retries=retries
        )

    async def set_message_interval(self, msgid: int, rate_hz: float) -> CommandDone:
        """MAV_CMD_SET_MESSAGE_INTERVAL (``rate_hz <= 0`` disables the message)."""
        return await self.run_command(message_interval_command(msgid, rate_hz))

    async def request_message(self, msgid: int) -> CommandDone:
        """MAV_CMD_REQUEST_MESSAGE (the message itself arrives as telemetry)."""
        return await self.run_command(request_message_command(msgid))

    def _flavour(self) -> Flavour:
        flavour = self._state.flavour
        if flavour is Flavour.UNKNOWN:
            raise LinkError("autopilot flavour unknown: wait_heartbeat() first")
        return flavour

    async def set_mode(self, mode: FlightMode) -> CommandDone:
        """DO_SET_MODE to OFFBOARD (PX4) / GUIDED (ArduPilot), HOLD, LAND or RTL."""
        return await self.run_command(set_mode_command(self._flavour(), mode, self._state.armed))

    async def arm(self, arm: bool = True) -> CommandDone:
        """COMPONENT_ARM_DISARM."""
        return await self.run_command(arm_command(self._flavour(), arm))

    async def takeoff(self, altitude_m: float) -> CommandDone:
        """NAV_TAKEOFF to ``altitude_m`` above home."""
        home = self._state.home
        return await self.run_command(
            takeoff_command(self._flavour(), altitude_m, None if home is None else home.alt_m)
        )

    async def land(self) -> CommandDone:
        """NAV_LAND."""
        return await self.run_command(land_command(self._flavour()))

    def raise_if_lost(self) -> None:
        """Raise ``LinkLost`` if the heartbeat timed out or the transport closed."""
        if self._closed_reason is not None:
            raise LinkLost(self._closed_reason)
        if self._state.heartbeats and not self._state.link_alive:
            raise LinkLost(f"no heartbeat for {self.link_timeout_s} s")


def _custom_mode(flavour: Flavour, mode: FlightMode) -> int:
    if flavour is Flavour.UNKNOWN:
        raise LinkError("autopilot flavour unknown: wait_heartbeat() first")
    return custom_mode_for(flavour, mode)
