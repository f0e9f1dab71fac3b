"""A companion's flight under an MQTT flood: setpoint rate and gaps, loop lag, memory.

    python tools/bench_flood.py [--seconds 8] [--rate 2000]

One real companion (``companion.app.Companion`` with its real MAVLink link and MQTT bus, in
this process) flies ``open_field`` at 1x against ``sitl-mock serve`` (a child process) over the
embedded broker (a child, open to anyone: the worst case). Once it is tracking, a flooder
(another child: this script with ``--publish``) sends one kind of message for ``--seconds``
into the subtree of uav3, a member of the companion's fleet roster:

- ``none``: nothing (the baseline, run first in the same process);
- ``unsigned``: well-formed obstacle reports, no signature, ``--rate`` per second;
- ``outsider``: the same signed with a key outside the roster;
- ``member``: signed with uav3's own key (a captured tracker), new off-map cells each time, at
  a tenth of ``--rate`` (the signature check budget per member drops the rest unverified);
- ``malformed``: random bytes.

Per kind it prints, over the flood's window: the setpoint rate the companion kept (from its
tlog: its own send times), the longest gap between setpoints in stream periods, the event
loop's lag (a 10 ms sleeper's oversleep, p50/p99/max), the growth of this process's resident
memory, and what the bus dropped. Goals (docs/architecture.md §9, T10): rate >= 14 Hz, no gap
over 3 periods, lag p99 < 100 ms, RSS growth < 20 MB. ``tools/bench_fuzz.py`` prints this table
after its own.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import itertools
import json
import os
import random
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from companion.adapters.broker import EmbeddedBroker  # noqa: E402
from companion.adapters.fleet_keys import (  # noqa: E402
    generate_fleet_keys,
    load_bus_auth,
    load_private_key,
)
from companion.adapters.loop_health import LagProbe, rss_mb  # noqa: E402
from companion.app import Companion, CompanionSettings  # noqa: E402
from companion.core.mission_loader import load_mission, resolve_mission_path  # noqa: E402
from companion.processes import (  # noqa: E402
    SERVE_READY_PREFIX,
    free_udp_port,
    read_ready_line_async,
    stop_async,
)

MISSION = "open_field"
SYSID = 2
MEMBER = 3
KINDS = ("none", "unsigned", "outsider", "member", "malformed")
#: After the flood, before the flight is stopped: the queued deliveries reach the counters.
DRAIN_S = 2.0
#: The companion's setpoint stream rate (SetpointStreamer's default, Hz at 1x).
STREAM_HZ = 15.0


@dataclass
class FloodRow:
    kind: str
    sent: int
    setpoint_hz: float
    max_gap_periods: float
    lag_ms: tuple[float, float, float]
    rss_growth_mb: float
    drops: dict[str, int]


def setpoint_times(tlog: Path, start_s: float, end_s: float) -> list[float]:
    """Wall times of the SET_POSITION_TARGET_LOCAL_NED the companion sent in [start, end]."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(tlog), robust_parsing=True)
    times: list[float] = []
    try:
        while (msg := log.recv_match(type="SET_POSITION_TARGET_LOCAL_NED")) is not None:
            t = float(msg._timestamp)
            if start_s <= t <= end_s:
                times.append(t)
    finally:
        log.close()
    return times


async def fly_under_flood(kind: str, seconds: float, rate: float, workdir: Path) -> FloodRow:
    keys = generate_fleet_keys(workdir / "keys", [SYSID, MEMBER])
    mission_path = resolve_mission_path(Path(MISSION))
    mission = load_mission(mission_path)
    out = workdir / "run"
    port = free_udp_port()
    async with EmbeddedBroker() as broker:
        mock = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "sitl_mock", "serve", str(mission_path), "--speed", "1",
            "--base-port", str(port - SYSID + 1), "--out", str(out / "mock"), "--grace-s", "30",
            stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.DEVNULL,
        )  # fmt: skip
        try:
            await read_ready_line_async(mock, SERVE_READY_PREFIX, 30.0, name="sitl-mock serve")
            tracking = asyncio.Event()
            stop = asyncio.Event()

            def progress(text: str) -> None:
                if text.startswith("tracking with"):
                    tracking.set()

            settings = CompanionSettings(
                mission=mission,
                sysid=SYSID,
                connect=f"udpin:127.0.0.1:{port}",
                broker_url=broker.url,
                out_dir=out,
                bus_auth=load_bus_auth(SYSID, keys.roster, keys.keys[SYSID], insecure=False),
                progress=progress,
                stop=stop,
            )
            companion = Companion(settings)
            probe = LagProbe()
            async with asyncio.TaskGroup() as tg:
                flight = tg.create_task(companion.run())
                async with asyncio.timeout(60):
                    await tracking.wait()
                before_mb = rss_mb()
                lag = tg.create_task(probe.run())
                start_s = time.time()
                sent = await _flood(broker, kind, seconds, rate, keys.keys[MEMBER])
                end_s = time.time()
                lag.cancel()
                growth_mb = rss_mb() - before_mb
                await asyncio.sleep(DRAIN_S)  # what is still queued gets judged and counted
                stop.set()
                flight.cancel()
        finally:
            await stop_async(mock)
    times = setpoint_times(out / f"uav{SYSID}.tlog", start_s, end_s)
    gaps = [b - a for a, b in itertools.pairwise(times)] or [end_s - start_s]
    result = json.loads((out / "result.json").read_text()) if (out / "result.json").exists() else {}
    drops = dict(Counter(result.get("options", {}).get("bus_drops", {})))
    drops.pop("own", None)
    return FloodRow(
        kind,
        sent,
        len(times) / (end_s - start_s),
        max(gaps) * STREAM_HZ,
        probe.summary(),
        growth_mb,
        drops,
    )


async def _flood(broker: EmbeddedBroker, kind: str, seconds: float, rate: float, key: Path) -> int:
    """Run the flooder child for ``seconds``; the number of messages it sent."""
    if kind == "none":
        await asyncio.sleep(seconds)
        return 0
    rate = rate / 10 if kind == "member" else rate
    publisher = await asyncio.create_subprocess_exec(
        sys.executable, __file__, "--publish", str(broker.port), kind, f"{rate:g}",
        f"{seconds:g}", str(key),
        stdout=asyncio.subprocess.PIPE,
    )  # fmt: skip
    stdout, _ = await publisher.communicate()
    return int(stdout.decode().strip() or 0)


async def publish(port: int, kind: str, rate: float, seconds: float, key_path: Path) -> int:
    """The flooder: ``kind`` messages into uav3's obstacle topic at ``rate`` for ``seconds``."""
    import aiomqtt
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

    from companion.protocol.peer_auth import sign

    key = load_private_key(key_path) if kind == "member" else Ed25519PrivateKey.generate()
    rng = random.Random(7)
    topic = f"uavtrack/{MISSION}/uav/{MEMBER}/obstacles"
    sent = 0
    loop = asyncio.get_running_loop()
    async with aiomqtt.Client("127.0.0.1", port, max_queued_outgoing_messages=100_000) as client:
        start = loop.time()
        while (elapsed := loop.time() - start) < seconds:
            due = int(elapsed * rate) + 1
            while sent < due:
                body = json.dumps(
                    {
                        "v": 1, "sysid": MEMBER, "epoch": 1, "seq": sent + 1, "t": time.time(),
                        "type": "obstacles", "cells": [[1000 + sent, rng.randrange(1000)]],
                    }
                ).encode()  # fmt: skip
                payload = {
                    "unsigned": body,
                    "malformed": os.urandom(rng.randrange(1, 200)),
                }.get(kind) or sign(key, topic, body)
                await client.publish(topic, payload, qos=0)
                sent += 1
            await asyncio.sleep(0.01)
    return sent


def format_rows(rows: list[FloodRow]) -> str:
    header = (
        f"{'flood during flight':<20} {'sent':>7} {'setpoint Hz':>11} {'max gap':>8} "
        f"{'lag p50/p99/max ms':>20} {'RSS +MB':>8}  drops"
    )
    lines = [header, "-" * (len(header) + 20)]
    for r in rows:
        lag = "/".join(f"{v:.1f}" for v in r.lag_ms)
        drops = ", ".join(f"{k} {v}" for k, v in sorted(r.drops.items())) or "-"
        lines.append(
            f"{r.kind:<20} {r.sent:>7} {r.setpoint_hz:>11.1f} {r.max_gap_periods:>8.1f} "
            f"{lag:>20} {r.rss_growth_mb:>8.1f}  {drops}"
        )
    return "\n".join(lines)


def meets_goals(row: FloodRow) -> bool:
    """Rate >= 14 Hz, no gap over 3 periods, lag p99 < 100 ms, RSS growth < 20 MB."""
    return (
        row.setpoint_hz >= 14.0
        and row.max_gap_periods <= 3.0
        and row.lag_ms[1] < 100.0
        and row.rss_growth_mb < 20.0
    )


async def all_kinds(kinds: list[str], seconds: float, rate: float) -> list[FloodRow]:
    rows = []
    for kind in kinds:
        with tempfile.TemporaryDirectory(prefix=f"bench-flood-{kind}-") as tmp:
            rows.append(await fly_under_flood(kind, seconds, rate, Path(tmp)))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0, help="flood length per kind")
    parser.add_argument("--rate", type=float, default=2000.0, help="messages per second")
    parser.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS))
    parser.add_argument("--publish", nargs=5, metavar=("PORT", "KIND", "RATE", "S", "KEY"))
    args = parser.parse_args(argv)
    if args.publish:
        port, kind, rate, seconds, key = args.publish
        print(asyncio.run(publish(int(port), kind, float(rate), float(seconds), Path(key))))
        return 0
    rows = asyncio.run(all_kinds(args.kinds, args.seconds, args.rate))
    print(format_rows(rows))
    return 0 if all(meets_goals(r) for r in rows) else 1


if __name__ == "__main__":
    with contextlib.suppress(KeyboardInterrupt):
        raise SystemExit(main())
