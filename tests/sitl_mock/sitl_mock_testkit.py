"""Shared helpers for the sitl_mock tests: free ports, small missions, an in-process server.

(A uniquely named module rather than conftest.py, so test files can import it by name.)
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import AsyncIterator
from pathlib import Path

from sitl_mock.serve import ServeConfig, Server

REPO = Path(__file__).resolve().parents[2]
MISSIONS = REPO / "mission_configs"

#: A small mission with a wall in a known area, for fast tests: 30x20 cells of 5 m, one tracker
#: (sysid 2) at cell (2, 10), the target at (10, 10) flying East along y = 10.
SMALL_MISSION = """
[mission]
name = "small"
seed = 3
max_steps = {max_steps}

[map]
width = 30
height = 20
cell_m = 5.0
altitude_m = 10.0

[[map.areas]]
kind = "open"
x = [0, 10]

[[map.areas]]
kind = "known"
x = [10, 30]
cells = [[15, 2], [15, 3], [15, 4], [16, 2], [20, 15]]

[target]
start = [10, 10]
speed_cells_per_step = {target_speed}
route = {{ kind = "waypoints", waypoints = {waypoints} }}

[pursuers]
count = {count}
sysids = {sysids}
starts = {starts}
speed_ratio = 1.5
sensor_range_cells = 6.0
"""


def write_small_mission(
    tmp_path: Path,
    *,
    count: int = 1,
    max_steps: int = 500,
    target_speed: float = 0.5,
    name: str = "small.toml",
    waypoints: list[list[int]] | None = None,
) -> Path:
    sysids = list(range(2, 2 + count))
    starts = [[2, 2 + 2 * i] for i in range(count)]
    text = SMALL_MISSION.format(
        max_steps=max_steps,
        target_speed=target_speed,
        count=count,
        sysids=sysids,
        starts=starts,
        waypoints=waypoints or [[29, 10]],
    )
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@contextlib.asynccontextmanager
async def running_server(config: ServeConfig) -> AsyncIterator[Server]:
    """Run a Server in the background of the test's loop; stop it on exit."""
    async with Server(config, install_signal_handlers=False) as server, asyncio.TaskGroup() as tg:
        task = tg.create_task(server.run())
        try:
            yield server
        finally:
            server.stop.set()
        await task
