"""The page under junk, and the viewer's login under test: on the embedded broker with the run's
users and its WebSocket listener, with the view server as ``sitl-mock run`` starts it.

A fleet user floods the page's topics with ``sitl_mock.hostile.malformed_payloads`` (the fuzz
generators of ``tools/bench_fuzz.py``) and with payloads wrong in one field of each kind; the
page must count and drop them all and still follow the valid messages around them. The viewer's
credentials, which the page holds, must not publish: the broker drops what it sends.
"""

from __future__ import annotations

import json
import random
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from paho.mqtt.client import CallbackAPIVersion, Client, MQTTMessage

from companion.adapters.broker_auth import VIEWER_USERNAME, BrokerAuth, make_broker_auth
from companion.processes import BrokerChild
from sitl_mock.hostile import malformed_payloads, state_payload
from sitl_mock.live_view import view_child
from tests.view.browser import page_state, wait_for

MISSION = Path(__file__).with_name("live_chase.toml")
PREFIX = "uavtrack/live_chase/uav"
JUNK_COUNT = 48


def _state(sysid: int, seq: int, x: float, y: float) -> bytes:
    payload = json.loads(state_payload(sysid, seq))
    payload["position_cells"] = [x, y]
    payload["cell"] = [int(x), int(y)]
    return json.dumps(payload).encode()


def _one_field_wrong() -> list[tuple[str, bytes]]:
    """A payload of each kind with one bad field (the state's junk is the generator's)."""
    envelope = {"v": 1, "sysid": 2, "epoch": 1, "seq": 1, "t": 1.0}
    cases: list[tuple[str, dict[str, Any]]] = [
        ("target", {"type": "target", "cell": [3.5, 1], "source_sysid": 2}),
        ("target", {"type": "target", "cell": [3, 1], "source_sysid": 0}),
        ("vt", {"type": "vt_assignment", "term": 1, "main_sysid": 2, "targets": {"x": [1, 1]}}),
        ("vt", {"type": "vt_assignment", "term": -1, "main_sysid": 2, "targets": {}}),
        ("obstacles", {"type": "obstacles", "cells": [[1, 1]] * 5000}),
        ("obstacles", {"type": "obstacles", "cells": [[1, "1"]]}),
        ("events", {"type": "event", "event": "exploded", "details": {}}),
        ("status", {"type": "status", "status": "maybe"}),
        ("state", {"type": "status", "status": "online"}),  # a kind on another kind's topic
    ]
    out = [
        (f"{PREFIX}/2/{leaf}", json.dumps({**envelope, **body}).encode()) for leaf, body in cases
    ]
    out.append((f"{PREFIX}/3/state", _state(2, 9, 1.0, 1.0)))  # sysid 2 in uav 3's subtree
    out.append((f"{PREFIX}/2/state", json.dumps({**envelope, "v": 2}).encode()))
    return out


class Subscriber:
    """A paho client that keeps every message it gets, in a thread of its own."""

    def __init__(self, port: int, username: str, password: str, *, transport: str = "tcp") -> None:
        self.messages: list[MQTTMessage] = []
        self.connected = threading.Event()
        self.client = Client(CallbackAPIVersion.VERSION2, transport=transport)
        self.client.username_pw_set(username, password)
        self.client.on_connect = lambda client, *_: (
            client.subscribe("uavtrack/#"),
            self.connected.set(),
        )
        self.client.on_message = lambda _c, _u, message: self.messages.append(message)
        self.client.connect("127.0.0.1", port)
        self.client.loop_start()
        assert self.connected.wait(15), f"{username} could not connect"

    def publish(self, topic: str, payload: bytes) -> None:
        self.client.publish(topic, payload, qos=1).wait_for_publish(10)

    def close(self) -> None:
        self.client.loop_stop()
        self.client.disconnect()


@pytest.fixture
def auth(tmp_path: Path) -> BrokerAuth:
    return make_broker_auth(tmp_path, [2, 3])


@pytest.fixture
def broker(auth: BrokerAuth) -> Iterator[BrokerChild]:
    with BrokerChild(
        password_file=auth.password_file, acl_file=auth.acl_file, websocket=True
    ) as child:
        yield child


@pytest.mark.integration
def test_the_page_drops_junk_and_the_viewer_cannot_publish(
    browser: Any, broker: BrokerChild, auth: BrokerAuth
) -> None:
    assert broker.ws_url is not None
    uav2 = Subscriber(broker.port, "uav2", auth.passwords[2])
    uav3 = Subscriber(broker.port, "uav3", auth.passwords[3])
    viewer = Subscriber(
        broker.ws_port, VIEWER_USERNAME, auth.viewer_password, transport="websockets"
    )
    try:
        with view_child(MISSION, broker.ws_url, auth.password_file.parent) as url:
            browser.get(url)
            wait_for(browser, lambda s: s.get("connected") is True)
            uav2.publish(f"{PREFIX}/2/state", _state(2, 1, 2.5, 3.5))
            wait_for(browser, lambda s: [t["x"] for t in s["trackers"]] == [2.5])
            junk = [
                (f"{PREFIX}/2/state", p) for p in malformed_payloads(random.Random(5), JUNK_COUNT)
            ]
            junk += _one_field_wrong()
            for topic, payload in junk:
                uav2.publish(topic, payload)
            uav2.publish(f"{PREFIX}/2/state", _state(2, 2, 7.5, 4.5))
            state = wait_for(browser, lambda s: [t["x"] for t in s["trackers"]] == [7.5])
            # everything the broker delivered was counted: two kept, the junk dropped
            assert state["kept"] == 2
            assert state["received"] == 2 + sum(state["dropped"].values())
            big = sum(1 for _, p in junk if len(p) > 256 * 1024)
            assert sum(state["dropped"].values()) >= len(junk) - big
            assert state["error"] is None
            severe = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
            assert severe == []

            # the viewer forges uav 2's state: the broker drops it, nobody hears it
            viewer.publish(f"{PREFIX}/2/state", _state(2, 3, 30.5, 20.5))
            time.sleep(0.5)
            uav2.publish(f"{PREFIX}/2/state", _state(2, 4, 9.5, 9.5))  # the marker after it
            wait_for(browser, lambda s: [t["x"] for t in s["trackers"]] == [9.5])
            deadline = time.monotonic() + 10
            while not any(b"9.5" in m.payload for m in uav3.messages):
                assert time.monotonic() < deadline, "the marker never reached uav3"
                time.sleep(0.05)
            for heard in (uav3.messages, viewer.messages):
                assert not any(b"30.5" in m.payload for m in heard)
            assert page_state(browser)["kept"] == 3
    finally:
        for client in (uav2, uav3, viewer):
            client.close()
