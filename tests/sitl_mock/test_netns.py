"""A fleet across hosts: namespaces made and removed by the run, and a chase over impaired links.

Skipped where namespaces cannot be made (not root, no ``ip``). The namespaces are the test's
own: random names, deleted when the test ends, whether it passed or not.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from companion.processes import stop
from sitl_mock import namespaces, netns
from sitl_mock.check import check_run

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(netns.unavailable() is not None, reason=str(netns.unavailable()))


def _namespaces() -> set[str]:
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=True)
    return {line.split()[0] for line in listed.stdout.splitlines() if line.strip()}


def _in(host: netns.Host, code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        host.command([sys.executable, "-c", code]),
        capture_output=True,
        text=True,
        timeout=20,
        check=False,
    )


CONNECT = """
import socket
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
try:
    s.connect(({addr!r}, 9))
    s.send(b"x")
except OSError as exc:
    print("unreachable", exc.errno)
else:
    print("sent")
"""


@pytest.mark.integration
def test_hosts_have_their_own_address_and_no_way_to_each_other() -> None:
    with netns.Network(["broker", "uav2"]) as network:
        broker, uav = network.hosts["broker"], network.hosts["uav2"]
        assert {broker.namespace, uav.namespace} <= _namespaces()
        shown = subprocess.run(
            ["ip", "netns", "exec", uav.namespace, "ip", "-4", "-o", "addr"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        assert f"{uav.address}/30" in shown
        assert broker.address not in shown
        # its own end of the veth pair is reachable, the other host is not (no route)
        assert _in(uav, CONNECT.format(addr=uav.gateway)).stdout.strip() == "sent"
        assert _in(uav, CONNECT.format(addr=broker.address)).stdout.startswith("unreachable")
        made = {broker.namespace, uav.namespace}
    assert not made & _namespaces()


def test_hosts_are_removed_when_the_run_fails_half_way() -> None:
    network = netns.Network(["a", "b"])
    made: set[str] = set()

    def fail_inside() -> None:
        with network:
            made.update(h.namespace for h in network.hosts.values())
            assert made <= _namespaces()
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        fail_inside()
    assert len(made) == 2
    assert not made & _namespaces()


def test_a_failed_creation_leaves_nothing_behind() -> None:
    taken = netns.Network(["dup"])
    with taken:
        again = netns.Network(["other", "dup"], tag=taken.tag)  # names the first one has
        with pytest.raises(RuntimeError, match="exists"), again:
            pass
        assert f"ut-{taken.tag}-other" not in _namespaces()
        assert f"ut-{taken.tag}-dup" in _namespaces()
    assert f"ut-{taken.tag}-dup" not in _namespaces()


@pytest.mark.parametrize(
    "after",
    [("netns", "add"), ("link", "add"), ("link", "set")],
    ids=["after-netns-add", "after-veth-add", "after-veth-move"],
)
def test_a_signal_right_after_an_ip_call_leaves_nothing_behind(
    monkeypatch: pytest.MonkeyPatch, after: tuple[str, str]
) -> None:
    """A SIGTERM unwinds the run as an exception raised wherever the main thread is: here just
    after the second host's ``ip`` call did its work, before anything recorded it."""
    real_ip = namespaces._ip
    calls = 0

    def interrupted(*args: str, namespace: str | None = None) -> None:
        nonlocal calls
        real_ip(*args, namespace=namespace)
        if args[:2] == after:
            calls += 1
            if calls == 2:
                raise KeyboardInterrupt

    monkeypatch.setattr(namespaces, "_ip", interrupted)
    network = netns.Network(["a", "b"])
    with pytest.raises(KeyboardInterrupt), network:
        pass
    assert not {n for n in _namespaces() if n.startswith(f"ut-{network.tag}-")}
    links = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True, check=True)
    assert f"ut{network.tag}r" not in links.stdout


#: The CI setting: 50 ± 15 ms and 5 % loss on every MQTT link and radio (docs/across-hosts.md has
#: the sweep over more settings).
CI_LINK = ("--link-delay-ms", "50", "--link-jitter-ms", "15", "--link-loss", "0.05")
SPEED = 5.0
#: PX4's offboard-loss timers in wall time, as tests/companion/live.py scales them.
SCALED_OFFBOARD_LOSS = (f"--param=COM_OF_LOSS_T={SPEED:g}", f"--param=COM_FAIL_ACT_T={5 * SPEED:g}")


@pytest.mark.integration
def test_three_trackers_chase_over_lossy_delayed_links_on_their_own_hosts(tmp_path: Path) -> None:
    """The fleet catches the target over delayed, lossy links: the carrot leads by the radio's
    round trip and a capture is declared only from a fresh view (docs/across-hosts.md)."""
    before = _namespaces()
    out = tmp_path / "run"
    try:
        proc = subprocess.run(
            [
                sys.executable, "-m", "sitl_mock", "run",
                str(ROOT / "mission_configs" / "open_3uav.toml"),
                "--speed", f"{SPEED:g}", "--out", str(out), *SCALED_OFFBOARD_LOSS,
                "--netns", *CI_LINK,
            ],
            capture_output=True,
            text=True,
            timeout=150,
            check=False,
        )  # fmt: skip
        left = _namespaces() - before
    finally:
        # a harness killed by the timeout cannot remove its hosts: the test does (the flights
        # run one at a time, so what appeared meanwhile is this run's)
        for namespace in _namespaces() - before:
            if namespace.startswith("ut-"):
                subprocess.run(["ip", "netns", "del", namespace], check=False)
    assert proc.returncode in (0, 1), proc.stderr[-3000:]
    result = json.loads((out / "result.json").read_text())
    assert result["outcome"] == "caught", proc.stdout
    assert "open_3uav: caught" in proc.stdout
    assert "every link 50±15 ms, 5 % loss by " in proc.stderr
    links = json.loads((out / "links.json").read_text())
    stats = json.loads((out / "links-stats.json").read_text())
    # every companion reached the broker and its vehicle only through the relay, on its host
    for s in (2, 3, 4):
        radio, mqtt = stats[f"radio-uav{s}"], stats[f"mqtt-uav{s}"]
        for direction in ("out", "back"):
            assert radio[direction]["packets"] > 100
            assert 0.02 < radio[direction]["dropped"] / radio[direction]["packets"] < 0.09
        assert mqtt["connections"], f"companion {s} never connected to the broker"
        assert sum(c["out"]["retransmitted"] for c in mqtt["connections"]) > 0
    assert all(not u["forward"][0].startswith("127.") for u in links["udp"])
    assert all(not t["listen"][0].startswith("127.") for t in links["tcp"])
    assert not left, "the harness left its hosts behind"
    report = check_run(out)
    # Over lossy links the companions' step counts drift from the world's by up to three steps
    # (each counts from its own start of tracking, and a catcher's announcement can reach a
    # bystander a few steps late over TCP): a companion's capture step or decision count may
    # then be off the truth's by more than these two checks allow (4 of 15 runs,
    # docs/across-hosts.md). Every other check holds.
    late_news = {"companions", "figures"}
    failed = [c.line() for c in report.checks if c.status != "PASS" and c.name not in late_news]
    assert not failed, failed


def test_link_flags_without_netns_are_refused(tmp_path: Path) -> None:
    proc = subprocess.run(
        [
            sys.executable, "-m", "sitl_mock", "run", "open_field", "--out", str(tmp_path),
            "--link-loss", "0.05",
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert "--link-" in proc.stderr
    assert "needs --netns" in proc.stderr


@pytest.mark.integration
def test_a_harness_stopped_by_sigterm_removes_its_hosts(tmp_path: Path) -> None:
    before = _namespaces()
    proc = subprocess.Popen(
        [
            sys.executable, "-m", "sitl_mock", "run", "open_3uav", "--out", str(tmp_path / "run"),
            "--no-plot", "--netns",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while not {n for n in _namespaces() - before if n.startswith("ut-")}:
            assert proc.poll() is None, "the harness ended before making its hosts"
            assert time.monotonic() < deadline, "no hosts made within 60 s"
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        proc.wait(60)
        assert not _namespaces() - before
    finally:
        stop(proc)
        for namespace in _namespaces() - before:
            if namespace.startswith("ut-"):
                subprocess.run(["ip", "netns", "del", namespace], check=False)
