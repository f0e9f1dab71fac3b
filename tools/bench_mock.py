"""Benchmark ``sitl-mock serve`` with many vehicles: world-loop rate, link rates, CPU.

Starts ``python -m sitl_mock serve`` on a generated mission with N trackers (default 16) at
``--speed 10``, listens on every vehicle's companion port, optionally flies every vehicle
(arm, take off, stream position setpoints, OFFBOARD: the realistic load), measures for
``--duration-s`` wall seconds and prints:

* the achieved world-loop rate against its target (``rate_hz * speed``) and the effective
  simulated speed, from the ``serve_stats.json`` the server rewrites every second;
* per message type, the achieved rate per vehicle (min / median over the vehicles);
* the serve process's CPU use from ``/proc/<pid>/stat`` (percent of one core).

Usage: ``python tools/bench_mock.py [--vehicles 16] [--speed 10] [--duration-s 10] [--no-fly]``
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import statistics
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion import processes

REPO = Path(__file__).resolve().parents[1]
FIRST_SYSID = 2
PX4_OFFBOARD = 6 << 16
#: Expected wall rates of the default streams (ADSB only while the target is visible).
EXPECTED_HZ = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "GLOBAL_POSITION_INT": 10.0,
    "LOCAL_POSITION_NED": 10.0,
    "OBSTACLE_DISTANCE": 5.0,
    "ADSB_VEHICLE": 5.0,
}


def mission_toml(vehicles: int) -> str:
    """A three-area 120x60 mission with ``vehicles`` trackers in the open area."""
    sysids = list(range(FIRST_SYSID, FIRST_SYSID + vehicles))
    starts = [[2 + 4 * (i // 12), 4 + 5 * (i % 12)] for i in range(vehicles)]
    return f"""
[mission]
name = "bench{vehicles}"
seed = 11
max_steps = 100000

[map]
width = 120
height = 60
cell_m = 5.0
altitude_m = 20.0

[[map.areas]]
kind = "open"
x = [0, 40]

[[map.areas]]
kind = "known"
x = [40, 80]
generator = {{ kind = "rectangles", density = 0.2 }}

[[map.areas]]
kind = "unknown"
x = [80, 120]
generator = {{ kind = "rectangles", density = 0.2 }}

[target]
start = [30, 30]
# Slow, so the chase outlasts the benchmark even at --speed 10.
speed_cells_per_step = 0.1
route = {{ kind = "planned", exit_y = 30 }}

[pursuers]
count = {vehicles}
sysids = {sysids}
starts = {starts}
speed_ratio = 10.0
sensor_range_cells = 6.0
"""


class Listener(asyncio.DatagramProtocol):
    """One vehicle's companion port: counts messages by type, can command and stream."""

    def __init__(self, sysid: int) -> None:
        self.sysid = sysid
        self.rx = mavlink.MAVLink(None)
        self.rx.robust_parsing = True
        self.tx = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=191)
        self.counts: Counter[str] = Counter()
        self.counting = False
        self.vehicle: tuple[str, int] | None = None
        self.transport: asyncio.DatagramTransport | None = None
        self.custom_mode = 0
        self.landed_state = 0
        self.heard = asyncio.Event()

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        self.vehicle = (str(addr[0]), int(addr[1]))
        for msg in self.rx.parse_buffer(data) or []:
            kind = msg.get_type()
            if self.counting:
                self.counts[kind] += 1
            if kind == "HEARTBEAT":
                self.custom_mode = msg.custom_mode
                self.heard.set()
            elif kind == "EXTENDED_SYS_STATE":
                self.landed_state = msg.landed_state

    def send(self, msg: Any) -> None:
        if self.transport is not None and self.vehicle is not None:
            self.transport.sendto(msg.pack(self.tx), self.vehicle)

    def command(self, command: int, *params: float) -> None:
        p = [*params] + [0.0] * (7 - len(params))
        self.send(self.tx.command_long_encode(self.sysid, 1, command, 0, *p))

    def setpoint(self, north_m: float, east_m: float, down_m: float) -> None:
        self.send(
            self.tx.set_position_target_local_ned_encode(
                0, self.sysid, 1, 1, 0x09F8, north_m, east_m, down_m, 0, 0, 0, 0, 0, 0, 0, 0
            )
        )


def _factory(listener: Listener) -> Callable[[], Listener]:
    return lambda: listener


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process, in seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    # Fields after the command: state is index 0, utime is field 14 overall → index 11 here.
    ticks = int(fields[11]) + int(fields[12])
    return ticks / os.sysconf("SC_CLK_TCK")


def read_stats(path: Path) -> dict[str, Any] | None:
    try:
        data: dict[str, Any] = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data


async def fly(
    listeners: list[Listener], starts: list[tuple[int, int]], flavour: str, stop: asyncio.Event
) -> None:
    """Arm, take off and fly every vehicle to a point 10 cells East of its start."""
    for ls in listeners:
        if flavour == "ardupilot":  # takeoff only in GUIDED, to p7
            ls.command(176, 1.0, 4.0)
            ls.command(400, 1.0)
            ls.command(22, 0, 0, 0, 0, 0, 0, 20.0)
        else:
            ls.command(400, 1.0)
            ls.command(22, *([math.nan] * 7))
    t0 = time.monotonic()
    commanded = False
    while not stop.is_set():
        for ls, (x, y) in zip(listeners, starts, strict=True):
            ls.setpoint((y + 0.5) * 5.0, (x + 10.5) * 5.0, -20.0)
        if not commanded and flavour == "px4" and time.monotonic() - t0 > 0.5:
            for ls in listeners:
                ls.command(176, 129.0, 6.0, 0.0)
            commanded = True
        # 50 Hz: PX4's stream rules scale with --speed (at 10x a 50 ms gap is 0.5 s simulated).
        await asyncio.sleep(0.02)


async def bench(args: argparse.Namespace) -> int:
    count = args.vehicles
    socks = processes.bind_udp_range(count)
    first_port = int(socks[0].getsockname()[1])
    base_port = first_port - FIRST_SYSID + 1
    loop = asyncio.get_running_loop()
    listeners = [Listener(FIRST_SYSID + i) for i in range(count)]
    starts = [(2 + 4 * (i // 12), 4 + 5 * (i % 12)) for i in range(count)]
    with tempfile.TemporaryDirectory(prefix="bench_mock_") as tmp:
        mission = Path(tmp) / f"bench{count}.toml"
        mission.write_text(mission_toml(count), encoding="utf-8")
        out = Path(tmp) / "run"
        transports = []
        for ls, s in zip(listeners, socks, strict=True):
            transport, _ = await loop.create_datagram_endpoint(_factory(ls), sock=s)
            transports.append(transport)
        cmd = [
            sys.executable, "-m", "sitl_mock", "serve", str(mission),
            "--speed", str(args.speed), "--rate-hz", str(args.rate_hz),
            "--flavour", args.flavour, "--base-port", str(base_port), "--out", str(out),
            "--target-starts", "immediately", "--grace-s", "0",
        ]  # fmt: skip
        proc = await asyncio.create_subprocess_exec(
            *cmd, cwd=REPO, stdout=asyncio.subprocess.DEVNULL
        )
        stop = asyncio.Event()
        try:
            await asyncio.wait_for(
                asyncio.gather(*(ls.heard.wait() for ls in listeners)), timeout=15
            )
            async with asyncio.TaskGroup() as tg:
                if args.fly:
                    tg.create_task(fly(listeners, starts, args.flavour, stop))
                await asyncio.sleep(args.warmup_s)
                stats_path = out / "serve_stats.json"
                before = read_stats(stats_path)
                cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
                for ls in listeners:
                    ls.counting = True
                await asyncio.sleep(args.duration_s)
                for ls in listeners:
                    ls.counting = False
                cpu1, wall1 = cpu_seconds(proc.pid), time.monotonic()
                await asyncio.sleep(1.1)  # let the next serve_stats.json land
                after = read_stats(stats_path)
                stop.set()
        finally:
            stop.set()
            await processes.stop_async(proc)
            for t in transports:
                t.close()
        final = read_stats(out / "serve_stats.json")
    window = wall1 - wall0
    print(
        f"sitl-mock serve bench: {count} vehicles, {args.flavour}, speed {args.speed:g}, "
        f"rate {args.rate_hz:g} Hz simulated (target loop {args.rate_hz * args.speed:g} Hz), "
        f"{'flying' if args.fly else 'on the ground'}, window {window:.1f} s"
    )
    if before and after:
        dt = after["wall_s"] - before["wall_s"]
        loop_hz = (after["iterations"] - before["iterations"]) / dt
        speed = (after["sim_s"] - before["sim_s"]) / dt
        print(
            f"world loop: {loop_hz:.1f} Hz achieved of {after['target_loop_hz']:g} Hz "
            f"({100 * loop_hz / after['target_loop_hz']:.0f} %), effective speed {speed:.2f}x, "
            f"overruns {after['overruns']}"
        )
    print(f"serve process CPU: {100 * (cpu1 - cpu0) / window:.1f} % of one core")
    if final:
        in_air = sum(1 for ls in listeners if ls.landed_state == 2)
        offboard = sum(1 for ls in listeners if ls.custom_mode == PX4_OFFBOARD)
        accepted = [v["accepted_setpoints"] for v in final["vehicles"].values()]
        rejected = sum(v["rejected_setpoints"] for v in final["vehicles"].values())
        bad = sum(v["bad_datagrams"] for v in final["vehicles"].values())
        print(
            f"vehicles in air {in_air}/{count}, in OFFBOARD {offboard}/{count}; setpoints "
            f"accepted per vehicle min {min(accepted)}, rejected {rejected}, bad datagrams {bad}"
        )
    print()
    print(f"{'message':<22}{'expected Hz':>12}{'min Hz':>10}{'median Hz':>11}{'total/s':>10}")
    kinds = sorted(
        {k for ls in listeners for k in ls.counts}, key=lambda k: (k not in EXPECTED_HZ, k)
    )
    total = 0.0
    for kind in kinds:
        rates = [ls.counts[kind] / window for ls in listeners]
        total += sum(rates)
        expected = EXPECTED_HZ.get(kind)
        exp_text = f"{expected:g}" if expected is not None else "-"
        print(
            f"{kind:<22}{exp_text:>12}{min(rates):>10.2f}{statistics.median(rates):>11.2f}"
            f"{sum(rates):>10.1f}"
        )
    print(f"{'all':<22}{'':>12}{'':>10}{'':>11}{total:>10.1f}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, default=16)
    parser.add_argument("--speed", type=float, default=10.0)
    parser.add_argument("--rate-hz", type=float, default=50.0)
    parser.add_argument("--duration-s", type=float, default=10.0)
    parser.add_argument("--warmup-s", type=float, default=2.0)
    parser.add_argument("--flavour", choices=["px4", "ardupilot"], default="px4")
    parser.add_argument(
        "--fly", action=argparse.BooleanOptionalAction, default=True,
        help="arm, take off and fly every vehicle in OFFBOARD during the measurement",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if not 1 <= args.vehicles <= 64:
        parser.error("--vehicles must be 1..64")
    return asyncio.run(bench(args))


if __name__ == "__main__":
    sys.exit(main())
