"""The clairvoyant bound against what the simulator lets trackers fly: never above a flight.

Random polylines are legal exactly when ``sitl_mock.kinematics.first_blocked`` lets every
segment through (the world's collision rule); lockstep runs give real tracks and captures.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.any_angle import FlyableMap
from companion.core.geometry import Point
from companion.core.grid import Grid
from companion.core.mission import Mission
from companion.core.mission_loader import load_mission
from sitl_mock.kinematics import first_blocked
from sitl_mock.lockstep import run_lockstep

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = ROOT / "mission_configs"

#: Lengths are sums of float hypotenuses; the distance may not exceed them by more than this.
_SLACK_CELLS = 1e-9


@st.composite
def _flights(draw: st.DrawFn) -> tuple[Grid, Point, list[Point]]:
    """A small random map, a free cell's centre and candidate waypoints, many of them on or a
    hair from obstacle corners, where grazing is decided."""
    width, height = draw(st.integers(4, 7)), draw(st.integers(4, 7))
    cells = [(x, y) for x in range(width) for y in range(height)]
    blocked = draw(st.sets(st.sampled_from(cells), max_size=len(cells) // 3))
    free = [c for c in cells if c not in blocked]
    start_cell = draw(st.sampled_from(free))
    near = st.tuples(
        st.integers(0, width), st.integers(0, height), st.sampled_from([0.0, 1e-9, -1e-9, 1e-4])
    ).map(
        lambda t: (
            min(max(t[0] + t[2], 0.0), width - 1e-9),
            min(max(t[1] - t[2], 0.0), height - 1e-9),
        )
    )
    anywhere = st.tuples(
        st.floats(0.0, width - 1e-9, allow_nan=False), st.floats(0.0, height - 1e-9)
    )
    points = draw(st.lists(st.one_of(near, anywhere), min_size=1, max_size=25))
    start = (start_cell[0] + 0.5, start_cell[1] + 0.5)
    return Grid(width, height, blocked), start, points


@settings(max_examples=40, deadline=None)
@given(_flights())
def test_no_legal_polyline_reaches_a_point_in_less_than_its_distance(
    flight: tuple[Grid, Point, list[Point]],
) -> None:
    grid, start, candidates = flight
    flyable = FlyableMap(grid)
    corner_dist = flyable.corner_distances(start)
    here, flown = start, 0.0
    for point in candidates:
        if first_blocked(grid, here[0], here[1], point[0], point[1]) is not None:
            continue  # the world would stop the vehicle here: not a legal leg
        flown += math.dist(here, point)
        here = point
        assert flyable.distance(start, corner_dist, here) <= flown + _SLACK_CELLS


def _mission(name: str, **overrides: dict[str, object]) -> Mission:
    return load_mission(MISSIONS / f"{name}.toml").with_overrides(**overrides)


def _runs() -> list[tuple[str, Mission]]:
    return [
        ("open_field", _mission("open_field")),
        ("three_areas", _mission("three_areas")),
        ("three_areas_3uav", _mission("three_areas_3uav")),
        (
            "three_areas_3uav-a1.5-seed2",
            _mission("three_areas_3uav", mission={"seed": 2}, pursuers={"speed_ratio": 1.5}),
        ),
        # One tracker starting among the known obstacles, the target 12 cells East of it.
        (
            "three_areas-among-obstacles",
            _mission(
                "three_areas",
                mission={"seed": 1},
                target={
                    "start": (58, 40),
                    "route": {"kind": "planned", "waypoints": (), "exit_y": 40},
                },
                pursuers={"starts": ((45, 41),), "speed_ratio": 2.0},
            ),
        ),
        # Any-angle flight among the obstacles. With the unsafe shortcuts of before, these two
        # beat the old bound (max of the straight line and grid distance / 1.0824): caught at
        # 14 and 7 against 15 and 8. The safe follower catches at 15 and 8; the new bound says
        # 12 and 7. (tests/core/test_distance.py pins the old formula's error on small maps.)
        _shortcut_run(seed=2, start=(50, 36), target=(57, 30), speed_ratio=1.5),
        _shortcut_run(seed=6, start=(84, 24), target=(98, 30), speed_ratio=3.0),
    ]


def _shortcut_run(
    *, seed: int, start: tuple[int, int], target: tuple[int, int], speed_ratio: float
) -> tuple[str, Mission]:
    name = f"three_areas-shortcut-seed{seed}-a{speed_ratio:g}"
    return name, _mission(
        "three_areas",
        mission={"seed": seed},
        target={
            "start": target,
            "route": {"kind": "planned", "waypoints": (), "exit_y": target[1]},
        },
        pursuers={"starts": (start,), "speed_ratio": speed_ratio},
        planners={"path_following": "any_angle"},
    )


RUNS = _runs()


@pytest.mark.parametrize("mission", [m for _, m in RUNS], ids=[n for n, _ in RUNS])
def test_every_lockstep_capture_is_at_or_after_the_bound(mission: Mission) -> None:
    run = run_lockstep(mission)
    result = run.result
    assert result.outcome == "caught"
    assert result.caught_step is not None
    assert result.clairvoyant_bound_steps is not None
    assert result.clairvoyant_bound_steps <= result.caught_step
    assert result.efficiency is not None
    assert result.efficiency >= 1.0
    # Every point a tracker actually reached was no nearer than its flyable distance allows.
    flyable = FlyableMap(run.world.grid)
    for uav in result.uavs.values():
        start = uav.track[0]
        corner_dist = flyable.corner_distances(start)
        for k, point in itertools.islice(enumerate(uav.track), 1, None):
            reached = flyable.distance(start, corner_dist, point)
            # result.json rounds positions to 1e-4 cells.
            assert reached <= uav.speed_cells_per_step * k + 1e-3
