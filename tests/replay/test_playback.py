"""Playback to a ground station's port: what a pymavlink and a MAVSDK client receive, at what
pace, and what a damaged tlog still plays."""

from __future__ import annotations

import asyncio
import math
import socket
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from companion.adapters.tlog import read_tlog
from replay.cli import main
from replay.playback import Sink, play
from replay.run_folder import tlog_paths
from tests.replay.foreign_tlog import LAT0_DEGE7, write_foreign_tlog

SPEED = 20.0


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


class Receiver:
    """A pymavlink GCS on ``udpin``: every message with the monotonic time it arrived."""

    def __init__(self) -> None:
        self.port = _free_udp_port()
        self.link: Any = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}")
        self.got: list[tuple[float, Any]] = []
        # One packet through first: pymavlink's first parse is slow, and packets queued behind
        # it would arrive in a burst.
        probe = mavutil.mavlink.MAVLink(None, srcSystem=9).heartbeat_encode(6, 8, 0, 0, 0)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(
                probe.pack(mavutil.mavlink.MAVLink(None, srcSystem=9)), ("127.0.0.1", self.port)
            )
        assert self.link.recv_match(type="HEARTBEAT", blocking=True, timeout=5) is not None

    def receive_until_quiet(self, quiet_s: float = 1.0) -> None:
        while True:
            msg = self.link.recv_match(blocking=True, timeout=quiet_s)
            if msg is None:
                return
            self.got.append((time.monotonic(), msg))

    def of(self, kind: str) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in self.got if m.get_type() == kind]

    def close(self) -> None:
        self.link.close()


def _play_in_thread(
    paths: list[Path], port: int, **options: Any
) -> tuple[threading.Thread, list[Any]]:
    sink = Sink(f"udpout:127.0.0.1:{port}")
    result: list[Any] = []

    def run() -> None:
        try:
            result.append(play(paths, sink.send, **options))
        finally:
            sink.close()

    thread = threading.Thread(target=run)
    thread.start()
    return thread, result


@pytest.fixture
def foreign(tmp_path: Path) -> Path:
    path = tmp_path / "px4.tlog"
    write_foreign_tlog(path, seconds=20.0)
    return path


def test_pymavlink_receives_a_foreign_tlog_at_the_requested_speed(foreign: Path) -> None:
    receiver = Receiver()
    try:
        thread, result = _play_in_thread([foreign], receiver.port, speed=SPEED)
        receiver.receive_until_quiet()
        thread.join()
    finally:
        receiver.close()
    positions = receiver.of("GLOBAL_POSITION_INT")
    assert len(positions) == 201
    # The pace, on the receiver's clock against the log's own (time_boot_ms) clock.
    paced = positions
    wall_s = paced[-1][0] - paced[0][0]
    log_s = (paced[-1][1].time_boot_ms - paced[0][1].time_boot_ms) / 1000
    assert log_s / wall_s == pytest.approx(SPEED, rel=0.05)
    assert [m.lat for _, m in positions] == [LAT0_DEGE7 + 90 * i for i in range(201)]
    # Only the vehicle's side, and nothing the dialect does not know.
    assert {m.get_srcSystem() for _, m in receiver.got} == {1}
    stats = result[0]
    assert stats.skipped == {"not from a vehicle": 21, "not understood": 1}
    assert not stats.errors


def test_from_and_to_play_a_window_of_the_log(foreign: Path) -> None:
    receiver = Receiver()
    try:
        thread, _ = _play_in_thread([foreign], receiver.port, speed=SPEED, from_s=5.0, to_s=8.0)
        receiver.receive_until_quiet()
        thread.join()
    finally:
        receiver.close()
    times_ms = [m.time_boot_ms for _, m in receiver.of("GLOBAL_POSITION_INT")]
    assert times_ms[0] == 5000
    assert times_ms[-1] == 7900


def test_a_truncated_tlog_plays_up_to_the_damage_and_names_its_offset(
    foreign: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = foreign.read_bytes()
    cut = foreign.with_name("cut.tlog")
    cut.write_bytes(data[: len(data) // 2 + 3])
    receiver = Receiver()
    try:
        thread, result = _play_in_thread([cut], receiver.port, speed=1000.0)
        receiver.receive_until_quiet(0.5)
        thread.join()
    finally:
        receiver.close()
    stats = result[0]
    (error,) = stats.errors
    assert error.offset < len(data) // 2 + 3 < error.offset + 60
    assert len(receiver.got) == stats.packets > 50
    code = main(
        ["play", str(cut), "--connect", f"udpout:127.0.0.1:{_free_udp_port()}", "--speed", "1000"]
    )
    assert code == 1
    assert f"corrupt record at byte offset {error.offset}" in capsys.readouterr().out


def test_a_fleet_run_folder_plays_every_vehicle_merged_by_time(fleet_run: Path) -> None:
    paths = tlog_paths(fleet_run)
    assert len(paths) == 3
    sent: list[bytes] = []
    stats = play(paths, sent.append, speed=1e6)
    assert stats.packets == len(sent) > 1000
    assert stats.skipped["sent to the vehicle"] > 0
    mav = mavlink.MAVLink(None)
    sources = {mav.decode(bytearray(p)).get_srcSystem() for p in sent}
    assert sources == {2, 3, 4}


@pytest.mark.integration
@pytest.mark.asyncio
async def test_mavsdk_sees_the_recorded_vehicle_move(fleet_run: Path) -> None:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    tlog = fleet_run / "uav2" / "uav2.tlog"
    recorded = {
        (round(m.lat / 1e7, 7), round(m.lon / 1e7, 7))
        for r in read_tlog(tlog)
        if (m := r.message) is not None and m.get_type() == "GLOBAL_POSITION_INT"
    }
    port = _free_udp_port()
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as drone:
        await drone.add_any_connection(f"udpin://127.0.0.1:{port}")
        sink = Sink(f"udpout:127.0.0.1:{port}")
        try:
            playing = asyncio.create_task(asyncio.to_thread(play, [tlog], sink.send, speed=2.0))
            system = await drone.first_autopilot(timeout_s=10)
            assert system is not None
            tel = TelemetryAsync(system)
            seen: list[tuple[float, float]] = []
            async with asyncio.timeout(30):
                while len(set(seen)) < 5:
                    pos = await tel.position()
                    if not math.isnan(pos.latitude_deg):
                        seen.append((round(pos.latitude_deg, 7), round(pos.longitude_deg, 7)))
                    await asyncio.sleep(0.05)
            await playing
        finally:
            sink.close()
    assert len(set(seen)) >= 5
    assert set(seen) <= recorded


def test_a_tcp_endpoint_receives_the_packets_whole(foreign: Path) -> None:
    with socket.create_server(("127.0.0.1", 0)) as server:
        port = server.getsockname()[1]
        sink_box: list[Sink] = []
        thread = threading.Thread(target=lambda: sink_box.append(Sink(f"tcp:127.0.0.1:{port}")))
        thread.start()
        conn, _ = server.accept()
        thread.join()
        sink = sink_box[0]
        stats = play([foreign], sink.send, speed=1e6)
        sink.close()
        data = b""
        with conn:
            while chunk := conn.recv(65536):
                data += chunk
    mav = mavlink.MAVLink(None)
    messages = mav.parse_buffer(data) or []
    assert len(messages) == stats.packets == 222


class VirtualTime:
    """A clock that only sleeping moves: playback pacing without waiting."""

    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += seconds


@pytest.mark.parametrize("pause_s", [0.0, 5.0], ids=["no-pause", "pause-5s"])
def test_playback_holds_at_every_mode_change_and_statustext(
    fleet_run: Path, pause_s: float
) -> None:
    vt = VirtualTime()
    lines: list[str] = []
    stats = play(
        [fleet_run / "uav2" / "uav2.tlog"],
        lambda _packet: None,
        speed=10.0,
        pause_s=pause_s,
        on_event=lines.append,
        clock=vt.now,
        sleep=vt.sleep,
    )
    assert lines == stats.events
    assert any("-> OFFBOARD" in e for e in stats.events)
    assert any("AUTO.LAND" in e for e in stats.events)
    assert stats.first_s is not None
    assert stats.last_s is not None
    logged_s = (stats.last_s - stats.first_s) / 10.0
    assert vt.t == pytest.approx(logged_s + pause_s * len(stats.events), abs=1e-3)
