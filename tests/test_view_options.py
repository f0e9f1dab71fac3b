"""companion.view_options and companion.terminal_progress: --view/--gcs and the progress line."""

from __future__ import annotations

import asyncio
import io
import json
from pathlib import Path

import pytest

from companion.cli import build_parser
from companion.core.mission import ConfigError
from companion.terminal_progress import show_progress
from companion.view_options import check, serve_arguments


@pytest.mark.parametrize(
    ("argv", "passed_on"),
    [
        pytest.param([], [], id="no-gcs"),
        pytest.param(["--gcs"], ["--gcs"], id="serve's-port"),
        pytest.param(["--gcs", "--gcs-port", "14600"], ["--gcs", "--gcs-port", "14600"], id="port"),
    ],
)
def test_gcs_flags_go_to_the_mock(argv: list[str], passed_on: list[str]) -> None:
    args = build_parser().parse_args(["--sysid", "2", "--mock", *argv])
    check(args)
    assert serve_arguments(args) == passed_on


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        pytest.param(["--view"], "--view", id="view-without-mock"),
        pytest.param(["--gcs"], "--gcs", id="gcs-without-mock"),
        pytest.param(["--mock", "--view", "--broker", "mqtt://h:1"], "--view", id="own-broker"),
    ],
)
def test_view_and_gcs_need_the_mock(argv: list[str], flag: str) -> None:
    with pytest.raises(ConfigError) as error:
        check(build_parser().parse_args(["--sysid", "2", *argv]))
    assert error.value.key == flag


@pytest.mark.asyncio
async def test_the_companion_prints_its_line_as_its_traffic_log_grows(tmp_path: Path) -> None:
    log, stream = tmp_path / "mqtt-uav2.jsonl", io.StringIO()
    payload = {"position_cells": [1.0, 1.0], "role": "solo", "planner": "astar", "step": 3}
    record = {"wall_t": 1.0, "dir": "out", "topic": "uavtrack/m/uav/2/state", "payload": payload}
    async with asyncio.TaskGroup() as tasks:
        shown = tasks.create_task(show_progress(log, 2, stream, every_s=0.0, rich_live=False))
        await asyncio.sleep(0.1)
        log.write_text(json.dumps(record) + "\n")
        async with asyncio.timeout(10):
            while "step 3" not in stream.getvalue():  # noqa: ASYNC110 (a StringIO has no event)
                await asyncio.sleep(0.05)
        shown.cancel()
    assert stream.getvalue().splitlines()[-1].startswith("[uav 2] progress: uav 2 step 3 role solo")
