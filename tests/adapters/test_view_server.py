"""companion.adapters.view_server: what it serves, over a real loopback socket."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from companion.adapters.view_server import (
    STATIC_FILES,
    ViewContent,
    ViewServer,
    live_content,
    playback_content,
)
from companion.view.playback_feed import PlaybackError

MISSION = Path(__file__).resolve().parents[1] / "view" / "live_chase.toml"


@pytest.fixture
def server() -> ViewServer:
    return ViewServer(live_content(MISSION, "ws://127.0.0.1:9", "pw"))


@pytest.mark.parametrize(
    ("method", "target", "status", "kind"),
    [
        pytest.param("GET", "/", 200, "text/html; charset=utf-8", id="page"),
        pytest.param("GET", "/view.js?v=1", 200, "text/javascript; charset=utf-8", id="script"),
        pytest.param("GET", "/mission.json", 200, "application/json", id="mission"),
        pytest.param("GET", "/traffic.json", 404, "text/plain", id="no-traffic-when-live"),
        pytest.param("GET", "/../pyproject.toml", 404, "text/plain", id="no-escape"),
        pytest.param("GET", "/__init__.py", 404, "text/plain", id="not-a-page-file"),
        pytest.param("POST", "/", 405, "text/plain", id="get-only"),
    ],
)
def test_it_serves_the_page_files_and_documents_only(
    server: ViewServer, method: str, target: str, status: int, kind: str
) -> None:
    got = server.response(method, target)
    assert got[:2] == (status, kind)


def test_every_page_file_ships_and_the_config_holds_the_viewer_login(server: ViewServer) -> None:
    for name in STATIC_FILES:
        assert server.response("GET", "/" + name)[2]
    config = json.loads(server.response("GET", "/config.json")[2])
    assert config == {
        "mode": "live",
        "ws_url": "ws://127.0.0.1:9",
        "username": "viewer",
        "password": "pw",
        "mission": "live_chase",
    }


def test_playback_needs_a_run_folder(tmp_path: Path) -> None:
    with pytest.raises(PlaybackError, match="no companion folder"):
        playback_content(tmp_path)


async def _get(port: int, request: bytes) -> bytes:
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    writer.write(request)
    await writer.drain()
    data = await reader.read()
    writer.close()
    return data


@pytest.mark.asyncio
async def test_it_answers_over_http_and_refuses_garbage() -> None:
    content = ViewContent({"name": "m"}, {"mode": "playback"}, [{"t": 1.0}])
    async with ViewServer(content) as server:
        assert server.port > 0
        ok = await _get(server.port, b"GET /traffic.json HTTP/1.1\r\nHost: x\r\n\r\n")
        head, body = ok.split(b"\r\n\r\n", 1)
        assert head.startswith(b"HTTP/1.1 200 OK")
        assert json.loads(body) == {"messages": [{"t": 1.0}]}
        bad = await _get(server.port, b"\x00\xff garbage\r\n\r\n")
        assert bad.startswith(b"HTTP/1.1 400")
        idle = await asyncio.open_connection("127.0.0.1", server.port)  # never sends a byte
    assert await idle[0].read() == b""  # closed by stop, not left to time out
    idle[1].close()
    assert server.requests == 2
