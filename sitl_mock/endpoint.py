"""MAVLink 2 over UDP for one mock vehicle (sysid S, compid 1), PX4-SITL style.

The vehicle binds its own port on 127.0.0.1 and sends to ``127.0.0.1:(base_port + S - 1)``
(the PX4 SITL offboard convention: the companion listens there with ``udpin``), optionally also
to a GCS port, and to every address a valid datagram came from (like PX4 SITL, so a client with
``udpout`` works too). All socket I/O goes through an asyncio datagram endpoint; datagrams are
decoded one by one (``sitl_mock.framing``) with pymavlink's ``common`` dialect and never block
the loop.

Time: the autopilot and the world run on the serve loop's simulated clock (``Clock.sim_s``,
already scaled by ``--speed``), so every timeout scales with the speed. Telemetry rates
(``sitl_mock.streams``) are wall-clock rates; time stamps in messages are simulated time.

Bad input never crashes the vehicle: undecodable datagrams are counted and dropped, messages for
other sysids are ignored, a handler error is counted and logged, and a bad setpoint
(``sitl_mock.setpoints``) is rejected (counted per reason, a rate-limited STATUSTEXT warning)
while the vehicle keeps its last valid setpoint.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion.core.geometry import Point
from companion.mavlink_facts import MAV_SEVERITY_INFO, MAV_SEVERITY_WARNING, Flavour
from sitl_mock.autopilot import Autopilot
from sitl_mock.clock import Clock
from sitl_mock.commands import CommandService
from sitl_mock.effects import ArmedChanged, Effect, ModeChanged, StatusText, VehicleDown
from sitl_mock.framing import (
    COMPONENT_ID,
    Address,
    BadDatagram,
    EndpointStats,
    decode_datagram,
    for_other_component,
    install_link_signing,
    is_signature_rejection,
)
from sitl_mock.mission_link import MissionLink
from sitl_mock.mission_protocol import MissionProtocol
from sitl_mock.modes import Behaviour
from sitl_mock.navigator import HEADING_MIN_SPEED_MPS, Navigator
from sitl_mock.setpoints import (
    SetpointCommand,
    SetpointRejected,
    global_setpoint,
    local_setpoint,
    to_setpoint,
)
from sitl_mock.streams import HEARTBEAT_ID, StreamSchedule
from sitl_mock.telemetry import Telemetry
from sitl_mock.truth import WorldEvent
from sitl_mock.udp_link import LOCALHOST, DatagramLinkFactory, UdpLink
from sitl_mock.world import World

log = logging.getLogger(__name__)

#: At most one STATUSTEXT warning per rejection reason per this many wall seconds.
WARNING_INTERVAL_S = 2.0
#: RTL counts home as reached within this many cells.
HOME_RADIUS_CELLS = 0.05
#: STATUSTEXT carries at most this many characters.
STATUSTEXT_MAX_CHARS = 50


class _Sink:
    """pymavlink's ``file``: every packed message goes to every peer."""

    def __init__(self, endpoint: VehicleEndpoint) -> None:
        self._endpoint = endpoint

    def write(self, buf: bytes) -> None:
        self._endpoint.link.sendto_peers(bytes(buf))


class VehicleEndpoint:
    """One mock vehicle: an ``Autopilot`` plus its world vehicle behind a MAVLink UDP link.

    Use as an async context manager (binds the socket); the serve loop calls ``control()``
    before each world advance, ``on_world_events()`` after it and then ``send_telemetry()``.

    Attributes:
        sysid: MAVLink system id (the world vehicle's key).
        autopilot: the mode/arming state machine.
        stats: link counters.
        link: the UDP socket and its peers.
        home_cells: where RTL flies to (the centre of the start cell).

    ``local_origin_at_home`` puts the local NED frame's origin (LOCAL_POSITION_NED, local
    setpoints, HOME_POSITION's x/y/z, GPS_GLOBAL_ORIGIN) at home, where PX4's and ArduPilot's
    EKF starts it; by default it is the mission map's south-west corner, the frame the
    companion uses.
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
        link_factory: DatagramLinkFactory = UdpLink,
        local_origin_at_home: bool = False,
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
            sysid=sysid,
        )
        self.stats = EndpointStats()
        configured: list[Address] = []
        if target_port is not None:
            configured.append((LOCALHOST, target_port))
        if gcs_port is not None:
            configured.append((LOCALHOST, gcs_port))
        self.link = link_factory(
            configured=configured,
            bind_port=bind_port,
            on_datagram=self.handle_datagram,
            stats=self.stats,
        )
        self._mav = mavlink.MAVLink(_Sink(self), srcSystem=sysid, srcComponent=COMPONENT_ID)
        self._rx = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=COMPONENT_ID)
        self.signing = signing_key is not None
        if signing_key is not None:
            install_link_signing(self._mav, self._rx, signing_key)
        pursuers = world.mission.pursuers
        start = pursuers.starts[pursuers.sysid_list().index(sysid)]
        self.home_cells: Point = (start[0] + 0.5, start[1] + 0.5)
        self._streams = StreamSchedule()
        self.telemetry = Telemetry(
            world=world,
            sysid=sysid,
            autopilot=self.autopilot,
            clock=clock,
            mav=self._mav,
            send=self._send,
            streams=self._streams,
            home_cells=self.home_cells,
            local_origin=(
                self.frame.point_to_ned(self.home_cells[0], self.home_cells[1], 0.0)
                if local_origin_at_home
                else None
            ),
        )
        self.missions = MissionProtocol()
        mission_link = MissionLink(protocol=self.missions, mav=self._mav, send=self._send)
        self.navigator = Navigator(
            world=world,
            sysid=sysid,
            frame=self.frame,
            autopilot=self.autopilot,
            home_cells=self.home_cells,
            mission=self.missions,
            on_effects=self._handle_effects,
            on_mission=mission_link.on_mission_event,
        )
        mission_link.navigator = self.navigator
        self.telemetry.senders[mavlink.MAVLINK_MSG_ID_MISSION_CURRENT] = mission_link.send_current
        self._commands = commands = CommandService(
            autopilot=self.autopilot,
            clock=clock,
            mav=self._mav,
            send=self._send,
            streams=self._streams,
            senders=self.telemetry.senders,
            stats=self.stats,
            on_effects=self._handle_effects,
            nav_rules=self.navigator.rules(),
        )
        self._handlers: dict[str, Callable[[Any], None]] = {
            **commands.handlers,
            **mission_link.handlers,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_setpoint_local,
            "SET_POSITION_TARGET_GLOBAL_INT": self._on_setpoint_global,
            "FOLLOW_TARGET": self._on_follow_target,
        }
        self._on_effect = on_effect
        self._yaw_command_rad: float | None = None
        self._yaw_rate_rps: float | None = None
        self._last_control_s: float | None = None
        self._last_warning_s: dict[str, float] = {}

    # -- lifecycle ----------------------------------------------------------------------------

    async def start(self) -> None:
        await self.link.start()

    def close(self) -> None:
        self.link.close()

    async def __aenter__(self) -> VehicleEndpoint:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.close()

    @property
    def local_port(self) -> int:
        """The bound UDP port (after ``start``)."""
        return self.link.local_port

    @property
    def peers(self) -> list[Address]:
        return self.link.peers

    @property
    def setpoint_cells(self) -> Point | None:
        """The last accepted position setpoint, in cells (None before the first)."""
        return self.navigator.setpoint_cells

    def obstacle_distances_cm(self) -> tuple[list[int], int, int]:
        """OBSTACLE_DISTANCE's (distances, min_distance, max_distance) in centimetres."""
        return self.telemetry.obstacle_distances_cm()

    # -- the serve loop's hooks ---------------------------------------------------------------

    def tick(self) -> None:
        """``control()`` then ``send_telemetry()`` (for callers that do not split them)."""
        self.control()
        self.send_telemetry()

    def control(self) -> None:
        """Before a world advance: apply the autopilot's timed rules, steer the world vehicle."""
        now = self.clock.sim_s
        self._handle_effects(self.autopilot.update(now))
        vehicle = self.world.vehicles[self.sysid]
        home = math.dist((vehicle.x, vehicle.y), self.home_cells)
        if self.autopilot.horizontal is Behaviour.RTL and home <= HOME_RADIUS_CELLS:
            self._handle_effects(self.autopilot.home_reached(now))
        self.navigator.steer(now)
        self._update_yaw(now)

    def send_telemetry(self) -> None:
        """After a world advance: send the streams that are due."""
        self.telemetry.note_time()
        self._streams.send_due(self.clock.wall_s(), self._send_now)
        self._commands.send_untransmitted()

    def on_world_events(self, events: Iterable[WorldEvent]) -> None:
        """React to world events: a collision crashes this vehicle; the end is announced."""
        for e in events:
            if e.kind == "collision" and e.sysid == self.sysid:
                where = f"at cell ({math.floor(e.x)}, {math.floor(e.y)})"
                self._handle_effects(self.autopilot.crash(self.clock.sim_s, where))
                self.navigator.reset_applied()
            elif e.kind == "caught":
                self._statustext(MAV_SEVERITY_INFO, f"Target caught by sysid {e.sysid}")
            elif e.kind == "escaped":
                self._statustext(MAV_SEVERITY_INFO, "Target escaped")

    def _update_yaw(self, now_s: float) -> None:
        """The heading ATTITUDE reports: as commanded in offboard, else along the motion."""
        dt = 0.0 if self._last_control_s is None else max(0.0, now_s - self._last_control_s)
        self._last_control_s = now_s
        tel = self.telemetry
        offboard = self.autopilot.mode.behaviour is Behaviour.SETPOINT
        if offboard and self._yaw_command_rad is not None:
            tel.yaw_rad = self._yaw_command_rad
        elif offboard and self._yaw_rate_rps is not None:
            tel.yaw_rad = (tel.yaw_rad + self._yaw_rate_rps * dt) % (2 * math.pi)
        else:
            vn, ve, _ = tel.velocity_ned_mps()
            if math.hypot(vn, ve) > HEADING_MIN_SPEED_MPS:
                tel.yaw_rad = math.atan2(ve, vn) % (2 * math.pi)

    def _handle_effects(self, effects: Iterable[Effect]) -> None:
        for effect in effects:
            if isinstance(effect, StatusText):
                self._statustext(effect.severity, effect.text)
            elif isinstance(effect, ModeChanged | ArmedChanged):
                # Heartbeat shows modes/arming at 1 Hz; send one now so clients see it at once.
                self._send_now(HEARTBEAT_ID)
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
        except BadDatagram as exc:
            self.stats.bad_datagrams += 1
            if is_signature_rejection(exc):
                self.stats.signature_rejected += 1
            return
        self.stats.parsed += 1
        self.link.learn(addr)
        for msg in messages:
            self.stats.messages += 1
            name = msg.get_type()
            if name == "HEARTBEAT":
                self.autopilot.note_heartbeat(self.clock.sim_s, msg.get_srcSystem(), msg.type)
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

    # -- setpoints ----------------------------------------------------------------------------

    def _on_setpoint_local(self, msg: Any) -> None:
        if for_other_component(msg):
            self.stats.ignored_other_sysid += 1
            return
        try:
            tel = self.telemetry
            self._accept(local_setpoint(msg, tel.ned_now, tel.yaw_rad, tel.local_origin))
        except SetpointRejected as r:
            self._reject(r.reason)

    def _on_setpoint_global(self, msg: Any) -> None:
        if for_other_component(msg):
            self.stats.ignored_other_sysid += 1
            return
        try:
            self._accept(global_setpoint(msg, self.frame))
        except SetpointRejected as r:
            self._reject(r.reason)

    def _accept(self, command: SetpointCommand) -> None:
        now = self.clock.sim_s
        if command.position is not None:
            setpoint = to_setpoint(command.position, self.frame)
            self.navigator.set_position(setpoint.cells, command.velocity_ned)
            self.autopilot.note_setpoint(now, setpoint.altitude_m)
        else:
            assert command.velocity_ned is not None
            self.navigator.set_velocity(command.velocity_ned)
            self.autopilot.note_setpoint(now, None, climb_mps=-command.velocity_ned[2])
        self._yaw_command_rad = command.yaw_rad
        self._yaw_rate_rps = command.yaw_rate_rps
        self.stats.accepted_setpoints += 1

    def _on_follow_target(self, msg: Any) -> None:
        vn, ve = float(msg.vel[0]), float(msg.vel[1])
        self.navigator.on_follow_target(int(msg.lat), int(msg.lon), float(msg.alt), vn, ve)

    def _reject(self, reason: str) -> None:
        self.stats.rejected_setpoints_by_reason[reason] += 1
        now = self.clock.wall_s()
        last = self._last_warning_s.get(reason)
        if last is None or now - last >= WARNING_INTERVAL_S:
            self._last_warning_s[reason] = now
            self._statustext(MAV_SEVERITY_WARNING, f"Setpoint rejected: {reason}")

    # -- sending ------------------------------------------------------------------------------

    def _send(self, msg: Any) -> None:
        self.stats.sent_by_type[msg.get_type()] += 1
        self._mav.send(msg)

    def _send_now(self, msg_id: int) -> None:
        self.telemetry.senders[msg_id]()

    def _statustext(self, severity: int, text: str) -> None:
        encoded = text.encode("ascii", "replace")[:STATUSTEXT_MAX_CHARS]
        self._send(self._mav.statustext_encode(severity, encoded))
