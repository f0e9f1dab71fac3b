"""A spoofer on an unsigned link, against a real companion process, `sitl-mock serve` and UDP.

Mid-chase, a second socket speaks to the companion's port with the autopilot's own ids (20
HEARTBEATs claiming Hold, 20 position reports) and as a ground station steering the vehicle (5
setpoints). The companion must fly on to the capture, never answer the spoofer, say once that
there is another setpoint source, and count exactly what was injected.
"""

from __future__ import annotations

import json
import socket
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.mavlink_facts import Flavour, FlightMode, custom_mode_for
from tests.companion.live import (
    MISSIONS,
    broker,
    free_udp_base,
    serve,
    start_companion,
    wait_for_progress,
)

pytestmark = pytest.mark.integration

SPOOFED_HEARTBEATS = 20
SPOOFED_POSITIONS = 20
FOREIGN_SETPOINTS = 5


def _spoof(companion_port: int) -> socket.socket:
    """Send the attack from one socket of its own (another port than the vehicle's)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    to = ("127.0.0.1", companion_port)
    autopilot = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    hold = custom_mode_for(Flavour.PX4, FlightMode.HOLD)
    for k in range(SPOOFED_HEARTBEATS):
        sock.sendto(autopilot.heartbeat_encode(2, 12, 129, hold, 4).pack(autopilot), to)
        if k < SPOOFED_POSITIONS:
            position = autopilot.local_position_ned_encode(0, 900.0, 900.0, -20.0, 0, 0, 0)
            sock.sendto(position.pack(autopilot), to)
        if k < FOREIGN_SETPOINTS:
            setpoint = gcs.set_position_target_local_ned_encode(
                0, 2, 1, 1, 0b110111111000, 0.0, 0.0, -20.0, 0, 0, 0, 0, 0, 0, 0, 0
            )
            sock.sendto(setpoint.pack(gcs), to)
        time.sleep(0.05)  # 20 Hz for a second, as in the attack that used to abort
    return sock


def test_a_spoofer_on_another_port_is_counted_and_never_obeyed(tmp_path: Path) -> None:
    mission = MISSIONS / "open_field.toml"
    base = free_udp_base(1)
    with (
        broker("amqtt", tmp_path) as broker_url,
        serve(mission, base, tmp_path / "mock", 4.0),
    ):
        proc = start_companion(mission, 2, base, broker_url, tmp_path / "run", 4.0, "--insecure")
        try:
            wait_for_progress(proc, "tracking with")
            spoofer = _spoof(base + 1)
            _, stderr = proc.communicate(timeout=120)
        finally:
            if proc.poll() is None:
                proc.kill()
    spoofer.setblocking(False)
    with pytest.raises(BlockingIOError):
        spoofer.recv(4096)  # the companion never replied to the spoofer
    spoofer.close()
    assert proc.returncode == 0, stderr[-2000:]
    assert stderr.count("another setpoint source: sysid 255 compid 190") == 1
    result = json.loads((tmp_path / "run" / "result.json").read_text())
    assert result["outcome"] == "caught"
    drops = result["options"]["link_drops"]
    assert drops["foreign_source"] == SPOOFED_HEARTBEATS + SPOOFED_POSITIONS
    assert drops["foreign_setpoint"] == FOREIGN_SETPOINTS
    assert result["options"]["reason"] == ""
