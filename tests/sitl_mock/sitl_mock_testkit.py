"""Shared helpers for the sitl_mock tests: small missions, an in-process server, a MAVLink client.

(A uniquely named module rather than conftest.py, so test files can import it by name.)
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Callable
from pathlib import Path
from typing import Any

from companion.mavlink_facts import Flavour
from companion.processes import free_udp_port as free_udp_port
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


class MavClient(asyncio.DatagramProtocol):
    """A pymavlink 'companion' on an asyncio UDP socket: sysid 2, compid 191 by default."""

    def __init__(self, sysid: int = 2, compid: int = 191) -> None:
        from pymavlink.dialects.v20 import common as mavlink

        self.mavlink = mavlink
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._rx = mavlink.MAVLink(None)
        self._rx.robust_parsing = True
        self.messages: list[Any] = []
        self._new = asyncio.Event()
        self.transport: asyncio.DatagramTransport | None = None
        self.vehicle: tuple[str, int] | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        self.vehicle = (str(addr[0]), int(addr[1]))
        for msg in self._rx.parse_buffer(data) or []:
            self.messages.append(msg)
        self._new.set()

    @classmethod
    @contextlib.asynccontextmanager
    async def listening(cls, port: int, **kwargs: int) -> AsyncIterator[MavClient]:
        loop = asyncio.get_running_loop()
        client = cls(**kwargs)
        transport, _ = await loop.create_datagram_endpoint(
            lambda: client, local_addr=("127.0.0.1", port)
        )
        try:
            yield client
        finally:
            transport.close()

    def send(self, msg: Any, to: tuple[str, int] | None = None) -> None:
        assert self.transport is not None
        target = to or self.vehicle
        assert target is not None, "no vehicle address yet"
        self.transport.sendto(msg.pack(self.mav), target)

    async def wait_for(
        self,
        msg_type: str,
        predicate: Callable[[Any], bool] = lambda m: True,
        timeout_s: float = 5.0,
        since: int = 0,
    ) -> Any:
        """The first message of a type (at index >= since) matching a predicate."""
        loop = asyncio.get_running_loop()
        end = loop.time() + timeout_s
        index = since
        while True:
            while index < len(self.messages):
                msg = self.messages[index]
                index += 1
                if msg.get_type() == msg_type and predicate(msg):
                    return msg
            remaining = end - loop.time()
            if remaining <= 0:
                raise AssertionError(f"no {msg_type} matching within {timeout_s} s")
            self._new.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._new.wait(), remaining)

    def mark(self) -> int:
        return len(self.messages)

    async def command(self, command: int, *params: float, timeout_s: float = 3.0) -> int:
        p = [*params] + [0.0] * (7 - len(params))
        since = self.mark()
        self.send(self.mav.command_long_encode(2, 1, command, 0, *p))
        ack = await self.wait_for(
            "COMMAND_ACK", lambda m: m.command == command, timeout_s, since=since
        )
        return int(ack.result)


#: MAVSDK-Python's examples (the ``examples/`` folder of mavlink/MAVSDK-Python) that the mock
#: flies, as test_mock_mavsdk_examples.py (mavsdk 4) and test_mock_mavsdk_legacy.py (mavsdk<4)
#: run them: at this speed, on the bundled mission ``single`` (sysid 1, PX4 SITL's home).
MAVSDK_EXAMPLES_SPEED = 10.0
MAVSDK_EXAMPLES = (
    "takeoff_and_land",
    "telemetry_takeoff_and_land",
    "telemetry_flight_mode",
    "telemetry_is_armed_is_in_air",
    "all_params",
    "firmware_version",
    "offboard_position_ned",
    "offboard_velocity_ned",
    "offboard_position_velocity_ned",
    "offboard_velocity_body",
    "goto",
    "mission",
    "geofence",
    "do_orbit",
    "failure_injection",
    "follow_me_example",
    "transponder",
)
#: The examples that apply to ArduCopter, or have an ArduPilot equivalent.
MAVSDK_ARDUPILOT_EXAMPLES = (
    "takeoff_and_land",
    "telemetry_takeoff_and_land",
    "telemetry_flight_mode",
    "telemetry_is_armed_is_in_air",
    "all_params",
    "firmware_version",
    "offboard_velocity_ned",
    "offboard_velocity_body",
    "goto",
    "mission",
    "geofence",
    "transponder",
)


def mavsdk_example_config(out_dir: Path, flavour: Flavour, port: int) -> ServeConfig:
    """The mock a MAVSDK example flies: sysid 1 sending to ``port``, as PX4 SITL to 14540."""
    return ServeConfig(
        mission_path=MISSIONS / "single.toml",
        speed=MAVSDK_EXAMPLES_SPEED,
        flavour=flavour,
        base_port=port,
        out_dir=out_dir,
        grace_s=0.2,
        local_origin="home",  # as PX4's and ArduPilot's EKF put it: NED (0, 0, 0) is home
    )
