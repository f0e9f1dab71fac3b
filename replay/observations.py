"""Observations rebuilt from the raw logs, with the live companion's own code.

The decision's input trail (``companion.flight.input_trail``) says in which order the flight
took in its scans, ADS-B sightings and peer messages, and what its clock read each time. Here
a ``PeerExchange`` (the live one) is fed the same inputs, taken from the raw logs: scans and
sightings as the companion's ``MavlinkSession`` makes them of the tlog, peer messages decoded
from the traffic log with ``peer_wire.decode``; each observation is built as the tracking loop
builds it. Where the logs and the trail disagree (a scan or sighting out of step, a message not
in the traffic log) the tick cannot be rebuilt and the reason is given.
"""

from __future__ import annotations

import json
from collections.abc import AsyncIterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, cast

from companion.adapters.bus_api import InboundMessage, PeerBus
from companion.core.grid import Cell
from companion.core.mission import Mission
from companion.core.observation import Observation, VehicleObs
from companion.flight.peer_exchange import PeerExchange
from companion.protocol.peer_wire import decode, kind_of
from replay.raw_inputs import Telemetry, Traffic


class TrailMismatch(ValueError):
    """The input trail and the raw logs disagree at an entry."""


class ScriptedClock:
    """Hands out the clock reads the trail recorded, in order."""

    def __init__(self) -> None:
        self._reads: list[float] = []

    def load(self, reads: Sequence[float]) -> None:
        self._reads = list(reads)

    def __call__(self) -> float:
        if not self._reads:
            raise TrailMismatch("the exchange read its clock more often than it did live")
        return self._reads.pop(0)


class _SilentBus:
    """The bus a replayed exchange is built on: it only needs to know our sysid."""

    def __init__(self, sysid: int) -> None:
        self.sysid = sysid

    async def messages(self) -> AsyncIterator[InboundMessage]:
        return
        yield


@dataclass
class _Sensing:
    """The tracking loop's event pump, for scans: what it collects between two decisions."""

    sensed: set[Cell] = field(default_factory=set)
    free: set[Cell] = field(default_factory=set)

    def take(self) -> tuple[set[Cell], set[Cell]]:
        cells, self.sensed = self.sensed, set()
        free, self.free = self.free - cells, set()
        return cells, free


class ObservationRebuilder:
    """Rebuilds each decision's observation from the raw logs, walking the input trail."""

    def __init__(
        self,
        mission: Mission,
        sysid: int,
        speed: float,
        telemetry: Telemetry,
        traffic: Traffic,
        trail: Sequence[Mapping[str, Any]],
    ) -> None:
        self.mission, self.sysid = mission, sysid
        self.tele, self.traffic, self.trail = telemetry, traffic, trail
        self.clock = ScriptedClock()
        bus = cast(PeerBus, _SilentBus(sysid))  # a replay publishes nothing
        self.exchange = PeerExchange(bus, mission, mission.frame(), clock=self.clock, speed=speed)
        self.sensing = _Sensing()
        self._next = 0

    def _take_in(self, entry: Mapping[str, Any]) -> None:
        kind = entry["k"]
        if kind == "scan":
            n = int(entry["n"])
            if n >= len(self.tele.scans) or len(self.tele.scans[n].cells) != entry["cells"]:
                raise TrailMismatch(f"scan {n} is not in the tlog as recorded")
            scan = self.tele.scans[n]
            self.sensing.sensed |= scan.cells
            self.sensing.free |= scan.free_cells
            self.exchange.sensed(scan.cells)
        elif kind == "adsb":
            n = int(entry["n"])
            if n >= len(self.tele.sightings) or list(self.tele.sightings[n].cell) != entry["cell"]:
                raise TrailMismatch(f"ADS-B sighting {n} is not in the tlog as recorded")
            self.clock.load(entry["reads"])
            self.exchange.own_sighting(replace(self.tele.sightings[n], time_s=entry["time_s"]))
        elif kind == "msg":
            key = (entry["topic"], entry["sysid"], entry["epoch"], entry["seq"])
            payload = self.traffic.inbound.get(key)
            if payload is None:
                raise TrailMismatch(f"peer message {key} is not in the traffic log")
            message = decode(json.dumps(payload))
            self.clock.load(entry["reads"])
            self.exchange.receive(
                InboundMessage(
                    kind_of(message), entry["topic"], message, entry["received_t"], entry["age_s"]
                )
            )

    def observe(self, record: Mapping[str, Any], own: tuple[float, float]) -> Observation:
        """The observation of one decision record, rebuilt (``own`` from the tlog).

        Raises:
            TrailMismatch: the trail and the logs disagree (the message says where).
            KeyError: the record has no trail position (a log written without a trail).
        """
        inputs = record["inputs"]
        upto = int(inputs["trail"])
        while self._next < upto:
            entry = self.trail[self._next]
            self._next += 1
            self._take_in(entry)
        step = int(record["step"])
        exchange = self.exchange
        self.clock.load(inputs["reads"])
        exchange.own_position(own[0], own[1])
        sensed, seen_free = self.sensing.take()
        # built as companion/flight/tracking.py builds it, in the same order (the clock reads)
        return Observation(
            step=step,
            time_s=step * self.mission.mission.tick_s,
            own=VehicleObs(sysid=self.sysid, x=own[0], y=own[1]),
            target=exchange.target(),
            peers=exchange.peers(),
            sensed_cells=tuple(sorted(sensed)),
            reported_cells=exchange.take_obstacles(),
            free_cells=tuple(sorted(seen_free)),
            vt_assignment=exchange.assignment(step),
        )
