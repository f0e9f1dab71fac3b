"""Broker fixtures: the embedded amqtt broker always, mosquitto when it is installed."""

from __future__ import annotations

import asyncio
import os
import shutil
import subprocess
from collections.abc import AsyncIterator
from pathlib import Path
from types import TracebackType
from typing import Protocol, Self

import pytest
import pytest_asyncio

from companion.adapters.broker import EmbeddedBroker
from companion.processes import LOCALHOST, free_tcp_port, stop_async, wait_accepting_async


class LocalBroker(Protocol):
    url: str

    async def stop(self) -> None: ...
    async def start(self) -> None: ...
    async def restart(self) -> None: ...


#: Started as root, mosquitto drops to user "mosquitto", which cannot read files in pytest's
#: private tmp folder; "user root" keeps it as it was started.
AS_ROOT = "user root\n" if os.geteuid() == 0 else ""


class MosquittoBroker:
    """A mosquitto child on 127.0.0.1 with a generated config; stopped by the pid we started."""

    def __init__(
        self,
        workdir: Path,
        port: int | None = None,
        password_file: Path | None = None,
        config_text: str | None = None,
    ) -> None:
        self.host = LOCALHOST
        self.port = port or free_tcp_port()
        self.config = workdir / "mosquitto.conf"
        self._process: asyncio.subprocess.Process | None = None
        if config_text is None:
            auth = (
                f"allow_anonymous false\npassword_file {password_file}\n{AS_ROOT}"
                if password_file is not None
                else "allow_anonymous true\n"
            )
            config_text = f"listener {self.port} {self.host}\n{auth}persistence false\n"
        self.config.write_text(config_text)  # a caller's own config names its listener itself

    @property
    def url(self) -> str:
        return f"mqtt://{self.host}:{self.port}"

    async def start(self) -> None:
        exe = shutil.which("mosquitto")
        if exe is None:
            pytest.skip("mosquitto is not installed")
        self._process = await asyncio.create_subprocess_exec(
            exe,
            "-c",
            str(self.config),
            stdout=asyncio.subprocess.DEVNULL,
            stderr=asyncio.subprocess.DEVNULL,
        )
        await wait_accepting_async(self.port, 10.0, self.host)

    async def stop(self) -> None:
        process, self._process = self._process, None
        if process is not None:
            await stop_async(process)

    async def restart(self) -> None:
        await self.stop()
        await self.start()

    async def __aenter__(self) -> Self:
        await self.start()
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.stop()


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
async def broker(request: pytest.FixtureRequest, tmp_path: Path) -> AsyncIterator[LocalBroker]:
    """A fresh local broker per test (amqtt child process, or mosquitto)."""
    if request.param == "amqtt":
        async with EmbeddedBroker() as amqtt_broker:
            yield amqtt_broker
    else:
        async with MosquittoBroker(tmp_path) as mosquitto:
            yield mosquitto


SHIPPED_BROKER = Path(__file__).resolve().parents[2] / "docs" / "mosquitto"


def shipped_fleet_config(workdir: Path, sysids: tuple[int, ...]) -> tuple[int, str, dict[int, str]]:
    """docs/mosquitto/'s config and ACL on a free port, a user uav<S> per sysid.

    Returns:
        The port, the config text and each user's password (``pw-uav<S>``).
    """
    tool = shutil.which("mosquitto_passwd")
    if tool is None or shutil.which("mosquitto") is None:
        pytest.skip("mosquitto / mosquitto_passwd are not installed")
    passwords = workdir / "passwd"
    users = {s: f"pw-uav{s}" for s in sysids}
    for n, (s, password) in enumerate(users.items()):
        create = ["-c"] if n == 0 else []
        subprocess.run([tool, "-b", *create, str(passwords), f"uav{s}", password], check=True)
    acl = workdir / "acl"
    acl.write_text((SHIPPED_BROKER / "acl").read_text())
    port = free_tcp_port()
    config = (
        (SHIPPED_BROKER / "mosquitto.conf")
        .read_text()
        .replace("listener 1883 0.0.0.0", f"listener {port} 127.0.0.1")
        .replace("listener 9001 0.0.0.0", f"listener {free_tcp_port()} 127.0.0.1")
        .replace("password_file passwd", f"password_file {passwords}")
        .replace("acl_file acl", f"acl_file {acl}")
    )
    assert f"listener {port}" in config
    assert str(acl) in config
    return port, config + AS_ROOT, users
