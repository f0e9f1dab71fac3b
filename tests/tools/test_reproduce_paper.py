"""The paper-reproduction sweep in --quick mode: it runs, and its outputs hold what the doc cites."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from sitl_mock.check import check_run
from tests.tools.tool_loader import load_tool

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.integration
def test_quick_sweep_writes_runs_plots_claims_and_examples(tmp_path: Path) -> None:
    tool = load_tool("reproduce_paper")
    doc = tmp_path / "doc.md"
    doc.write_text(f"prose\n{tool.BEGIN}\nold numbers\n{tool.END}\nmore prose\n")
    out = tmp_path / "out"
    argv = ["--quick", "--out", str(out), "--quiet", "--workers", "2", "--doc", str(doc)]
    assert tool.main(argv) == 0
    with (out / "runs.csv").open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["experiment"] for r in rows} == {
        "fig4",
        "fig5",
        "ablation",
        "fig7",
        "fig7_independent",
        "beyond",
        "budget",
    }
    assert {r["method"] for r in rows if r["experiment"] == "fig5"} == {"bt-opp", "opp"}
    assert {r["planners"] for r in rows if r["experiment"] == "budget"} == {"paper", "astar"}
    for row in rows:
        assert row["outcome"] in {"caught", "escaped", "timeout"}
        if row["outcome"] == "caught":
            # The clairvoyant bound is a lower bound of the capture step.
            assert float(row["bound_steps"]) <= int(row["caught_step"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == len(rows)
    assert summary["bound_check"]["violations"] == 0
    assert summary["collisions"]["collisions_any_angle"] == 0
    assert {c["verdict"] for c in summary["claims"]} <= {"agrees", "no difference", "disagrees"}
    claims_md = (out / "claims.md").read_text(encoding="utf-8")
    assert f"**{len(rows)} lockstep runs**" in claims_md
    assert "| claim | setting | our figure (95 % interval) | test | verdict |" in claims_md
    for name in ("fig5_final_distance_weave.png", "fig7_capture_step.png", "budget_catch_rate.png"):
        assert (out / name).stat().st_size > 5_000
    examples = [
        run for ex in summary["examples"].values() for run in ex.values() if isinstance(run, dict)
    ]
    folders = {run["folder"] for run in examples}
    assert folders == {"fig4_bt-opp", "fig4_opp", "fig6_n1", "fig6_n3"}
    for run in examples:
        assert (out / run["folder"] / "trajectories.png").exists()
        mission = tool.build_mission(tool.Config(**run["config"]))
        report = check_run(out / run["folder"], mission=mission)
        assert report.passed, [c.line() for c in report.checks if c.status != "PASS"]
    # the doc's generated part is replaced, the prose around it kept
    text = doc.read_text(encoding="utf-8")
    assert text.startswith(f"prose\n{tool.BEGIN}\n")
    assert text.endswith(f"{tool.END}\nmore prose\n")
    assert "old numbers" not in text
    assert "### The claims, tested" in text
    # the same sweep on a Dask local cluster (`distributed`: the test extras) writes the same
    # CSV as the process pool did
    sweep = load_tool("paper_sweep")
    dask_rows = sweep.run_all(sweep.sweep_configs(quick=True), 2, True, "local")
    tool.write_csv(dask_rows, tmp_path / "dask.csv")
    pool_csv = (out / "runs.csv").read_text(encoding="utf-8")
    assert pool_csv.count("\n") == len(dask_rows) + 1
    assert (tmp_path / "dask.csv").read_text(encoding="utf-8") == pool_csv


def test_committed_doc_embeds_the_committed_claims_table() -> None:
    """docs/paper-reproduction.md carries the claims table the tool last wrote, unedited."""
    doc = (ROOT / "docs" / "paper-reproduction.md").read_text(encoding="utf-8")
    claims_md = (ROOT / "docs" / "paper-results" / "claims.md").read_text(encoding="utf-8")
    tool = load_tool("reproduce_paper")
    generated = doc.split(tool.BEGIN, 1)[1].split(tool.END, 1)[0]
    table = claims_md.split("### The claims, tested", 1)[1].split("\n### ", 1)[0]
    assert table.strip() in generated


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

    tool = load_tool("reproduce_paper")
    title = tool.heatmap_title("opp", "weave", np.array(values))
    assert title == f"OPP (weave route){suffix}"


def test_configurations_place_the_target_in_the_open_area() -> None:
    tool = load_tool("reproduce_paper")
    shapes = {}
    for config in tool.sweep_configs(quick=False):
        shapes.setdefault((config.distance, config.trackers, config.route, config.map), config)
    for config in shapes.values():
        mission = tool.build_mission(config)
        open_end = next(a.x[1] for a in mission.map.areas if a.kind == "open")
        assert mission.target.start[0] < open_end
        assert all(w[0] > mission.target.start[0] for w in mission.target.route.waypoints)
        assert mission.pursuers.count == config.trackers
        assert mission.pursuers.speed_ratio == config.speed_ratio
        assert mission.planners.path_following == config.following
        assert mission.planners.expansions_per_tick == config.expansions


def test_the_larger_map_is_the_paper_map_at_twice_the_size() -> None:
    tool = load_tool("reproduce_paper")
    small = tool.build_mission(tool.Config("budget", "bt-opp", 1.0, 36, 1, 3, False))
    large = tool.build_mission(tool.Config("budget", "bt-opp", 1.0, 36, 1, 3, False, map="large"))
    assert (large.map.width, large.map.height) == (2 * small.map.width, 2 * small.map.height)
    assert [a.kind for a in large.map.areas] == [a.kind for a in small.map.areas]
    assert [a.x[1] for a in large.map.areas] == [2 * a.x[1] for a in small.map.areas]
    assert large.mission.max_steps == 2 * small.mission.max_steps
    astar = tool.build_mission(
        tool.Config("budget", "bt-opp", 1.0, 36, 1, 3, False, planners="astar")
    )
    assert (astar.planners.open, astar.planners.known, astar.planners.unknown) == ("astar",) * 3
