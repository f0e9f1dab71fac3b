"""What every legacy example needs: the connection, simulated sleeps, and checks that fail in one line.

Runs under the legacy interpreter (mavsdk<4, the gRPC ``System()`` API) beside
``mavsdk_legacy_examples.py``, so it imports nothing from uavtrack or pytest. Telemetry in the
legacy API is streams only; ``first`` and ``until`` read them as the examples' ``async for ...:
break`` loops do.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import socket
import warnings
from collections.abc import AsyncGenerator, AsyncIterator, Awaitable, Callable
from dataclasses import dataclass
from typing import Any, TypeVar

# mavsdk 3.17.4 warns at import that the gRPC wrapper lives on as mavsdk-grpc; the code under
# test is what `pip install 'mavsdk<4'` users run, so the notice is noise on our stderr.
with warnings.catch_warnings():
    warnings.simplefilter("ignore", FutureWarning)
    from mavsdk import System
    from mavsdk.telemetry import Position

T = TypeVar("T")

PX4 = "px4"
ARDUPILOT = "ardupilot"
METRES_PER_DEG_LAT = 111_195.0


class Mismatch(Exception):
    """What the example would have printed differs from what PX4 SITL would show."""


def check(ok: bool, what: str) -> None:
    if not ok:
        raise Mismatch(what)


def near(value: float, expected: float, tol: float, what: str) -> None:
    if not (math.isfinite(value) and abs(value - expected) <= tol):
        raise Mismatch(f"{what}: {value:.3f}, expected {expected:.3f} ± {tol}")


async def first(stream: AsyncGenerator[T, None]) -> T:
    """The examples' ``async for x in stream: break``: the next value of a subscription."""
    async with contextlib.aclosing(stream):
        async for value in stream:
            return value
    raise Mismatch("a telemetry stream ended")


async def until(
    what: str, stream: AsyncGenerator[T, None], ok: Callable[[T], bool], timeout_s: float = 10.0
) -> T:
    """The first value of a subscription that passes ``ok``, within ``timeout_s`` wall seconds."""
    try:
        async with asyncio.timeout(timeout_s), contextlib.aclosing(stream):
            async for value in stream:
                if ok(value):
                    return value
    except TimeoutError:
        raise Mismatch(f"timed out waiting for {what}") from None
    raise Mismatch(f"the stream ended before {what}")


async def poll(what: str, ok: Callable[[], Awaitable[bool]], timeout_s: float = 10.0) -> None:
    """Ask ``ok()`` every 50 ms until it holds, within ``timeout_s`` wall seconds."""
    try:
        async with asyncio.timeout(timeout_s):
            while True:
                if await ok():
                    return
                await asyncio.sleep(0.05)
    except TimeoutError:
        raise Mismatch(f"timed out waiting for {what}") from None


async def within(what: str, task: Awaitable[T], timeout_s: float = 10.0) -> T:
    try:
        async with asyncio.timeout(timeout_s):
            return await task
    except TimeoutError:
        raise Mismatch(f"timed out waiting for {what}") from None


async def collect(stream: AsyncGenerator[T, None], into: list[T]) -> None:
    """An example's printing task: what it would print, kept for the checks."""
    async with contextlib.aclosing(stream):
        async for value in stream:
            into.append(value)


@contextlib.asynccontextmanager
async def printing(stream: AsyncGenerator[T, None]) -> AsyncIterator[list[T]]:
    """An example's printing task, for as long as the block runs."""
    printed: list[T] = []
    async with asyncio.TaskGroup() as tg:
        task = tg.create_task(collect(stream, printed))
        try:
            yield printed
        finally:
            task.cancel()


async def observe_is_in_air(drone: Any) -> None:
    """The examples' termination task: returns once the drone has been in the air and landed."""
    was_in_air = False
    stream = drone.telemetry.in_air()
    async with contextlib.aclosing(stream):
        async for is_in_air in stream:
            was_in_air = was_in_air or is_in_air
            if was_in_air and not is_in_air:
                return


def free_tcp_port() -> int:
    """A port for this example's own mavsdk_server (the examples' default 50051 would be shared).

    Only for a manual run: the test passes ``--grpc-port``. This one comes from the kernel's
    ephemeral range and is free only until the socket closes, and mavsdk_server's gRPC listens
    with SO_REUSEPORT, so two servers on one drawn port share it silently and an example's
    client may reach the other lane's vehicle (two CI runs failed so: a goto never arrived).
    """
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Run:
    """One example's drone and what it needs to know about the world it flies in."""

    drone: Any  # mavsdk.System: the legacy package ships no type hints
    flavour: str
    speed: float
    target_icao: int

    @property
    def px4(self) -> bool:
        return self.flavour == PX4

    async def sleep(self, example_s: float) -> None:
        """One of the example's ``asyncio.sleep``: the same simulated time."""
        await asyncio.sleep(example_s / self.speed)

    async def midway(self, example_s: float, read: Callable[[], Awaitable[T]]) -> tuple[T, float]:
        """The example's sleep, with ``read()`` taken half-way through it.

        Returns what was read and when, in simulated seconds since the call: a fresh
        subscription's first value is the next message, sent when it arrives, but waiting for it
        takes up to a stream period (``speed`` times as much simulated time).
        """
        loop = asyncio.get_running_loop()
        start_s = loop.time()

        async def later() -> tuple[T, float]:
            await self.sleep(example_s / 2)
            value = await read()
            return value, (loop.time() - start_s) * self.speed

        async with asyncio.TaskGroup() as tg:
            sample = tg.create_task(later())
            await self.sleep(example_s)
        return sample.result()

    async def connected(self) -> None:
        """The examples' ``async for state in drone.core.connection_state()`` loop."""
        await until("the connection", self.drone.core.connection_state(), lambda s: s.is_connected)

    async def healthy(self) -> None:
        """The examples' ``is_global_position_ok and is_home_position_ok`` loop."""
        await until(
            "global position and home OK",
            self.drone.telemetry.health(),
            lambda h: bool(h.is_global_position_ok and h.is_home_position_ok),
        )

    async def landed_and_disarmed(self, timeout_s: float = 10.0) -> None:
        """Both read at once: each comes about once a wall second (EXTENDED_SYS_STATE, HEARTBEAT)."""
        tel = self.drone.telemetry
        async with asyncio.TaskGroup() as tg:
            tg.create_task(until("landed", tel.in_air(), lambda in_air: not in_air, timeout_s))
            tg.create_task(until("disarmed", tel.armed(), lambda armed: not armed, timeout_s))

    async def mode_becomes(self, mode: Any, timeout_s: float = 10.0) -> None:
        await until(
            f"flight mode {mode}", self.drone.telemetry.flight_mode(), mode.__eq__, timeout_s
        )

    async def ned(self) -> tuple[float, float, float]:
        """Where telemetry has the vehicle: north and east of home, height above it (m)."""
        p = (await first(self.drone.telemetry.position_velocity_ned())).position
        return (p.north_m, p.east_m, -p.down_m)

    async def distance_to_m(self, lat: float, lon: float) -> float:
        return distance_m(await first(self.drone.telemetry.position()), lat, lon)

    async def reach(
        self, what: str, ok: Callable[[Position], bool], timeout_s: float = 10.0
    ) -> list[Position]:
        """Wait for a position reading that passes ``ok``, on one subscription.

        Polling with a fresh subscription per reading races in mavsdk_server: it keeps one
        callback per stream (MAVSDK-Python issues #60 and #380), so the late cancellation of one
        subscription can remove the callback the next one just set, and that one never yields
        (seen on a loaded box: "timed out waiting for the goto location" with the vehicle
        there). Returns the readings, for the error message.
        """
        seen: list[Position] = []
        with contextlib.suppress(TimeoutError):  # the message below says what was seen
            async with (
                asyncio.timeout(timeout_s),
                contextlib.aclosing(self.drone.telemetry.position()) as stream,
            ):
                async for p in stream:
                    seen.append(p)
                    if ok(p):
                        return seen
        last = seen[-1] if seen else None
        where = "no reading" if last is None else f"last at {last.relative_altitude_m:.2f} m up"
        raise Mismatch(f"timed out waiting for {what} ({len(seen)} readings, {where})")


def distance_m(p: Position, lat: float, lon: float) -> float:
    """Horizontal metres from a position reading to a point (flat earth, short range)."""
    north = (p.latitude_deg - lat) * METRES_PER_DEG_LAT
    east = (p.longitude_deg - lon) * METRES_PER_DEG_LAT * math.cos(math.radians(lat))
    return math.hypot(north, east)


@contextlib.asynccontextmanager
async def connect(
    port: int, flavour: str, speed: float, target_icao: int, grpc_port: int | None = None
) -> AsyncIterator[Run]:
    """``System()`` and ``connect()`` as the examples do, on the mock vehicle's port, with the
    mavsdk_server's gRPC on ``grpc_port`` (or ``free_tcp_port()``)."""
    drone = System(port=free_tcp_port() if grpc_port is None else grpc_port)
    try:
        await drone.connect(system_address=f"udpin://0.0.0.0:{port}")
        yield Run(drone, flavour, speed, target_icao)
    finally:
        # System has no public close, and its atexit hook runs only after the interpreter has
        # joined the thread that reads the server's output, which ends with the server.
        drone._stop_mavsdk_server()
