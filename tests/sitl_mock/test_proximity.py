"""The world's proximity watch: near misses, UAV-UAV collisions and fence breaches, in truth."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from companion.core.mission import Mission, parse_mission_dict
from sitl_mock.check import check_run
from sitl_mock.lockstep import run_lockstep, write_run
from sitl_mock.proximity import closest_approach, proximity_counts
from sitl_mock.world import World


def mission(starts: list[list[int]], **pursuers: Any) -> Mission:
    """A 40x20 open map of 5 m cells, a slow target far East, trackers at a cell per step
    from the first instant (the distances below are the idealised move's), a one-cell fence
    margin."""
    return parse_mission_dict(
        {
            "mission": {"name": "p", "max_steps": 50},
            "map": {
                "width": 40,
                "height": 20,
                "fence_margin_m": 5.0,
                "areas": [{"kind": "open", "x": [0, 40]}],
            },
            "target": {
                "start": [38, 10],
                "speed_cells_per_step": 0.1,
                "route": {"kind": "waypoints", "waypoints": [[38, 18]]},
            },
            "pursuers": {
                "count": len(starts),
                "starts": starts,
                "speed_ratio": 10.0,
                "acceleration_mps2": "unlimited",
                **pursuers,
            },
        },
        source="test",
    )


def flying(m: Mission) -> World:
    world = World(m)
    for v in world.vehicles.values():
        v.active = True
    return world


def kinds(world: World) -> list[str]:
    return [e.kind for e in world.events]


def test_two_trackers_flying_into_each_other_collide_and_both_go_down() -> None:
    world = flying(mission([[5, 10], [15, 10]], separation_m=10.0))
    world.set_waypoints(2, [(30.0, 10.5)])
    world.set_waypoints(3, [(1.0, 10.5)])
    for _ in range(6):
        world.advance(1.0)
    assert kinds(world).count("near_miss") == 1
    assert kinds(world).count("uav_collision") == 1
    assert kinds(world).count("collision") == 2  # each vehicle crashed
    hit = next(e for e in world.events if e.kind == "uav_collision")
    assert (hit.sysid, hit.other) == (2, 3)
    assert all(v.crashed for v in world.vehicles.values())
    a, b = world.vehicles[2], world.vehicles[3]
    assert abs(a.x - b.x) == pytest.approx(0.2)  # stopped where they touched: 1 m apart
    figures = world.proximity.figures()
    assert figures["uav_collisions"] == 1
    assert figures["near_misses"] == 1
    assert figures["min_distance_m"] == pytest.approx(1.0)


def test_a_near_miss_is_counted_once_per_approach() -> None:
    world = flying(mission([[5, 10], [5, 14]], separation_m=12.0))
    for y in (13.0, 10.5, 13.0):  # 1.5 cells from the other, 4, then 1.5 again
        world.set_waypoints(2, [(5.5, y)])
        for _ in range(6):
            world.advance(0.5)
    assert kinds(world).count("near_miss") == 2
    assert "uav_collision" not in kinds(world)
    assert not any(v.crashed for v in world.vehicles.values())


def test_leaving_the_fence_is_a_breach_once_until_back_inside() -> None:
    world = flying(mission([[5, 10]]))
    world.set_waypoints(2, [(0.3, 10.5)])  # on the map, inside the 1-cell margin
    for _ in range(6):
        world.advance(1.0)
    breaches = [e for e in world.events if e.kind == "fence_breach"]
    assert len(breaches) == 1
    assert breaches[0].x < 1.0  # seen outside the fence line
    assert world.proximity.figures()["min_fence_m"] == pytest.approx(-3.5)


def test_closest_approach_is_exact_between_samples() -> None:
    a = [(0.0, 0.0, 0.0), (1.0, 10.0, 0.0)]
    b = [(0.0, 10.0, 1.0), (1.0, 0.0, 1.0)]  # they pass 1 cell apart at s = 0.5
    assert closest_approach(a, b, 1.0) == pytest.approx(1.0)
    assert closest_approach(a, b, 0.25) == pytest.approx(5.0990195)


def test_the_truths_events_give_the_harness_its_counts() -> None:
    events = [
        {"kind": "near_miss"},
        {"kind": "near_miss"},
        {"kind": "caught"},
        {"kind": "fence_breach"},
    ]
    assert proximity_counts(events) == {"near_misses": 2, "uav_collisions": 0, "fence_breaches": 1}


def _write(tmp_path: Path, separation_guard: bool) -> Path:
    # two trackers each side of the target, which sits still: both aim at it head-on
    m = parse_mission_dict(
        {
            "mission": {"name": "headon", "max_steps": 40, "capture_radius_cells": 0.05},
            "map": {"width": 30, "height": 12, "areas": [{"kind": "open", "x": [0, 30]}]},
            "target": {
                "start": [15, 6],
                "speed_cells_per_step": 0.1,
                "route": {"kind": "waypoints", "waypoints": [[15, 11]]},
            },
            "pursuers": {
                "count": 2,
                "starts": [[3, 6], [27, 6]],
                "vtbt": False,
                "speed_ratio": 10.0,
            },
        },
        source="test",
    )
    run = run_lockstep(m, separation_guard=separation_guard, record_ticks=True)
    return write_run(run, tmp_path / ("on" if separation_guard else "off"), plot=False)


def _separation_check(folder: Path, mission: Mission | None = None) -> tuple[str, str]:
    check = next(
        c for c in check_run(folder, plot=False, mission=mission).checks if c.name == "separation"
    )
    return check.status, check.line()


def test_check_fails_a_run_folder_with_a_uav_collision(tmp_path: Path) -> None:
    folder = _write(tmp_path, separation_guard=False)
    raw = json.loads((folder / "result.json").read_text())
    assert raw["options"]["proximity"]["uav_collisions"] == 1
    status, line = _separation_check(folder)
    assert status == "FAIL", line
    assert "UAV-UAV collision" in line


def test_check_passes_the_guarded_run_and_catches_a_doctored_one(tmp_path: Path) -> None:
    folder = _write(tmp_path, separation_guard=True)
    status, line = _separation_check(folder)
    assert status == "PASS", line
    raw = json.loads((folder / "result.json").read_text())
    assert raw["options"]["proximity"]["uav_collisions"] == 0
    raw["uavs"]["3"]["track"][-1] = raw["uavs"]["2"]["track"][-1]  # both on one spot
    (folder / "result.json").write_text(json.dumps(raw))
    status, line = _separation_check(folder)
    assert status == "FAIL"
    assert "on one spot" in line
