"""tools/netns_sweep.py's table: its settings, the links' totals and the markdown rows."""

from __future__ import annotations

from types import ModuleType

import pytest

from tests.tools.tool_loader import load_tool


@pytest.fixture(scope="module")
def tool() -> ModuleType:
    return load_tool("netns_sweep")


def test_every_delay_meets_every_loss_with_its_share_of_jitter(tool: ModuleType) -> None:
    grid = tool.settings([0.0, 100.0], [0.0, 0.05], 0.3)
    assert [(s.delay_ms, s.jitter_ms, s.loss) for s in grid] == [
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.05),
        (100.0, 30.0, 0.0),
        (100.0, 30.0, 0.05),
    ]
    assert grid[3].name == "d100-j30-l0.05"


def test_the_totals_add_both_radio_directions_and_every_mqtt_connection(tool: ModuleType) -> None:
    direction = {"packets": 100, "dropped": 5, "retransmitted": 0}
    segments = {"packets": 10, "dropped": 0, "retransmitted": 2}
    stats = {
        "radio-uav2": {"out": direction, "back": direction},
        "mqtt-uav2": {"connections": [{"out": segments, "back": segments}] * 2},
    }
    assert tool.link_totals(stats) == {"radio_loss": 0.05, "mqtt_retransmitted": 8}


@pytest.mark.parametrize(
    ("row", "cells"),
    [
        pytest.param(
            {"outcome": "caught", "caught_step": 37, "caught_by": 3, "radio_loss": 0.049,
             "mqtt_retransmitted": 12, "wall_s": 48.0},
            "| 100 ± 30 | 5 % | caught | 37 | 3 | 4.9 % | 12 | 48 |",
            id="caught",
        ),
        pytest.param(
            {"outcome": "no result", "wall_s": 200.0},
            "| 100 ± 30 | 5 % | no result | – | – | – | – | 200 |",
            id="no-result",
        ),
    ],
)  # fmt: skip
def test_a_row_shows_the_setting_the_outcome_and_the_links(
    tool: ModuleType, row: dict[str, object], cells: str
) -> None:
    setting = tool.Setting(100.0, 30.0, 0.05)
    assert tool.markdown([{"setting": setting, **row}]).splitlines()[-1] == cells
