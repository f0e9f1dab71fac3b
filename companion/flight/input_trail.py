"""The input trail of a flight's decisions (``decision-inputs.jsonl``): every event that changed
what the peer exchange and the event pump knew, in the order the flight took them in.

With it a replay rebuilds each observation from the raw logs (``replay.decisions``): the n-th
obstacle scan and ADS-B sighting are the n-th the companion's session makes of the tlog, a peer
message is the traffic-log line with its topic, epoch and sequence number, and the trail gives
the one thing the raw logs do not carry: the flight's clock. ``RecordingClock`` sits between the
flight clock and the ``PeerExchange``; each entry keeps the clock reads the exchange made for it
(a receive reads it once, an own sighting twice, an observation four times: own position, target,
peers, assignment), so a replayed exchange computes with the very same times.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from companion.adapters.bus_api import PeerBus
from companion.flight.peer_exchange import PeerExchange
from companion.protocol.sensing import ObstacleScan, TargetSighting

#: Clock reads the exchange makes per kind of entry (see the module docstring).
READS = {"msg": 1, "adsb": 2, "observation": 4}


class RecordingClock:
    """A clock that remembers its reads since they were last taken."""

    def __init__(self, clock: Callable[[], float]) -> None:
        self._clock = clock
        self._reads: list[float] = []

    def __call__(self) -> float:
        t = self._clock()
        self._reads.append(t)
        return t

    def take(self, last: int) -> list[float]:
        """The ``last`` reads (fewer if there were fewer), and forget every read so far."""
        reads, self._reads = self._reads[-last:] if last else [], []
        return reads


class InputTrail:
    """The entries, and the counters that name scans and sightings by their order."""

    def __init__(self, clock: RecordingClock) -> None:
        self.clock = clock
        self.entries: list[dict[str, Any]] = []
        self._scans = 0
        self._sightings = 0

    def link_event(self, event: object) -> None:
        """A link event the pump has just handled (only sensing matters to decisions)."""
        if isinstance(event, ObstacleScan):
            self.entries.append({"k": "scan", "n": self._scans, "cells": len(event.cells)})
            self._scans += 1
        elif isinstance(event, TargetSighting):
            self.entries.append(
                {
                    "k": "adsb",
                    "n": self._sightings,
                    "cell": list(event.cell),
                    "time_s": event.time_s,
                    "reads": self.clock.take(READS["adsb"]),
                }
            )
            self._sightings += 1

    def observation(self) -> dict[str, Any]:
        """Where a decision's observation stands in the trail, and its clock reads."""
        return {"trail": len(self.entries), "reads": self.clock.take(READS["observation"])}

    async def pump(self, bus: PeerBus, exchange: PeerExchange) -> None:
        """``exchange.run()``, noting every message it takes in."""
        async for inbound in bus.messages():
            exchange.receive(inbound)
            m = inbound.message
            self.entries.append(
                {
                    "k": "msg",
                    "topic": inbound.topic,
                    "sysid": m.sysid,
                    "epoch": m.epoch,
                    "seq": m.seq,
                    "received_t": inbound.received_t,
                    "age_s": inbound.age_s,
                    "reads": self.clock.take(READS["msg"]),
                }
            )
