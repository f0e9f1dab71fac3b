"""The companion benchmark's reaction time, read from a run folder's input trail and decisions."""

from __future__ import annotations

import json
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from tests.tools.tool_loader import load_tool


def _jsonl(path: Path, rows: list[dict[str, Any]]) -> None:
    path.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")


def _folder(
    tmp_path: Path,
    sightings: list[tuple[float, list[int]]],
    decisions: list[tuple[int, float, list[float] | None]],
) -> Path:
    """A run folder: ADS-B trail entries (time, cell) and decisions (trail seen, time, target)."""
    _jsonl(
        tmp_path / "decision-inputs.jsonl",
        [
            {"k": "adsb", "n": n, "cell": cell, "time_s": t, "reads": []}
            for n, (t, cell) in enumerate(sightings)
        ],
    )
    _jsonl(
        tmp_path / "decisions.jsonl",
        [{"schema": "uavtrack.decisions/1"}]
        + [
            {"tick": k, "inputs": {"trail": seen}, "observation": {"target": target}}
            for k, (seen, _, target) in enumerate(decisions)
        ],
    )
    _jsonl(
        tmp_path / "decision-timings.jsonl",
        [{"tick": k, "clock_s": t} for k, (_, t, _) in enumerate(decisions)],
    )
    return tmp_path


@pytest.fixture(scope="module")
def tool() -> ModuleType:
    return load_tool("bench_decisions")


def test_each_sighting_waits_for_the_first_decision_that_saw_it(
    tmp_path: Path, tool: ModuleType
) -> None:
    folder = _folder(
        tmp_path,
        sightings=[(10.0, [3, 4]), (10.2, [3, 4]), (10.4, [4, 4])],
        decisions=[(1, 10.05, [3.5, 4.5]), (3, 10.41, [4.2, 4.5]), (3, 11.0, [4.6, 4.5])],
    )
    stats = tool.reaction_stats(folder, (0.0, 100.0), 0.0)
    assert stats.sightings == 3
    assert stats.latencies_s == pytest.approx([0.05, 0.21, 0.01])
    assert stats.new_cell_latencies_s == pytest.approx([0.01])
    assert stats.decisions == 3
    assert stats.unresolved == 0


def test_a_new_cell_the_decision_before_already_aimed_at_waits_nothing(
    tmp_path: Path, tool: ModuleType
) -> None:
    folder = _folder(
        tmp_path,
        sightings=[(10.0, [3, 4]), (10.4, [4, 4])],
        decisions=[(1, 10.3, [4.1, 4.5]), (2, 11.0, [4.9, 4.5])],
    )
    stats = tool.reaction_stats(folder, (0.0, 100.0), 0.0)
    assert stats.new_cell_latencies_s == [0.0]
    assert stats.anticipated == 1


def test_sightings_outside_the_window_or_never_decided_on(tmp_path: Path, tool: ModuleType) -> None:
    folder = _folder(
        tmp_path,
        sightings=[(1.0, [3, 4]), (10.0, [4, 4]), (19.5, [5, 4]), (25.0, [6, 4])],
        decisions=[(2, 10.1, [4.5, 4.5])],
    )
    stats = tool.reaction_stats(folder, (5.0, 20.0), 0.0)
    assert stats.sightings == 2  # 1.0 and 25.0 are outside
    assert stats.unresolved == 1  # 19.5: no decision after it
    assert stats.latencies_s == pytest.approx([0.1])
    assert tool.reaction_stats(folder, (5.0, 20.0), 1.0).sightings == 1  # the horizon drops 19.5


def test_a_folder_without_logs_has_nothing_to_say(tmp_path: Path, tool: ModuleType) -> None:
    stats = tool.reaction_stats(tmp_path, (0.0, 100.0), 0.0)
    assert (stats.sightings, stats.decisions, stats.latencies_s) == (0, 0, [])
