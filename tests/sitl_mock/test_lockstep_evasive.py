"""The lockstep plays the evasive target deterministically; its bound is over the flown track,
and ``sitl-mock check`` judges such a folder by the evasive target's rules."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Literal

import pytest

from companion.core.distance import clairvoyant_bound_steps
from companion.core.grid import Cell
from companion.core.mission import Mission
from companion.core.mission_loader import load_mission
from companion.core.result import RunResult
from sitl_mock.check import check_run
from sitl_mock.evasion_check import evasive_end_problems
from sitl_mock.lockstep import LockstepRun, run_lockstep, write_run


@pytest.fixture(scope="module")
def mission() -> Mission:
    return load_mission("evasive_3uav")


@pytest.fixture(scope="module")
def run(mission: Mission) -> LockstepRun:
    return run_lockstep(mission, record_ticks=True)


@pytest.fixture(scope="module")
def folder(run: LockstepRun, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_run(run, tmp_path_factory.mktemp("evasive") / "run", plot=False)


def test_the_shipped_evasive_mission_is_caught_and_the_target_ran(run: LockstepRun) -> None:
    result = run.result
    assert result.outcome == "caught"
    start = result.target_track[0]
    assert any(p != start for p in result.target_track)
    assert result.options["trackers"] == 3
    assert {role for uav in result.uavs.values() for role in uav.roles} >= {"support"}


def test_the_same_mission_and_seed_give_the_same_result(run: LockstepRun, mission: Mission) -> None:
    assert run_lockstep(mission).result.to_json() == run.result.to_json()


def test_the_bound_is_over_the_flown_track_and_below_the_capture(
    run: LockstepRun, mission: Mission
) -> None:
    result = run.result
    speed = mission.pursuers.speed_ratio * mission.target.speed_cells_per_step
    starts: dict[int, Cell] = {
        int(s): (int(u.track[0][0]), int(u.track[0][1])) for s, u in result.uavs.items()
    }
    want = clairvoyant_bound_steps(
        run.world.maps.truth_grid(),
        starts,
        dict.fromkeys(starts, speed),
        result.target_track,
        mission.mission.capture_radius_cells,
        target_speed_cells_per_step=mission.target.speed_cells_per_step,
    )
    assert result.clairvoyant_bound_steps == want
    assert result.caught_step is not None
    assert want is not None
    assert want <= result.caught_step


def test_check_passes_on_its_folder(folder: Path, mission: Mission) -> None:
    report = check_run(folder, mission=mission, plot=False)
    assert report.passed, [c.line() for c in report.checks]
    assert any(c.name == "end" and c.status == "PASS" for c in report.checks)


def test_check_fails_a_target_that_jumps(folder: Path, mission: Mission, tmp_path: Path) -> None:
    broken = tmp_path / "run"
    shutil.copytree(folder, broken)
    data = json.loads((broken / "result.json").read_text())
    x, y = data["target_track"][3]
    data["target_track"][3] = [x + 3.0, y]
    (broken / "result.json").write_text(json.dumps(data))
    report = check_run(broken, mission=mission, plot=False)
    end = next(c for c in report.checks if c.name == "end")
    assert end.status == "FAIL"
    assert "moved" in end.reason


@pytest.mark.parametrize(
    ("kind", "want"),
    [("lockstep", 2), ("companion", 1)],
    ids=["lockstep-judges-the-track", "companion-only-the-outcome"],
)
def test_an_evasive_target_never_escapes(
    run: LockstepRun, mission: Mission, kind: Literal["lockstep", "companion"], want: int
) -> None:
    raw = json.loads(run.result.to_json())
    raw.update(outcome="escaped", caught_step=None, caught_by=None)
    raw["target_track"][1] = [raw["target_track"][0][0] + 5, raw["target_track"][0][1]]
    problems = evasive_end_problems(RunResult.model_validate(raw), mission, kind)
    assert len(problems) == want
    assert "escaped" in problems[0]
