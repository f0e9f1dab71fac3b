"""The lockstep simulator: determinism, outcomes, the run folder, and the `sim` command."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from companion.core.mission_loader import load_mission, parse_mission
from companion.core.result import SCHEMA
from sitl_mock.check import check_run
from sitl_mock.lockstep import run_lockstep, target_route_preview, write_run

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = sorted((ROOT / "mission_configs").glob("*.toml"))

OPEN_CHASE = """
[mission]
name = "chase"
max_steps = 200
[map]
width = 80
height = 20
[[map.areas]]
kind = "open"
x = [0, 80]
[target]
start = [15, 10]
route = { kind = "waypoints", waypoints = [[79, 10]] }
[pursuers]
count = 1
starts = [[0, 3]]
speed_ratio = 2.0
vtbt = false
"""


@pytest.mark.parametrize("method", ["bt-opp", "opp"])
@pytest.mark.parametrize("path", MISSIONS, ids=[p.stem for p in MISSIONS])
def test_both_methods_run_every_shipped_mission(path: Path, method: str) -> None:
    mission = load_mission(path).with_overrides(pursuers={"method": method})
    run = run_lockstep(mission)
    result = run.result
    assert result.outcome in {"caught", "escaped", "timeout"}
    assert result.method == method
    assert len(result.target_track) == result.steps + 1
    for uav in result.uavs.values():
        assert len(uav.track) == result.steps + 1
        assert uav.collisions == 0
        # Never further than its speed per step (no teleporting, no speeding).
        steps = np.diff(np.asarray(uav.track), axis=0)
        assert np.all(np.hypot(steps[:, 0], steps[:, 1]) <= uav.speed_cells_per_step + 1e-3)
    if result.outcome == "caught":
        assert result.caught_step == result.steps
        assert result.final_distance_cells == 0.0


@pytest.mark.parametrize(
    ("acceleration", "slack_steps"),
    [
        # the paper's grid move: full speed at once, at most two steps over the bound
        pytest.param("unlimited", 2, id="idealised"),
        # PX4's 3 m/s²: about 1.7 steps to reach 10 m/s from rest, then the approach to a goal
        # that trails the target by up to a cell costs the rest
        pytest.param(None, 6, id="accelerated"),
    ],
)
def test_open_field_chase_at_twice_the_speed_is_caught_near_the_bound(
    acceleration: str | None, slack_steps: int
) -> None:
    mission = parse_mission(OPEN_CHASE)
    if acceleration is not None:
        mission = mission.with_overrides(pursuers={"acceleration_mps2": acceleration})
    run = run_lockstep(mission)
    result = run.result
    assert result.outcome == "caught"
    assert result.clairvoyant_bound_steps is not None
    assert result.caught_step is not None
    # Straight flight in the open: a few steps of slack over the clairvoyant bound.
    assert (
        result.clairvoyant_bound_steps
        <= result.caught_step
        <= result.clairvoyant_bound_steps + slack_steps
    )
    assert result.uavs["2"].planner_ticks == {"straight": result.steps}


def test_same_mission_and_seed_give_the_same_result() -> None:
    mission = load_mission(ROOT / "mission_configs" / "three_areas_3uav.toml")
    a = run_lockstep(mission, seed=3).result
    b = run_lockstep(mission, seed=3).result
    assert a.to_json() == b.to_json()
    c = run_lockstep(mission, seed=4).result
    assert a.to_json() != c.to_json()


def test_same_mission_and_seed_write_byte_identical_deterministic_files(tmp_path: Path) -> None:
    mission = load_mission(ROOT / "mission_configs" / "open_field.toml")
    for name in ("a", "b"):
        write_run(run_lockstep(mission, record_ticks=True), tmp_path / name, plot=False)
    for file in ("result.json", "ticks.jsonl", "world.npz"):
        assert (tmp_path / "a" / file).read_bytes() == (tmp_path / "b" / file).read_bytes(), file
    assert "wall_time_s" not in (tmp_path / "a" / "result.json").read_text()
    assert json.loads((tmp_path / "a" / "timings.json").read_text())["wall_time_s"] >= 0


def test_equal_speed_tracker_cannot_catch_a_target_flying_straight_away() -> None:
    mission = parse_mission(OPEN_CHASE.replace("speed_ratio = 2.0", "speed_ratio = 1.0"))
    result = run_lockstep(mission).result
    assert result.outcome == "escaped"
    assert result.caught_step is None
    assert result.final_distance_cells > 1.0


def test_target_route_preview_matches_the_flown_target_track() -> None:
    mission = parse_mission(OPEN_CHASE.replace("speed_ratio = 2.0", "speed_ratio = 0.5"))
    run = run_lockstep(mission)
    preview = target_route_preview(mission, mission.mission.max_steps)
    flown = run.result.target_track
    assert [tuple(round(v, 4) for v in p) for p in preview[: len(flown)]] == [
        tuple(p) for p in flown
    ]


def test_run_folder_holds_result_world_and_plot(tmp_path: Path) -> None:
    mission = load_mission(ROOT / "mission_configs" / "three_areas.toml")
    run = run_lockstep(mission, record_ticks=True)
    write_run(run, tmp_path)
    data = json.loads((tmp_path / "result.json").read_text())
    assert data["schema"] == SCHEMA
    assert data["mode"] == "lockstep"
    for key in (
        "mission",
        "method",
        "vtbt",
        "outcome",
        "steps",
        "caught_step",
        "caught_by",
        "final_distance_cells",
        "tick_s",
        "capture_radius_cells",
        "target_speed_cells_per_step",
        "target_track",
        "uavs",
    ):
        assert key in data
    with np.load(tmp_path / "world.npz") as world:
        assert world["truth"].shape == (60, 120)
        assert world["truth"].dtype == bool
        assert (world["known"] <= world["truth"]).all()
        assert list(world["area_kinds"][:1]) == ["open"]
    assert (tmp_path / "trajectories.png").stat().st_size > 10_000
    ticks = (tmp_path / "ticks.jsonl").read_text().splitlines()
    assert len(ticks) == data["steps"]
    report = check_run(tmp_path)
    assert report.passed, [c.line() for c in report.checks]


@pytest.mark.integration
def test_sim_command_writes_a_run_folder(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "sitl_mock",
            "sim",
            str(ROOT / "mission_configs" / "open_field.toml"),
            "--out",
            str(out),
            "--show-tree",
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "caught" in proc.stdout
    assert "Straight" in proc.stdout or "straight" in proc.stdout
    assert f"run folder: {out}" in proc.stdout
    assert (out / "result.json").exists()


@pytest.mark.integration
def test_sim_command_config_error_exits_2_without_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(OPEN_CHASE.replace("width = 80", "width = 10"))
    proc = subprocess.run(
        [sys.executable, "-m", "sitl_mock", "sim", str(bad), "--quiet"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"error: {bad}: map.areas[0].x: end 80 > map.width 10")
