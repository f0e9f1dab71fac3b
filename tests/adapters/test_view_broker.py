"""The live map's broker side: the WebSocket listener and the read-only viewer, on the embedded
amqtt broker (the run's users) and on mosquitto with docs/mosquitto/ (its shipped config)."""

from __future__ import annotations

import asyncio
import json
import re
import shutil
import subprocess
from collections.abc import AsyncIterator
from contextlib import AsyncExitStack
from dataclasses import dataclass
from pathlib import Path

import aiomqtt
import pytest
import pytest_asyncio

from companion.adapters.broker import EmbeddedBroker
from companion.adapters.broker_auth import VIEWER_USERNAME, make_broker_auth
from companion.processes import wait_accepting_async
from tests.adapters.conftest import MosquittoBroker, shipped_fleet_config
from tests.adapters.test_mqtt_bus import _state_payload

PREFIX = "uavtrack/m/uav"


@dataclass
class Fleet:
    """A broker's TCP and WebSocket ports and each user's password."""

    port: int
    ws_port: int
    passwords: dict[str, str]


@pytest_asyncio.fixture(
    params=[
        pytest.param("amqtt", id="amqtt"),
        pytest.param(
            "mosquitto",
            id="mosquitto",
            marks=pytest.mark.skipif(
                shutil.which("mosquitto") is None, reason="mosquitto is not installed"
            ),
        ),
    ]
)
async def fleet(request: pytest.FixtureRequest, tmp_path: Path) -> AsyncIterator[Fleet]:
    async with AsyncExitStack() as stack:
        if request.param == "amqtt":
            auth = make_broker_auth(tmp_path, [2, 3])
            broker = await stack.enter_async_context(EmbeddedBroker(auth=auth, websocket=True))
            assert broker.ws_url is not None
            ws_port = int(broker.ws_url.rsplit(":", 1)[1])
            passwords = {f"uav{s}": p for s, p in auth.passwords.items()}
            yield Fleet(broker.port, ws_port, {**passwords, VIEWER_USERNAME: auth.viewer_password})
            return
        port, config, users = shipped_fleet_config(tmp_path, (2, 3))
        tool = shutil.which("mosquitto_passwd")
        assert tool is not None
        viewer = [tool, "-b", str(tmp_path / "passwd"), "viewer", "pw-viewer"]
        await asyncio.to_thread(subprocess.run, viewer, check=True)
        found = re.search(r"listener (\d+) 127\.0\.0\.1\nprotocol websockets", config)
        assert found, "the shipped config has a WebSocket listener"
        await stack.enter_async_context(MosquittoBroker(tmp_path, port=port, config_text=config))
        await wait_accepting_async(int(found[1]), 10.0)  # opened just after the TCP listener
        passwords = {f"uav{s}": p for s, p in users.items()}
        yield Fleet(port, int(found[1]), {**passwords, VIEWER_USERNAME: "pw-viewer"})


def _client(fleet: Fleet, user: str, *, websocket: bool = False) -> aiomqtt.Client:
    return aiomqtt.Client(
        "127.0.0.1",
        fleet.ws_port if websocket else fleet.port,
        username=user,
        password=fleet.passwords[user],
        transport="websockets" if websocket else "tcp",
        protocol=aiomqtt.ProtocolVersion.V311,
    )


async def _epochs_until(client: aiomqtt.Client, epoch: int) -> list[int]:
    """The state epochs ``client`` receives, up to and including ``epoch``."""
    seen: list[int] = []
    async with asyncio.timeout(10):
        async for message in client.messages:
            assert isinstance(message.payload, bytes)
            seen.append(json.loads(message.payload)["epoch"])
            if seen[-1] == epoch:
                return seen
    return seen


@pytest.mark.integration
@pytest.mark.asyncio
async def test_the_viewer_reads_the_fleet_over_websocket_and_cannot_publish(fleet: Fleet) -> None:
    async with (
        _client(fleet, VIEWER_USERNAME, websocket=True) as viewer,
        _client(fleet, "uav2") as uav2,
        _client(fleet, "uav3") as uav3,
    ):
        for client in (viewer, uav3):
            await client.subscribe("uavtrack/#", qos=1)
        # the viewer forges uav 2's state, then uav 2 publishes its own: only that one arrives
        await viewer.publish(f"{PREFIX}/2/state", _state_payload(2, 1, epoch=666), qos=1)
        await asyncio.sleep(0.3)
        await uav2.publish(f"{PREFIX}/2/state", _state_payload(2, 1, epoch=200), qos=1)
        assert await _epochs_until(uav3, 200) == [200]
        assert await _epochs_until(viewer, 200) == [200]  # it reads over the WebSocket
