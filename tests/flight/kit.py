"""Whole flights in one process: companions, the mock's world and vehicles, and their links.

Each tracker's companion (``companion.app.Companion``, as the command builds it) talks real
MAVLink 2 to the mock's ``VehicleEndpoint`` over an in-memory pair, and to its peers over a
``MemoryBus``; the event loop is fast-forwarded (``looptime``), so a minute of flight at 1x takes
a fraction of a second and no timing depends on the machine's load  (``in_virtual_time``). Faults are injected as the
outside world would cause them: a radio that drops everything, a ground station's MAVLink
command, a vehicle whose motors stop.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Callable, Coroutine
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import looptime
from pymavlink.dialects.v20 import common as mavlink

from companion.adapters.fleet_keys import generate_fleet_keys, load_bus_auth
from companion.adapters.mavlink_link import MavlinkLink
from companion.adapters.memory_bus import MemoryBus, MemoryHub
from companion.adapters.peer_bus import PeerBusBase
from companion.adapters.transports import MemoryTransport, Receiver, memory_pair
from companion.app import Companion, CompanionSettings
from companion.core.mission import Mission
from companion.core.mission_loader import load_mission
from companion.flight.flight_log import FlightLog
from companion.mavlink_facts import Flavour
from sitl_mock.framing import Address, EndpointStats
from sitl_mock.serve import COMPANION_BASE_PORT, LocalOrigin, ServeConfig, Server

GCS: Address = ("gcs", 14550)


class MemoryVehicleLink:
    """The mock vehicle's side of an in-memory pair, in the shape of its UDP link."""

    local_port = 0

    def __init__(self, end: MemoryTransport, on_datagram: Callable[[bytes, Address], None]) -> None:
        self.end = end
        self.on_datagram = on_datagram

    async def start(self) -> None:
        def on_bytes(data: bytes, _source: object) -> bool:
            self.on_datagram(data, ("companion", 0))
            return True

        await self.end.open(Receiver(on_bytes, lambda _r: None, lambda _r: None))

    def close(self) -> None:
        self.end.dropping = True

    @property
    def peers(self) -> list[Address]:
        return [("companion", 0)]

    def learn(self, addr: Address) -> None:
        """The companion is the only peer of an in-memory link."""

    def sendto_peers(self, buf: bytes) -> None:
        self.end.send(buf)


class PartitionHub(MemoryHub):
    """A broker that can cut one tracker off: its publishes and deliveries are lost while cut,
    its session stays up (a partition, as a stalled TCP path)."""

    def __init__(self) -> None:
        super().__init__()
        self.cut: set[int] = set()

    def deliver(self, topic: str, payload: bytes, retain: bool) -> None:
        author = _author(topic)
        if author in self.cut:
            return
        if retain:
            self.retained[topic] = payload
        for bus in list(self._buses):
            if bus.sysid not in self.cut:
                bus.receive(topic, payload)


def _author(topic: str) -> int | None:
    parts = topic.split("/")
    return int(parts[3]) if len(parts) > 3 and parts[2] == "uav" and parts[3].isdigit() else None


@dataclass
class Radio:
    """One tracker's in-memory MAVLink pair; ``cut()`` silences both directions."""

    companion_end: MemoryTransport
    vehicle_end: MemoryTransport

    def cut(self, on: bool = True) -> None:
        self.companion_end.dropping = on
        self.vehicle_end.dropping = on


@dataclass
class InProcessFleet:
    """Builds and flies a mission: the mock world, and one companion per tracker."""

    mission_path: Path
    out: Path
    speed: float = 1.0
    link_loss_timeout_s: float = 10.0
    sysids: tuple[int, ...] | None = None
    #: the mock vehicles' local NED origin (``sitl-mock serve --local-origin``)
    local_origin: LocalOrigin = "home"
    #: called with the server once it is open, before the world runs (to break something)
    prepare: Callable[[Server], None] | None = None
    flavour: Flavour = Flavour.PX4
    hub: PartitionHub = field(default_factory=PartitionHub)
    radios: dict[int, Radio] = field(default_factory=dict)
    buses: dict[int, MemoryBus] = field(default_factory=dict)
    lines: dict[int, list[str]] = field(default_factory=dict)
    flights: dict[int, FlightLog] = field(default_factory=dict)
    errors: dict[int, BaseException] = field(default_factory=dict)
    server: Server | None = None
    _said: asyncio.Event = field(default_factory=asyncio.Event)

    def __post_init__(self) -> None:
        self.mission: Mission = load_mission(self.mission_path)
        if self.sysids is None:
            self.sysids = tuple(self.mission.pursuers.sysid_list())
        self.keys = generate_fleet_keys(self.out / "keys", self.mission.pursuers.sysid_list())
        for sysid in self.mission.pursuers.sysid_list():
            a, b = memory_pair()
            self.radios[sysid] = Radio(a, b)

    def _vehicle_link(
        self,
        *,
        configured: list[Address],
        bind_port: int,
        on_datagram: Callable[[bytes, Address], None],
        stats: EndpointStats,
    ) -> MemoryVehicleLink:
        sysid = configured[0][1] - COMPANION_BASE_PORT + 1
        return MemoryVehicleLink(self.radios[sysid].vehicle_end, on_datagram)

    def companion(self, sysid: int) -> Companion:
        settings = CompanionSettings(
            mission=self.mission,
            sysid=sysid,
            connect="memory",
            broker_url="memory",
            out_dir=self.out / f"uav{sysid}",
            bus_auth=load_bus_auth(sysid, self.keys.roster, self.keys.keys[sysid], insecure=False),
            speed=self.speed,
            link_loss_timeout_s=self.link_loss_timeout_s,
            progress=self._progress(sysid),
        )
        radio = self.radios[sysid]

        @contextlib.asynccontextmanager
        async def link_factory(
            s: CompanionSettings, tlog: Path, clock: Callable[[], float]
        ) -> AsyncIterator[MavlinkLink]:
            async with MavlinkLink(
                radio.companion_end,
                s.sysid,
                frame=s.mission.frame(),
                tlog_path=tlog,
                clock=clock,
                # as the command's link does
                learn_frame=True,
                silence_timeout_s=s.link_timeout_s,
                vehicle_speed=s.speed,
            ) as link:
                yield link

        @contextlib.asynccontextmanager
        async def bus_factory(s: CompanionSettings, log_path: Path) -> AsyncIterator[PeerBusBase]:
            bus = MemoryBus(
                self.hub, s.mission.mission.name, s.sysid, log_path=log_path, **s.bus_auth
            )
            self.buses[s.sysid] = bus
            async with bus:
                yield bus

        return Companion(settings, link_factory=link_factory, bus_factory=bus_factory)

    def endpoint_of(self, sysid: int) -> Any:
        assert self.server is not None
        return self.server.endpoint(sysid)

    def gcs_send(self, sysid: int, msg: Any) -> None:
        """A ground station's MAVLink message to vehicle ``sysid``."""
        mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.endpoint_of(sysid).handle_datagram(msg.pack(mav), GCS)

    async def fly(
        self,
        script: Callable[[InProcessFleet], Coroutine[Any, Any, None]] | None = None,
        *,
        timeout_s: float = 600.0,
    ) -> None:
        """Fly every companion to its end (and the world until then), with ``script`` beside."""
        # The world keeps its vehicles flying after the chase ends until every companion has
        # landed (then ``stop``): a companion needs a few ticks to see that the target is gone.
        config = ServeConfig(
            self.mission_path,
            speed=self.speed,
            out_dir=self.out / "mock",
            grace_s=60.0,
            local_origin=self.local_origin,
            flavour=self.flavour,
        )
        server = Server(config, install_signal_handlers=False, link_factory=self._vehicle_link)
        self.server = server
        async with server, asyncio.timeout(timeout_s):
            if self.prepare is not None:
                self.prepare(server)
            world = asyncio.ensure_future(server.run())
            try:
                async with asyncio.TaskGroup() as tg:
                    for sysid in self.sysids or ():
                        tg.create_task(self._fly_one(sysid), name=f"uav{sysid}")
                    if script is not None:
                        tg.create_task(script(self), name="script")
            finally:
                server.stop.set()
                await world

    async def _fly_one(self, sysid: int) -> None:
        companion = self.companion(sysid)
        try:
            self.flights[sysid] = await companion.run()
        except Exception as exc:  # the command turns these into exit codes; tests look at them
            self.errors[sysid] = exc
            self.flights[sysid] = companion.flight

    async def wait_line(self, sysid: int, text: str) -> None:
        """Until tracker ``sysid`` has said a line containing ``text``."""
        while not any(text in line for line in self.lines.get(sysid, [])):
            self._said.clear()
            await self._said.wait()

    def _progress(self, sysid: int) -> Callable[[str], None]:
        lines = self.lines.setdefault(sysid, [])

        def say(text: str) -> None:
            lines.append(text)
            self._said.set()

        return say


def in_virtual_time(coro: Coroutine[Any, Any, None]) -> None:
    """Run ``coro`` on a fast-forwarded loop: time jumps to the next timer whenever every task
    waits, so nothing depends on the wall clock or the machine's load."""
    loop = looptime.new_event_loop(start=0.0, noop_cycles=1)
    try:
        loop.run_until_complete(coro)
    finally:
        loop.close()
