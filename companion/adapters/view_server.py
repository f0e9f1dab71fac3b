"""The live map's HTTP server: the page, its mission and how to reach the fleet (asyncio).

A small GET-only HTTP/1.1 server on 127.0.0.1 (one request per connection) serving:

- ``/`` and the page's static files (``companion/view/static/``, package data);
- ``/mission.json``: the map, areas and known obstacles (``companion.view.mission_view``);
- ``/config.json``: live mode, the broker's MQTT-over-WebSocket URL, the mission's topic prefix
  and the read-only ``viewer`` user's login (``broker_auth.VIEWER_USERNAME``: it can subscribe
  and never publish, so handing it to a local page costs nothing); or playback mode;
- ``/traffic.json`` in playback mode: a finished run folder's fleet traffic
  (``companion.view.playback_feed``), which the page replays with its slider.

Run as a child by ``sitl-mock run`` and ``companion --mock --view``, and by ``uavtrack view``::

    python -m companion.adapters.view_server --mission M.toml --ws-url ws://127.0.0.1:P
    python -m companion.adapters.view_server --run-dir RUN_DIR

It prints ``VIEW_READY_PREFIX URL`` once it listens and serves until SIGTERM/SIGINT.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import TracebackType
from typing import Any, Self

from companion.adapters.broker_auth import VIEWER_USERNAME
from companion.core.mission import ConfigError
from companion.core.mission_loader import load_mission
from companion.processes import VIEW_READY_PREFIX
from companion.view.mission_view import mission_view
from companion.view.playback_feed import PlaybackError, fleet_traffic, load_run_mission

#: The static files the page is made of: nothing else under ``/`` is served.
STATIC_FILES: Mapping[str, str] = {
    "index.html": "text/html; charset=utf-8",
    "view.js": "text/javascript; charset=utf-8",
    "view_model.js": "text/javascript; charset=utf-8",
    "view.css": "text/css; charset=utf-8",
    "mqtt.min.js": "text/javascript; charset=utf-8",
}
#: A request line and headers longer than this are refused (the page sends a few hundred bytes).
MAX_REQUEST_BYTES = 16 * 1024
#: How long a client may take to send its request.
REQUEST_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class ViewContent:
    """What the server hands out besides the static files.

    Attributes:
        mission: ``mission.json``'s object.
        config: ``config.json``'s object.
        traffic: playback's fleet traffic, None in live mode.
    """

    mission: Mapping[str, Any]
    config: Mapping[str, Any]
    traffic: Sequence[Mapping[str, Any]] | None = None
    _bodies: dict[str, bytes] = field(default_factory=dict, repr=False, compare=False)

    def body(self, name: str) -> bytes | None:
        """The bytes of ``/name``, None if there is no such document."""
        if name not in self._bodies:
            docs = {"mission.json": self.mission, "config.json": self.config}
            if self.traffic is not None:
                docs["traffic.json"] = {"messages": list(self.traffic)}
            if name not in docs:
                return None
            self._bodies[name] = json.dumps(docs[name], separators=(",", ":")).encode()
        return self._bodies[name]


def live_content(
    mission_path: Path, ws_url: str | None, viewer_password: str | None
) -> ViewContent:
    """Live mode: the page subscribes to the fleet at ``ws_url`` (None: no broker to reach)."""
    mission = load_mission(mission_path)
    config = {
        "mode": "live",
        "ws_url": ws_url,
        "username": VIEWER_USERNAME if viewer_password else None,
        "password": viewer_password or None,
        "mission": mission.mission.name,
    }
    return ViewContent(mission_view(mission), config)


def playback_content(run_dir: Path) -> ViewContent:
    """Playback mode: the page replays ``run_dir``'s fleet traffic, no broker.

    Raises:
        PlaybackError: not a run folder with a companion's traffic log.
    """
    mission = load_run_mission(run_dir)
    config = {"mode": "playback", "mission": mission.mission.name, "run_dir": str(run_dir)}
    return ViewContent(mission_view(mission), config, fleet_traffic(run_dir))


class ViewServer:
    """An async context manager serving the page on ``host:port`` (0 = a free port).

    Args:
        content: the documents besides the static files.
        host: the bind address; the page holds a broker login, so keep it on loopback.
        port: the port, 0 for a free one (``port`` tells it once started).
    """

    def __init__(self, content: ViewContent, host: str = "127.0.0.1", port: int = 0) -> None:
        self.content = content
        self.host = host
        self.port = port
        self.requests = 0
        #: browsers that went away before their answer was written (counted, not an error)
        self.disconnects = 0
        self._server: asyncio.Server | None = None
        # open connections, closed by ``stop``: a browser's idle pre-connect would otherwise
        # hold ``wait_closed`` for the request timeout
        self._writers: set[asyncio.StreamWriter] = set()
        self._static = resources.files("companion.view") / "static"

    @property
    def url(self) -> str:
        """``http://HOST:PORT/``."""
        return f"http://{self.host}:{self.port}/"

    async def start(self) -> None:
        """Listen (a bind error is an ``OSError``)."""
        self._server = await asyncio.start_server(self._serve, self.host, self.port)
        self.port = int(self._server.sockets[0].getsockname()[1])

    async def stop(self) -> None:
        """Stop listening and close open connections; idempotent."""
        server, self._server = self._server, None
        if server is not None:
            server.close()
            for writer in list(self._writers):
                writer.close()
            await server.wait_closed()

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

    def response(self, method: str, target: str) -> tuple[int, str, bytes]:
        """Status, content type and body for one request (no I/O: tested directly)."""
        if method not in ("GET", "HEAD"):
            return 405, "text/plain", b"GET only\n"
        name = target.split("?", 1)[0].lstrip("/") or "index.html"
        if name in STATIC_FILES:
            return 200, STATIC_FILES[name], (self._static / name).read_bytes()
        body = self.content.body(name)
        if body is None:
            return 404, "text/plain", b"not found\n"
        return 200, "application/json", body

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._writers.add(writer)
        try:
            await self._answer(reader, writer)
        finally:
            self._writers.discard(writer)
            writer.close()

    async def _answer(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            async with asyncio.timeout(REQUEST_TIMEOUT_S):
                head = await reader.readuntil(b"\r\n\r\n")
            if len(head) > MAX_REQUEST_BYTES:
                raise ValueError("request too long")
            method, target, _ = head.split(b"\r\n", 1)[0].decode("latin-1").split(" ", 2)
            status, kind, body = self.response(method, target)
        except asyncio.IncompleteReadError as exc:
            if not exc.partial:
                return  # closed (or stopped) before a byte of a request: nobody to answer
            status, kind, body, method = 400, "text/plain", b"bad request\n", "GET"
        except (TimeoutError, asyncio.LimitOverrunError, ValueError):
            status, kind, body, method = 400, "text/plain", b"bad request\n", "GET"
        self.requests += 1
        reason = {200: "OK", 400: "Bad Request", 404: "Not Found", 405: "Method Not Allowed"}
        headers = (
            f"HTTP/1.1 {status} {reason[status]}\r\nContent-Type: {kind}\r\n"
            f"Content-Length: {len(body)}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n"
        )
        try:
            writer.write(headers.encode("latin-1") + (body if method != "HEAD" else b""))
            await writer.drain()
        except ConnectionError:
            self.disconnects += 1


async def serve(content: ViewContent, host: str, port: int) -> None:
    """Serve ``content`` until SIGTERM or SIGINT; prints the start line first."""
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    async with ViewServer(content, host, port) as server:
        print(f"{VIEW_READY_PREFIX} {server.url}", flush=True)
        await stop.wait()


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m companion.adapters.view_server``: serve the live map or a run's playback."""
    parser = argparse.ArgumentParser(prog="companion.adapters.view_server", description=__doc__)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--mission", type=Path, help="live: the mission TOML being flown")
    source.add_argument("--run-dir", type=Path, help="playback: a finished run folder")
    parser.add_argument("--ws-url", help="live: the broker's MQTT-over-WebSocket URL")
    parser.add_argument(
        "--viewer-password-file", type=Path, help="live: the viewer user's password (a file)"
    )
    parser.add_argument("--host", default="127.0.0.1", help="bind address (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=0, help="port (default: a free one)")
    args = parser.parse_args(argv)
    try:
        if args.run_dir is not None:
            content = playback_content(args.run_dir)
        else:
            password = None
            if args.viewer_password_file is not None:
                password = args.viewer_password_file.read_text(encoding="utf-8").strip()
            content = live_content(args.mission, args.ws_url, password)
        asyncio.run(serve(content, args.host, args.port))
    except (ConfigError, PlaybackError, OSError) as exc:
        print(f"uavtrack view: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
