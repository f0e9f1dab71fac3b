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
from collections.abc import Sequence
from types import TracebackType
from typing import Any, Self

from companion.errors import BusError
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


def broker_config(host: str, port: int) -> dict[str, Any]:
    """amqtt configuration: one TCP listener, anonymous clients, no $SYS or packet logging.

    A ``plugins`` key replaces amqtt's defaults (which include a noisy packet logger and a
    ``$SYS`` publisher), so list only what we want.
    """
    return {
        "listeners": {"default": {"type": "tcp", "bind": f"{host}:{port}"}},
        "plugins": {"amqtt.plugins.authentication.AnonymousAuthPlugin": {"allow_anonymous": True}},
    }


class EmbeddedBroker:
    """Async context manager over :class:`companion.processes.BrokerChild` (the one launcher).

    The child's start and stop block for at most their timeouts, so they run in a worker
    thread; a cancelled ``start`` stops the child it was starting before it re-raises.

    Args:
        port: the port; None = a free one.
        startup_timeout_s: how long the child may take to print its start line.
        stop_timeout_s: how long after SIGTERM before SIGKILL.
    """

    def __init__(
        self,
        port: int | None = None,
        *,
        startup_timeout_s: float = 15.0,
        stop_timeout_s: float = 5.0,
    ) -> None:
        self._child = BrokerChild(
            port, startup_timeout_s=startup_timeout_s, stop_grace_s=stop_timeout_s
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


async def serve(host: str, port: int) -> None:
    """Run an amqtt broker in this process until SIGTERM or SIGINT."""
    # imported here: only the child needs amqtt, which the drone side need not install
    from amqtt.broker import Broker

    broker = Broker(broker_config(host, port))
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
    args = parser.parse_args(argv)
    # amqtt logs every client that vanishes; only errors are worth a line in the stderr file
    logging.basicConfig(level=logging.ERROR)
    try:
        asyncio.run(serve(args.host, args.port))
    except ModuleNotFoundError as exc:
        print(f"broker: {exc} ({SIM_EXTRA_HINT})", file=sys.stderr)
        return 2
    except Exception as exc:  # amqtt wraps bind errors in BrokerError; report any start failure
        print(f"broker: cannot serve on {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
