"""The command lines of the children the project starts, and the embedded MQTT broker child.

The broker is started as a command (``python -m companion.adapters.broker``), never imported, so
this package imports nothing else of ``companion``.
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Self

from companion.processes.children import STOP_GRACE_S, ChildFailed, read_ready_line, stop
from companion.processes.ports import LOCALHOST, free_tcp_port

BROKER_MODULE = "companion.adapters.broker"


#: The start line of ``python -m companion.adapters.broker`` (followed by ``HOST:PORT``).
BROKER_READY_PREFIX = "amqtt listening"


VIEW_MODULE = "companion.adapters.view_server"


#: The start line of ``python -m companion.adapters.view_server`` (followed by the page's URL).
VIEW_READY_PREFIX = "uavtrack view at"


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
