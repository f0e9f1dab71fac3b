"""An embedded amqtt MQTT broker, run as a child process on 127.0.0.1 (for ``--mock`` and tests).

A child process, not a task in our loop: the broker then cannot stall the setpoint stream, it is
stopped by the pid we started, and killing it is a faithful "broker crashed" test. Run directly,
``python -m companion.adapters.broker --port N`` serves until SIGTERM/SIGINT.

Typical use::

    async with EmbeddedBroker() as broker:
        async with MqttBus(broker.url, "three_areas", sysid=2) as bus:
            ...
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import signal
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Self

from companion.adapters.broker_auth import BrokerAuth, load_acl
from companion.errors import BusError, ConfigError
from companion.processes import BROKER_READY_PREFIX, LOCALHOST, BrokerChild, ChildFailed
from companion.processes import free_tcp_port as free_port

__all__ = [
    "SIM_EXTRA_HINT",
    "EmbeddedBroker",
    "broker_config",
    "free_port",
    "main",
    "serve",
]

#: What to install when amqtt (an optional dependency: the drone side needs no broker) is missing.
SIM_EXTRA_HINT = "pip install 'uavtrack[sim]'"

log = logging.getLogger(__name__)


def broker_config(
    host: str,
    port: int,
    password_file: Path | None = None,
    acl: Mapping[str, Mapping[str, list[str]]] | None = None,
    ws_port: int | None = None,
) -> dict[str, Any]:
    """amqtt configuration: one TCP listener (and a WebSocket one on ``ws_port``, for the
    browser's live map, ``companion/view/``), no $SYS or packet logging.

    Without ``password_file`` clients are anonymous (tests, ``--insecure``); with it only its
    users get a session, and ``acl`` (``broker_auth.fleet_acl``'s tables) says what each may
    subscribe to and publish on. A ``plugins`` key replaces amqtt's defaults (which include a
    noisy packet logger and a ``$SYS`` publisher), so list only what we want.
    """
    plugins: dict[str, Any]
    if password_file is None:
        plugins = {"amqtt.plugins.authentication.AnonymousAuthPlugin": {"allow_anonymous": True}}
    else:
        plugins = {
            "amqtt.plugins.authentication.FileAuthPlugin": {"password_file": str(password_file)},
            # named, not imported: this module must import without amqtt
            "companion.adapters.broker_plugins.TrackerClientIds": {},
        }
        if acl is not None:
            plugins["amqtt.plugins.topic_checking.TopicAccessControlListPlugin"] = {
                key: {user: list(topics) for user, topics in table.items()}
                for key, table in acl.items()
            }
    listeners: dict[str, Any] = {"default": {"type": "tcp", "bind": f"{host}:{port}"}}
    if ws_port is not None:
        listeners["ws"] = {"type": "ws", "bind": f"{host}:{ws_port}"}
    return {"listeners": listeners, "plugins": plugins}


class EmbeddedBroker:
    """Async context manager over :class:`companion.processes.BrokerChild` (the one launcher).

    The child's start and stop block for at most their timeouts, so they run in a worker
    thread; a cancelled ``start`` stops the child it was starting before it re-raises.

    Args:
        port: the port; None = a free one.
        startup_timeout_s: how long the child may take to print its start line.
        stop_timeout_s: how long after SIGTERM before SIGKILL.
        auth: users, passwords and ACL (``broker_auth.make_broker_auth``); None = anonymous.
        websocket: also serve MQTT over WebSocket (``ws_url``) for the browser's live map.
    """

    def __init__(
        self,
        port: int | None = None,
        *,
        startup_timeout_s: float = 15.0,
        stop_timeout_s: float = 5.0,
        auth: BrokerAuth | None = None,
        websocket: bool = False,
    ) -> None:
        self._child = BrokerChild(
            port,
            startup_timeout_s=startup_timeout_s,
            stop_grace_s=stop_timeout_s,
            password_file=None if auth is None else auth.password_file,
            acl_file=None if auth is None else auth.acl_file,
            websocket=websocket,
        )

    @property
    def host(self) -> str:
        """The bind address, ``127.0.0.1``."""
        return self._child.host

    @property
    def port(self) -> int:
        """The listening port (fixed across ``restart``)."""
        return self._child.port

    @property
    def url(self) -> str:
        """``mqtt://127.0.0.1:PORT``."""
        return self._child.url

    @property
    def ws_url(self) -> str | None:
        """``ws://127.0.0.1:PORT`` of the WebSocket listener, None without one."""
        return self._child.ws_url

    @property
    def pid(self) -> int | None:
        """The child's pid while running."""
        return self._child.pid

    async def start(self) -> None:
        """Start the child and wait until it listens.

        Raises:
            BusError: the child exited or never got ready.
        """
        starting = asyncio.ensure_future(asyncio.to_thread(self._child.start))
        try:
            await asyncio.shield(starting)
        except asyncio.CancelledError:
            self._child.abort()  # the start line never comes now: the thread returns at once
            with contextlib.suppress(Exception):
                await starting
            await asyncio.to_thread(self._child.stop)
            raise
        except ChildFailed as exc:
            raise BusError(str(exc)) from None

    async def stop(self) -> None:
        """SIGTERM the child, SIGKILL it after ``stop_timeout_s``; idempotent."""
        await asyncio.to_thread(self._child.stop)

    async def kill(self) -> None:
        """SIGKILL the child at once (a broker crash, for tests)."""
        await asyncio.to_thread(self._child.kill)

    async def restart(self) -> None:
        """Stop and start again on the same port."""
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


async def serve(
    host: str,
    port: int,
    password_file: Path | None = None,
    acl_file: Path | None = None,
    ws_port: int | None = None,
) -> None:
    """Run an amqtt broker in this process until SIGTERM or SIGINT."""
    # imported here: only the child needs amqtt, which the drone side need not install
    from amqtt.broker import Broker

    acl = load_acl(acl_file) if acl_file is not None else None
    broker = Broker(broker_config(host, port, password_file, acl, ws_port))
    await broker.start()
    print(f"{BROKER_READY_PREFIX} {host}:{port}", flush=True)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    try:
        await stop.wait()
    finally:
        await broker.shutdown()


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m companion.adapters.broker --port N``: serve MQTT on 127.0.0.1:N."""
    parser = argparse.ArgumentParser(prog="companion.adapters.broker", description=__doc__)
    parser.add_argument("--host", default=LOCALHOST, help="bind address (default 127.0.0.1)")
    parser.add_argument("--port", type=int, required=True, help="TCP port")
    parser.add_argument(
        "--password-file", type=Path, help="user:argon2 lines; no anonymous clients"
    )
    parser.add_argument("--acl-file", type=Path, help="broker_auth's JSON topic ACL")
    parser.add_argument("--ws-port", type=int, help="also serve MQTT over WebSocket on this port")
    args = parser.parse_args(argv)
    if args.acl_file is not None and args.password_file is None:
        print(
            "broker: --acl-file needs --password-file (an ACL of anonymous users)", file=sys.stderr
        )
        return 2
    # amqtt logs every client that vanishes; only errors are worth a line in the stderr file
    logging.basicConfig(level=logging.ERROR)
    try:
        asyncio.run(serve(args.host, args.port, args.password_file, args.acl_file, args.ws_port))
    except ModuleNotFoundError as exc:
        print(f"broker: {exc} ({SIM_EXTRA_HINT})", file=sys.stderr)
        return 2
    except ConfigError as exc:
        print(f"broker: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # amqtt wraps bind errors in BrokerError; report any start failure
        print(f"broker: cannot serve on {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
