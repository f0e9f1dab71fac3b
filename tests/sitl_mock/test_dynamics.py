"""The accelerated world model (``sitl_mock.dynamics``): the same flight however the time is
cut, turns, a moving point passed at its speed, braking, and deterministic lockstep runs."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import pytest

from companion.core.mission import Mission, parse_mission_dict
from companion.core.mission_loader import load_mission, shipped_missions_dir
from sitl_mock.dynamics import stopping_point
from sitl_mock.lockstep import run_lockstep, write_run
from sitl_mock.world import World

SYSID = 2
#: 3 m/s² on 5 m cells and 1 s steps.
ACCEL_CELLS = 0.6


def open_mission(acceleration: float | str = 3.0, speed_ratio: float = 2.0) -> Mission:
    data: dict[str, Any] = {
        "mission": {"name": "t", "max_steps": 500},
        "map": {"width": 80, "height": 40, "areas": [{"kind": "open", "x": [0, 80]}]},
        "target": {
            "start": [70, 30],
            "speed_cells_per_step": 1.0,
            "route": {"kind": "waypoints", "waypoints": [[79, 30]]},
        },
        "pursuers": {
            "count": 1,
            "starts": [[2, 2]],
            "speed_ratio": speed_ratio,
            "acceleration_mps2": acceleration,
        },
    }
    return parse_mission_dict(data, source="test")


def flying(mission: Mission) -> World:
    world = World(mission)
    world.vehicles[SYSID].active = True
    return world


def speed(world: World) -> float:
    v = world.vehicles[SYSID]
    return math.hypot(v.vx_cells_per_step, v.vy_cells_per_step)


@pytest.mark.parametrize("pieces", [pytest.param(n, id=f"{n}-pieces") for n in (1, 7, 20, 50)])
def test_a_flight_is_the_same_however_its_time_is_cut(pieces: int) -> None:
    """Live (many small advances) and lockstep (one per step) fly the same kinematics."""
    world = flying(open_mission())
    world.set_waypoints(SYSID, [(30.5, 2.5), (30.5, 20.5)])
    for _ in range(6):
        for _ in range(pieces):
            world.fly_vehicles(1.0 / pieces)
    v = world.vehicles[SYSID]
    reference = flying(open_mission())
    reference.set_waypoints(SYSID, [(30.5, 2.5), (30.5, 20.5)])
    for _ in range(6 * 20):
        reference.fly_vehicles(0.05)
    r = reference.vehicles[SYSID]
    assert (v.x, v.y) == pytest.approx((r.x, r.y), abs=0.02)
    assert speed(world) == pytest.approx(speed(reference), abs=0.02)


def test_it_accelerates_cruises_and_brakes_within_its_limits() -> None:
    world = flying(open_mission())
    world.set_waypoints(SYSID, [(42.5, 2.5)])
    speeds = [0.0]
    for _ in range(600):
        world.fly_vehicles(0.05)
        speeds.append(speed(world))
    steps = [abs(b - a) / 0.05 for a, b in itertools.pairwise(speeds)]
    assert max(speeds) == pytest.approx(2.0)
    assert max(steps) <= ACCEL_CELLS + 1e-6
    assert world.vehicles[SYSID].x == pytest.approx(42.5)
    assert speeds[-1] == 0.0


@pytest.mark.parametrize(
    ("turn_deg", "kept"),
    [
        pytest.param(45.0, math.cos(math.radians(45.0)), id="45deg"),
        pytest.param(90.0, 0.0, id="90deg"),
    ],
)
def test_a_turn_keeps_only_the_speed_along_the_new_leg(turn_deg: float, kept: float) -> None:
    world = flying(open_mission())
    v = world.vehicles[SYSID]
    v.x, v.y, v.vx_cells_per_step = 10.5, 10.5, 2.0  # flying East at full speed
    t = math.radians(turn_deg)
    world.set_waypoints(SYSID, [(10.5 + 20 * math.cos(t), 10.5 + 20 * math.sin(t))])
    world.fly_vehicles(1e-6)
    assert speed(world) == pytest.approx(2.0 * kept, abs=1e-4)


def test_a_moving_point_is_passed_at_its_speed_then_braked_after() -> None:
    world = flying(open_mission())
    world.set_waypoints(SYSID, [(20.5, 2.5)], end_speed_cells_per_step=1.0)
    v = world.vehicles[SYSID]
    for _ in range(400):
        world.fly_vehicles(0.05)
        if v.x >= 20.5 - 1e-9:
            break
    assert speed(world) == pytest.approx(1.0, abs=0.05)
    furthest = v.x
    for _ in range(400):
        world.fly_vehicles(0.05)
        furthest = max(furthest, v.x)
    # it brakes v²/2a beyond the point, then (no newer point came) flies back to hold there
    assert furthest == pytest.approx(20.5 + 1.0 / (2 * ACCEL_CELLS), abs=0.1)
    assert (v.x, speed(world)) == pytest.approx((20.5, 0.0), abs=1e-6)


def test_the_stopping_point_is_the_braking_distance_ahead() -> None:
    world = flying(open_mission())
    v = world.vehicles[SYSID]
    v.x, v.y, v.vx_cells_per_step, v.vy_cells_per_step = 10.0, 10.0, 1.2, 1.6  # 2 cells/step
    x, y = stopping_point(v)
    assert math.hypot(x - 10.0, y - 10.0) == pytest.approx(4.0 / (2 * ACCEL_CELLS))
    assert math.atan2(y - 10.0, x - 10.0) == pytest.approx(math.atan2(1.6, 1.2))


def test_unlimited_acceleration_is_the_idealised_grid_move() -> None:
    world = flying(open_mission(acceleration="unlimited"))
    assert world.vehicles[SYSID].accel_cells_per_step2 is None
    world.set_waypoints(SYSID, [(42.5, 2.5)])
    world.fly_vehicles(1.0)
    assert world.vehicles[SYSID].x == pytest.approx(4.5)  # full speed from the first instant
    assert speed(world) == pytest.approx(2.0)


def test_the_default_is_pxfours_mpc_acc_hor() -> None:
    mission = load_mission(shipped_missions_dir() / "open_field.toml")
    assert mission.pursuers.acceleration_mps2 is None
    accel = World(mission).vehicles[SYSID].accel_cells_per_step2
    assert accel == pytest.approx(3.0 * mission.mission.tick_s**2 / mission.map.cell_m)


def test_lockstep_run_folders_are_byte_identical(tmp_path: Path) -> None:
    mission = load_mission(shipped_missions_dir() / "three_areas_3uav.toml")
    folders = []
    for name in ("a", "b"):
        run = run_lockstep(mission, seed=5, record_ticks=True)
        folders.append(write_run(run, tmp_path / name, plot=False))
    for file in ("result.json", "ticks.jsonl", "world.npz"):
        assert (folders[0] / file).read_bytes() == (folders[1] / file).read_bytes(), file
