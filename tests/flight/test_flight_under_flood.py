"""A flood of forgeries while three trackers fly, in one process and in virtual time.

What a flood must not do is starve or stop the flight, or make memory grow. In virtual time
the setpoint stream's rhythm and the memory held are exact and load-free; how much CPU a flood
costs on a real machine is ``tools/bench_flood.py``'s business (rate, gaps, loop lag, RSS).
"""

from __future__ import annotations

import asyncio
import itertools
import json
import random
import time
import tracemalloc
from pathlib import Path

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from companion.core.mission_loader import shipped_missions_dir
from companion.core.outcome import Outcome
from companion.protocol.peer_auth import sign
from tests.companion.live import truth_summary
from tests.flight.kit import InProcessFleet, in_virtual_time

MISSION = shipped_missions_dir() / "open_3uav.toml"
#: Forgeries per second of flight, and for how long.
FLOOD_HZ = 1000
FLOOD_S = 3.0
#: The companion's setpoint stream (SetpointStreamer's default rate at 1x).
STREAM_PERIOD_S = 1 / 15
REFUSED = ("missing_signature", "bad_signature", "verify_rate_limited", "invalid")


def _forgery(rng: random.Random, k: int, outsider: Ed25519PrivateKey) -> tuple[str, bytes]:
    """Every third unsigned, signed by an outsider, or not even JSON; all in uav3's subtree."""
    leaf = ("obstacles", "target", "state", "events")[k % 4]
    topic = f"uavtrack/open_3uav/uav/3/{leaf}"
    body = json.dumps(
        {"v": 1, "sysid": 3, "epoch": 1, "seq": k + 1, "t": time.time(), "type": "obstacles",
         "cells": [[rng.randrange(-1000, 1000), rng.randrange(-1000, 1000)]]}
    ).encode()  # fmt: skip
    payload = (body, sign(outsider, topic, body), rng.randbytes(rng.randrange(1, 300)))[k % 3]
    return topic, payload


def test_a_flood_of_forgeries_neither_starves_the_flight_nor_grows_memory(tmp_path: Path) -> None:
    # uav3 stays on the ground (its subtree is the attacker's): two trackers fly the chase
    fleet = InProcessFleet(MISSION, tmp_path, sysids=(2, 4))
    rng = random.Random(11)
    outsider = Ed25519PrivateKey.generate()
    sent = 0
    setpoint_times: list[float] = []
    memory_growth_b = 0

    async def flood(fleet: InProcessFleet) -> None:
        nonlocal sent, memory_growth_b
        loop = asyncio.get_running_loop()
        for s in (2, 4):
            await fleet.wait_line(s, "tracking with")
        endpoint = fleet.endpoint_of(2)
        tracemalloc.start()
        try:
            baseline_b, _ = tracemalloc.get_traced_memory()
            start = loop.time()
            seen = endpoint.stats.accepted_setpoints
            while loop.time() - start < FLOOD_S:
                for _ in range(FLOOD_HZ // 100):
                    fleet.hub.deliver(*_forgery(rng, sent, outsider), retain=False)
                    sent += 1
                await asyncio.sleep(0.01)
                if endpoint.stats.accepted_setpoints > seen:
                    seen = endpoint.stats.accepted_setpoints
                    setpoint_times.append(loop.time())
            now_b, _ = tracemalloc.get_traced_memory()
            memory_growth_b = now_b - baseline_b
        finally:
            tracemalloc.stop()

    in_virtual_time(fleet.fly(flood))
    assert not fleet.errors, fleet.errors
    truth = truth_summary(tmp_path / "mock")
    for s in (2, 4):
        assert fleet.flights[s].outcome is Outcome(truth["outcome"]) is Outcome.CAUGHT
    # the stream kept its rhythm through the flood: >= 14 Hz, never 3 periods without a setpoint
    span_s = setpoint_times[-1] - setpoint_times[0]
    assert (len(setpoint_times) - 1) / span_s >= 14.0
    gaps = [b - a for a, b in itertools.pairwise(setpoint_times)]
    assert max(gaps) <= 3 * STREAM_PERIOD_S
    assert memory_growth_b < 20 * 1024 * 1024
    # every forgery was counted by both trackers that are not uav3, and none got through
    assert sent == FLOOD_HZ * FLOOD_S
    for s in (2, 4):
        drops = fleet.buses[s].drops
        assert sum(drops[reason] for reason in REFUSED) == sent, drops
