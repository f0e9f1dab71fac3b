"""A fleet across two sites: two mosquitto brokers bridged by docs/mosquitto/bridge-*.conf."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from companion.processes import free_tcp_port, stop, wait_accepting

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "docs" / "mosquitto"
SYSIDS = (2, 3, 4)
#: Trackers 2 and 3 fly from site A, tracker 4 from site B.
SITE_B = (4,)
SPEED = 5.0
#: PX4's offboard-loss timers in wall time, as tests/companion/live.py scales them: the flight
#: tests the bridge, not PX4's 200 ms (at 5x) on a loaded machine.
SCALED_OFFBOARD_LOSS = (f"--param=COM_OF_LOSS_T={SPEED:g}", f"--param=COM_FAIL_ACT_T={5 * SPEED:g}")
#: mosquitto started as root drops to user "mosquitto", who cannot read pytest's tmp folder.
AS_ROOT = "user root\n" if os.geteuid() == 0 else ""

pytestmark = pytest.mark.skipif(
    shutil.which("mosquitto") is None or shutil.which("mosquitto_passwd") is None,
    reason="mosquitto / mosquitto_passwd are not installed",
)


def _site_configs(workdir: Path, port_a: int, port_b: int) -> tuple[str, str, dict[int, str]]:
    """Both shipped configs with this test's paths, ports and passwords filled in."""
    passwd = workdir / "passwd"
    users = {f"uav{s}": f"pw-uav{s}" for s in SYSIDS} | {"bridge-b": "pw-bridge"}
    for n, (user, password) in enumerate(users.items()):
        create = ["-c"] if n == 0 else []
        subprocess.run(["mosquitto_passwd", "-b", *create, str(passwd), user, password], check=True)
    acl_a, acl_b = workdir / "acl-a", workdir / "acl-b"
    acl_a.write_text((SHIPPED / "bridge-site-a-acl.conf").read_text())
    acl_b.write_text((SHIPPED / "acl").read_text())
    site_a = (
        (SHIPPED / "bridge-site-a.conf")
        .read_text()
        .replace("listener 1883 0.0.0.0", f"listener {port_a} 127.0.0.1")
        .replace("password_file passwd", f"password_file {passwd}")
        .replace("acl_file bridge-site-a-acl.conf", f"acl_file {acl_a}")
    )
    site_b = (
        (SHIPPED / "bridge-site-b.conf")
        .read_text()
        .replace("listener 1883 0.0.0.0", f"listener {port_b} 127.0.0.1")
        .replace("password_file passwd", f"password_file {passwd}")
        .replace("acl_file acl", f"acl_file {acl_b}")
        .replace("address site-a.example.net:1883", f"address 127.0.0.1:{port_a}")
        .replace("remote_password change-me", "remote_password pw-bridge")
    )
    for text, port in ((site_a, port_a), (site_b, port_b)):
        assert f"listener {port} 127.0.0.1" in text
        assert str(passwd) in text
    assert f"address 127.0.0.1:{port_a}" in site_b
    return site_a + AS_ROOT, site_b + AS_ROOT, {s: f"pw-uav{s}" for s in SYSIDS}


@pytest.fixture
def two_sites(tmp_path: Path) -> Iterator[tuple[int, int, dict[int, str]]]:
    """Site A's and site B's brokers, B bridged to A; their ports and the trackers' passwords."""
    port_a, port_b = free_tcp_port(), free_tcp_port()
    site_a, site_b, passwords = _site_configs(tmp_path, port_a, port_b)
    procs: list[subprocess.Popen[bytes]] = []
    try:
        for name, text, port in (("a", site_a, port_a), ("b", site_b, port_b)):
            conf = tmp_path / f"site-{name}.conf"
            conf.write_text(text)
            log = (tmp_path / f"site-{name}.log").open("wb")
            with log:
                procs.append(
                    subprocess.Popen(["mosquitto", "-c", str(conf)], stdout=log, stderr=log)
                )
            wait_accepting(port, 10.0)
        yield port_a, port_b, passwords
    finally:
        for proc in reversed(procs):
            stop(proc)


def _peers_heard(mqtt_log: Path) -> set[int]:
    """The trackers whose messages a companion received (kept, not dropped)."""
    heard = set()
    for line in mqtt_log.read_text().splitlines():
        record = json.loads(line)
        if record.get("dir") == "in" and record.get("drop") is None:
            parts = str(record.get("topic", "")).split("/")
            if len(parts) > 3 and parts[2] == "uav":
                heard.add(int(parts[3]))
    return heard


@pytest.mark.integration
def test_trackers_on_two_bridged_brokers_hear_each_other_and_catch(
    tmp_path: Path, two_sites: tuple[int, int, dict[int, str]]
) -> None:
    port_a, port_b, passwords = two_sites
    secrets = tmp_path / "passwords.json"
    secrets.write_text(json.dumps({str(s): p for s, p in passwords.items()}))
    out = tmp_path / "run"
    cmd = [
        sys.executable, "-m", "sitl_mock", "run",
        str(ROOT / "mission_configs" / "open_3uav.toml"),
        "--speed", f"{SPEED:g}", "--out", str(out), "--no-plot", *SCALED_OFFBOARD_LOSS,
        "--broker", f"mqtt://127.0.0.1:{port_a}", "--broker-passwords", str(secrets),
        *(f"--tracker-broker={s}=mqtt://127.0.0.1:{port_b}" for s in SITE_B),
    ]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=150, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "open_3uav: caught" in proc.stdout
    for s in SYSIDS:
        heard = _peers_heard(out / f"uav{s}" / f"mqtt-uav{s}.jsonl")
        assert set(SYSIDS) - {s} <= heard, f"uav{s} heard only {sorted(heard)}"
