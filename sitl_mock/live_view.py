"""``sitl-mock run``'s live map and GCS options: the flags, and the view server as a child.

The map's server is ``python -m companion.adapters.view_server`` (started as a command, as the
broker is: the harness imports nothing of the companion's adapters); the page it serves reaches
the run's embedded broker over its WebSocket listener as the read-only ``viewer`` user.
``--gcs``/``--gcs-port`` are passed on to ``sitl-mock serve`` (``sitl_mock/serve_cli.py``), so a
ground station sees every vehicle of the run on one port, as with ``serve``.
"""

from __future__ import annotations

import argparse
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from companion.processes import VIEW_READY_PREFIX, ChildFailed, read_ready_line, stop, view_command
from sitl_mock.serve import GCS_PORT

#: The viewer's password file in the run's key folder (``broker_auth.VIEWER_PASSWORD_FILE``).
VIEWER_PASSWORD_FILE = "broker-viewer-password"
#: How long the view server may take to print its start line.
VIEW_START_TIMEOUT_S = 20.0
#: How long it has after SIGTERM before SIGKILL.
VIEW_STOP_GRACE_S = 3.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--no-view``, ``--view-port``, ``--gcs`` and ``--gcs-port``."""
    parser.add_argument(
        "--no-view", action="store_true", help="do not serve the live map in a browser"
    )
    parser.add_argument(
        "--view-port", type=int, default=0, help="the live map's HTTP port (default: a free one)"
    )
    parser.add_argument(
        "--gcs",
        action="store_true",
        help=f"also send every vehicle to one GCS port (default {GCS_PORT}), as serve --gcs does",
    )
    parser.add_argument(
        "--gcs-port", type=int, default=GCS_PORT, help="the GCS port all vehicles send to"
    )


def serve_arguments(args: argparse.Namespace) -> list[str]:
    """What ``sitl-mock run`` passes on to its ``sitl-mock serve`` child for the GCS."""
    return ["--gcs", "--gcs-port", str(args.gcs_port)] if args.gcs else []


@contextmanager
def view_child(mission: Path, ws_url: str, keys: Path | None, port: int = 0) -> Iterator[str]:
    """Run the view server for ``mission`` until the block ends; yields the page's URL.

    Raises:
        RuntimeError: the server did not start (its error quoted).
    """
    password_file = None if keys is None else keys / VIEWER_PASSWORD_FILE
    proc = subprocess.Popen(
        view_command(mission, ws_url, password_file, port),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        try:
            line = read_ready_line(proc, VIEW_READY_PREFIX, VIEW_START_TIMEOUT_S, name="view")
        except ChildFailed as exc:
            raise RuntimeError(str(exc)) from None
        yield line[len(VIEW_READY_PREFIX) :].strip()
    finally:
        stop(proc, VIEW_STOP_GRACE_S)
        for pipe in (proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()
