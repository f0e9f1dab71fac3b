"""Outsiders attack a flying fleet over real brokers: nothing they send changes the chase.

The fleet is ``sitl-mock run open_3uav`` (three companion processes, signed by default)
on a broker the test starts: the embedded amqtt broker open to anyone (the worst case: only the
signatures protect the fleet), and mosquitto with the shipped ``docs/mosquitto/`` config, where
the attacker holds uav3's stolen broker password but not its signing key. While the fleet flies,
the attacker sends every forgery of the attack list in uav3's subtree: "caught by 99", a wall of
obstacles, sightings on top of the trackers, a virtual-target assignment, far-future stamps and
a huge epoch. The companions' outcome must equal the truth's, and the two other trackers must
count every forgery, no more, no less. (Each companion's steps against the truth's are
``sitl-mock check``'s business, not this test's.)
"""

from __future__ import annotations

import asyncio
import json
import sys
import time
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import aiomqtt
import pytest
import pytest_asyncio
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from companion.adapters.broker import EmbeddedBroker
from companion.processes import stop_async
from companion.protocol.peer_auth import sign
from tests.adapters.conftest import MosquittoBroker, shipped_fleet_config

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
MISSION = "open_3uav"
FLEET = (2, 3, 4)
SPEED = 8.0
#: The companions stream setpoints at 20 Hz of wall time, 2.5 Hz of simulated time at 8x: with
#: PX4's 1 s ``COM_OF_LOSS_T`` a loaded CI box would lose offboard after 125 ms of wall time.
#: Scaled by the speed it stays what PX4 allows a companion at 1x (this test is about MQTT).

#: Each forgery is sent this many times.
REPEATS = 10
#: What drops a forgery before anything else reads it.
REFUSED = ("missing_signature", "bad_signature", "verify_rate_limited", "unknown_sender")


def _forgeries(prefix: str, author: int) -> list[tuple[str, bytes]]:
    """(topic, payload) of every attack in ``author``'s subtree, well-formed, never signed by it."""
    outsider = Ed25519PrivateKey.generate()
    now = time.time()
    base: dict[str, Any] = {"v": 1, "sysid": author, "epoch": 2**62, "seq": 1, "t": now}
    ned = {"north_m": 0.0, "east_m": 0.0, "down_m": -20.0}
    still = {"north_m_s": 0.0, "east_m_s": 0.0, "down_m_s": 0.0}
    bodies = {
        "events": {**base, "type": "event", "event": "caught", "details": {"by": 99}},
        "obstacles": {
            **base,
            "type": "obstacles",
            "cells": [[x, y] for x in range(20) for y in range(10)],
        },
        "target": {
            **base,
            "t": now + 10**6,  # a far-future stamp, to hide uav3's genuine sightings
            "type": "target",
            "cell": [2, 2],
            "position_ned": ned,
            "velocity_ned": still,
            "source_sysid": author,
            "age_s": 0.0,
        },
        "vt": {
            **base,
            "type": "vt_assignment",
            "term": 10**6,
            "main_sysid": author,
            "targets": {"2": [5, 5], "3": [5, 5], "4": [5, 5]},  # two vehicles on one cell
        },
        "state": {
            **base,
            "type": "state",
            "position_ned": ned,
            "position_cells": [2.5, 2.5],
            "cell": [2, 2],
            "velocity_ned": still,
            "role": "main",
            "planner": "straight",
            "status": "tracking",
        },
    }
    out: list[tuple[str, bytes]] = []
    for k in range(REPEATS):
        for leaf, body in bodies.items():
            topic = f"{prefix}/uav/{author}/{leaf}"
            payload = json.dumps({**body, "seq": 1 + k}).encode()
            out.append((topic, payload if k % 2 == 0 else sign(outsider, topic, payload)))
    return out


@dataclass(frozen=True)
class Attack:
    url: str
    login: dict[str, Any]  # the attacker's aiomqtt.Client arguments
    author: int  # whose subtree the forgeries are in
    run_args: list[str]  # the fleet's extra `sitl-mock run` arguments


@pytest_asyncio.fixture(params=["amqtt-open", "mosquitto-shipped"])
async def attack(request: pytest.FixtureRequest, tmp_path: Path) -> AsyncIterator[Attack]:
    if request.param == "amqtt-open":
        # anyone may connect and write anywhere: the forgeries go into uav3's own subtree
        async with EmbeddedBroker() as amqtt:
            yield Attack(amqtt.url, {"hostname": amqtt.host, "port": amqtt.port}, 3, [])
        return
    # The ACL lets a broker user write only its own subtree. The attacker has the broker
    # password of uav5, a fleet drone not flying this mission (with a flying tracker's it
    # would take over that tracker's session: the shipped config names clients by user).
    port, config, users = shipped_fleet_config(tmp_path, (*FLEET, 5))
    acl = tmp_path / "acl"
    acl.write_text(
        acl.read_text() + "\nuser uav5\ntopic read uavtrack/#\ntopic write uavtrack/+/uav/5/+\n"
    )
    passwords = tmp_path / "passwords.json"
    passwords.write_text(json.dumps({str(s): users[s] for s in FLEET}))
    login = {"hostname": "127.0.0.1", "port": port, "username": "uav5", "password": users[5]}
    async with MosquittoBroker(tmp_path, port=port, config_text=config) as mosquitto:
        yield Attack(mosquitto.url, login, 5, ["--broker-passwords", str(passwords)])


async def _wait_for_fleet(client: aiomqtt.Client, prefix: str) -> None:
    """Until all three trackers said "online" (retained statuses count)."""
    await client.subscribe(f"{prefix}/uav/+/status", qos=1)
    online: set[str] = set()
    async with asyncio.timeout(60):
        async for message in client.messages:
            if b'"online"' in bytes(message.payload):  # type: ignore[arg-type]
                online.add(str(message.topic).split("/")[-2])
            if online >= {"2", "3", "4"}:
                return


@pytest.mark.asyncio
async def test_outsiders_forgeries_change_nothing_and_are_each_counted(
    tmp_path: Path, attack: Attack
) -> None:
    out = tmp_path / "run"
    run = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "sitl_mock", "run", MISSION, "--speed", f"{SPEED:g}",
        "--broker", attack.url, *attack.run_args, "--no-plot", "--out", str(out),
        f"--param=COM_OF_LOSS_T={SPEED:g}",
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE,
    )  # fmt: skip
    prefix = f"uavtrack/{MISSION}"
    forgeries = _forgeries(prefix, attack.author)
    try:
        async with aiomqtt.Client(**attack.login, protocol=aiomqtt.ProtocolVersion.V311) as client:
            await _wait_for_fleet(client, prefix)
            for topic, payload in forgeries:
                await client.publish(topic, payload, qos=1)
        async with asyncio.timeout(150):
            _, stderr = await run.communicate()
    finally:
        await stop_async(run)
    assert run.returncode == 0, stderr.decode()[-2000:]
    truth = json.loads((out / "result.json").read_text())
    assert truth["outcome"] == "caught"
    assert truth["caught_by"] in FLEET  # not 99
    for s in FLEET:
        own = json.loads((out / f"uav{s}" / "result.json").read_text())
        assert own["outcome"] == truth["outcome"], (s, own["options"].get("reason"))
        if s == attack.author:
            continue  # its own subtree: dropped unread as "own"
        drops = own["options"]["bus_drops"]
        assert sum(drops.get(reason, 0) for reason in REFUSED) == len(forgeries), (s, drops)
