"""tools/eval_evasive.py: seeded evasive-target missions, every strategy, the table and files."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from types import ModuleType

import pytest

from companion.core.grid import connected
from companion.core.mission_maps import build_maps
from tests.tools.tool_loader import load_tool


@pytest.fixture(scope="module")
def tool() -> ModuleType:
    return load_tool("eval_evasive")


def test_most_families_are_in_the_goal_setting(tool: ModuleType) -> None:
    assert tool.GOAL_SPEED_RATIO == 1.2
    goal = [f for f in tool.FAMILIES if f.speed_ratio >= tool.GOAL_SPEED_RATIO]
    assert len(goal) >= 5
    assert all(2 <= f.trackers <= 5 for f in tool.FAMILIES)


@pytest.mark.parametrize("index", range(7), ids=lambda i: f"family{i}")
def test_a_family_mission_is_seeded_evasive_and_nobody_is_walled_in(
    tool: ModuleType, index: int
) -> None:
    family = tool.FAMILIES[index]
    mission = tool.family_mission(family, 3)
    assert mission == tool.family_mission(family, 3)
    assert mission.target.route.kind == "evasive"
    assert mission.pursuers.count == family.trackers
    grid = build_maps(mission).truth_grid()
    target = tuple(mission.target.start)
    for start in mission.pursuers.starts:
        assert connected(grid, target, tuple(start))
        assert math.dist(start, target) >= load_tool("evasive_missions").MIN_START_CELLS


def test_every_registered_strategy_and_the_plain_chase_are_flown(tool: ModuleType) -> None:
    names = tool.strategies()
    assert names[:2] == ["paper", "chase"]
    assert {"intercept", "voronoi"} <= set(names[2:])
    mission = tool.family_mission(tool.FAMILIES[0], 0)
    chase = tool.with_strategy(mission, "chase").pursuers
    assert (chase.strategy, chase.vtbt) == ("paper", False)
    assert tool.with_strategy(mission, "voronoi").pursuers.strategy == "voronoi"


def test_the_paired_table_counts_sooner_captures_and_a_capture_beats_none(
    tool: ModuleType,
) -> None:
    def row(seed: int, strategy: str, step: int | None) -> object:
        return tool.Row("f", seed, strategy, 2, 1.2, "caught" if step else "timeout", step, 1.0, 0)

    rows = [
        row(0, "paper", 30), row(0, "voronoi", 20),
        row(1, "paper", None), row(1, "voronoi", 50),
        row(2, "paper", 10), row(2, "voronoi", 10),
        row(3, "paper", 12), row(3, "voronoi", 16),
    ]  # fmt: skip
    pairs = tool.paired(rows)
    assert [(p.family, p.other) for p in pairs] == [("f", "paper"), (tool.GOAL_ROW, "paper")]
    first = pairs[0]
    assert (first.test.a_better, first.test.b_better, first.test.ties) == (2, 1, 1)
    assert first.median_difference == 0.0  # -10, 0, +4 over the missions both caught
    assert "| f | paper | 2 | 1 | 1 |" in tool.paired_table(pairs)


def test_quick_mode_on_one_small_family_writes_table_csv_and_plot(
    tool: ModuleType, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        tool.main(["--quick", "--family", "open-2", "--workers", "1", "--out", str(tmp_path)]) == 0
    )
    out = capsys.readouterr().out
    with (tmp_path / "runs.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * len(tool.strategies())  # 2 missions x every strategy
    assert {r["strategy"] for r in rows} == set(tool.strategies())
    assert all(r["outcome"] in ("caught", "timeout") for r in rows)
    for name in tool.strategies():
        assert f"| open-2 | {name} | 2 |" in out
        assert f"| all a>=1.2 | {name} | 2 |" in out
    table = (tmp_path / "table.md").read_text()
    assert table.startswith("| family | strategy |")
    assert "| open-2 | paper |" in table.split("voronoi against")[1]
    assert (tmp_path / "capture.png").stat().st_size > 10_000
