"""Pure world tests: target route, kinematics, collisions, closest-approach capture, escape."""

from __future__ import annotations

import heapq
import itertools
import math
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sitl_mock_testkit import MISSIONS

from companion.core.grid import Grid
from companion.core.mission import ConfigError, Mission, parse_mission_dict
from companion.core.mission_loader import load_mission
from companion.core.sensing import cast_rays
from sitl_mock.world import World


def mission(
    *,
    width: int = 30,
    height: int = 20,
    cells: list[list[int]] | None = None,
    target_start: tuple[int, int] = (10, 10),
    route: dict[str, Any] | None = None,
    target_speed: float = 1.0,
    starts: list[list[int]] | None = None,
    speed_ratio: float = 1.0,
    capture_radius: float = 1.0,
    detection: float | None = None,
    max_steps: int = 500,
    acceleration: float | str = "unlimited",
) -> Mission:
    """A test mission; its trackers change speed at once unless ``acceleration`` is a number
    (the accelerated model has its own tests: ``test_dynamics.py``)."""
    starts = starts or [[2, 2]]
    target: dict[str, Any] = {
        "start": list(target_start),
        "speed_cells_per_step": target_speed,
        "route": route or {"kind": "waypoints", "waypoints": [[width - 1, target_start[1]]]},
    }
    if detection is not None:
        target["detection_range_cells"] = detection
    data: dict[str, Any] = {
        "mission": {"name": "t", "max_steps": max_steps, "capture_radius_cells": capture_radius},
        "map": {
            "width": width,
            "height": height,
            "areas": [
                {"kind": "open", "x": [0, 5]},
                {"kind": "known", "x": [5, width], "cells": cells or []},
            ],
        },
        "target": target,
        "pursuers": {
            "count": len(starts),
            "sysids": list(range(2, 2 + len(starts))),
            "starts": starts,
            "speed_ratio": speed_ratio,
            "acceleration_mps2": acceleration,
        },
    }
    return parse_mission_dict(data, source="test")


def dijkstra_cost(grid: Grid, start: tuple[int, int], goal: tuple[int, int]) -> int | None:
    s, g = grid.index(*start), grid.index(*goal)
    best = {s: 0}
    heap = [(0, s)]
    while heap:
        d, node = heapq.heappop(heap)
        if node == g:
            return d
        if d > best[node]:
            continue
        for nxt, cost in grid.neighbours(node):
            if d + cost < best.get(nxt, 1 << 62):
                best[nxt] = d + cost
                heapq.heappush(heap, (d + cost, nxt))
    return None


# -- target route -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name", ["three_areas", "three_areas_3uav", "open_3uav", "open_field"], ids=lambda n: str(n)
)
def test_planned_route_is_a_shortest_legal_path_through_cell_centres(name: str) -> None:
    m = load_mission(MISSIONS / f"{name}.toml")
    world = World(m)
    route = world.target.route
    assert route[0] == (m.target.start[0] + 0.5, m.target.start[1] + 0.5)
    assert all(x % 1 == 0.5 and y % 1 == 0.5 for x, y in route)
    if m.target.route.kind != "planned":
        return
    cells = [(math.floor(x), math.floor(y)) for x, y in route]
    assert cells[-1][0] == m.map.width - 1
    cost = world.grid.path_cost(cells)
    assert cost is not None, "every step is a legal 8-connected move without corner cutting"
    # Each leg between consecutive stops (start, waypoints, exit) is a shortest path.
    stops = [tuple(m.target.start), *(tuple(w) for w in m.target.route.waypoints), cells[-1]]
    indices = [cells.index(s) for s in stops]
    assert indices == sorted(indices)
    for i, j in itertools.pairwise(indices):
        leg_cost = world.grid.path_cost(cells[i : j + 1])
        assert leg_cost == dijkstra_cost(world.grid, cells[i], cells[j])


def test_planned_route_exit_falls_back_to_nearest_free_cell_in_the_last_column() -> None:
    m = mission(cells=[[29, 10], [29, 9]], route={"kind": "planned", "exit_y": 10})
    route = World(m).target.route
    assert route[-1] == (29.5, 11.5)  # y 11 and 9 are both 1 away; 9 is blocked


def test_impossible_planned_route_is_a_config_error() -> None:
    wall = [[15, y] for y in range(20)]
    m = mission(cells=wall, route={"kind": "planned"})
    with pytest.raises(ConfigError) as info:
        World(m)
    assert info.value.key == "target.route"


def test_waypoint_route_and_target_speed() -> None:
    m = mission(route={"kind": "waypoints", "waypoints": [[20, 10], [20, 15]]}, target_speed=2.0)
    world = World(m)
    assert world.target.route == [(10.5, 10.5), (20.5, 10.5), (20.5, 15.5)]
    world.advance(1.0)
    assert (world.target.x, world.target.y) == pytest.approx((12.5, 10.5))
    world.advance(5.5)  # 11 cells: 8 to the corner, then 3 North
    assert (world.target.x, world.target.y) == pytest.approx((20.5, 13.5))
    assert world.target.heading_deg == pytest.approx(0.0)


def test_target_escapes_at_the_end_of_its_route() -> None:
    world = World(mission(target_speed=1.0))
    events = world.advance(18.5)  # from x 10.5 to 29.5 is 19 cells
    assert events == []
    events = world.advance(1.0)
    assert [e.kind for e in events] == ["escaped"]
    assert events[0].time_s == pytest.approx(19.0)
    assert events[0].step == 19
    assert world.outcome == "escaped"
    assert world.target.finished
    assert world.advance(1.0) == []
    assert world.step_index == 19


# -- vehicle kinematics ---------------------------------------------------------------------------


def test_vehicle_flies_straight_at_its_speed_and_holds_at_the_last_waypoint() -> None:
    world = World(mission(speed_ratio=2.0, target_speed=0.5))
    v = world.vehicles[2]
    assert (v.x, v.y) == (2.5, 2.5)
    assert v.speed_cells_per_step == 1.0
    world.set_waypoints(2, [(2.5, 6.5), (5.5, 6.5)])
    world.advance(1.0)
    assert (v.x, v.y) == (2.5, 2.5), "inactive vehicles do not move"
    v.active = True
    for _ in range(10):
        world.advance(0.25)
    assert (v.x, v.y) == pytest.approx((2.5, 5.0))
    world.advance(3.0)  # 1.5 to the corner, then 1.5 East
    assert (v.x, v.y) == pytest.approx((4.0, 6.5))
    assert v.waypoints == [(5.5, 6.5)]
    world.advance(5.0)
    assert (v.x, v.y) == pytest.approx((5.5, 6.5))
    assert v.path_length_cells == pytest.approx(7.0)


@pytest.mark.parametrize(
    "point",
    [(math.nan, 1.0), (1.0, math.inf), (-0.1, 1.0), (30.0, 1.0), (1.0, 20.0)],
    ids=["nan", "inf", "west", "east-edge", "north-edge"],
)
def test_set_waypoints_rejects_bad_points(point: tuple[float, float]) -> None:
    world = World(mission())
    world.set_waypoints(2, [(3.0, 3.0)])
    with pytest.raises(ValueError, match="waypoint"):
        world.set_waypoints(2, [(4.0, 4.0), point])
    assert world.vehicles[2].waypoints == [(3.0, 3.0)]


@settings(max_examples=40, deadline=None)
@given(
    gx=st.floats(0.0, 29.99),
    gy=st.floats(0.0, 19.99),
    pieces=st.integers(1, 20),
)
def test_fractional_advances_equal_one_whole_advance(gx: float, gy: float, pieces: int) -> None:
    results = []
    for n in (1, pieces):
        world = World(mission(starts=[[2, 2]], target_speed=0.3))
        world.vehicles[2].active = True
        world.set_waypoints(2, [(gx, gy)])
        for _ in range(n):
            world.advance(3.0 / n)
        results.append((world.vehicles[2].x, world.vehicles[2].y, world.target.x))
    assert results[0] == pytest.approx(results[1], abs=1e-9)


# -- collisions --------------------------------------------------------------------------------------


def test_collision_stops_the_vehicle_on_the_cell_boundary() -> None:
    world = World(mission(cells=[[8, 2]], speed_ratio=3.0, target_speed=1.0))
    v = world.vehicles[2]
    v.active = True
    world.set_waypoints(2, [(12.5, 2.5)])
    events = world.advance(1.0)  # 2.5 → 5.5: free
    assert events == []
    events = world.advance(1.0)  # 5.5 → 8.5: enters cell 8 at x = 8.0
    assert [(e.kind, e.sysid) for e in events] == [("collision", 2)]
    assert (v.x, v.y) == pytest.approx((8.0, 2.5))
    assert events[0].time_s == pytest.approx(1.0 + 2.5 / 3.0)
    assert v.crashed
    assert v.collisions == 1
    world.set_waypoints(2, [(2.5, 2.5)])
    world.advance(1.0)
    assert (v.x, v.y) == pytest.approx((8.0, 2.5)), "a crashed vehicle never moves again"


def test_squeezing_diagonally_between_two_blocked_cells_is_a_collision() -> None:
    # Cells (6, 3) and (7, 2) are blocked; the diagonal from (6,2) to (7,3) passes their corner.
    world = World(mission(cells=[[6, 3], [7, 2]], speed_ratio=2.0))
    v = world.vehicles[2]
    world.vehicles[2].x, world.vehicles[2].y = 6.5, 2.5
    v.active = True
    world.set_waypoints(2, [(7.5, 3.5)])
    events = world.advance(1.0)
    assert [e.kind for e in events] == ["collision"]
    assert (v.x, v.y) == pytest.approx((7.0, 3.0))


def test_a_fast_vehicle_cannot_tunnel_through_a_thin_wall() -> None:
    wall = [[12, y] for y in range(0, 8)]
    world = World(mission(cells=wall, speed_ratio=10.0))
    v = world.vehicles[2]
    v.active = True
    world.set_waypoints(2, [(20.5, 5.5)])
    events = world.advance(1.0)
    assert [e.kind for e in events] == ["collision"]
    assert v.x == pytest.approx(12.0)


# -- capture -------------------------------------------------------------------------------------------


def test_capture_uses_the_closest_approach_within_a_step() -> None:
    # The tracker flies South across the target's path; both endpoints of the step are > 1
    # cell apart, but mid-step they pass within 0.5 cells.
    m = mission(target_start=(10, 10), target_speed=2.0, starts=[[11, 12]], speed_ratio=2.0)
    world = World(m)
    v = world.vehicles[2]
    v.active = True
    world.set_waypoints(2, [(11.5, 8.5)])
    assert world.distance_to_target(2) > 1.0
    events = world.advance(2.0)
    assert [(e.kind, e.sysid) for e in events] == [("caught", 2)]
    assert world.outcome == "caught"
    assert events[0].step == 1
    assert world.step_index == 1
    assert world.distance_to_target(2) == pytest.approx(1.0)


def test_after_the_end_the_target_rests_and_vehicles_fly_on() -> None:
    m = mission(target_start=(10, 10), target_speed=2.0, starts=[[11, 12]], speed_ratio=2.0)
    world = World(m)
    world.vehicles[2].active = True
    world.set_waypoints(2, [(11.5, 8.5)])
    world.advance(2.0)
    assert world.outcome == "caught"
    target = (world.target.x, world.target.y)
    assert (world.target.vx_cells_per_step, world.target.vy_cells_per_step) == (0.0, 0.0)
    step = world.step_index
    # The companion sees the end itself only if its vehicle can still close in and land.
    world.set_waypoints(2, [(target[0], target[1] + 0.2)])
    assert world.advance(1.0) == []
    assert (world.target.x, world.target.y) == target
    assert world.distance_to_target(2) == pytest.approx(0.2)
    assert world.step_index == step
    assert [e.kind for e in world.events] == ["caught"]


def test_a_near_miss_is_not_a_capture() -> None:
    m = mission(target_start=(10, 10), target_speed=2.0, starts=[[14, 14]], capture_radius=1.0)
    world = World(m)
    v = world.vehicles[2]
    v.active = True
    world.set_waypoints(2, [(14.5, 11.6)])  # ends 1.1 cells North of the target's line
    for _ in range(10):
        assert all(e.kind != "caught" for e in world.advance(0.5))
    assert world.outcome is None


def test_lockstep_step_numbering_of_a_capture() -> None:
    world = World(mission(target_speed=1.0, starts=[[14, 10]], speed_ratio=1.0))
    world.vehicles[2].active = True
    world.set_waypoints(2, [(14.5, 10.5)])  # wait on the route
    steps_with_events = []
    for k in range(1, 5):
        if world.advance(1.0):
            steps_with_events.append(k)
    events = world.events
    assert [e.kind for e in events] == ["caught"]
    assert steps_with_events == [3]
    assert events[0].step == world.step_index == 3  # distance 4 → 1 during step 3
    snap = world.snapshot()
    assert snap["outcome"] == "caught"
    assert snap["events"][0]["sysid"] == 2


# -- sensing, snapshot, determinism ------------------------------------------------------------------


def test_obstacle_distances_and_visibility() -> None:
    m = mission(cells=[[11, 2], [7, 6]], detection=5.0, target_start=(15, 2), starts=[[7, 2]])
    world = World(m)
    distances = world.obstacle_distances(2)
    assert distances == cast_rays(world.grid, 7.5, 2.5, m.pursuers.sensor_range_cells)
    assert distances[0] == pytest.approx(3.5)  # North: cell (7, 6) starts at y = 6
    assert distances[18] == pytest.approx(3.5)  # East: cell (11, 2) starts at x = 11
    assert distances[36] is None
    assert not world.target_visible_to(2)  # 8 cells away
    world.vehicles[2].x = 10.6
    assert world.target_visible_to(2)


def test_runs_are_deterministic_and_the_seed_overrides_the_mission() -> None:
    m = load_mission(MISSIONS / "three_areas_3uav.toml")

    def run(seed: int | None) -> list[dict[str, Any]]:
        world = World(m, seed=seed)
        for v in world.vehicles.values():
            v.active = True
        out = []
        for _ in range(60):
            for s in world.vehicles:
                if not world.vehicles[s].crashed:
                    world.set_waypoints(s, [(world.target.x, world.target.y)])
            world.advance(0.5)
            out.append(world.snapshot())
        return out

    assert run(None) == run(None)
    assert World(m, seed=m.mission.seed).maps.truth.tolist() == World(m).maps.truth.tolist()
    assert World(m, seed=99).maps.truth.tolist() != World(m).maps.truth.tolist()
    assert World(m, seed=99).mission.mission.seed == 99
