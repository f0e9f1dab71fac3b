"""MavlinkLink over a serial device: a pseudo-terminal pair plays the flight controller's UART."""

from __future__ import annotations

import asyncio
import contextlib
import os
import sys
from collections.abc import AsyncIterator, Iterator
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from companion.adapters.mavlink_link import MavlinkLink
from companion.errors import ConfigError, LinkError, LinkLost
from companion.mavlink_facts import Flavour
from companion.protocol.mavlink_session import LinkStatusChanged

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(sys.platform == "win32", reason="serial links need POSIX terminals"),
]

SYSID = 2
# Every byte a cooked terminal would rewrite or swallow: CR, LF, XON, XOFF, ^C, ^Z, DEL.
NASTY_CUSTOM_MODE = int.from_bytes(bytes([0x0D, 0x0A, 0x11, 0x13]), "little")
NASTY_MSG_TEXT = "\r\n\x11\x13\x03\x1a\x7f end"


class PtyAutopilot:
    """The vehicle end of a pty: pymavlink encodes and parses, the companion owns the other end."""

    def __init__(self, master_fd: int) -> None:
        self.fd = master_fd
        self.mav = mavlink.MAVLink(None, srcSystem=SYSID, srcComponent=1)
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self.received: list[Any] = []

    def send(self, msg: Any) -> None:
        os.write(self.fd, msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256

    def heartbeat(self, custom_mode: int = NASTY_CUSTOM_MODE) -> None:
        self.send(
            self.mav.heartbeat_encode(
                mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 1, custom_mode, 3
            )
        )

    def poll(self) -> None:
        with contextlib.suppress(BlockingIOError):
            while chunk := os.read(self.fd, 4096):
                self.received.extend(self._parser.parse_buffer(chunk) or [])

    async def wait_for(self, msg_type: str, timeout_s: float = 3.0) -> Any:
        async with asyncio.timeout(timeout_s):
            while True:
                self.poll()
                for msg in self.received:
                    if msg.get_type() == msg_type:
                        self.received.remove(msg)
                        return msg
                await asyncio.sleep(0.01)


@pytest.fixture
def pty_pair() -> Iterator[tuple[int, str]]:
    master, slave = os.openpty()
    name = os.ttyname(slave)
    os.close(slave)  # the link opens the device by name, as it would /dev/ttyACM0
    os.set_blocking(master, False)
    try:
        yield master, name
    finally:
        with contextlib.suppress(OSError):
            os.close(master)


@contextlib.asynccontextmanager
async def serial_link(device: str, tmp_path: Path) -> AsyncIterator[MavlinkLink]:
    async with MavlinkLink(
        f"serial:{device}:57600",
        SYSID,
        tlog_path=tmp_path / "serial.tlog",
        heartbeat_period_s=0.05,
        link_timeout_s=1.0,
    ) as link:
        yield link


@pytest.mark.asyncio
async def test_heartbeats_and_a_command_cross_a_raw_serial_line(
    pty_pair: tuple[int, str], tmp_path: Path
) -> None:
    master, device = pty_pair
    vehicle = PtyAutopilot(master)
    async with serial_link(device, tmp_path) as link:
        vehicle.heartbeat()
        state = await link.wait_heartbeat(timeout_s=3)
        assert state.flavour is Flavour.PX4
        # the line is raw: CR/LF/XON/XOFF bytes inside packets arrive unchanged
        assert state.custom_mode == NASTY_CUSTOM_MODE
        ours = await vehicle.wait_for("HEARTBEAT")
        assert (ours.get_srcSystem(), ours.get_srcComponent(), ours.type) == (SYSID, 191, 18)

        async def autopilot_acks() -> None:
            command = await vehicle.wait_for("COMMAND_LONG")
            assert (command.command, command.param1) == (400, 1.0)
            vehicle.send(
                vehicle.mav.command_ack_encode(400, mavlink.MAV_RESULT_ACCEPTED, 0, 0, SYSID, 191)
            )

        async with asyncio.TaskGroup() as tg:
            tg.create_task(autopilot_acks())
            done = await link.arm()
        assert done.result == mavlink.MAV_RESULT_ACCEPTED
        vehicle.send(vehicle.mav.statustext_encode(4, NASTY_MSG_TEXT.encode()))
        async with asyncio.timeout(3):
            while link.state.last_statustext is None:  # noqa: ASYNC110
                await asyncio.sleep(0.01)
        assert link.state.last_statustext == NASTY_MSG_TEXT
        assert link.drops.total() == 0
    # the tlog holds both directions, as on UDP
    log = mavutil.mavlink_connection(str(tmp_path / "serial.tlog"))
    seen: set[tuple[str, int]] = set()
    try:
        while (msg := log.recv_match()) is not None:
            seen.add((msg.get_type(), msg.get_srcComponent()))
    finally:
        log.close()
    assert {("HEARTBEAT", 1), ("HEARTBEAT", 191), ("COMMAND_LONG", 191)} <= seen
    assert ("COMMAND_ACK", 1) in seen


@pytest.mark.asyncio
async def test_an_unplugged_device_is_a_lost_link_at_once(
    pty_pair: tuple[int, str], tmp_path: Path
) -> None:
    master, device = pty_pair
    vehicle = PtyAutopilot(master)
    async with serial_link(device, tmp_path) as link:
        vehicle.heartbeat()
        await link.wait_heartbeat(timeout_s=3)
        events = link.events()
        os.close(master)  # the USB cable comes out
        async with asyncio.timeout(0.8):  # sooner than the 1 s heartbeat timeout
            while (event := await anext(events)) != LinkStatusChanged(False, event.time_s):
                pass
        with pytest.raises(LinkLost, match="serial device"):
            link.raise_if_lost()
        assert not link.state.link_alive


@pytest.mark.asyncio
async def test_a_missing_device_is_a_link_error_naming_it(tmp_path: Path) -> None:
    device = str(tmp_path / "ttyNOPE")
    with pytest.raises(LinkError, match="ttyNOPE"):
        async with serial_link(device, tmp_path):
            pass


@pytest.mark.asyncio
async def test_a_file_that_is_not_a_terminal_is_refused(tmp_path: Path) -> None:
    plain = tmp_path / "not-a-tty"
    plain.write_bytes(b"")
    with pytest.raises(LinkError, match="not-a-tty"):
        async with serial_link(str(plain), tmp_path):
            pass


@pytest.mark.parametrize(
    "url",
    [
        pytest.param("serial:/dev/ttyACM0:12345", id="odd-baud"),
        pytest.param("serial:/dev/ttyACM0:0", id="zero-baud"),
    ],
)
def test_a_baud_rate_the_platform_lacks_is_a_config_error(url: str) -> None:
    with pytest.raises(ConfigError) as info:
        MavlinkLink(url, SYSID)
    assert (info.value.source, info.value.key) == ("connect", "url")
