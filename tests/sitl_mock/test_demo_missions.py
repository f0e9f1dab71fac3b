"""The shipped fleet missions do what mission_configs/README.md says they show, in the lockstep.

``three_areas_3uav`` is the demo of BT-OPP's idea: the planner follows the target's area, so a
chase that crosses the open, known and unknown areas has every tracker fly Straight, I-ARA* and
MT-D* Lite before the capture. ``open_3uav`` is the quick round-up the multi-process tests fly:
caught in the open area, early, with a main hunter and two supports.
"""

from __future__ import annotations

import math

import pytest

from companion.core.mission_loader import load_mission
from companion.core.mission_maps import area_kinds
from companion.core.result import RunResult
from sitl_mock.lockstep import run_lockstep

#: The live tests fly open_3uav at 8x: a longer chase would make each of them slower.
OPEN_3UAV_MAX_STEPS = 40


def _fly(name: str) -> RunResult:
    """The mission as shipped (its own seed), flown to its end."""
    return run_lockstep(load_mission(name)).result


def _capture_area(name: str, result: RunResult) -> str:
    x, _ = result.target_track[-1]
    return area_kinds(load_mission(name))[math.floor(x)]


@pytest.fixture(scope="module")
def demo() -> RunResult:
    return _fly("three_areas_3uav")


def test_the_three_uav_demo_is_caught_in_the_unknown_area(demo: RunResult) -> None:
    assert demo.outcome == "caught"
    assert demo.caught_step == demo.steps
    assert _capture_area("three_areas_3uav", demo) == "unknown"
    assert all(uav.collisions == 0 for uav in demo.uavs.values())


@pytest.mark.parametrize("sysid", ["2", "3", "4"])
def test_every_demo_tracker_flies_every_areas_planner(demo: RunResult, sysid: str) -> None:
    ticks = demo.uavs[sysid].planner_ticks
    assert {"straight", "iara", "mtdstar"} <= set(ticks), ticks
    assert sum(ticks.values()) == demo.steps


def test_the_demo_rounds_the_target_up_with_a_main_hunter_and_supports(demo: RunResult) -> None:
    roles = {role for uav in demo.uavs.values() for role in uav.roles}
    assert {"main", "support"} <= roles


def test_the_quick_round_up_is_caught_early_in_the_open_area() -> None:
    result = _fly("open_3uav")
    assert result.outcome == "caught"
    assert result.caught_step is not None
    assert result.caught_step <= OPEN_3UAV_MAX_STEPS
    assert _capture_area("open_3uav", result) == "open"
    assert {role for uav in result.uavs.values() for role in uav.roles} >= {"main", "support"}
    for uav in result.uavs.values():
        assert set(uav.planner_ticks) == {"straight"}
