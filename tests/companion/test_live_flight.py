"""The companion as a real OS process: against `sitl-mock serve`, a real broker, real UDP.

These are the acceptance tests of the live path: a demo that exits 0 on a fresh install, one
companion whose result agrees with the mock's own truth, three companions rounding the target up
over MQTT (amqtt and mosquitto), clear one-line failures, and a clean SIGTERM.
"""

from __future__ import annotations

import contextlib
import json
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest

from sitl_mock.check import check_run
from tests.companion.live import (
    MISSIONS,
    assert_fleet_coordinated,
    assert_replays_identically,
    broker,
    companion_cmd,
    free_tcp_port,
    free_udp_base,
    mode_changes,
    mqtt_log,
    peer_keys,
    pid_alive,
    serve,
    start_companion,
    start_fleet,
    tlog_messages,
    truth_summary,
    wait_all_exit_0,
    wait_for_progress,
)

pytestmark = pytest.mark.integration

BROKERS = [
    pytest.param("amqtt", id="amqtt"),
    pytest.param(
        "mosquitto",
        id="mosquitto",
        marks=pytest.mark.skipif(shutil.which("mosquitto") is None, reason="mosquitto absent"),
    ),
]


def _result(folder: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((folder / "result.json").read_text())
    return data


def _assert_folder_valid(folder: Path) -> None:
    """``sitl-mock check`` finds nothing wrong with a run folder; its decisions replay."""
    failed = [c for c in check_run(folder).checks if c.status == "FAIL"]
    assert not failed, failed
    assert_replays_identically(folder)


def _assert_agrees_with_the_truth(out: Path) -> None:
    """One companion's result.json against the mock's own truth, and its tlog."""
    result = _result(out)
    truth = truth_summary(out / "mock")
    assert result["schema"] == "uavtrack.result/1"
    assert result["mode"] == "live"
    assert result["outcome"] == truth["outcome"] == "caught"
    caught = next(e for e in truth["events"] if e["kind"] == "caught")
    assert result["caught_by"] == caught["sysid"] == 2
    # Both count steps on the autopilot's (simulated) clock from the mission altitude; the
    # companion declares a capture a margin inside the radius, so it may be a step later.
    assert caught["step"] <= result["caught_step"] <= caught["step"] + 1
    track = result["uavs"]["2"]["track"]
    assert len(track) == len(result["target_track"]) == result["steps"] + 1
    # Where the companion thought it was when it declared the catch vs where the world had it.
    snapshots = [
        json.loads(line)
        for line in (out / "mock" / "truth.jsonl").read_text().splitlines()
        if '"snapshot"' in line
    ]
    at_catch = next(s for s in snapshots if s["step"] == caught["step"])
    vehicle = at_catch["vehicles"]["2"]
    assert abs(track[-1][0] - vehicle["x"]) <= 2.5
    assert abs(track[-1][1] - vehicle["y"]) <= 1.5
    # the tlog replays with pymavlink and holds both directions
    seen = {(m.get_type(), m.get_srcComponent()) for m in tlog_messages(out / "uav2.tlog")}
    assert ("HEARTBEAT", 1) in seen  # from the autopilot
    assert ("ADSB_VEHICLE", 1) in seen
    assert ("HEARTBEAT", 191) in seen  # ours, as MAV_COMP_ID_ONBOARD_COMPUTER
    assert ("SET_POSITION_TARGET_LOCAL_NED", 191) in seen
    assert ("COMMAND_LONG", 191) in seen


def test_readme_demo_command_exits_0(tmp_path: Path) -> None:
    exe = shutil.which("companion")
    cmd = [exe] if exe else companion_cmd()
    proc = subprocess.run(
        [*cmd, "--sysid", "2", "--mock", "--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
        timeout=150,
        check=False,
        cwd=tmp_path,  # nothing in the working directory is needed
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "open_field: caught" in proc.stdout
    assert f"run folder: {tmp_path / 'run'}" in proc.stdout
    assert "Traceback" not in proc.stderr
    _assert_folder_valid(tmp_path / "run")
    _assert_agrees_with_the_truth(tmp_path / "run")
    # signed by default: a fresh key of this run's own (never left in the run folder), and
    # every packet both ways signed; peer messages signed with keys made for the run too
    assert not list((tmp_path / "run").rglob("*.key"))
    assert "MAVLink link signed with a key made for this run" in proc.stderr
    assert "peer messages signed with keys made for this run" in proc.stderr
    assert ", signed" in proc.stderr
    assert _signing_by_direction(tmp_path / "run" / "uav2.tlog") == {
        "to vehicle": (True,),
        "from vehicle": (True,),
    }
    # its own broker admits only it, with a password made for the run (and left nowhere)
    assert "(password protected, pid" in proc.stderr
    assert not list((tmp_path / "run").rglob("broker-*"))


def test_insecure_contradicts_a_key_file(tmp_path: Path) -> None:
    key_file = tmp_path / "fleet.key"
    key_file.write_text("a passphrase\n")
    proc = subprocess.run(
        companion_cmd("--sysid", "2", "--mock", "--insecure", "--signing-key-file", str(key_file)),
        capture_output=True, text=True, timeout=60, check=False, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.strip() == "error: companion: --insecure: contradicts --signing-key-file"


def _packets(tlog: Path) -> list[bytes]:
    """The MAVLink 2 packets of a tlog, in order (records: 8-byte stamp + packet)."""
    data, i, packets = tlog.read_bytes(), 0, []
    while i + 8 + 3 <= len(data):
        i += 8  # the record's timestamp
        assert data[i] == 0xFD, "the companion only speaks MAVLink 2"
        size = 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
        packets.append(data[i : i + size])
        i += size
    return packets


def _signed_share(tlog: Path) -> tuple[int, int]:
    """(signed, unsigned) MAVLink 2 packets in a tlog, both directions."""
    flags = [p[2] & 1 for p in _packets(tlog)]
    return sum(flags), len(flags) - sum(flags)


def _signing_by_direction(tlog: Path) -> dict[str, tuple[bool, ...]]:
    """Per direction (our compid 191 sends, the autopilot's 1 answers): the signed flags seen."""
    seen: dict[str, set[bool]] = {}
    for packet in _packets(tlog):
        direction = "to vehicle" if packet[6] == 191 else "from vehicle"
        seen.setdefault(direction, set()).add(bool(packet[2] & 1))
    return {d: tuple(sorted(flags)) for d, flags in seen.items()}


def test_a_companion_with_the_wrong_key_hears_nothing_and_commands_nothing(
    tmp_path: Path,
) -> None:
    mission = MISSIONS / "open_field.toml"
    (tmp_path / "vehicle.key").write_text("the vehicle's passphrase\n")
    (tmp_path / "other.key").write_text("somebody else's passphrase\n")
    base = free_udp_base(1)
    vehicle_key = ("--signing-key-file", str(tmp_path / "vehicle.key"))
    with serve(mission, base, tmp_path / "mock", 4.0, *vehicle_key):
        proc = subprocess.run(
            companion_cmd(
                "--sysid", "2", "--mission", str(mission), "--speed", "4",
                "--connect", f"udpin:127.0.0.1:{base + 1}", "--broker", "mqtt://127.0.0.1:9",
                "--signing-key-file", str(tmp_path / "other.key"), "--autopilot-timeout", "2",
                "--out", str(tmp_path / "run"), *peer_keys(tmp_path, mission, 2),
            ),
            capture_output=True, text=True, timeout=60, check=False,
        )  # fmt: skip
    assert proc.returncode == 3, proc.stderr[-2000:]
    result = _result(tmp_path / "run")
    assert result["options"]["link_drops"]["bad_signature"] > 0
    # An unauthenticated vehicle is never answered (udpin learns its peer from good packets
    # only), so the mock got nothing at all; the mock's own refusals are in test_mock_signing.
    stats = json.loads((tmp_path / "mock" / "serve_stats.json").read_text())["vehicles"]["2"]
    assert stats["datagrams"] == 0
    assert stats["commands"] == 0
    assert stats["accepted_setpoints"] == 0


@pytest.mark.skipif(shutil.which("mosquitto") is None, reason="mosquitto absent")
def test_three_companions_round_up_the_target_over_mosquitto(tmp_path: Path) -> None:
    """Three companion processes, the mock, and mosquitto. The same fleet on the embedded amqtt
    broker is ``tests/sitl_mock/test_harness_run.py``'s signed ``sitl-mock run``."""
    mission = MISSIONS / "open_3uav.toml"
    base = free_udp_base(5)
    speed = 8.0
    with (
        broker("mosquitto", tmp_path) as url,
        serve(mission, base, tmp_path / "mock", speed),
    ):
        procs = {
            s: start_companion(mission, s, base, url, tmp_path / f"uav{s}", speed)
            for s in (2, 3, 4)
        }
        outputs = {s: p.communicate(timeout=150) for s, p in procs.items()}
    for s, p in procs.items():
        assert p.returncode == 0, outputs[s][1][-2000:]
    assert truth_summary(tmp_path / "mock")["outcome"] == "caught"
    for s in procs:
        _assert_folder_valid(tmp_path / f"uav{s}")
    assert_fleet_coordinated({s: tmp_path / f"uav{s}" for s in procs}, tmp_path / "mock")


def test_a_frozen_main_hunter_wakes_up_as_a_follower(tmp_path: Path) -> None:
    """docs/architecture.md §9 (T2): SIGSTOP the main hunter for 5 s, then SIGCONT. Meanwhile the
    others elect a new main; the vehicle of the frozen one fails safe into Hold. Woken up, it
    takes OFFBOARD back, does not claim the main role from its stale view, and all catch."""
    mission = MISSIONS / "open_3uav.toml"
    base = free_udp_base(5)
    speed = 1.5
    sysids = (2, 3, 4)
    with (
        broker("amqtt", tmp_path) as url,
        serve(mission, base, tmp_path / "mock", speed),
        contextlib.ExitStack() as stack,
    ):
        urls = dict.fromkeys(sysids, url)
        procs, logs, zombie = start_fleet(stack, mission, base, urls, tmp_path, speed)
        procs[zombie].send_signal(signal.SIGSTOP)
        time.sleep(5.0)
        procs[zombie].send_signal(signal.SIGCONT)
        woke_at = time.time()
        wait_all_exit_0(procs, logs)
    assert truth_summary(tmp_path / "mock")["outcome"] == "caught"
    assert _result(tmp_path / f"uav{zombie}")["options"]["reengagements"] == 1
    sent = [m for m in mqtt_log(tmp_path / f"uav{zombie}", zombie) if m["dir"] == "out"]
    # A publish caught mid-way by the freeze goes out on waking; what counts is what the woken
    # tracker decides: nothing it publishes after its first state since waking is a claim.
    first_decision = min(
        m["wall_t"] for m in sent if m["topic"].endswith("/state") and m["wall_t"] > woke_at
    )
    claims = [
        m
        for m in sent
        if m["topic"].endswith("/vt") and first_decision <= m["wall_t"] < woke_at + 3.0
    ]
    assert claims == [], "the woken main hunter claimed the role from its stale view"
    assert_replays_identically(tmp_path)  # the freeze included


def test_survivors_finish_the_chase_when_a_tracker_is_killed(tmp_path: Path) -> None:
    """docs/architecture.md §9 (T1): kill -9 one companion mid-chase. The others stop counting on it
    (no slot is assigned to it again, a main hunter among them decides) and still catch."""
    mission = MISSIONS / "open_3uav.toml"
    base = free_udp_base(5)
    speed = 8.0
    victim = 3
    with (
        broker("amqtt", tmp_path) as url,
        serve(mission, base, tmp_path / "mock", speed),
    ):
        procs = {
            s: start_companion(mission, s, base, url, tmp_path / f"uav{s}", speed)
            for s in (2, 3, 4)
        }
        wait_for_progress(procs[victim], "step 10:")
        procs[victim].kill()
        killed_at_s = time.time()
        procs[victim].communicate(timeout=10)  # drains and closes its pipes
        outputs = {s: procs[s].communicate(timeout=150) for s in (2, 4)}
    for s in (2, 4):
        assert procs[s].returncode == 0, outputs[s][1][-2000:]
    assert truth_summary(tmp_path / "mock")["outcome"] == "caught"
    # Assignments the survivors received well after the kill leave the dead tracker out. The will
    # comes at once (kill -9 closes the socket): tools/reliability.py measures the reassignment
    # within 0.75 s; a longer grace leaves too few steps before the capture at 8x.
    grace_s = 1.0
    early, late = [], []
    for s in (2, 4):
        for m in mqtt_log(tmp_path / f"uav{s}", s):
            if not m["topic"].endswith("/vt"):
                continue
            if m["wall_t"] < killed_at_s:
                early.append(m["payload"])
            elif m["wall_t"] > killed_at_s + grace_s:
                late.append(m["payload"])
    # the victim had a part before (a slot, or the main hunter's role)
    assert any(str(victim) in a["targets"] or a["main_sysid"] == victim for a in early)
    assert late, "the survivors kept coordinating after the kill"
    assert all(str(victim) not in a["targets"] for a in late), late[-1:]
    assert all(a["main_sysid"] != victim for a in late)
    for s in (2, 4):  # the killed one left no decision log
        assert_replays_identically(tmp_path / f"uav{s}")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        pytest.param(
            ["--mission", "nope.toml"], "error: nope.toml: cannot read mission file", id="no-file"
        ),
        pytest.param(
            ["--mission", str(MISSIONS / "open_field.toml"), "--speed", "-1"],
            "error: companion: --speed",
            id="bad-speed",
        ),
        pytest.param(["--sysid", "9", "--mock"], "pursuers.sysids: --sysid 9", id="foreign-sysid"),
        pytest.param([], "--mission: required", id="no-mission"),
    ],
)
def test_config_errors_are_one_line_and_exit_2(
    tmp_path: Path, args: list[str], message: str
) -> None:
    if "--sysid" not in args:
        args = ["--sysid", "2", *args]
    proc = subprocess.run(
        companion_cmd(*args), capture_output=True, text=True, timeout=60, check=False, cwd=tmp_path
    )
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_unreachable_autopilot_exits_3(tmp_path: Path) -> None:
    port = free_udp_base(1) + 1
    proc = subprocess.run(
        companion_cmd(
            "--sysid", "2", "--mission", str(MISSIONS / "open_field.toml"),
            "--connect", f"udpin:127.0.0.1:{port}", "--autopilot-timeout", "1",
            "--out", str(tmp_path / "run"), "--quiet", "--insecure",
        ),
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert proc.returncode == 3
    assert proc.stderr.strip().startswith("error: autopilot unreachable: HEARTBEAT")
    assert "Traceback" not in proc.stderr


def test_a_reused_run_folder_holds_only_the_last_run(tmp_path: Path) -> None:
    port = free_udp_base(1) + 1
    out = tmp_path / "run"

    def attempt() -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            companion_cmd(
                "--sysid", "2", "--mission", str(MISSIONS / "open_field.toml"),
                "--connect", f"udpout:127.0.0.1:{port}", "--autopilot-timeout", "1",
                "--out", str(out), "--insecure",
            ),
            capture_output=True, text=True, timeout=60, check=False,
        )  # fmt: skip

    first = attempt()
    assert first.returncode == 3
    assert "reused" not in first.stderr
    second_started_s = time.time()
    second = attempt()
    assert second.returncode == 3
    assert "reused: replaced uav2.tlog, result.json" in second.stderr
    # udpout sends heartbeats with nobody listening: each run leaves about one a second
    stamps_s = [m._timestamp for m in tlog_messages(out / "uav2.tlog")]
    assert stamps_s
    assert min(stamps_s) >= second_started_s
    result = json.loads((out / "result.json").read_text())
    assert result["outcome"] == "aborted"


def test_unreachable_broker_exits_4(tmp_path: Path) -> None:
    mission = MISSIONS / "open_field.toml"
    base = free_udp_base(1)
    with serve(mission, base, tmp_path / "mock", 4.0):
        proc = subprocess.run(
            companion_cmd(
                "--sysid", "2", "--mission", str(mission),
                "--connect", f"udpin:127.0.0.1:{base + 1}",
                "--broker", f"mqtt://127.0.0.1:{free_tcp_port()}", "--broker-timeout", "1",
                "--out", str(tmp_path / "run"), "--quiet", "--insecure",
            ),
            capture_output=True, text=True, timeout=60, check=False,
        )  # fmt: skip
    assert proc.returncode == 4, proc.stderr
    assert proc.stderr.strip().startswith("error: broker unreachable")
    assert "Traceback" not in proc.stderr


def test_sigterm_holds_reports_offline_and_leaves_no_children(tmp_path: Path) -> None:
    """SIGTERM mid-flight: exit 130 within 2.5 s, no child left, ``offline`` last on MQTT.

    The flight is ``--insecure`` too: nothing on the link is signed either way and its broker
    takes anonymous clients (one flight for both, to keep the live suite short)."""
    out = tmp_path / "run"
    children: list[int] = []
    seen: list[str] = []
    with subprocess.Popen(
        companion_cmd("--sysid", "2", "--mock", "--insecure", "--out", str(out)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    ) as proc:
        assert proc.stderr is not None
        deadline = time.monotonic() + 60
        for line in proc.stderr:
            seen.append(line)
            children += [int(p) for p in re.findall(r"pid (\d+)", line)]
            if "tracking with" in line or time.monotonic() > deadline:
                break
        assert len(children) == 2, children  # the broker and the mock autopilot
        start = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=10)
        assert time.monotonic() - start < 2.5
        assert proc.returncode == 130
        seen.append(proc.stderr.read())
    for pid in children:
        assert not pid_alive(pid), f"child {pid} survived"
    result = _result(out)
    assert result["outcome"] == "aborted"
    assert result["options"]["reason"] == "interrupted"
    log = (out / "mqtt-uav2.jsonl").read_text().splitlines()
    statuses = [json.loads(x)["payload"] for x in log if '"status"' in x and '"out"' in x]
    assert statuses[-1]["status"] == "offline"
    stderr = "".join(seen)
    assert ", signed" not in stderr
    assert "keys made for this run" not in stderr
    assert "(anonymous, pid" in stderr
    assert _signing_by_direction(out / "uav2.tlog") == {
        "to vehicle": (False,),
        "from vehicle": (False,),
    }


def test_a_stalled_companion_takes_offboard_back(tmp_path: Path) -> None:
    """A loaded machine: the companion's process stops for 0.2 s wall (1.6 s simulated at
    --speed 8), long enough for PX4's offboard-loss failsafe but too short to miss a heartbeat.
    The companion sees its own setpoint stream stalled and takes OFFBOARD back."""
    mission = MISSIONS / "open_field.toml"
    base = free_udp_base(1)
    out = tmp_path / "run"
    with (
        broker("amqtt", tmp_path) as url,
        serve(mission, base, tmp_path / "mock", 8.0, offboard_loss_wall_s=None),
        start_companion(mission, 2, base, url, out, 8.0) as proc,
    ):
        wait_for_progress(proc, "tracking with")
        proc.send_signal(signal.SIGSTOP)
        time.sleep(0.2)
        proc.send_signal(signal.SIGCONT)
        proc.wait(timeout=60)
    result = _result(out)
    assert proc.returncode == 0, result["options"]["reason"]
    assert result["options"]["reengagements"] == 1
    assert "AUTO.LOITER" in mode_changes(tmp_path / "mock")
    assert_replays_identically(out)


def test_an_ardupilot_demo_with_a_key_file_is_caught_and_signs_every_packet(
    tmp_path: Path,
) -> None:
    """The ArduPilot flavour (GUIDED), and a fleet key file: every packet both ways is signed
    and the passphrase is nowhere in the result (one flight for both)."""
    key_file = tmp_path / "fleet.key"
    key_file.write_text("correct horse battery staple\n")
    out = tmp_path / "run"
    proc = subprocess.run(
        companion_cmd(
            *("--sysid", "2", "--mock", "--flavour", "ardupilot", "--speed", "5"),
            *("--signing-key-file", str(key_file), "--out", str(out)),
        ),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = _result(out)
    assert result["options"]["flavour"] == "ardupilot"
    assert truth_summary(out / "mock")["outcome"] == result["outcome"] == "caught"
    modes = (out / "mock" / "autopilot.jsonl").read_text()
    assert '"new": "GUIDED"' in modes
    assert_replays_identically(out)
    assert ", signed" in proc.stderr
    signed, unsigned = _signed_share(out / "uav2.tlog")
    assert signed > 100
    assert unsigned == 0
    assert "correct horse" not in (out / "result.json").read_text()
