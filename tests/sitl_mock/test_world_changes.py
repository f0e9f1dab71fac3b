"""The world plays ``[map.changes]``: the same schedule whole-step or live-style, out of the
trackers' sight, with collisions and sensing on the map as it is then."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion.core.mission import Mission, parse_mission_dict
from sitl_mock.run_folder import RunLog, write_world_npz
from sitl_mock.truth import WorldEvent
from sitl_mock.world import World

CHANGE_KINDS = ("obstacle_appeared", "obstacle_cleared")


def _mission(**changes: Any) -> Mission:
    return parse_mission_dict(
        {
            "mission": {"name": "changing", "seed": 4, "max_steps": 80},
            "map": {
                "width": 40,
                "height": 14,
                "areas": [{"kind": "open", "x": [0, 10]}, {"kind": "unknown", "x": [10, 40]}],
                "changes": {
                    "enabled": True,
                    "first_step": 2,
                    "period_steps": 2,
                    "cells_per_change": 4,
                    "min_duration_steps": 30,
                    "max_duration_steps": 40,
                    "max_active": 40,
                    **changes,
                },
            },
            "target": {
                "start": [5, 1],
                "speed_cells_per_step": 0.2,
                "route": {"kind": "waypoints", "waypoints": [[39, 1]]},
            },
            "pursuers": {"count": 1, "sysids": [2], "starts": [[2, 7]], "speed_ratio": 5.0},
        }
    )


def _changes(events: list[WorldEvent]) -> list[tuple[int, str, float, float]]:
    return [(e.step, e.kind, e.x, e.y) for e in events if e.kind in CHANGE_KINDS]


def _fly(world: World, steps: int, pieces: int) -> list[WorldEvent]:
    """Advance in ``pieces`` equal parts per step (the live mock ends every piece run on a step)."""
    events: list[WorldEvent] = []
    for _ in range(steps * pieces):
        events += world.advance(1.0 / pieces)
    return events


def test_the_world_plays_its_schedule_on_the_true_grid() -> None:
    world = World(_mission())
    events = _fly(world, 60, 1)
    played = _changes(events)
    assert played, "the schedule played"
    scheduled = {(c.cell, c.on_step, c.off_step) for c in world.changes}
    on_at = {}
    for step, kind, x, y in played:
        cell = (math.floor(x), math.floor(y))
        if kind == "obstacle_appeared":
            assert any(c == cell and on == step for c, on, _ in scheduled)
            on_at[cell] = step
        else:
            assert any(c == cell and on == on_at[cell] and off == step for c, on, off in scheduled)
            del on_at[cell]
    blocked = world.grid.to_array() & ~world.maps.truth
    assert {(int(x), int(y)) for y, x in zip(*np.nonzero(blocked), strict=True)} == set(on_at)
    assert not world.maps.truth[blocked].any(), "the static map stays as built"


def test_live_style_fractional_advances_play_the_same_changes() -> None:
    whole, live = World(_mission()), World(_mission())
    assert _changes(_fly(whole, 40, 1)) == _changes(_fly(live, 40, 4))
    assert (whole.grid.to_array() == live.grid.to_array()).all()


def test_no_obstacle_appears_within_sensor_range_of_a_tracker() -> None:
    world = World(_mission())
    vehicle = world.vehicles[2]
    vehicle.active = True
    world.set_waypoints(2, [(12.5, 7.5), (38.5, 7.5), (12.5, 12.5), (38.5, 12.5)])
    reach = world.mission.pursuers.sensor_range_cells
    skipped = 0
    for _ in range(60):
        before = {c.cell for c in world.changes if c.on_step == world.step_index + 1}
        events = world.advance(1.0)
        appeared = {
            (math.floor(e.x), math.floor(e.y)) for e in events if e.kind == "obstacle_appeared"
        }
        skipped += len(before - appeared)
        for cx, cy in appeared:
            dx = max(cx - vehicle.x, 0.0, vehicle.x - cx - 1)
            dy = max(cy - vehicle.y, 0.0, vehicle.y - cy - 1)
            assert math.hypot(dx, dy) > reach
    assert skipped > 0, "the tracker's flight made the world skip some appearances"


def test_a_tracker_flying_into_an_appeared_obstacle_collides_and_sensing_sees_it() -> None:
    world = World(_mission())
    _fly(world, 2, 1)
    # an appeared cell with three free cells west of it (the static map is free there)
    cell = next(
        c.cell
        for c in world.changes
        if c.on_step == 2
        and world.grid.is_blocked(c.cell)
        and all(world.grid.is_free((c.cell[0] - k, c.cell[1])) for k in (1, 2, 3))
    )
    vehicle = world.vehicles[2]
    vehicle.active = True
    vehicle.x, vehicle.y = cell[0] - 2.5, cell[1] + 0.5
    distances = world.obstacle_distances(2)
    east = distances[len(distances) // 4]
    assert east == pytest.approx(cell[0] - vehicle.x)
    world.set_waypoints(2, [(cell[0] + 0.5, cell[1] + 0.5)])
    events = _fly(world, 10, 1)
    crash = next(e for e in events if e.kind == "collision")
    assert crash.x <= cell[0] + 1e-9
    assert vehicle.crashed


def test_without_changes_the_world_is_static() -> None:
    world = World(_mission(enabled=False))
    assert world.changes == ()
    assert _changes(_fly(world, 30, 1)) == []
    assert (world.grid.to_array() == world.maps.truth).all()


@pytest.mark.parametrize("enabled", [True, False], ids=["changing", "static"])
def test_world_npz_holds_the_schedule_only_with_changes(tmp_path: Path, enabled: bool) -> None:
    world = World(_mission(enabled=enabled))
    write_world_npz(world, tmp_path)
    with np.load(tmp_path / "world.npz") as npz:
        if not enabled:
            assert sorted(npz.files) == ["area_kinds", "known", "truth"]
            return
        rows = npz["changes_scheduled"].tolist()
    assert rows == [[c.cell[0], c.cell[1], c.on_step, c.off_step] for c in world.changes]


def test_the_truth_log_carries_each_change_on_its_step(tmp_path: Path) -> None:
    world = World(_mission())
    log = RunLog(tmp_path)
    log.snapshot(world)
    played = _fly_logged(world, log, 12)
    log.close()
    lines = [json.loads(x) for x in (tmp_path / "truth.jsonl").read_text().splitlines()]
    logged = [
        (line["step"], e["kind"], e["x"], e["y"])
        for line in lines
        for e in line["events"]
        if e["kind"] in CHANGE_KINDS
    ]
    assert logged == _changes(played)
    assert logged, "some changes were played in 12 steps"


def _fly_logged(world: World, log: RunLog, steps: int) -> list[WorldEvent]:
    """Advance as ``serve`` does: small pieces ending on whole steps, a snapshot per step."""
    events: list[WorldEvent] = []
    for _ in range(steps):
        for _piece in range(5):
            events += world.advance(0.2 if _piece < 4 else world.step_index + 1 - world.time_steps)
        log.snapshot(world)
    return events
