"""RunRecorder: the one assembly of result.json, fed step by step."""

from __future__ import annotations

import json

import pytest

from companion.core.grid import Grid
from companion.core.mission import Mission
from companion.core.mission_loader import parse_mission
from companion.core.recorder import RunRecorder

MISSION = """
[mission]
name = "recorded"
max_steps = 50
capture_radius_cells = 1.0
[map]
width = 20
height = 10
[[map.areas]]
kind = "open"
x = [0, 20]
[target]
start = [10, 5]
route = { kind = "waypoints", waypoints = [[19, 5]] }
[pursuers]
count = 2
sysids = [2, 3]
starts = [[0, 5], [0, 2]]
speed_ratio = 2.0
vtbt = false
"""


@pytest.fixture
def mission() -> Mission:
    return parse_mission(MISSION)


def _fly(recorder: RunRecorder, steps: int) -> None:
    """A chase on a line: the target at 10 + k, tracker 2 at 2k, tracker 3 idle."""
    for k in range(steps + 1):
        if k:
            for s in (2, 3):
                recorder.record_decision(s, planner="straight" if s == 2 else None, role="hunter")
        recorder.record_step(k, (10.0 + k, 5.0), {2: (2.0 * k, 5.0), 3: (0.0, 2.0)})


def test_tracks_hold_steps_plus_one_points_and_the_capture_is_the_last_step(
    mission: Mission,
) -> None:
    recorder = RunRecorder(mission, [3, 2], mode="lockstep")
    _fly(recorder, 10)
    recorder.finish("caught", caught_by=2)
    result = recorder.build()
    assert result.steps == 10
    assert len(result.target_track) == 11
    assert all(len(u.track) == 11 for u in result.uavs.values())
    assert (result.caught_step, result.caught_by, result.final_distance_cells) == (10, 2, 0.0)
    assert list(result.uavs) == ["2", "3"]
    assert result.uavs["2"].planner_ticks == {"straight": 10}
    assert result.uavs["3"].planner_ticks == {}
    assert result.uavs["3"].roles == {"hunter": 10}
    assert result.uavs["2"].path_length_cells == 20.0
    assert result.uavs["2"].speed_cells_per_step == 2.0
    assert result.mode == "lockstep"


def test_a_run_not_caught_reports_the_closest_tracker_at_the_last_step(mission: Mission) -> None:
    recorder = RunRecorder(mission, [2, 3], mode="live")
    _fly(recorder, 3)
    recorder.finish("timeout")
    result = recorder.build()
    assert result.caught_step is None
    assert result.caught_by is None
    assert result.final_distance_cells == 7.0  # target at 13, tracker 2 at 6


def test_a_skipped_step_repeats_the_last_positions(mission: Mission) -> None:
    recorder = RunRecorder(mission, [2], mode="live")
    recorder.record_step(0, (1.0, 1.0), {2: (0.0, 0.0)})
    recorder.record_step(3, (4.0, 1.0), {2: (3.0, 0.0)})
    recorder.finish("aborted")
    result = recorder.build()
    assert result.steps == 3
    assert result.uavs["2"].track == [(0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (3.0, 0.0)]
    assert result.target_track[1:3] == [(1.0, 1.0), (1.0, 1.0)]


def test_positions_are_rounded_to_four_decimals_and_lengths_use_the_exact_track(
    mission: Mission,
) -> None:
    recorder = RunRecorder(mission, [2], mode="live")
    recorder.record_step(0, (0.123456, 0.0), {2: (0.0, 0.0)})
    recorder.record_step(1, (0.123456, 0.0), {2: (1 / 3, 0.0)})
    recorder.finish("aborted")
    result = recorder.build()
    assert result.uavs["2"].track[1] == (0.3333, 0.0)
    assert result.target_track[0] == (0.1235, 0.0)
    assert result.uavs["2"].path_length_cells == 0.3333


@pytest.mark.parametrize(
    "followed", [[None, None], [True, False, True]], ids=["not-counted", "counted"]
)
def test_virtual_targets_followed_are_in_the_file_only_when_counted(
    mission: Mission, followed: list[bool | None]
) -> None:
    recorder = RunRecorder(mission, [2], mode="live")
    recorder.record_step(0, (5.0, 5.0), {2: (0.0, 5.0)})
    for k, flag in enumerate(followed, start=1):
        recorder.record_decision(2, planner="straight", role="follower", followed_vt=flag)
        recorder.record_step(k, (5.0, 5.0), {2: (float(k), 5.0)})
    recorder.finish("aborted")
    uav = json.loads(recorder.build().to_json())["uavs"]["2"]
    if followed[0] is None:
        assert "vt_followed_ticks" not in uav
    else:
        assert uav["vt_followed_ticks"] == 2


def test_the_bound_and_efficiency_need_the_map_and_the_route(mission: Mission) -> None:
    recorder = RunRecorder(mission, [2, 3], mode="lockstep")
    _fly(recorder, 10)
    recorder.finish("caught", caught_by=2)
    assert recorder.build().clairvoyant_bound_steps is None
    route = [(10.0 + k, 5.0) for k in range(11)]
    result = recorder.build(grid=Grid(20, 10), route=route, options={"trackers": 2})
    assert result.clairvoyant_bound_steps is not None
    assert result.efficiency == round(10 / result.clairvoyant_bound_steps, 4)
    assert result.options == {"trackers": 2}


@pytest.mark.parametrize(
    ("feed", "message"),
    [
        (lambda r: r.record_step(1, (0.0, 0.0), {2: (0.0, 0.0)}), "first step recorded must be 0"),
        (lambda r: r.record_step(0, (0.0, 0.0), {}), "no position for trackers"),
        (lambda r: r.finish("timeout"), r"finish\(\) before record_step"),
        (lambda r: r.build(), r"build\(\) before finish\(\)"),
    ],
    ids=["first-step-not-0", "tracker-missing", "finish-empty", "build-unfinished"],
)
def test_misuse_is_refused(mission: Mission, feed: object, message: str) -> None:
    recorder = RunRecorder(mission, [2], mode="live")
    with pytest.raises(ValueError, match=message):
        feed(recorder)  # type: ignore[operator]


@pytest.mark.parametrize(
    ("after_start", "message"),
    [
        (lambda r: r.record_step(0, (0.0, 0.0), {2: (0.0, 0.0)}), "after step 0"),
        (lambda r: r.finish("caught"), "caught_by is given exactly when"),
        (lambda r: r.finish("timeout", caught_by=2), "caught_by is given exactly when"),
    ],
    ids=["step-repeated", "caught-without-catcher", "catcher-without-capture"],
)
def test_steps_go_forward_and_a_capture_names_its_catcher(
    mission: Mission, after_start: object, message: str
) -> None:
    recorder = RunRecorder(mission, [2], mode="live")
    recorder.record_step(0, (0.0, 0.0), {2: (0.0, 0.0)})
    with pytest.raises(ValueError, match=message):
        after_start(recorder)  # type: ignore[operator]


def test_nothing_is_recorded_after_the_end(mission: Mission) -> None:
    recorder = RunRecorder(mission, [2], mode="live")
    recorder.record_step(0, (0.0, 0.0), {2: (0.0, 0.0)})
    recorder.finish("aborted")
    with pytest.raises(ValueError, match="after the run finished"):
        recorder.record_step(1, (0.0, 0.0), {2: (0.0, 0.0)})
    with pytest.raises(ValueError, match="already finished"):
        recorder.finish("aborted")
