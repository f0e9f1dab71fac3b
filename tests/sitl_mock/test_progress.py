"""sitl_mock.progress and sitl_mock.live_view: the harness's progress lines, view and GCS flags."""

from __future__ import annotations

import argparse
import io
import json
from pathlib import Path

import pytest

from companion.adapters import broker_auth
from sitl_mock.live_view import VIEWER_PASSWORD_FILE, add_arguments, serve_arguments
from sitl_mock.progress import FleetProgress, LineTail


def _append(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as file:
        file.write(text)


def _state(step: int, x: float) -> str:
    payload = {"position_cells": [x, 1.0], "role": "main", "planner": "iara", "step": step}
    record = {"wall_t": 100.0, "dir": "out", "topic": "uavtrack/m/uav/2/state", "payload": payload}
    return json.dumps(record) + "\n"


def test_a_tail_returns_complete_lines_only(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    tail = LineTail(path)
    assert tail.lines() == []  # not there yet
    _append(path, '{"a": 1}\n{"b"')
    assert tail.lines() == [{"a": 1}]
    _append(path, ": 2}\nnot json\n[3]\n")
    assert tail.lines() == [{"b": 2}]
    tail.close()


def test_plain_lines_come_when_a_row_changes_with_the_truths_distance(tmp_path: Path) -> None:
    progress = FleetProgress(tmp_path, [2, 3], io.StringIO(), rich_live=False)
    assert progress.plain_lines(100.0) == []  # no tracker has said anything yet
    _append(tmp_path / "uav2" / "mqtt-uav2.jsonl", _state(4, 3.0))
    snapshot = {"type": "snapshot", "step": 4, "target": {"x": 6.0, "y": 5.0}}
    snapshot["vehicles"] = {"2": {"x": 3.0, "y": 1.0}, "3": {"x": 6.0, "y": 5.0}}
    _append(tmp_path / "mock" / "truth.jsonl", json.dumps(snapshot) + "\n")
    progress.poll()
    assert progress.plain_lines(100.5) == [
        "uav 2 step 4 role main planner iara dist 5.0 link ok broker -",
    ]
    assert progress.plain_lines(101.0) == []  # nothing changed: nothing printed
    progress.close()


def test_the_thread_prints_plain_lines_until_it_stops(tmp_path: Path) -> None:
    stream = io.StringIO()
    _append(tmp_path / "uav2" / "mqtt-uav2.jsonl", _state(7, 3.0))
    with FleetProgress(tmp_path, [2], stream, every_s=0.05, rich_live=False):
        pass
    assert "progress: uav 2 step 7 role main" in stream.getvalue()


@pytest.mark.parametrize(
    ("argv", "passed_on"),
    [
        pytest.param([], [], id="no-gcs"),
        pytest.param(["--gcs"], ["--gcs", "--gcs-port", "14550"], id="gcs"),
        pytest.param(["--gcs", "--gcs-port", "14600"], ["--gcs", "--gcs-port", "14600"], id="port"),
    ],
)
def test_gcs_flags_go_to_serve(argv: list[str], passed_on: list[str]) -> None:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    assert serve_arguments(parser.parse_args(argv)) == passed_on


def test_the_viewer_password_file_is_the_one_broker_auth_writes() -> None:
    assert VIEWER_PASSWORD_FILE == broker_auth.VIEWER_PASSWORD_FILE


def test_on_a_terminal_it_is_a_rich_table(tmp_path: Path) -> None:
    stream = io.StringIO()
    _append(tmp_path / "uav2" / "mqtt-uav2.jsonl", _state(7, 3.0))
    with FleetProgress(tmp_path, [2], stream, rich_live=True):
        pass
    text = stream.getvalue()
    assert "planner" in text
    assert "iara" in text
    assert "progress:" not in text  # a table, not lines
