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


@pytest.mark.parametrize(
    ("family", "seed"),
    [
        # flew on past its last waypoint at the meeting speed into an obstacle it had not seen
        pytest.param("dense-4", 2, id="unseen-obstacle-past-the-end"),
        # ... and off the map, past a virtual target on the fence
        pytest.param("blocks-5", 6, id="off-the-map-past-the-fence"),
        # the tracker with the right of way flew into the one yielding to it in a corridor
        pytest.param("blocks-5", 14, id="trackers-touch-head-on"),
        # ... and from behind, along the fence
        pytest.param("blocks-5", 18, id="trackers-touch-from-behind"),
    ],
)
def test_paper_runs_that_collided_fly_clean(tool: ModuleType, family: str, seed: int) -> None:
    """Paper-strategy runs of the benchmark in which a tracker hit an obstacle or another
    tracker (companion.core.run_out, companion.core.separation); about 3 s each."""
    row = tool.fly(next(f for f in tool.FAMILIES if f.name == family), seed, "paper")
    assert row.collisions == 0
    assert row.outcome == "caught"
