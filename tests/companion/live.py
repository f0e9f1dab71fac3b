"""Helpers for the multi-process tests: brokers, the mock autopilot and companions as real
OS processes on loopback, each stopped by the pid we started."""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from companion.processes import (
    SERVE_READY_PREFIX,
    BrokerChild,
    free_udp_range,
    read_ready_line,
    stop,
    wait_accepting,
)
from companion.processes import free_tcp_port as free_tcp_port

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = ROOT / "mission_configs"


def free_udp_base(count: int) -> int:
    """A base port B such that B+1 .. B+count are free UDP ports (sysids 2 .. count+1)."""
    return free_udp_range(count) - 1


@contextmanager
def broker(kind: str, workdir: Path) -> Iterator[str]:
    """An MQTT broker child process: ``amqtt`` (embedded) or ``mosquitto``; yields its URL."""
    if kind == "amqtt":
        with BrokerChild() as amqtt:
            yield amqtt.url
        return
    exe = shutil.which("mosquitto")
    assert exe is not None
    port = free_tcp_port()
    conf = workdir / "mosquitto.conf"
    conf.write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\npersistence false\n")
    proc = subprocess.Popen(
        [exe, "-c", str(conf)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        wait_accepting(port, 15.0)
        yield f"mqtt://127.0.0.1:{port}"
    finally:
        stop(proc)


@dataclass(frozen=True)
class Served:
    """A running ``sitl-mock serve`` and the start line it printed (its bound ports)."""

    proc: subprocess.Popen[str]
    start_line: str

    def vehicle_port(self, sysid: int) -> int:
        """The UDP port the mock vehicle ``sysid`` listens on (where a GCS sends commands)."""
        match = re.search(rf"sysid {sysid} 127\.0\.0\.1:(\d+)", self.start_line)
        assert match is not None, self.start_line
        return int(match.group(1))


@contextmanager
def serve(
    mission: Path,
    base_port: int,
    out: Path,
    speed: float,
    *extra: str,
    offboard_loss_wall_s: float | None = 1.0,
) -> Iterator[Served]:
    """``sitl-mock serve`` as a child process, returned once it printed its start line.

    ``offboard_loss_wall_s``: PX4's ``COM_OF_LOSS_T`` counts simulated time, so at ``speed``
    8 its 1 s is 125 ms of wall time, which a loaded CI box (five processes on two cores)
    misses now and then. Scaled, it stays the second of wall time PX4 gives a companion at
    1x: these flights test the chase, not PX4's timer. None keeps PX4's own (the offboard-loss
    tests). ``COM_FAIL_ACT_T``, the Hold before the offboard-loss Land, is scaled the same way,
    to its 5 s of wall time.
    """
    if offboard_loss_wall_s is not None:
        extra = (
            *extra,
            f"--param=COM_OF_LOSS_T={offboard_loss_wall_s * speed:g}",
            f"--param=COM_FAIL_ACT_T={5.0 * speed:g}",
        )
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl_mock",
            "serve",
            str(mission),
            "--speed",
            f"{speed:g}",
            "--base-port",
            str(base_port),
            "--out",
            str(out),
            "--grace-s",
            "60",
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = read_ready_line(proc, SERVE_READY_PREFIX, 30.0, name="sitl-mock serve")
        yield Served(proc, line)
    finally:
        stop(proc)
        for pipe in (proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()


def companion_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "companion", *args]


def truth_summary(mock_dir: Path) -> dict[str, Any]:
    lines = (mock_dir / "truth.jsonl").read_text().splitlines()
    summary = json.loads(lines[-1])
    assert summary["type"] == "summary"
    return summary


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill(0): look at its state
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return False
    return state != "Z"


def peer_keys(folder: Path, mission: Path, sysid: int) -> list[str]:
    """``--fleet-roster``/``--key-file`` for tracker ``sysid``: the mission's fleet's keys, made
    once in ``folder`` for all the test's companions."""
    from companion.adapters.fleet_keys import ROSTER_NAME, generate_fleet_keys, key_file_name
    from companion.core.mission_loader import load_mission

    keys = folder / "peer-keys"
    if not (keys / ROSTER_NAME).exists():
        generate_fleet_keys(keys, load_mission(mission).pursuers.sysid_list())
    return [
        "--fleet-roster",
        str(keys / ROSTER_NAME),
        "--key-file",
        str(keys / key_file_name(sysid)),
    ]


def start_companion(
    mission: Path,
    sysid: int,
    base_port: int,
    broker_url: str,
    out: Path,
    speed: float,
    *extra: str,
    connect: str | None = None,
) -> subprocess.Popen[str]:
    """One companion process for tracker ``sysid`` of a ``serve`` at ``base_port``."""
    connect = connect or f"udpin:127.0.0.1:{base_port + sysid - 1}"
    return subprocess.Popen(
        companion_cmd(
            *("--sysid", str(sysid), "--mission", str(mission), "--speed", f"{speed:g}"),
            *("--connect", connect, "--broker", broker_url),
            *("--out", str(out)),
            *(() if "--insecure" in extra else peer_keys(out.parent, mission, sysid)),
            *extra,
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for_progress(proc: subprocess.Popen[str], text: str) -> None:
    """Read the companion's progress lines until one contains ``text``."""
    assert proc.stderr is not None
    for line in proc.stderr:
        if text in line:
            return
    raise AssertionError(f"the companion ended before printing {text!r}")


class UdpRelay:
    """A loopback UDP relay between a companion and its mock vehicle that can go silent.

    It binds the port the mock sends to (``14540+S-1`` style) and forwards to the companion's
    own port; whatever comes back from the companion goes on to the vehicle's port. While
    ``cut`` is set, both directions are dropped: a radio link out of range.
    """

    def __init__(self, listen_port: int, companion_port: int, vehicle_port: int) -> None:
        self.companion = ("127.0.0.1", companion_port)
        self.vehicle = ("127.0.0.1", vehicle_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", listen_port))
        self.sock.settimeout(0.05)
        self.cut = threading.Event()
        self.dropped = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="udp relay", daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65535)
            except TimeoutError:
                continue
            except OSError:
                return
            if self.cut.is_set():
                self.dropped += 1
                continue
            self.sock.sendto(data, self.vehicle if addr == self.companion else self.companion)

    def __enter__(self) -> UdpRelay:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(2)
        self.sock.close()


class LineCollector:
    """Reads a child's stderr lines in a thread, so several children can be watched at once."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        assert proc.stderr is not None
        self.lines: list[str] = []
        self._stream = proc.stderr
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        for line in self._stream:
            self.lines.append(line)

    def wait_for(self, text: str, timeout_s: float = 60.0) -> str:
        deadline = time.monotonic() + timeout_s
        seen = 0
        while time.monotonic() < deadline:
            while seen < len(self.lines):
                line = self.lines[seen]
                seen += 1
                if text in line:
                    return line
            time.sleep(0.02)
        raise AssertionError(f"no line with {text!r} within {timeout_s} s")


# -- reading what a run left behind -------------------------------------------------------------


def tlog_messages(path: Path, types: list[str] | None = None) -> list[Any]:
    """Every message of a tlog (or those of ``types``), each with its ``_timestamp``."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(path))
    try:
        messages = []
        while (msg := log.recv_match(type=types)) is not None:
            messages.append(msg)
        return messages
    finally:
        log.close()


def mqtt_log(folder: Path, sysid: int) -> list[dict[str, Any]]:
    """A companion's MQTT traffic log (``mqtt-uav<S>.jsonl``), one record per message."""
    lines = (folder / f"mqtt-uav{sysid}.jsonl").read_text().splitlines()
    return [json.loads(line) for line in lines]


def mode_changes(mock_dir: Path) -> list[str]:
    """The modes the mock's autopilots went into, in order (``autopilot.jsonl``)."""
    lines = (mock_dir / "autopilot.jsonl").read_text().splitlines()
    return [json.loads(line)["new"] for line in lines if '"ModeChanged"' in line]


@contextmanager
def gcs_link(mock: Served, sysid: int = 2) -> Iterator[Any]:
    """A pymavlink GCS (255/190) talking to the mock vehicle ``sysid``, closed afterwards."""
    from pymavlink import mavutil

    link = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{mock.vehicle_port(sysid)}", source_system=255, source_component=190
    )
    try:
        yield link
    finally:
        link.close()


def start_fleet(
    stack: ExitStack,
    mission: Path,
    base_port: int,
    broker_urls: dict[int, str],
    out_root: Path,
    speed: float,
) -> tuple[dict[int, subprocess.Popen[str]], dict[int, LineCollector], int]:
    """One companion per sysid of ``broker_urls`` (each with its own broker URL), watched until
    step 10; returns the processes, their progress lines and the main hunter at step 10."""
    procs = {
        s: stack.enter_context(
            start_companion(mission, s, base_port, url, out_root / f"uav{s}", speed)
        )
        for s, url in broker_urls.items()
    }
    logs = {s: LineCollector(p) for s, p in procs.items()}
    roles = {s: logs[s].wait_for("step 10:") for s in procs}
    mains = [s for s, line in roles.items() if "step 10: main" in line]
    assert len(mains) == 1, roles
    return procs, logs, mains[0]


def wait_all_exit_0(
    procs: dict[int, subprocess.Popen[str]], logs: dict[int, LineCollector], timeout_s: float = 120
) -> None:
    """Wait for every companion of a fleet; each must exit 0 (its last lines if not)."""
    for s, p in procs.items():
        p.wait(timeout=timeout_s)
        assert p.returncode == 0, "".join(logs[s].lines[-20:])


def assert_replays_identically(run_dir: Path) -> None:
    """Every companion folder in ``run_dir`` replays its decisions with zero divergences
    (``uavtrack replay``: the pure core re-run on what the companion recorded)."""
    from replay.decisions import replay_companion
    from replay.run_folder import companion_folders

    for folder in companion_folders(run_dir):
        report = replay_companion(folder, stop_at_first=True)
        assert report.identical, report.text()


def assert_fleet_coordinated(folders: dict[int, Path], mock_dir: Path) -> None:
    """A fleet's companions (run folders by sysid) caught the target together: one main
    hunter, the others supports flying virtual targets received from it over MQTT, and every
    obstacle they shared a real one (scans placed where the vehicle was when it took them)."""
    results = {s: json.loads((folder / "result.json").read_text()) for s, folder in folders.items()}
    assert {r["outcome"] for r in results.values()} == {"caught"}
    roles = {s: r["uavs"][str(s)]["roles"] for s, r in results.items()}
    mains = [s for s, r in roles.items() if r.get("main", 0) > r.get("support", 0)]
    supports = [s for s, r in roles.items() if r.get("support", 0) > r.get("main", 0)]
    assert len(mains) == 1, roles
    assert len(supports) == len(folders) - 1, roles
    for s in supports:
        assert results[s]["uavs"][str(s)]["vt_followed_ticks"] > 0
        assignments = [
            m
            for m in mqtt_log(folders[s], s)
            if m["dir"] == "in" and m["topic"].endswith("/vt") and m["drop"] is None
        ]
        assert assignments
        assert {m["payload"]["main_sysid"] for m in assignments} >= {mains[0]}
        assert str(s) in assignments[-1]["payload"]["targets"]
    with np.load(mock_dir / "world.npz") as world:
        truth = world["truth"]
    for s, folder in folders.items():
        for message in mqtt_log(folder, s):
            if message["dir"] == "out" and message["topic"].endswith("/obstacles"):
                assert all(truth[y, x] for x, y in message["payload"]["cells"]), message
