"""`sitl-mock run`: broker + mock + one companion process per tracker, judged from the truth."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sitl_mock.check import check_run
from tests.companion.live import assert_fleet_coordinated, assert_replays_identically

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.integration
def test_run_flies_a_mission_and_writes_a_truth_result(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "sitl_mock",
            "run",
            str(ROOT / "mission_configs" / "open_field.toml"),
            "--speed",
            "5",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=150,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "open_field: caught" in proc.stdout
    result = json.loads((out / "result.json").read_text())
    assert result["mode"] == "live"
    assert result["outcome"] == "caught"
    assert result["options"]["source"] == "sitl-mock truth.jsonl"
    assert len(result["uavs"]["2"]["track"]) == result["steps"] + 1
    assert result["clairvoyant_bound_steps"] <= result["caught_step"]
    assert (out / "trajectories.png").stat().st_size > 10_000
    companion = json.loads((out / "uav2" / "result.json").read_text())
    assert companion["outcome"] == "caught"
    assert (out / "uav2" / "uav2.tlog").stat().st_size > 1000
    # What only the companion knew reaches the top level.
    assert result["uavs"]["2"]["planner_ticks"] == companion["uavs"]["2"]["planner_ticks"] != {}
    report = check_run(out)
    assert report.passed, [c.line() for c in report.checks]
    assert_replays_identically(out)  # every companion of the harness run
    # signed by default, with a fresh key of the run's own, gone with the run: no key is left
    # in the run folder nor in the temporary folder it lived in
    assert "mavlink: signed (" in proc.stderr
    key_file = Path(proc.stderr.split("mavlink: signed (", 1)[1].split(")", 1)[0])
    assert key_file.name == "mavlink.key"
    assert not key_file.exists()
    assert not list(out.rglob("*.key"))
    # the embedded broker admits only the fleet's users, with passwords made for the run
    assert "(fleet users only, pid" in proc.stderr
    assert not key_file.parent.exists()
    assert not list(out.rglob("broker-*"))
    stats = json.loads((out / "mock" / "serve_stats.json").read_text())["vehicles"]["2"]
    assert stats["signature_rejected"] == 0
    assert_every_packet_signed(out / "uav2" / "uav2.tlog")


def assert_every_packet_signed(tlog_path: Path) -> None:
    """Every record's packet has the signed flag (records: 8-byte stamp + MAVLink 2 packet)."""
    tlog, i = tlog_path.read_bytes(), 0
    assert tlog
    while i < len(tlog):
        flags, length = tlog[i + 10], tlog[i + 9]
        assert flags & 1, f"unsigned packet in {tlog_path.name} at {i}"
        i += 8 + 12 + length + 13


@pytest.mark.integration
def test_run_insecure_contradicts_a_key_file(tmp_path: Path) -> None:
    key_file = tmp_path / "fleet.key"
    key_file.write_text("a passphrase\n")
    proc = subprocess.run(
        [sys.executable, "-m", "sitl_mock", "run", "open_field", "--insecure",
         "--signing-key-file", str(key_file), "--out", str(tmp_path / "run")],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.strip() == "error: sitl-mock run: --insecure: contradicts --signing-key-file"
    assert not (tmp_path / "run").exists()


@pytest.mark.integration
def test_run_config_error_exits_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[mission]\nname = 'x'\n")
    proc = subprocess.run(
        [sys.executable, "-m", "sitl_mock", "run", str(bad)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"error: {bad}: map: ")
    assert "Traceback" not in proc.stderr


@pytest.mark.integration
def test_run_signs_every_link_with_one_key_file(tmp_path: Path) -> None:
    """A signed fleet of three on the embedded broker: every link signed with one key file, and
    the trackers coordinate over amqtt under its ACL."""
    key_file = tmp_path / "fleet.key"
    key_file.write_text("ab" * 32 + "\n")  # 64 hex digits: the key itself
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable, "-m", "sitl_mock", "run", "open_3uav", "--speed", "8",
            "--param=COM_OF_LOSS_T=8",  # 1 s of wall time, as tests/companion/live.py says
            "--signing-key-file", str(key_file), "--no-plot", "--out", str(out),
        ],
        capture_output=True, text=True, timeout=150, check=False, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "caught" in proc.stdout
    # three users, each writing only its own subtree under the broker's ACL, still hear each other
    assert "(fleet users only, pid" in proc.stderr
    vehicles = json.loads((out / "mock" / "serve_stats.json").read_text())["vehicles"]
    assert set(vehicles) == {"2", "3", "4"}
    for stats in vehicles.values():
        assert stats["accepted_setpoints"] > 0
        assert stats["signature_rejected"] == 0
    for s in (2, 3, 4):
        assert_every_packet_signed(out / f"uav{s}" / f"uav{s}.tlog")
    assert not (out / "mavlink.key").exists()  # the given key is used, none is made
    # the fleet on the embedded amqtt broker (mosquitto: tests/companion/test_live_flight.py)
    assert_fleet_coordinated({s: out / f"uav{s}" for s in (2, 3, 4)}, out / "mock")
    for s in (2, 3, 4):
        assert check_run(out / f"uav{s}").passed
    assert_replays_identically(out)
