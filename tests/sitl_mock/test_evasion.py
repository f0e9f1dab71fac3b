"""The evasive target's policy (sitl_mock/evasion.py) and the world playing it: it runs away
from the trackers within its speed, the map and the free cells, the same way for a seed."""

from __future__ import annotations

import itertools
import math
import random
from typing import Any

import pytest

from companion.core.geometry import Point
from companion.core.grid import Grid
from companion.core.mission import Mission, parse_mission_dict
from companion.core.outcome import Outcome
from companion.core.strategies.geodesic import geodesic_field
from sitl_mock.evasion import Evader
from sitl_mock.kinematics import first_blocked
from sitl_mock.world import World


def evasive_mission(
    *,
    width: int = 20,
    height: int = 20,
    cells: list[list[int]] | None = None,
    target_start: tuple[int, int] = (10, 10),
    target_speed: float = 1.0,
    starts: list[list[int]] | None = None,
    speed_ratio: float = 1.2,
    seed: int = 0,
    max_steps: int = 100,
) -> Mission:
    starts = starts or [[1, 1]]
    data: dict[str, Any] = {
        "mission": {"name": "evasive", "seed": seed, "max_steps": max_steps},
        "map": {
            "width": width,
            "height": height,
            "areas": [{"kind": "known", "x": [0, width], "cells": cells or []}],
        },
        "target": {
            "start": list(target_start),
            "speed_cells_per_step": target_speed,
            "route": {"kind": "evasive"},
        },
        "pursuers": {
            "count": len(starts),
            "starts": starts,
            "speed_ratio": speed_ratio,
            "acceleration_mps2": "unlimited",
        },
    }
    return parse_mission_dict(data, source="test")


def _chased_world(mission: Mission, steps: int) -> tuple[World, list[Point]]:
    """The world with every tracker flying straight at the target each step."""
    world = World(mission)
    for v in world.vehicles.values():
        v.active = True
    track = [(world.target.x, world.target.y)]
    for _ in range(steps):
        for sysid in world.vehicles:
            world.set_waypoints(sysid, [(world.target.x, world.target.y)])
        world.advance(1.0)
        track.append((world.target.x, world.target.y))
        if world.finished:
            break
    return world, track


def _geodesic_from(grid: Grid, source: Point, p: Point) -> float:
    cell = (math.floor(p[0]), math.floor(p[1]))
    return geodesic_field(grid, [(math.floor(source[0]), math.floor(source[1]))]).distance(cell)


def test_it_moves_away_from_the_tracker() -> None:
    grid = Grid(20, 20)
    evader = Evader(20, 20, seed=0, speed_cells_per_step=1.0)
    tracker = (3.5, 10.5)
    path = evader.next_path(grid, (10.5, 10.5), [tracker], 1.2)
    assert path[0] == (10.5, 10.5)
    assert _geodesic_from(grid, tracker, path[1]) > _geodesic_from(grid, tracker, path[0])
    goal = evader.destination(grid, (10.5, 10.5), [tracker], 1.2)
    assert goal is not None
    assert goal[0] > 10


def test_with_no_tracker_it_holds() -> None:
    evader = Evader(5, 5, seed=0, speed_cells_per_step=1.0)
    assert evader.next_path(Grid(5, 5), (2.5, 2.5), [], 1.0) == [(2.5, 2.5)]


@pytest.mark.parametrize("speed", [0.5, 1.0, 1.7], ids=["slow", "unit", "fast"])
def test_each_step_respects_its_speed(speed: float) -> None:
    _, track = _chased_world(evasive_mission(target_speed=speed, speed_ratio=0.5), 30)
    for a, b in itertools.pairwise(track):
        assert math.dist(a, b) <= speed + 1e-9


@pytest.mark.parametrize("seed", [1, 2, 3, 4], ids=lambda s: f"map{s}")
def test_it_stays_on_the_map_and_off_every_obstacle(seed: int) -> None:
    rng = random.Random(seed)
    cells = [[rng.randrange(20), rng.randrange(20)] for _ in range(70)]
    cells = [c for c in cells if c not in ([10, 10], [1, 1], [18, 18])]
    mission = evasive_mission(cells=cells, starts=[[1, 1], [18, 18]], speed_ratio=0.8, seed=seed)
    world, track = _chased_world(mission, 60)
    grid = world.grid
    for a, b in itertools.pairwise(track):
        assert 0 <= b[0] < 20
        assert 0 <= b[1] < 20
        assert first_blocked(grid, a[0], a[1], b[0], b[1]) is None
    assert len({(round(x, 6), round(y, 6)) for x, y in track}) > 1  # it did run


def test_it_never_escapes_an_uncaught_run_times_out() -> None:
    mission = evasive_mission(speed_ratio=0.5, max_steps=25)
    world, _ = _chased_world(mission, 40)
    assert world.outcome is Outcome.TIMEOUT
    assert world.step_index == 25
    assert not world.target.finished


def test_the_same_seed_flies_the_same_track() -> None:
    mission = evasive_mission(cells=[[12, 12], [12, 13], [13, 12]], starts=[[1, 10]], seed=5)
    assert _chased_world(mission, 30)[1] == _chased_world(mission, 30)[1]


def test_the_seed_breaks_ties() -> None:
    # a tracker on the middle row of a 21-row map, West of the target: the North-East and
    # South-East corners are equally far from it, and each seed picks one
    def first_move(seed: int) -> tuple[float, float]:
        mission = evasive_mission(height=21, starts=[[1, 10]], seed=seed)
        x, y = _chased_world(mission, 1)[1][1]
        return (round(x, 6), round(y, 6))

    moves = {first_move(seed) for seed in range(8)}
    assert len(moves) == 2
    assert {y > 10.5 for _, y in moves} == {True, False}  # one North, one South
    assert first_move(3) == first_move(3)


def test_it_is_caught_by_faster_trackers_in_a_bounded_map() -> None:
    world, _ = _chased_world(evasive_mission(starts=[[1, 1], [18, 1]], speed_ratio=1.5), 100)
    assert world.outcome is Outcome.CAUGHT


def test_an_obstacle_appearing_on_the_target_is_left_by_the_shortest_way() -> None:
    grid = Grid(10, 10, [(5, 5)])  # as [map.changes] can block the target's own cell
    evader = Evader(10, 10, seed=0, speed_cells_per_step=1.0)
    path = evader.next_path(grid, (5.5, 5.5), [(0.5, 5.5)], 1.2)
    assert len(path) >= 2
    nxt = (math.floor(path[1][0]), math.floor(path[1][1]))
    assert grid.is_free(nxt)
    assert max(abs(nxt[0] - 5), abs(nxt[1] - 5)) == 1
