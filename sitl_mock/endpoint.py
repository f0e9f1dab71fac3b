"""MAVLink 2 over UDP for one mock vehicle (sysid S, compid 1), PX4-SITL style.

The vehicle binds its own port on 127.0.0.1 and sends to ``127.0.0.1:(base_port + S - 1)``
(the PX4 SITL offboard convention: the companion listens there with ``udpin``), optionally also
to a GCS port, and to every address a valid datagram came from (like PX4 SITL, so a client with
``udpout`` works too). All socket I/O goes through an asyncio datagram endpoint; datagrams are
decoded one by one with pymavlink's ``common`` dialect and never block the loop.

Time: the autopilot and the world run on the serve loop's simulated clock (``Clock.sim_s``,
already scaled by ``--speed``), so every timeout scales with the speed. Telemetry rates
(HEARTBEAT 1 Hz, positions 10 Hz, ...; changeable with SET_MESSAGE_INTERVAL) are wall-clock
rates: the link is real and a client's heartbeat timeout (MAVSDK: 3 s) is wall time. Time
stamps in messages (``time_boot_ms``, ``time_usec``, TIMESYNC) are simulated time.

Bad input never crashes the vehicle: undecodable datagrams are counted and dropped, messages for
other sysids are ignored, and a setpoint that is non-finite, has an unsupported type_mask or
frame, or lies off the map or below ground is rejected (counted per reason, a rate-limited
STATUSTEXT warning) while the vehicle keeps its last valid setpoint.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion.core.geometry import GlobalPosition, LocalNED
from companion.core.signing import install_signing
from sitl_mock.autopilot import (
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_UNSUPPORTED,
    MAV_SEVERITY_INFO,
    MAV_SEVERITY_WARNING,
    ArmedChanged,
    Autopilot,
    Behaviour,
    Effect,
    Flavour,
    ModeChanged,
    StatusText,
    VehicleDown,
)
from sitl_mock.world import Point, World, WorldEvent

log = logging.getLogger(__name__)

LOCALHOST = "127.0.0.1"
COMPONENT_ID = 1
#: ADS-B identity of the target UAV.
TARGET_ICAO = 0xA1B2C3
TARGET_CALLSIGN = b"TARGET"

MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_PX4 = 12
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_PARAM_TYPE_REAL32 = 9
MAV_FRAME_GLOBAL = 0
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_LOCAL_OFFSET_NED = 7
MAV_DISTANCE_SENSOR_LASER = 0
ADSB_ALTITUDE_TYPE_GEOMETRIC = 1
ADSB_EMITTER_TYPE_UAV = 14
ADSB_FLAGS = 1 | 2 | 4 | 8 | 16  # valid coords, altitude, heading, velocity, callsign

# SYS_STATUS sensor bits MAVSDK turns into health: gyro, accel, mag, baro, GPS, RC, pre-arm.
_SENSORS = 1 | 2 | 4 | 8 | 32 | 65536 | 268435456
_PREARM = 268435456

# Position-setpoint type_masks (low 9 bits; the yaw, yaw-rate and FORCE bits may be anything):
_MASK_POSITION = 0x1F8  # position only (0x0DF8, 0x09F8)
_MASK_POSITION_VELOCITY = 0x1C0  # position + velocity feed-forward (the velocity is ignored)
_LOCAL_FRAMES = (MAV_FRAME_LOCAL_NED, MAV_FRAME_LOCAL_OFFSET_NED)
_GLOBAL_AMSL_FRAMES = (MAV_FRAME_GLOBAL, MAV_FRAME_GLOBAL_INT)
_GLOBAL_RELATIVE_FRAMES = (MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)

#: Default stream intervals in wall seconds by message id (None = only on request).
DEFAULT_INTERVALS_S: dict[int, float | None] = {
    0: 1.0,  # HEARTBEAT
    1: 1.0,  # SYS_STATUS
    245: 1.0,  # EXTENDED_SYS_STATE
    33: 0.1,  # GLOBAL_POSITION_INT
    32: 0.1,  # LOCAL_POSITION_NED
    330: 0.2,  # OBSTACLE_DISTANCE
    246: 0.2,  # ADSB_VEHICLE (only while the target is visible)
    242: None,  # HOME_POSITION
}
#: Fastest stream SET_MESSAGE_INTERVAL may ask for (the serve loop caps it anyway).
MIN_INTERVAL_S = 0.005
#: At most one STATUSTEXT warning per rejection reason per this many wall seconds.
WARNING_INTERVAL_S = 2.0
#: Peers learned from incoming datagrams (beyond the configured ones); the oldest is dropped.
MAX_LEARNED_PEERS = 8
#: RTL counts home as reached within this many cells.
HOME_RADIUS_CELLS = 0.05

Address = tuple[str, int]


class Clock:
    """The serve loop's time: ``sim_s`` (advanced by the loop) and the wall clock."""

    def __init__(self) -> None:
        self.sim_s = 0.0
        self._wall0 = time.monotonic()

    def wall_s(self) -> float:
        return time.monotonic() - self._wall0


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


class _BadDatagram(Exception):
    pass


class _Rejected(Exception):
    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass
class _Stream:
    interval_s: float | None
    next_due_s: float = 0.0


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, endpoint: VehicleEndpoint) -> None:
        self._endpoint = endpoint

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        self._endpoint.handle_datagram(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        # ICMP port-unreachable from a peer that is not listening yet: harmless on UDP.
        self._endpoint.stats.send_errors += 1


class _Sink:
    """pymavlink's ``file``: every packed message goes to every peer."""

    def __init__(self, endpoint: VehicleEndpoint) -> None:
        self._endpoint = endpoint

    def write(self, buf: bytes) -> None:
        self._endpoint._sendto_peers(bytes(buf))


def decode_datagram(mav: Any, data: bytes) -> list[Any]:
    """Decode every MAVLink packet of one datagram; any defect rejects the whole datagram.

    Framing is done here rather than with pymavlink's streaming parser so a truncated or garbage
    datagram cannot leave state behind that corrupts the next one.

    Raises:
        _BadDatagram: garbage, a truncated packet, bad CRC, unknown message id, bad flags.
    """
    out: list[Any] = []
    i, n = 0, len(data)
    if n == 0:
        raise _BadDatagram("empty")
    while i < n:
        magic = data[i]
        if magic == mavlink.PROTOCOL_MARKER_V2:
            if i + 3 > n:
                raise _BadDatagram("truncated header")
            flags = data[i + 2]
            if flags & ~mavlink.MAVLINK_IFLAG_SIGNED:
                raise _BadDatagram("unknown incompat flags")
            size = mavlink.HEADER_LEN_V2 + 2 + data[i + 1]
            if flags & mavlink.MAVLINK_IFLAG_SIGNED:
                size += mavlink.MAVLINK_SIGNATURE_BLOCK_LEN
        elif magic == mavlink.PROTOCOL_MARKER_V1:
            if i + 2 > n:
                raise _BadDatagram("truncated header")
            size = mavlink.HEADER_LEN_V1 + 2 + data[i + 1]
        else:
            raise _BadDatagram("bad magic")
        if i + size > n:
            raise _BadDatagram("truncated packet")
        try:
            msg = mav.decode(bytearray(data[i : i + size]))
        except Exception as exc:  # pymavlink raises MAVError, struct.error, ...
            raise _BadDatagram(str(exc)) from None
        if isinstance(msg, mavlink.MAVLink_unknown):
            raise _BadDatagram("unknown message id")
        out.append(msg)
        i += size
    return out


class VehicleEndpoint:
    """One mock vehicle: an ``Autopilot`` plus its world vehicle behind a MAVLink UDP link.

    Use as an async context manager (binds the socket); the serve loop calls ``tick()`` every
    loop iteration and ``on_world_events()`` after each world advance.

    Attributes:
        sysid: MAVLink system id (the world vehicle's key).
        autopilot: the mode/arming state machine.
        stats: link counters.
        local_port: the bound UDP port (after start).
    """

    def __init__(
        self,
        world: World,
        sysid: int,
        *,
        clock: Clock,
        flavour: Flavour | str = Flavour.PX4,
        target_port: int | None = None,
        gcs_port: int | None = None,
        bind_port: int = 0,
        autopilot_params: dict[str, float] | None = None,
        on_effect: Callable[[int, Effect], None] | None = None,
        signing_key: bytes | None = None,
    ) -> None:
        if sysid not in world.vehicles:
            raise KeyError(
                f"sysid {sysid} is not a tracker of mission {world.mission.mission.name}"
            )
        self.world = world
        self.sysid = sysid
        self.clock = clock
        self.frame = world.mission.frame()
        self.autopilot = Autopilot(
            flavour,
            params=autopilot_params,
            now_s=clock.sim_s,
            home_alt_amsl_m=self.frame.origin.alt_m,  # home is on the ground at the origin
        )
        self.stats = EndpointStats()
        self._bind_port = bind_port
        self._configured: list[Address] = []
        if target_port is not None:
            self._configured.append((LOCALHOST, target_port))
        if gcs_port is not None:
            self._configured.append((LOCALHOST, gcs_port))
        self._learned: dict[Address, None] = {}
        self._transport: asyncio.DatagramTransport | None = None
        self.local_port = 0
        self._mav = mavlink.MAVLink(_Sink(self), srcSystem=sysid, srcComponent=COMPONENT_ID)
        self._rx = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=COMPONENT_ID)
        self.signing = signing_key is not None
        if signing_key is not None:
            # Signing clocks are wall time by definition (10 µs since 2015-01-01).
            install_signing(self._mav, signing_key, unix_s=time.time(), sign_outgoing=True)
            install_signing(
                self._rx,
                signing_key,
                unix_s=time.time(),
                sign_outgoing=False,
                allow_unsigned_ids=frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS}),
            )
        self._streams = {mid: _Stream(iv) for mid, iv in DEFAULT_INTERVALS_S.items()}
        self._senders: dict[int, Callable[[], None]] = {
            0: self._send_heartbeat,
            1: self._send_sys_status,
            245: self._send_extended_sys_state,
            33: self._send_global_position,
            32: self._send_local_position,
            330: self._send_obstacle_distance,
            246: self._send_adsb_target,
            242: self._send_home_position,
            148: self._send_autopilot_version,
        }
        self._handlers: dict[str, Callable[[Any], None]] = {
            "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_setpoint_local,
            "SET_POSITION_TARGET_GLOBAL_INT": self._on_setpoint_global,
            "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_REQUEST_LIST": self._on_param_request_list,
            "PARAM_SET": self._on_param_set,
            "TIMESYNC": self._on_timesync,
            "PING": self._on_ping,
        }
        self._on_effect = on_effect
        start = world.mission.pursuers.starts[world.mission.pursuers.sysid_list().index(sysid)]
        self.home_cells: Point = (start[0] + 0.5, start[1] + 0.5)
        self._setpoint_cells: Point | None = None
        self._setpoint_seq = 0
        self._applied: tuple[Behaviour | None, int] | None = None
        self._last_warning_s: dict[str, float] = {}
        self._last_altitude_m = 0.0
        self._last_sim_s = clock.sim_s
        self._local_position_sent_sim_s: float | None = None
        self._vz_mps = 0.0
        self._heading_deg = 0.0

    # -- lifecycle ----------------------------------------------------------------------------

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        transport, _ = await loop.create_datagram_endpoint(
            lambda: _Protocol(self), local_addr=(LOCALHOST, self._bind_port)
        )
        self._transport = transport
        self.local_port = int(transport.get_extra_info("sockname")[1])

    def close(self) -> None:
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    async def __aenter__(self) -> VehicleEndpoint:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.close()

    @property
    def peers(self) -> list[Address]:
        return list(dict.fromkeys([*self._configured, *self._learned]))

    # -- the serve loop's hooks ---------------------------------------------------------------

    def tick(self) -> None:
        """``control()`` then ``send_telemetry()`` (for callers that do not split them)."""
        self.control()
        self.send_telemetry()

    def control(self) -> None:
        """Before a world advance: apply the autopilot's timed rules, steer the world vehicle."""
        self._handle_effects(self.autopilot.update(self.clock.sim_s))
        self._steer()

    def send_telemetry(self) -> None:
        """After a world advance: send the streams that are due."""
        now = self.clock.sim_s
        dt = now - self._last_sim_s
        if dt > 0:
            self._vz_mps = -(self.autopilot.altitude_m - self._last_altitude_m) / dt
            self._last_altitude_m = self.autopilot.altitude_m
            self._last_sim_s = now
        self._send_due(self.clock.wall_s())

    def on_world_events(self, events: Iterable[WorldEvent]) -> None:
        """React to world events: a collision crashes this vehicle; the end is announced."""
        for e in events:
            if e.kind == "collision" and e.sysid == self.sysid:
                where = f"at cell ({math.floor(e.x)}, {math.floor(e.y)})"
                self._handle_effects(self.autopilot.crash(self.clock.sim_s, where))
                self._applied = None
            elif e.kind == "caught":
                self._statustext(MAV_SEVERITY_INFO, f"Target caught by sysid {e.sysid}")
            elif e.kind == "escaped":
                self._statustext(MAV_SEVERITY_INFO, "Target escaped")

    def _steer(self) -> None:
        """Keep the world vehicle's activity and waypoints in line with the autopilot."""
        vehicle = self.world.vehicles[self.sysid]
        behaviour = self.autopilot.horizontal
        vehicle.active = behaviour is not None and not vehicle.crashed
        key = (behaviour, self._setpoint_seq if behaviour is Behaviour.SETPOINT else 0)
        home = math.dist((vehicle.x, vehicle.y), self.home_cells)
        if behaviour is Behaviour.RTL and home <= HOME_RADIUS_CELLS:
            self._handle_effects(self.autopilot.home_reached(self.clock.sim_s))
            key = (self.autopilot.horizontal, 0)
        if key == self._applied:
            return
        self._applied = key
        if behaviour is Behaviour.SETPOINT and self._setpoint_cells is not None:
            self.world.set_waypoints(self.sysid, [self._setpoint_cells])
        elif key[0] is Behaviour.RTL:
            self.world.set_waypoints(self.sysid, [self.home_cells])
        else:
            # Hold (and on the ground): stay exactly where it is now.
            self.world.set_waypoints(self.sysid, [(vehicle.x, vehicle.y)])

    def _handle_effects(self, effects: Iterable[Effect]) -> None:
        for effect in effects:
            if isinstance(effect, StatusText):
                self._statustext(effect.severity, effect.text)
            elif isinstance(effect, ModeChanged | ArmedChanged):
                # Heartbeat shows modes/arming at 1 Hz; send one now so clients see it at once.
                self._send_now(0)
            elif isinstance(effect, VehicleDown) and not self.world.vehicles[self.sysid].crashed:
                self.world.vehicle_down(self.sysid)  # a collision is already in the world
            if self._on_effect is not None:
                self._on_effect(self.sysid, effect)

    # -- receiving ----------------------------------------------------------------------------

    def handle_datagram(self, data: bytes, addr: Address) -> None:
        """Decode and act on one datagram; never raises."""
        self.stats.datagrams += 1
        self.stats.bytes += len(data)
        try:
            messages = decode_datagram(self._rx, data)
        except _BadDatagram as exc:
            self.stats.bad_datagrams += 1
            if "signature" in str(exc):
                self.stats.signature_rejected += 1
            return
        self.stats.parsed += 1
        if addr not in self._learned and addr not in self._configured:
            if len(self._learned) >= MAX_LEARNED_PEERS:
                del self._learned[next(iter(self._learned))]
            self._learned[addr] = None
        for msg in messages:
            self.stats.messages += 1
            name = msg.get_type()
            self.stats.received_by_type[name] += 1
            handler = self._handlers.get(name)
            if handler is None:
                self.stats.unhandled_messages += 1
                continue
            target = getattr(msg, "target_system", 0)
            if target not in (0, self.sysid):
                self.stats.ignored_other_sysid += 1
                continue
            try:
                handler(msg)
            except Exception:
                # A handler bug must not take the vehicle down; it is counted and logged.
                self.stats.handler_errors += 1
                log.exception("sysid %d: error handling %s", self.sysid, name)

    def _for_other_component(self, msg: Any) -> bool:
        return getattr(msg, "target_component", 0) not in (0, COMPONENT_ID)

    def _on_command_long(self, msg: Any) -> None:
        params = (
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            msg.param5,
            msg.param6,
            msg.param7,
        )
        self._command(msg, msg.command, params)

    def _on_command_int(self, msg: Any) -> None:
        params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        self._command(msg, msg.command, params)

    def _command(self, msg: Any, command: int, params: tuple[float, ...]) -> None:
        if self._for_other_component(msg):
            self.stats.ignored_other_sysid += 1
            return
        self.stats.commands += 1
        follow_up: Callable[[], None] | None = None
        if command == 511:  # SET_MESSAGE_INTERVAL
            result = self._set_message_interval(params[0], params[1])
        elif command == 512:  # REQUEST_MESSAGE
            result, follow_up = self._request_message(params[0])
        elif command == 520:  # REQUEST_AUTOPILOT_CAPABILITIES
            result, follow_up = MAV_RESULT_ACCEPTED, self._send_autopilot_version
        else:
            outcome = self.autopilot.handle_command(command, params, self.clock.sim_s)
            result = outcome.result
            self._send(
                self._mav.command_ack_encode(
                    command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
                )
            )
            self._handle_effects(outcome.effects)
            return
        self._send(
            self._mav.command_ack_encode(
                command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )
        if follow_up is not None:
            follow_up()

    def _set_message_interval(self, msg_id: float, interval_us: float) -> int:
        if not (math.isfinite(msg_id) and math.isfinite(interval_us)):
            return MAV_RESULT_DENIED
        stream = self._streams.get(int(msg_id))
        if stream is None or int(msg_id) != msg_id:
            return MAV_RESULT_UNSUPPORTED
        if interval_us < 0:
            stream.interval_s = None
        elif interval_us == 0:
            stream.interval_s = DEFAULT_INTERVALS_S[int(msg_id)]
        else:
            stream.interval_s = max(MIN_INTERVAL_S, interval_us / 1e6)
        stream.next_due_s = self.clock.wall_s()
        return MAV_RESULT_ACCEPTED

    def _request_message(self, msg_id: float) -> tuple[int, Callable[[], None] | None]:
        if not math.isfinite(msg_id) or int(msg_id) != msg_id:
            return MAV_RESULT_DENIED, None
        sender = self._senders.get(int(msg_id))
        if sender is None:
            return MAV_RESULT_UNSUPPORTED, None
        return MAV_RESULT_ACCEPTED, sender

    # -- setpoints ----------------------------------------------------------------------------

    def _on_setpoint_local(self, msg: Any) -> None:
        if self._for_other_component(msg):
            self.stats.ignored_other_sysid += 1
            return
        try:
            self._check_mask(msg)
            frame = msg.coordinate_frame
            if frame not in _LOCAL_FRAMES:
                raise _Rejected("unknown_frame")
            north, east, down = float(msg.x), float(msg.y), float(msg.z)
            if frame == MAV_FRAME_LOCAL_OFFSET_NED:
                here = self._ned_now()
                north, east, down = north + here.north_m, east + here.east_m, down + here.down_m
            self._accept(LocalNED(north, east, down))
        except _Rejected as r:
            self._reject(r.reason)

    def _on_setpoint_global(self, msg: Any) -> None:
        if self._for_other_component(msg):
            self.stats.ignored_other_sysid += 1
            return
        try:
            self._check_mask(msg)
            frame = msg.coordinate_frame
            alt = float(msg.alt)
            if frame in _GLOBAL_RELATIVE_FRAMES:
                alt += self.frame.origin.alt_m  # home is on the ground at the origin's altitude
            elif frame not in _GLOBAL_AMSL_FRAMES:
                raise _Rejected("unknown_frame")
            position = GlobalPosition(msg.lat_int / 1e7, msg.lon_int / 1e7, alt)
            self._accept(self.frame.global_to_ned(position))
        except _Rejected as r:
            self._reject(r.reason)

    def _check_mask(self, msg: Any) -> None:
        mask = int(msg.type_mask)
        core = mask & 0x1FF
        if core not in (_MASK_POSITION, _MASK_POSITION_VELOCITY):
            raise _Rejected("unsupported_type_mask")
        used = ["x", "y", "z"] if hasattr(msg, "x") else ["alt"]
        if core == _MASK_POSITION_VELOCITY:
            used += ["vx", "vy", "vz"]
        if not mask & 1024:
            used.append("yaw")
        if not mask & 2048:
            used.append("yaw_rate")
        if not all(math.isfinite(float(getattr(msg, f))) for f in used):
            raise _Rejected("non_finite")

    def _accept(self, ned: LocalNED) -> None:
        if not self.frame.contains_ned(ned):
            raise _Rejected("out_of_map" if math.isfinite(ned.down_m) else "non_finite")
        altitude = -ned.down_m
        if altitude < -0.01:
            raise _Rejected("below_ground")
        self._setpoint_cells = self.frame.ned_to_point(ned)
        self._setpoint_seq += 1
        self.stats.accepted_setpoints += 1
        self.autopilot.note_setpoint(self.clock.sim_s, max(0.0, altitude))

    def _reject(self, reason: str) -> None:
        self.stats.rejected_setpoints_by_reason[reason] += 1
        now = self.clock.wall_s()
        last = self._last_warning_s.get(reason)
        if last is None or now - last >= WARNING_INTERVAL_S:
            self._last_warning_s[reason] = now
            self._statustext(MAV_SEVERITY_WARNING, f"Setpoint rejected: {reason}")

    # -- params, time sync, ping --------------------------------------------------------------

    def _param_value(self, name: str) -> None:
        names = list(self.autopilot.params)
        self._send(
            self._mav.param_value_encode(
                name.encode("ascii"),
                self.autopilot.params[name],
                MAV_PARAM_TYPE_REAL32,
                len(names),
                names.index(name),
            )
        )

    def _on_param_request_read(self, msg: Any) -> None:
        names = list(self.autopilot.params)
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                self._param_value(names[msg.param_index])
        elif msg.param_id in self.autopilot.params:
            self._param_value(msg.param_id)

    def _on_param_request_list(self, msg: Any) -> None:
        for name in self.autopilot.params:
            self._param_value(name)

    def _on_param_set(self, msg: Any) -> None:
        name = msg.param_id
        if name in self.autopilot.params:
            self.autopilot.set_param(name, float(msg.param_value))
            self._param_value(name)  # echo the value now in force (the old one if refused)

    def _on_timesync(self, msg: Any) -> None:
        if msg.tc1 == 0:
            self._send(self._mav.timesync_encode(max(1, self._sim_ns()), msg.ts1))

    def _on_ping(self, msg: Any) -> None:
        if msg.target_system == 0 and msg.target_component == 0:
            self._send(
                self._mav.ping_encode(
                    msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()
                )
            )

    # -- sending ------------------------------------------------------------------------------

    def _sendto_peers(self, buf: bytes) -> None:
        if self._transport is None:
            return
        for peer in self.peers:
            try:
                self._transport.sendto(buf, peer)
            except OSError:
                self.stats.send_errors += 1

    def _send(self, msg: Any) -> None:
        self.stats.sent_by_type[msg.get_type()] += 1
        self._mav.send(msg)

    def _send_now(self, msg_id: int) -> None:
        self._senders[msg_id]()

    def _send_due(self, wall_s: float) -> None:
        for msg_id, stream in self._streams.items():
            if stream.interval_s is None or wall_s < stream.next_due_s:
                continue
            self._senders[msg_id]()
            # Keep the phase (so the rate is exact) unless we fell more than a period behind.
            stream.next_due_s += stream.interval_s
            if stream.next_due_s < wall_s:
                stream.next_due_s = wall_s + stream.interval_s

    def _statustext(self, severity: int, text: str) -> None:
        self._send(self._mav.statustext_encode(severity, text.encode("ascii", "replace")[:50]))

    def _sim_ns(self) -> int:
        return int(self.clock.sim_s * 1e9)

    def _time_boot_ms(self) -> int:
        return int(self.clock.sim_s * 1000) & 0xFFFFFFFF

    def _ned_now(self) -> LocalNED:
        v = self.world.vehicles[self.sysid]
        return self.frame.point_to_ned(v.x, v.y, self.autopilot.altitude_m)

    def _velocity_ned_mps(self) -> tuple[float, float, float]:
        v = self.world.vehicles[self.sysid]
        scale = self.frame.cell_m / self.world.tick_s
        return (v.vy_cells_per_step * scale, v.vx_cells_per_step * scale, self._vz_mps)

    def _send_heartbeat(self) -> None:
        ap = self.autopilot
        kind = MAV_AUTOPILOT_PX4 if ap.flavour is Flavour.PX4 else MAV_AUTOPILOT_ARDUPILOTMEGA
        self._send(
            self._mav.heartbeat_encode(
                MAV_TYPE_QUADROTOR, kind, ap.base_mode, ap.custom_mode, ap.system_status, 3
            )
        )

    def _send_sys_status(self) -> None:
        health = _SENSORS if not self.autopilot.crashed else _SENSORS & ~_PREARM
        self._send(
            self._mav.sys_status_encode(
                _SENSORS, _SENSORS, health, 200, 12600, -1, 100, 0, 0, 0, 0, 0, 0
            )
        )

    def _send_extended_sys_state(self) -> None:
        self._send(self._mav.extended_sys_state_encode(0, int(self.autopilot.landed_state)))

    def _send_global_position(self) -> None:
        ned = self._ned_now()
        pos = self.frame.ned_to_global(ned)
        vn, ve, vd = self._velocity_ned_mps()
        if math.hypot(vn, ve) > 0.05:
            self._heading_deg = math.degrees(math.atan2(ve, vn)) % 360
        self._send(
            self._mav.global_position_int_encode(
                self._time_boot_ms(),
                round(pos.lat_deg * 1e7),
                round(pos.lon_deg * 1e7),
                round(pos.alt_m * 1000),
                round(self.autopilot.altitude_m * 1000),
                _clamp_i16(vn * 100),
                _clamp_i16(ve * 100),
                _clamp_i16(vd * 100),
                round(self._heading_deg * 100) % 36000,
            )
        )

    def _send_local_position(self) -> None:
        self._local_position_sent_sim_s = self.clock.sim_s
        ned = self._ned_now()
        vn, ve, vd = self._velocity_ned_mps()
        self._send(
            self._mav.local_position_ned_encode(
                self._time_boot_ms(), ned.north_m, ned.east_m, ned.down_m, vn, ve, vd
            )
        )

    def _send_home_position(self) -> None:
        home = self.frame.point_to_ned(self.home_cells[0], self.home_cells[1], 0.0)
        pos = self.frame.ned_to_global(home)
        self._send(
            self._mav.home_position_encode(
                round(pos.lat_deg * 1e7),
                round(pos.lon_deg * 1e7),
                round(pos.alt_m * 1000),
                home.north_m,
                home.east_m,
                home.down_m,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
                int(self.clock.sim_s * 1e6),
            )
        )

    def _send_autopilot_version(self) -> None:
        # MISSION_INT | COMMAND_INT | SET_POSITION_TARGET_GLOBAL_INT | ..._LOCAL_NED | MAVLINK2
        capabilities = 4 | 8 | 128 | 256 | 8192
        self._send(
            self._mav.autopilot_version_encode(
                capabilities,
                0x010E0000,  # "1.14.0"
                0,
                0,
                0,
                [0] * 8,
                [0] * 8,
                [0] * 8,
                0,
                0,
                self.sysid,
            )
        )

    def obstacle_distances_cm(self) -> tuple[list[int], int, int]:
        """OBSTACLE_DISTANCE's (distances, min_distance, max_distance) in centimetres."""
        cm_per_cell = self.frame.cell_m * 100.0
        max_cm = min(65533, round(self.world.mission.pursuers.sensor_range_cells * cm_per_cell))
        distances = [
            max_cm + 1 if d is None else min(max_cm, round(d * cm_per_cell))
            for d in self.world.obstacle_distances(self.sysid)
        ]
        return distances, 0, max_cm

    def _send_obstacle_distance(self) -> None:
        # A scan is only as good as the position it is placed at. Between two position samples
        # the vehicle may start, stop or turn (it flies setpoint to setpoint), so a companion
        # extrapolating the last sample can be off by a tenth of a cell, enough to put a hit on
        # a wall's free side. A sample of the same instant right before the scan removes that.
        stream_on = self._streams[32].interval_s is not None
        if stream_on and self._local_position_sent_sim_s != self.clock.sim_s:
            self._send_local_position()
        distances, min_cm, max_cm = self.obstacle_distances_cm()
        self._send(
            self._mav.obstacle_distance_encode(
                int(self.clock.sim_s * 1e6),
                MAV_DISTANCE_SENSOR_LASER,
                distances,
                5,
                min_cm,
                max_cm,
                5.0,
                0.0,
                MAV_FRAME_LOCAL_NED,
            )
        )

    def _send_adsb_target(self) -> None:
        target = self.world.target
        if target.finished or not self.world.target_visible_to(self.sysid):
            return
        altitude = self.world.mission.map.altitude_m
        pos = self.frame.ned_to_global(self.frame.point_to_ned(target.x, target.y, altitude))
        speed_cms = (
            math.hypot(target.vx_cells_per_step, target.vy_cells_per_step)
            * self.frame.cell_m
            / self.world.tick_s
            * 100
        )
        self._send(
            self._mav.adsb_vehicle_encode(
                TARGET_ICAO,
                round(pos.lat_deg * 1e7),
                round(pos.lon_deg * 1e7),
                ADSB_ALTITUDE_TYPE_GEOMETRIC,
                round(pos.alt_m * 1000),
                round(target.heading_deg * 100) % 36000,
                min(65535, round(speed_cms)),
                0,
                TARGET_CALLSIGN,
                ADSB_EMITTER_TYPE_UAV,
                0,
                ADSB_FLAGS,
                0,
            )
        )


def _clamp_i16(value: float) -> int:
    return max(-32768, min(32767, round(value)))
