"""companion.view: the page's mission document and a run folder's playback feed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from companion.core.mission_loader import load_mission
from companion.view.mission_view import SCHEMA, mission_view, obstacle_runs
from companion.view.playback_feed import PlaybackError, companion_dirs, fleet_traffic

MISSION = Path(__file__).with_name("live_chase.toml")


@pytest.mark.parametrize(
    ("rows", "runs"),
    [
        pytest.param(["...."], [], id="empty"),
        pytest.param(["##.#"], [(0, 0, 1), (0, 3, 3)], id="two-runs"),
        pytest.param(["####", ".##."], [(0, 0, 3), (1, 1, 2)], id="rows"),
    ],
)
def test_obstacle_runs(rows: list[str], runs: list[tuple[int, int, int]]) -> None:
    mask = np.array([[c == "#" for c in row] for row in rows])
    assert obstacle_runs(mask) == runs


def test_the_mission_document_has_the_known_obstacles_only() -> None:
    view = mission_view(load_mission(MISSION))
    assert view["schema"] == SCHEMA
    assert (view["width"], view["height"], view["sysids"]) == (40, 24, [2, 3])
    assert view["area_kinds"][:1] == ["open"]
    assert view["area_kinds"][-1] == "unknown"
    assert view["known_obstacles"] == [(4, 24, 25), (5, 24, 25)]  # not the hidden block
    json.dumps(view)


def _log(path: Path, lines: list[object]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join((x if isinstance(x, str) else json.dumps(x)) + "\n" for x in lines))


def test_the_feed_is_what_the_fleet_sent_merged_by_time(tmp_path: Path) -> None:
    out = {"dir": "out", "topic": "uavtrack/m/uav/2/state", "payload": {"a": 1}}
    _log(
        tmp_path / "uav2" / "mqtt-uav2.jsonl",
        [
            {**out, "wall_t": 3.0},
            {**out, "dir": "in", "wall_t": 1.0},
            "not json",
            [1],
            '{"dir": "out", "topic": "t", "wall_t": 4.0, "payload": {"x": NaN}}',
        ],
    )
    _log(tmp_path / "uav3" / "mqtt-uav3.jsonl", [{**out, "wall_t": 2.0}, {**out, "wall_t": "x"}])
    assert [m["t"] for m in fleet_traffic(tmp_path)] == [2.0, 3.0]
    assert companion_dirs(tmp_path) == [tmp_path / "uav2", tmp_path / "uav3"]
    with pytest.raises(PlaybackError):
        companion_dirs(tmp_path / "uav2" / "nothing")
