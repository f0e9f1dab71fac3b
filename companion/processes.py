"""Child processes on loopback: free ports, readiness, stopping, and the embedded MQTT broker.

Every command that starts children (``companion --mock``, ``sitl-mock run``, the benchmarks,
the multi-process tests) uses these, so a child is always stopped by the pid we started (SIGTERM,
then SIGKILL after a grace period) and "ready" means the same thing everywhere: the child printed
its start line (a port squatter that merely accepts TCP connections cannot fake that), or, for
programs that print none (mosquitto), a TCP connect succeeds.

This module imports nothing else of ``companion``: the harness in ``sitl_mock`` uses it too, and
it starts the broker as a command (``python -m companion.adapters.broker``), not as an import.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import selectors
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Self

LOCALHOST = "127.0.0.1"
#: How long a child has after SIGTERM before it gets SIGKILL.
STOP_GRACE_S = 5.0

BROKER_MODULE = "companion.adapters.broker"
#: The start line of ``python -m companion.adapters.broker`` (followed by ``HOST:PORT``).
BROKER_READY_PREFIX = "amqtt listening"
#: The first line ``sitl-mock serve`` prints, once its vehicle sockets are bound.
SERVE_READY_PREFIX = "sitl-mock serve"
VIEW_MODULE = "companion.adapters.view_server"
#: The start line of ``python -m companion.adapters.view_server`` (followed by the page's URL).
VIEW_READY_PREFIX = "uavtrack view at"


class ChildFailed(RuntimeError):
    """A child process exited, or never printed its start line, before it was ready."""


# -- ports ----------------------------------------------------------------------------------------


def free_tcp_port(host: str = LOCALHOST) -> int:
    """A TCP port that was free a moment ago (a caller that loses the race retries)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def free_udp_port(host: str = LOCALHOST) -> int:
    """A UDP port that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def bind_udp_range(
    count: int, host: str = LOCALHOST, *, attempts: int = 100
) -> list[socket.socket]:
    """``count`` UDP sockets bound to consecutive ports, the lowest first; the caller owns them.

    Raises:
        ValueError: ``count`` < 1.
        RuntimeError: no such range found in ``attempts`` tries.
    """
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    for _ in range(attempts):
        first = free_udp_port(host)
        if first + count - 1 > 65535:
            continue
        held: list[socket.socket] = []
        try:
            for port in range(first, first + count):
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                held.append(sock)
                sock.bind((host, port))
        except OSError:
            for sock in held:
                sock.close()
            continue
        return held
    raise RuntimeError(f"no {count} consecutive free UDP ports on {host}")


def free_udp_range(count: int, host: str = LOCALHOST) -> int:
    """The first of ``count`` consecutive UDP ports that were all free a moment ago."""
    held = bind_udp_range(count, host)
    first = int(held[0].getsockname()[1])
    for sock in held:
        sock.close()
    return first


def tcp_accepts(port: int, host: str = LOCALHOST, timeout_s: float = 0.5) -> bool:
    """Whether a TCP connect to ``host:port`` succeeds now."""
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def wait_accepting(port: int, timeout_s: float, host: str = LOCALHOST) -> None:
    """Poll until a TCP connect to ``host:port`` succeeds.

    Raises:
        TimeoutError: not accepting within ``timeout_s``.
    """
    deadline = time.monotonic() + timeout_s
    while not tcp_accepts(port, host):
        if time.monotonic() > deadline:
            raise TimeoutError(f"nothing accepts on {host}:{port} within {timeout_s:g} s")
        time.sleep(0.05)


async def wait_accepting_async(port: int, timeout_s: float, host: str = LOCALHOST) -> None:
    """:func:`wait_accepting` without blocking the event loop."""
    try:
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
    except TimeoutError:
        raise TimeoutError(f"nothing accepts on {host}:{port} within {timeout_s:g} s") from None


# -- start lines ----------------------------------------------------------------------------------


def last_line(text: str | bytes) -> str:
    """The last non-empty line of a child's output (what explains why it died)."""
    if isinstance(text, bytes):
        text = text.decode("utf-8", "replace")
    lines = text.strip().splitlines()
    return lines[-1] if lines else "no output"


def read_ready_line(
    proc: subprocess.Popen[Any],
    prefix: str,
    timeout_s: float,
    *,
    name: str,
    stderr_file: IO[bytes] | None = None,
) -> str:
    """Wait for the child's first stdout line and check it starts with ``prefix``.

    The line is read byte by byte from the pipe, so nothing after it is consumed. On failure the
    child is stopped and the message (``name`` did not start: …) quotes the last line of its
    stderr (a pipe, or ``stderr_file``).

    Returns:
        The start line, without its newline.

    Raises:
        ChildFailed: the child exited, printed something else, or nothing within ``timeout_s``.
    """
    if proc.stdout is None:
        raise ValueError("the child's stdout must be a pipe")
    fd = proc.stdout.fileno()
    line = bytearray()
    deadline = time.monotonic() + timeout_s
    with selectors.DefaultSelector() as selector:
        selector.register(fd, selectors.EVENT_READ)
        while not line.endswith(b"\n"):
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not selector.select(remaining):
                break
            byte = os.read(fd, 1)
            if not byte:
                break  # the child closed stdout: it exited
            line += byte
    text = line.decode("utf-8", "replace").rstrip("\r\n")
    if line.endswith(b"\n") and text.startswith(prefix):
        return text
    stop(proc)
    errors: str | bytes = ""
    if stderr_file is not None:
        stderr_file.seek(0)
        errors = stderr_file.read()
    elif proc.stderr is not None:
        errors = proc.stderr.read()
    raise ChildFailed(f"{name} did not start: {_why(errors, text)}")


async def read_ready_line_async(
    proc: asyncio.subprocess.Process, prefix: str, timeout_s: float, *, name: str
) -> str:
    """:func:`read_ready_line` for an asyncio child (``name`` names it in the error)."""
    if proc.stdout is None:
        raise ValueError("the child's stdout must be a pipe")
    try:
        async with asyncio.timeout(timeout_s):
            line = await proc.stdout.readline()
    except TimeoutError:
        line = b""
    text = line.decode("utf-8", "replace").rstrip("\r\n")
    if line.endswith(b"\n") and text.startswith(prefix):
        return text
    await stop_async(proc)
    errors = b""
    if proc.stderr is not None:
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(2.0):
                errors = await proc.stderr.read()
    raise ChildFailed(f"{name} did not start: {_why(errors, text)}")


def _why(errors: str | bytes, first_line: str) -> str:
    """The last line of the child's stderr, else what it printed instead of its start line."""
    if errors.strip():
        return last_line(errors)
    return first_line or "no start line"


# -- stopping -------------------------------------------------------------------------------------


def stop(proc: subprocess.Popen[Any], grace_s: float = STOP_GRACE_S) -> int:
    """SIGTERM the child, SIGKILL it after ``grace_s``; idempotent. Returns its exit code."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            proc.wait()
    return proc.returncode


async def stop_async(proc: asyncio.subprocess.Process, grace_s: float = STOP_GRACE_S) -> int:
    """:func:`stop` for an asyncio child."""
    if proc.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            proc.terminate()
        try:
            async with asyncio.timeout(grace_s):
                await proc.wait()
        except TimeoutError:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            await proc.wait()
    assert proc.returncode is not None
    return proc.returncode


def kill_pids(pids: Iterable[int]) -> None:
    """SIGKILL every pid at once, skipping those already gone (the last resort at exit)."""
    for pid in pids:
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)


# -- the embedded broker --------------------------------------------------------------------------


def broker_command(
    port: int,
    host: str = LOCALHOST,
    password_file: Path | None = None,
    acl_file: Path | None = None,
    ws_port: int | None = None,
) -> list[str]:
    """The command line of the embedded amqtt broker child on ``host:port``."""
    cmd = [sys.executable, "-m", BROKER_MODULE, "--host", host, "--port", str(port)]
    if ws_port is not None:
        cmd += ["--ws-port", str(ws_port)]
    if password_file is not None:
        cmd += ["--password-file", str(password_file)]
    if acl_file is not None:
        cmd += ["--acl-file", str(acl_file)]
    return cmd


def view_command(
    mission: Path, ws_url: str | None, viewer_password_file: Path | None, port: int = 0
) -> list[str]:
    """The command line of the live map's server child (``companion/adapters/view_server.py``)
    for ``mission``, reaching the broker at ``ws_url`` as the read-only viewer."""
    cmd = [sys.executable, "-m", VIEW_MODULE, "--mission", str(mission), "--port", str(port)]
    if ws_url is not None:
        cmd += ["--ws-url", ws_url]
    if viewer_password_file is not None:
        cmd += ["--viewer-password-file", str(viewer_password_file)]
    return cmd


class BrokerChild:
    """The embedded MQTT broker (``python -m companion.adapters.broker``) as a child process.

    A context manager; ``start`` returns once the child printed its start line. With no
    ``port``, a free one is picked, and another one if the child could not bind it.

    Args:
        port: the port; None = a free one (kept across ``restart``).
        host: the bind address.
        startup_timeout_s: how long the child may take to print its start line.
        stop_grace_s: how long after SIGTERM before SIGKILL.
        password_file: the users (``adapters/broker_auth.py``); None = anonymous clients.
        acl_file: their topic ACL (needs ``password_file``).
        websocket: also serve MQTT over WebSocket (the live map's), on a free port.
    """

    def __init__(
        self,
        port: int | None = None,
        *,
        host: str = LOCALHOST,
        startup_timeout_s: float = 15.0,
        stop_grace_s: float = STOP_GRACE_S,
        password_file: Path | None = None,
        acl_file: Path | None = None,
        websocket: bool = False,
    ) -> None:
        if acl_file is not None and password_file is None:
            raise ValueError("an ACL needs a password file (anonymous users have no names)")
        self.password_file = password_file
        self.acl_file = acl_file
        self.host = host
        self.port = port or 0
        self._fixed_port = port is not None
        self.startup_timeout_s = startup_timeout_s
        self.stop_grace_s = stop_grace_s
        self._proc: subprocess.Popen[bytes] | None = None
        self._aborted = False
        self.websocket = websocket
        #: the WebSocket listener's port once started (0 without ``websocket``)
        self.ws_port = 0

    @property
    def url(self) -> str:
        """``mqtt://HOST:PORT``."""
        return f"mqtt://{self.host}:{self.port}"

    @property
    def ws_url(self) -> str | None:
        """``ws://HOST:PORT`` of the WebSocket listener, None without one."""
        return f"ws://{self.host}:{self.ws_port}" if self.ws_port else None

    @property
    def pid(self) -> int | None:
        """The child's pid while it runs."""
        return None if self._proc is None else self._proc.pid

    def start(self) -> None:
        """Start the child and wait for its start line.

        Raises:
            ChildFailed: the child exited or never got ready (the message quotes its stderr).
        """
        if self._proc is not None:
            raise RuntimeError("broker already running")
        self._aborted = False
        attempts = 1 if self._fixed_port or self.port else 3
        failure = ChildFailed("the broker was not started")
        for _ in range(attempts):
            if self._aborted:
                break
            if not self.port:
                self.port = free_tcp_port(self.host)
            if self.websocket and not self.ws_port:
                self.ws_port = free_tcp_port(self.host)
            try:
                self._spawn()
                return
            except ChildFailed as exc:
                failure = exc
                self.ws_port = 0
                if not self._fixed_port:
                    self.port = 0  # someone may have taken the port meanwhile: pick another
        raise failure

    def _spawn(self) -> None:
        # stderr goes to a file: a pipe nobody drains would fill up and stall the broker
        with tempfile.TemporaryFile() as stderr_file:
            proc = subprocess.Popen(
                broker_command(
                    self.port,
                    self.host,
                    self.password_file,
                    self.acl_file,
                    self.ws_port if self.websocket else None,
                ),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=stderr_file,
            )
            self._proc = proc
            try:
                read_ready_line(
                    proc,
                    BROKER_READY_PREFIX,
                    self.startup_timeout_s,
                    name=BROKER_MODULE,
                    stderr_file=stderr_file,
                )
            except ChildFailed as exc:
                self._proc = None
                assert proc.stdout is not None
                proc.stdout.close()
                raise ChildFailed(f"embedded broker on port {self.port}: {exc}") from None

    def abort(self) -> None:
        """From another thread, while ``start`` runs: SIGTERM the child so ``start`` fails now."""
        self._aborted = True
        proc = self._proc
        if proc is not None and proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGTERM)

    def stop(self) -> None:
        """SIGTERM the child, SIGKILL it after ``stop_grace_s``; idempotent."""
        proc, self._proc = self._proc, None
        if proc is not None:
            stop(proc, self.stop_grace_s)
            assert proc.stdout is not None
            proc.stdout.close()

    def kill(self) -> None:
        """SIGKILL the child at once (a broker crash, for tests)."""
        proc, self._proc = self._proc, None
        if proc is not None:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            proc.wait()
            assert proc.stdout is not None
            proc.stdout.close()

    def restart(self) -> None:
        """Stop and start again on the same port."""
        self.stop()
        self.start()

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
