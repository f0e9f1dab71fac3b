"""``companion --mock``'s live map and GCS options: the flags, and the view server as a child.

``--view`` gives the embedded broker a WebSocket listener and starts the map's server
(``python -m companion.adapters.view_server``, a child stopped by its pid, as the broker and the
mock are); the page logs in as the read-only ``viewer``. ``--gcs``/``--gcs-port`` are passed on
to the ``sitl-mock serve`` child, whose convention they are (one UDP port, 14550 by default, for
every vehicle: QGroundControl tells them apart by sysid).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
from collections.abc import AsyncIterator
from pathlib import Path

from companion.adapters.broker_auth import VIEWER_PASSWORD_FILE
from companion.core.mission import ConfigError
from companion.processes import (
    VIEW_READY_PREFIX,
    ChildFailed,
    read_ready_line_async,
    stop_async,
    view_command,
)

#: How long the view server may take to print its start line.
VIEW_START_TIMEOUT_S = 20.0
#: How long it has after SIGTERM before SIGKILL.
VIEW_STOP_GRACE_S = 2.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--view``, ``--view-port``, ``--gcs`` and ``--gcs-port``."""
    parser.add_argument(
        "--view",
        action="store_true",
        help="with --mock: serve the live map in a browser (prints its URL)",
    )
    parser.add_argument(
        "--view-port", type=int, default=0, help="the live map's HTTP port (default: a free one)"
    )
    parser.add_argument(
        "--gcs",
        action="store_true",
        help="with --mock: the mock also sends the vehicle to a ground station's UDP port, as"
        " `sitl-mock serve --gcs` does",
    )
    parser.add_argument(
        "--gcs-port", type=int, help="with --gcs: that port (default: serve's, 14550)"
    )


def check(args: argparse.Namespace) -> None:
    """``--view`` and ``--gcs`` are ``--mock``'s: they need its broker and its mock.

    Raises:
        ConfigError: one of them without ``--mock``, or ``--view`` with ``--broker`` (the page
            reaches the embedded broker's WebSocket listener).
    """
    for flag, given in (("--view", args.view), ("--gcs", args.gcs)):
        if given and not args.mock:
            raise ConfigError("companion", flag, "needs --mock")
    if args.view and args.broker is not None:
        raise ConfigError("companion", "--view", "needs the embedded broker (not --broker)")


def serve_arguments(args: argparse.Namespace) -> list[str]:
    """What ``companion --mock`` passes on to its ``sitl-mock serve`` child for the GCS."""
    if not args.gcs:
        return []
    return ["--gcs"] + ([] if args.gcs_port is None else ["--gcs-port", str(args.gcs_port)])


@contextlib.asynccontextmanager
async def view_server_child(
    mission: Path, ws_url: str, keys: Path | None, port: int = 0
) -> AsyncIterator[tuple[str, int]]:
    """Run the view server until the block ends; yields (the page's URL, its pid).

    Raises:
        RuntimeError: it did not start (its error quoted).
    """
    password_file = None if keys is None else keys / VIEWER_PASSWORD_FILE
    command = view_command(mission, ws_url, password_file, port)
    proc = await asyncio.create_subprocess_exec(
        *command,
        stdin=asyncio.subprocess.DEVNULL,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    try:
        try:
            line = await read_ready_line_async(
                proc, VIEW_READY_PREFIX, VIEW_START_TIMEOUT_S, name="view server"
            )
        except ChildFailed as exc:
            raise RuntimeError(str(exc)) from None
        yield line[len(VIEW_READY_PREFIX) :].strip(), proc.pid
    finally:
        await stop_async(proc, VIEW_STOP_GRACE_S)
