"""The paper-reproduction sweep in --quick mode: it runs, and its outputs hold what the doc cites."""

from __future__ import annotations

import csv
import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

import pytest

from sitl_mock.check import check_run

ROOT = Path(__file__).resolve().parents[2]


def _load_tool(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # the process pool pickles functions by module name
    spec.loader.exec_module(module)
    return module


@pytest.mark.integration
def test_quick_sweep_writes_runs_plots_and_summary(tmp_path: Path) -> None:
    tool = _load_tool("reproduce_paper")
    assert tool.main(["--quick", "--out", str(tmp_path), "--quiet", "--workers", "2"]) == 0
    with (tmp_path / "runs.csv").open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["experiment"] for r in rows} == {"fig5", "fig7", "beyond"}
    assert {r["method"] for r in rows if r["experiment"] == "fig5"} == {"bt-opp", "opp"}
    for row in rows:
        assert row["outcome"] in {"caught", "escaped", "timeout"}
        if row["outcome"] == "caught":
            # The clairvoyant bound is a lower bound of the capture step.
            assert float(row["bound_steps"]) <= int(row["caught_step"])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["fig4"]) == {"bt-opp", "opp"}
    assert "weave" in summary["fig5_paired"]
    for name in ("fig5_final_distance_weave.png", "fig7_capture_step.png"):
        assert (tmp_path / name).stat().st_size > 5_000
    assert (tmp_path / "fig4_bt-opp" / "trajectories.png").exists()
    for method in ("bt-opp", "opp"):
        report = check_run(tmp_path / f"fig4_{method}")
        assert report.passed, [c.line() for c in report.checks]


@pytest.mark.parametrize(
    ("values", "suffix"),
    [
        ([[0.0, 0.0], [0.0, float("nan")]], ": every run caught (all 0)"),
        ([[float("nan")] * 2] * 2, ": no runs"),
        ([[0.0, 2.5], [0.0, 0.0]], ""),
    ],
    ids=["all-caught", "no-runs", "some-distance"],
)
def test_fig5_panels_say_why_they_are_empty(values: list[list[float]], suffix: str) -> None:
    import numpy as np

    tool = _load_tool("reproduce_paper")
    title = tool.heatmap_title("opp", "weave", np.array(values))
    assert title == f"OPP (weave route){suffix}"


def test_configurations_place_the_target_in_the_open_area() -> None:
    tool = _load_tool("reproduce_paper")
    for config in tool.sweep_configs(quick=False):
        mission = tool.build_mission(config)
        assert mission.target.start[0] < 40
        assert all(w[0] > mission.target.start[0] for w in mission.target.route.waypoints)
        assert mission.pursuers.count == config.trackers
        assert mission.pursuers.speed_ratio == config.speed_ratio
