"""Decision replay: a recorded flight replays identically; a changed planner option and a
mutated pursuer are caught at the right tick and field."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from companion.core.decision_log import Attempt, decision_fields
from companion.core.goal_selection import GoalSelector
from companion.core.mission_loader import load_mission, shipped_missions_dir
from companion.core.observation import Observation, TargetObs, VehicleObs
from companion.core.planning import make_planner
from companion.core.pursuer import Pursuer
from replay.decisions import AttemptScript, ScriptedPlanner, read_decisions, replay_companion
from replay.run_folder import CompanionFolder, RunFolderError, companion_folders


def _records(folder: CompanionFolder) -> list[dict[str, Any]]:
    return read_decisions(folder)[1]


def test_every_companion_of_a_recorded_flight_replays_identically(fleet_run: Path) -> None:
    folders = companion_folders(fleet_run)
    assert [f.sysid for f in folders] == [2, 3, 4]
    for folder in folders:
        report = replay_companion(folder)
        assert report.identical, report.text()
        assert report.ticks == len(_records(folder)) > 10
        assert all(c.checked > 0 for c in report.checks), report.text()


def test_a_changed_planner_option_diverges_at_the_first_tick_it_plans(fleet_run: Path) -> None:
    folder = companion_folders(fleet_run)[0]
    first = next(r for r in _records(folder) if r["decision"]["planner"] == "straight")
    report = replay_companion(folder, overrides={"planners": {"open": "astar"}})
    d = report.divergence
    assert d is not None
    assert (d.tick, d.step, d.field) == (first["tick"], first["step"], "planner")
    assert (d.recorded, d.replayed) == ("straight", "astar")
    assert d.inputs["position_time_ms"] == first["inputs"]["position_time_ms"]


MUTATED_FROM_STEP = 10


def test_a_mutated_pursuer_diverges_at_the_first_goal_it_moves(
    fleet_run: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    folder = companion_folders(fleet_run)[1]
    choose = GoalSelector.choose_goal

    def off_by_one(self: GoalSelector, observation: Observation) -> Any:
        choice = choose(self, observation)
        if observation.step < MUTATED_FROM_STEP:
            return choice
        return dataclasses.replace(choice, goal=(choice.goal[0], choice.goal[1] + 1))

    monkeypatch.setattr(GoalSelector, "choose_goal", off_by_one)
    first = next(
        r
        for r in _records(folder)
        if r["step"] >= MUTATED_FROM_STEP and r["decision"]["goal"] is not None
    )
    report = replay_companion(folder, stop_at_first=True)
    d = report.divergence
    assert d is not None, report.text()
    assert (d.tick, d.field) == (first["tick"], "goal")
    assert d.replayed == [d.recorded[0], d.recorded[1] + 1]


def test_a_mission_file_replaces_the_recorded_one(fleet_run: Path) -> None:
    folder = companion_folders(fleet_run)[0]
    mission = load_mission(shipped_missions_dir() / "open_3uav.toml")
    assert replay_companion(folder, mission=mission).identical


def test_a_folder_without_a_decision_log_is_refused(fleet_run: Path, tmp_path: Path) -> None:
    (tmp_path / "uav2.tlog").write_bytes((fleet_run / "uav2" / "uav2.tlog").read_bytes())
    with pytest.raises(RunFolderError, match="no decision log"):
        replay_companion(companion_folders(tmp_path)[0])


class SteppingClock:
    """A clock that moves on at every read: a time budget runs out after a few checks."""

    def __init__(self, step_s: float) -> None:
        self.t, self.step_s = 0.0, step_s

    def __call__(self) -> float:
        self.t += self.step_s
        return self.t


def test_a_budget_cut_planner_call_gets_the_same_work_in_the_replay() -> None:
    # The live budget is wall time; the replay gives each call the expansions the live one made.
    mission = load_mission(shipped_missions_dir() / "three_areas.toml").with_overrides(
        planners={"wall_budget_s": 0.001}
    )
    sysid = mission.pursuers.sysid_list()[0]
    live = Pursuer(mission, sysid, clock=SteppingClock(0.0006))
    script = AttemptScript()
    replayed = Pursuer(
        mission,
        sysid,
        clock=lambda: 0.0,
        planner_factory=lambda name, grid, **o: ScriptedPlanner(
            make_planner(name, grid, **o), script
        ),
    )
    frame, altitude = mission.frame(), mission.map.altitude_m
    statuses = []
    try:
        for step in range(12):
            obs = Observation(
                step=step,
                time_s=float(step),
                own=VehicleObs(sysid, 2.5 + 0.5 * step, 30.5),
                target=TargetObs(78.5, 55.5) if step < 6 else TargetObs(110.5, 5.5),
            )
            recorded = live.tick(obs)
            script.load(
                [
                    Attempt(a.planner, a.plan.status.value, a.plan.expansions)
                    for a in recorded.trace.attempts
                ]
            )
            again = replayed.tick(obs)
            statuses += [a.plan.status.value for a in recorded.trace.attempts]
            assert decision_fields(obs, again, frame, altitude) == decision_fields(
                obs, recorded, frame, altitude
            ), step
    finally:
        live.close()
        replayed.close()
    assert {"budget_exhausted", "ok"} <= set(statuses), statuses


def test_the_json_report_names_the_first_divergence(fleet_run: Path) -> None:
    folder = companion_folders(fleet_run)[0]
    data = replay_companion(folder, overrides={"planners": {"open": "astar"}}).to_json()
    json.dumps(data)
    assert data["identical"] is False
    assert data["first_divergence"]["field"] == "planner"


def test_a_truncated_tlog_replays_up_to_the_damage_and_names_its_offset(
    fleet_run: Path, tmp_path: Path
) -> None:
    source = fleet_run / "uav3"
    folder = tmp_path / "uav3"
    shutil.copytree(source, folder)
    data = (source / "uav3.tlog").read_bytes()
    (folder / "uav3.tlog").write_bytes(data[: len(data) // 2 + 5])
    report = replay_companion(companion_folders(tmp_path)[0])
    assert report.tlog_error is not None
    assert "corrupt record at byte offset" in report.tlog_error
    checks = {c.name: c for c in report.checks}
    position = checks["own position from the tlog"]
    rebuilt = checks["observation rebuilt from the raw logs"]
    assert rebuilt.first is not None
    assert "is not in the tlog as recorded" in rebuilt.first
    # the ticks before the damage are rebuilt from the tlog, the later ones are reported
    assert 0 < position.mismatches < report.ticks
    assert position.first is not None
    assert position.first.startswith(f"tick {report.ticks - position.mismatches}:")
    assert report.divergence is None


def test_a_peer_message_missing_from_the_traffic_log_stops_the_rebuild(
    fleet_run: Path, tmp_path: Path
) -> None:
    folder = tmp_path / "uav2"
    shutil.copytree(fleet_run / "uav2", folder)
    log = folder / "mqtt-uav2.jsonl"
    lines = log.read_text().splitlines()
    kept_state = next(
        i
        for i, line in enumerate(lines)
        if '"dir":"in"' in line and '"drop":null' in line and "/state" in line
    )
    log.write_text("\n".join(lines[:kept_state] + lines[kept_state + 1 :]) + "\n")
    report = replay_companion(companion_folders(tmp_path)[0])
    rebuilt = next(c for c in report.checks if c.name == "observation rebuilt from the raw logs")
    assert rebuilt.mismatches == 1
    assert rebuilt.first is not None
    assert "is not in the traffic log" in rebuilt.first
    assert not report.identical


def test_every_observation_is_rebuilt_from_the_raw_logs(fleet_run: Path) -> None:
    for folder in companion_folders(fleet_run):
        report = replay_companion(folder)
        rebuilt = next(
            c for c in report.checks if c.name == "observation rebuilt from the raw logs"
        )
        assert rebuilt.checked == report.ticks
        assert rebuilt.mismatches == 0, rebuilt.first
