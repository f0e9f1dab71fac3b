"""Hostile input at a companion's two doors, with the figures docs/architecture.md §9 asks for (T10).

    python tools/bench_fuzz.py [--datagrams 100000] [--payloads 2400]

1. MAVLink: a real ``MavlinkLink`` on loopback UDP streams setpoints while a fake vehicle sends
   it random bytes, mutated good frames and frames with a valid CRC but random payloads.
2. MQTT: a real ``MqttBus`` on the embedded broker receives malformed payloads (bad JSON, wrong
   types, NaN, 1 MB, deep nesting).
3. MQTT forgeries: a signed, verifying ``MqttBus`` receives forged well-formed payloads in a
   fleet member's subtree (unsigned, signed with another tracker's or an outsider's key, from
   outside the fleet, naming another sysid than the topic's), then one genuine message.
4. A flight under a flood (``tools/bench_flood.py``, skipped with ``--flood-seconds 0``): a real
   companion flying the mock while a flooder child floods its fleet's topics; setpoint rate and
   gaps, loop lag and memory per kind of flood.

For each it prints what came in and what was dropped, handler errors, the event loop's lag
(a 10 ms sleeper's oversleep, p50/p99/max) and the growth of the process's resident memory. The
generators (``sitl_mock.hostile``) are shared with ``tests/adapters/test_link_fuzz.py`` and
``test_mqtt_bus.py``.
"""

from __future__ import annotations

import argparse
import asyncio
import random
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import aiomqtt
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from pymavlink.dialects.v20 import common as mavlink

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from companion.adapters.broker import EmbeddedBroker  # noqa: E402
from companion.adapters.loop_health import LagProbe, rss_mb  # noqa: E402
from companion.adapters.mavlink_link import MavlinkLink  # noqa: E402
from companion.adapters.mqtt_bus import MqttBus  # noqa: E402
from companion.adapters.setpoint_streamer import SetpointStreamer  # noqa: E402
from companion.core.geometry import GlobalPosition, GridFrame, LocalNED  # noqa: E402
from companion.protocol.peer_auth import Roster, sign  # noqa: E402
from companion.protocol.setpoint import WaypointFollower  # noqa: E402

sys.path.insert(0, str(ROOT / "tools"))
import bench_flood  # noqa: E402

from sitl_mock.hostile import (  # noqa: E402
    malformed_payloads,
    mutated,
    random_bytes,
    state_payload,
    valid_crc_frame,
)

SYSID = 2
FRAME = GridFrame(cell_m=5.0, width=20, height=10, origin=GlobalPosition(47.0, 8.0, 488.0))
#: Datagrams sent before waiting for the link to take them in (no socket-buffer overflow).
BURST = 50

# -- measuring ----------------------------------------------------------------------------------


@dataclass
class Row:
    name: str
    inputs: int
    taken_in: int
    dropped: int
    handler_errors: int
    lag_ms: tuple[float, float, float]
    rss_growth_mb: float
    setpoints: int = 0
    bad_setpoints: int = 0


class _Vehicle(asyncio.DatagramProtocol):
    """A minimal vehicle end: sends what it is given, keeps the setpoints it receives."""

    def __init__(self) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=SYSID, srcComponent=1)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.setpoints: list[Any] = []
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: Any) -> None:
        for msg in self.parser.parse_buffer(data) or []:
            if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                self.setpoints.append(msg)

    def send(self, data: bytes) -> None:
        assert self.transport is not None
        self.transport.sendto(data)

    def pack(self, msg: Any) -> bytes:
        data: bytes = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return data


async def fuzz_mavlink(datagrams: int, seed: int) -> Row:
    rng = random.Random(seed)
    loop = asyncio.get_running_loop()
    probe = LagProbe()
    async with MavlinkLink(
        "udpin:127.0.0.1:0", SYSID, frame=FRAME, heartbeat_period_s=0.1, link_timeout_s=30.0
    ) as link:
        transport, vehicle = await loop.create_datagram_endpoint(
            _Vehicle, remote_addr=("127.0.0.1", link.local_address[1])
        )
        try:
            heartbeat = vehicle.pack(vehicle.mav.heartbeat_encode(2, 12, 1, 0, 3))
            vehicle.send(heartbeat)
            await link.wait_heartbeat(3)
            vehicle.send(
                vehicle.pack(vehicle.mav.local_position_ned_encode(0, 12.5, 12.5, -10, 0, 0, 0))
            )
            good = [
                heartbeat,
                vehicle.pack(vehicle.mav.local_position_ned_encode(0, 1, 1, -10, 0, 0, 0)),
            ]
            makers: list[Callable[[int], bytes]] = [
                lambda _i: random_bytes(rng),
                lambda _i: mutated(rng, rng.choice(good)),
                lambda i: valid_crc_frame(rng, i),
            ]
            follower = WaypointFollower(FRAME, 10.0)
            follower.set_waypoints([(5.5, 5.5), (12.5, 7.5)])
            before_mb = rss_mb()
            async with asyncio.TaskGroup() as tg, SetpointStreamer(link, follower, rate_hz=50.0):
                lag_task = tg.create_task(probe.run())
                start = link.received_chunks
                for i in range(datagrams):
                    vehicle.send(makers[i % 3](i))
                    if i % BURST == BURST - 1:
                        # polled: the link has no event for "datagram taken in"
                        while link.received_chunks - start < i + 1:  # noqa: ASYNC110
                            await asyncio.sleep(0)
                await asyncio.sleep(0.2)
                lag_task.cancel()
            taken_in = link.received_chunks - start
        finally:
            transport.close()
    bad = sum(1 for sp in vehicle.setpoints if not FRAME.contains_ned(LocalNED(sp.x, sp.y, sp.z)))
    dropped = sum(n for reason, n in link.drops.items() if not reason.startswith("send"))
    return Row(
        "mavlink datagrams",
        datagrams,
        taken_in,
        dropped,
        link.drops["handler_error"] + link.drops["parser_error"],
        probe.summary(),
        rss_mb() - before_mb,
        len(vehicle.setpoints),
        bad,
    )


async def fuzz_mqtt(payloads: int, seed: int) -> Row:
    bad_payloads = malformed_payloads(random.Random(seed), payloads)
    probe = LagProbe()
    async with EmbeddedBroker() as broker:
        host, port = broker.url.removeprefix("mqtt://").split(":")
        async with (
            # unsigned: the row measures the decoder (a verifying bus drops these unread)
            MqttBus(broker.url, "fuzz", 3, insecure=True) as bus,
            aiomqtt.Client(host, int(port), protocol=aiomqtt.ProtocolVersion.V311) as raw,
        ):
            await bus.wait_connected(10)
            before_mb = rss_mb()
            topic = "uavtrack/fuzz/uav/7/state"
            async with asyncio.TaskGroup() as tg:
                lag_task = tg.create_task(probe.run())
                for i, payload in enumerate(bad_payloads):
                    await raw.publish(topic, payload, qos=1)
                    if i % 100 == 99:
                        await asyncio.sleep(0)
                await raw.publish(topic, state_payload(7, 2), qos=1)
                async with asyncio.timeout(120):
                    async for inbound in bus.messages():
                        if inbound.message.sysid == 7:
                            break
                lag_task.cancel()
            invalid = bus.drops["invalid"]
            errors = bus.drops["handler_error"]
    return Row(
        "mqtt payloads",
        payloads,
        invalid + 1,
        invalid,
        errors,
        probe.summary(),
        rss_mb() - before_mb,
    )


def forged_payloads(
    rng: random.Random, count: int, keys: Mapping[int, Ed25519PrivateKey]
) -> list[tuple[str, bytes]]:
    """(topic, payload) forgeries against member 7 of mission "fuzz" (``keys``: 4 and 7), in turn."""
    outsider = Ed25519PrivateKey.generate()
    own = "uavtrack/fuzz/uav/7/state"
    stranger = "uavtrack/fuzz/uav/99/state"
    kinds: list[Callable[[], tuple[str, bytes]]] = [
        lambda: (own, state_payload(7, rng.randrange(1 << 30))),
        lambda: (own, sign(keys[4], own, state_payload(7, rng.randrange(1 << 30)))),
        lambda: (own, sign(outsider, own, state_payload(7, rng.randrange(1 << 30)))),
        lambda: (stranger, sign(outsider, stranger, state_payload(99, 1))),
        lambda: (own, sign(keys[7], own, state_payload(4, rng.randrange(1 << 30)))),
    ]
    return [kinds[i % len(kinds)]() for i in range(count)]


async def fuzz_mqtt_forgeries(count: int, seed: int) -> Row:
    keys = {sysid: Ed25519PrivateKey.generate() for sysid in (3, 4, 7)}
    forgeries = forged_payloads(random.Random(seed), count, keys)
    probe = LagProbe()

    def refused(bus: MqttBus) -> int:
        return sum(n for reason, n in bus.drops.items() if reason != "own")

    async with EmbeddedBroker() as broker:
        host, port = broker.url.removeprefix("mqtt://").split(":")
        roster = Roster.of_private(keys)
        async with (
            MqttBus(broker.url, "fuzz", 3, private_key=keys[3], roster=roster) as bus,
            aiomqtt.Client(host, int(port), protocol=aiomqtt.ProtocolVersion.V311) as raw,
        ):
            await bus.wait_connected(10)
            before_mb = rss_mb()
            async with asyncio.TaskGroup() as tg:
                lag_task = tg.create_task(probe.run())
                for i, (topic, payload) in enumerate(forgeries):
                    await raw.publish(topic, payload, qos=1)
                    if i % 100 == 99:
                        await asyncio.sleep(0)
                async with asyncio.timeout(120):
                    while refused(bus) < count:  # noqa: ASYNC110 (no event for "dropped")
                        await asyncio.sleep(0.05)
                await asyncio.sleep(1.1)  # member 7's signature-check budget refills
                topic = "uavtrack/fuzz/uav/7/state"
                marker = sign(keys[7], topic, state_payload(7, 1, epoch=10**6))
                await raw.publish(topic, marker, qos=1)
                async with asyncio.timeout(30):
                    async for inbound in bus.messages():
                        if inbound.message.sysid == 7:
                            break
                lag_task.cancel()
            dropped = refused(bus)
            errors = bus.drops["handler_error"]
    return Row(
        "mqtt forgeries", count, dropped + 1, dropped, errors, probe.summary(), rss_mb() - before_mb
    )


def format_rows(rows: list[Row]) -> str:
    header = (
        f"{'fuzz':<18} {'inputs':>7} {'taken in':>9} {'dropped':>8} {'errors':>6} "
        f"{'lag p50/p99/max ms':>20} {'RSS +MB':>8} {'setpoints':>9} {'bad':>4}"
    )
    lines = [header, "-" * len(header)]
    for r in rows:
        lag = "/".join(f"{v:.1f}" for v in r.lag_ms)
        lines.append(
            f"{r.name:<18} {r.inputs:>7} {r.taken_in:>9} {r.dropped:>8} {r.handler_errors:>6} "
            f"{lag:>20} {r.rss_growth_mb:>8.1f} {r.setpoints:>9} {r.bad_setpoints:>4}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--datagrams", type=int, default=100_000)
    parser.add_argument("--payloads", type=int, default=2_400)
    parser.add_argument("--forgeries", type=int, default=2_000)
    parser.add_argument("--seed", type=int, default=20261212)
    parser.add_argument(
        "--flood-seconds",
        type=float,
        default=8.0,
        help="length of each flood of tools/bench_flood.py (0: skip the flight under flood)",
    )
    args = parser.parse_args(argv)

    async def both() -> list[Row]:
        return [
            await fuzz_mavlink(args.datagrams, args.seed),
            await fuzz_mqtt(args.payloads, args.seed),
            await fuzz_mqtt_forgeries(args.forgeries, args.seed),
        ]

    rows = asyncio.run(both())
    print(format_rows(rows))
    ok = all(r.handler_errors == 0 and r.bad_setpoints == 0 for r in rows)
    if args.flood_seconds > 0:
        flood = asyncio.run(
            bench_flood.all_kinds(list(bench_flood.KINDS), args.flood_seconds, 2000.0)
        )
        print()
        print(bench_flood.format_rows(flood))
        missed = [r.kind for r in flood if not bench_flood.meets_goals(r)]
        print(f"goals (>= 14 Hz, gaps <= 3 periods, lag p99 < 100 ms, RSS < 20 MB): "
              f"{'missed by ' + ', '.join(missed) if missed else 'met by every kind'}")  # fmt: skip
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
