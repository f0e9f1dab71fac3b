"""The ``uavtrack`` command: exit codes, the JSON report, ``--set`` values."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from replay.cli import main, parse_override


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        pytest.param("planners.open=astar", ("planners", "open", "astar"), id="bare-word"),
        pytest.param('planners.open="astar"', ("planners", "open", "astar"), id="toml-string"),
        pytest.param(
            "planners.wall_budget_s=0.05", ("planners", "wall_budget_s", 0.05), id="float"
        ),
    ],
)
def test_a_set_option_takes_a_toml_value(text: str, expected: tuple[str, str, object]) -> None:
    assert parse_override(text) == expected


def test_replay_exits_0_on_identical_decisions(
    fleet_run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["replay", str(fleet_run), "--sysid", "3"]) == 0
    assert "uav 3: " in capsys.readouterr().out


def test_replay_json_reports_the_first_divergence_and_exits_1(
    fleet_run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["replay", str(fleet_run / "uav2"), "--set", "planners.open=astar", "--json"])
    assert code == 1
    report = json.loads(capsys.readouterr().out)
    (uav,) = report["companions"]
    assert uav["first_divergence"]["field"] == "planner"


@pytest.mark.parametrize(
    "argv",
    [
        pytest.param(["replay", "/nonexistent"], id="no-folder"),
        pytest.param(["replay", ".", "--set", "planners"], id="bad-set"),
        pytest.param(["play", "/nonexistent.tlog"], id="no-tlog"),
        pytest.param(["play", ".", "--connect", "serial:/dev/x"], id="bad-url"),
    ],
)
def test_usage_errors_exit_2_in_one_line(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("uavtrack ")
    assert err.count("\n") == 1
