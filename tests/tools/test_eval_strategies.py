"""tools/eval_strategies.py in --quick mode: every strategy on the tiny missions, the table,
the CSV and the plot; and the benchmark families are generated the same way every time."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from tests.tools.tool_loader import load_tool


def test_quick_mode_flies_every_strategy_on_every_tiny_mission(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tool = load_tool("eval_strategies")
    out = tmp_path / "out"
    assert tool.main(["--quick", "--out", str(out), "--workers", "1"]) == 0
    with (out / "runs.csv").open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    missions = {r["mission"] for r in rows}
    assert len(missions) == 3
    assert {(r["mission"], r["strategy"]) for r in rows} == {
        (m, s) for m in missions for s in tool.STRATEGIES
    }
    for row in rows:
        assert row["outcome"] == "caught", row
        assert float(row["ratio"]) >= 1.0  # the bound is a lower bound
    printed = capsys.readouterr().out
    assert "| intercept |" in printed
    assert "capture rate" in printed
    assert (out / "ratios.png").stat().st_size > 0
    summary = (out / "summary.md").read_text(encoding="utf-8")
    assert summary.startswith("3 missions")
    # the table can be made again from the CSV alone, to the same text
    again = tmp_path / "again"
    assert tool.main(["--from-csv", str(out / "runs.csv"), "--out", str(again), "--no-plot"]) == 0
    assert (again / "summary.md").read_text(encoding="utf-8") == summary


def test_the_summary_counts_misses_as_infinite_and_compares_with_the_best_other() -> None:
    tool = load_tool("eval_strategies")
    rows = [
        {
            "mission": "m1",
            "strategy": "a",
            "ratio": 1.0,
            "bound_steps": 10.0,
            "escape_step": 50,
            "collisions": 0,
        },
        {
            "mission": "m1",
            "strategy": "b",
            "ratio": 1.2,
            "bound_steps": 10.0,
            "escape_step": 50,
            "collisions": 0,
        },
        {
            "mission": "m2",
            "strategy": "a",
            "ratio": math.inf,
            "bound_steps": 10.0,
            "escape_step": 50,
            "collisions": 0,
        },
        {
            "mission": "m2",
            "strategy": "b",
            "ratio": 1.1,
            "bound_steps": 10.0,
            "escape_step": 50,
            "collisions": 0,
        },
    ]
    a, b = tool.summarise(rows, ("a", "b"))
    assert a["capture"].estimate == pytest.approx(0.5)
    assert a["worst"] == math.inf
    assert a["missed_should_catch"] == ["m2"]
    assert a["worse_5pct"] == 1
    assert b["worst_vs_best"] == pytest.approx(1.2)
    assert b["missed_should_catch"] == []


def test_the_benchmark_families_are_seeded() -> None:
    missions = load_tool("strategy_missions")
    for name, family in missions.FAMILIES.items():
        first = [m.sections for m in family(False)]
        again = [m.sections for m in family(False)]
        assert first == again, name
        assert len(first) == missions.PER_FAMILY
