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
import socket
import sys
import tempfile
from collections.abc import Sequence
from types import TracebackType
from typing import IO, Any, Self

from companion.errors import BusError

log = logging.getLogger(__name__)

LOCALHOST = "127.0.0.1"
#: What the child prints on stdout once it listens.
READY_LINE = b"amqtt listening"


def broker_config(host: str, port: int) -> dict[str, Any]:
    """amqtt configuration: one TCP listener, anonymous clients, no $SYS or packet logging.

    A ``plugins`` key replaces amqtt's defaults (which include a noisy packet logger and a
    ``$SYS`` publisher), so list only what we want.
    """
    return {
        "listeners": {"default": {"type": "tcp", "bind": f"{host}:{port}"}},
        "plugins": {"amqtt.plugins.authentication.AnonymousAuthPlugin": {"allow_anonymous": True}},
    }


def _tail(file: IO[bytes]) -> str:
    file.seek(0)
    lines = file.read().decode("utf-8", "replace").strip().splitlines()
    return lines[-1] if lines else "no output"


def free_port(host: str = LOCALHOST) -> int:
    """A TCP port that was free a moment ago (the caller retries if it got taken meanwhile)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


async def wait_until_accepting(host: str, port: int, timeout_s: float) -> None:
    """Poll until a TCP connect to ``host:port`` succeeds.

    Raises:
        TimeoutError: not accepting within ``timeout_s``.
    """
    async with asyncio.timeout(timeout_s):
        while True:
            try:
                _, writer = await asyncio.open_connection(host, port)
            except OSError:
                await asyncio.sleep(0.05)
                continue
            writer.close()
            with contextlib.suppress(OSError):
                await writer.wait_closed()
            return


class EmbeddedBroker:
    """Async context manager running amqtt in a child process bound to 127.0.0.1.

    Args:
        port: the port; None = a free one.
        startup_timeout_s: how long the child may take to accept connections.
        stop_timeout_s: how long after SIGTERM before SIGKILL.

    Attributes:
        host: always ``127.0.0.1``.
        port: the listening port (fixed across ``restart``).
    """

    def __init__(
        self,
        port: int | None = None,
        *,
        startup_timeout_s: float = 15.0,
        stop_timeout_s: float = 5.0,
    ) -> None:
        self.host = LOCALHOST
        self._fixed_port = port
        self.port = port or 0
        self.startup_timeout_s = startup_timeout_s
        self.stop_timeout_s = stop_timeout_s
        self._process: asyncio.subprocess.Process | None = None

    @property
    def url(self) -> str:
        """``mqtt://127.0.0.1:PORT``."""
        return f"mqtt://{self.host}:{self.port}"

    @property
    def pid(self) -> int | None:
        """The child's pid while running."""
        return None if self._process is None else self._process.pid

    async def start(self) -> None:
        """Start the child and wait until it accepts connections.

        Raises:
            BusError: the child exited or never accepted connections.
        """
        if self._process is not None:
            raise RuntimeError("broker already running")
        attempts = 1 if self._fixed_port is not None or self.port else 3
        last = ""
        for _ in range(attempts):
            if not self.port:
                self.port = free_port(self.host)
            try:
                await self._spawn()
                return
            except BusError as exc:
                last = str(exc)
                if self._fixed_port is None:
                    self.port = 0  # maybe someone took the port: pick another
        raise BusError(last)

    async def _spawn(self) -> None:
        # stderr goes to a file: a pipe nobody drains would fill up and stall the broker
        stderr_file = await asyncio.to_thread(tempfile.TemporaryFile)
        try:
            process = await asyncio.create_subprocess_exec(
                sys.executable,
                "-m",
                "companion.adapters.broker",
                "--host",
                self.host,
                "--port",
                str(self.port),
                stdin=asyncio.subprocess.DEVNULL,
                stdout=asyncio.subprocess.PIPE,
                stderr=stderr_file,
            )
            self._process = process
            assert process.stdout is not None
            try:
                # the child prints one line once amqtt is bound; a port squatter that merely
                # accepts TCP connections cannot fake that
                async with asyncio.timeout(self.startup_timeout_s):
                    line = await process.stdout.readline()
            except TimeoutError:
                line = b""
            if line.startswith(READY_LINE):
                return
            await self.stop()
            detail = await asyncio.to_thread(_tail, stderr_file)
        finally:
            await asyncio.to_thread(stderr_file.close)
        raise BusError(f"embedded broker on port {self.port} did not start: {detail}")

    async def stop(self) -> None:
        """SIGTERM the child, SIGKILL it after ``stop_timeout_s``; idempotent."""
        process, self._process = self._process, None
        if process is None or process.returncode is not None:
            return
        process.terminate()
        try:
            async with asyncio.timeout(self.stop_timeout_s):
                await process.wait()
        except TimeoutError:
            log.warning("broker pid %d ignored SIGTERM; killing it", process.pid)
            process.kill()
            await process.wait()

    async def kill(self) -> None:
        """SIGKILL the child at once (a broker crash, for tests)."""
        process, self._process = self._process, None
        if process is not None and process.returncode is None:
            process.kill()
            await process.wait()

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
    from amqtt.broker import Broker  # imported here: only the child needs amqtt loaded

    broker = Broker(broker_config(host, port))
    await broker.start()
    print(f"{READY_LINE.decode()} {host}:{port}", flush=True)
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
    except Exception as exc:  # amqtt wraps bind errors in BrokerError; report any start failure
        print(f"broker: cannot serve on {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
