"""Voronoi-partition pursuit: the target's geodesic cell, the shared boundary's centroid, and
the paper's rule (boundary centroid if shared, else the target)."""

from __future__ import annotations

from typing import Any

import pytest

from companion.core.grid import Cell, Grid
from companion.core.mission import Mission, parse_mission_dict
from companion.core.observation import Observation, PeerObs, TargetObs, VehicleObs
from companion.core.strategies import STRATEGIES, goal_source_for
from companion.core.strategies.voronoi import VoronoiPursuit, evader_cell, shared_boundary


def _mission(width: int, height: int, starts: list[list[int]], speed_ratio: float = 1.0) -> Mission:
    data: dict[str, Any] = {
        "mission": {"name": "voronoi", "capture_radius_cells": 1.0},
        "map": {"width": width, "height": height, "areas": [{"kind": "open", "x": [0, width]}]},
        "target": {"start": [width - 1, 0], "route": {"kind": "evasive"}},
        "pursuers": {
            "count": len(starts),
            "starts": starts,
            "speed_ratio": speed_ratio,
            "strategy": "voronoi",
            "separation_m": 0.0,
        },
    }
    return parse_mission_dict(data)


def _observe(me: int, trackers: dict[int, Cell], target: Cell) -> Observation:
    def centre(c: Cell) -> tuple[float, float]:
        return (c[0] + 0.5, c[1] + 0.5)

    x, y = centre(trackers[me])
    return Observation(
        step=0,
        time_s=0.0,
        own=VehicleObs(sysid=me, x=x, y=y),
        target=TargetObs(*centre(target)),
        peers=tuple(PeerObs(s, *centre(c)) for s, c in sorted(trackers.items()) if s != me),
    )


def test_in_a_corridor_the_target_owns_the_cells_it_reaches_first() -> None:
    region, owners = evader_cell(Grid(11, 1), (5, 0), [(0, 0)], 1.0, 1.0)
    assert sorted(region) == [(x, 0) for x in range(3, 11)]
    assert owners == {(0, 0): 0, (1, 0): 0, (2, 0): 0}


@pytest.mark.parametrize(
    ("speed_ratio", "first"), [(1.0, 3), (2.0, 4)], ids=["equal-speed", "twice-as-fast"]
)
def test_faster_trackers_shrink_the_target_cell(speed_ratio: float, first: int) -> None:
    region, _ = evader_cell(Grid(11, 1), (5, 0), [(0, 0)], 1.0, speed_ratio)
    assert min(x for x, _ in region) == first


def test_the_partition_is_geodesic_a_wall_gives_the_cell_behind_it_to_the_target() -> None:
    # a wall at x = 4 from y = 0 to 7: the tracker at (3, 0) must go round it at y = 8
    grid = Grid(9, 9, [(4, y) for y in range(8)])
    region, owners = evader_cell(grid, (5, 4), [(3, 0)], 1.0, 1.0)
    assert (5, 0) in region  # 2 cells from the tracker in a straight line, 4 from the target
    assert owners[(3, 4)] == 0
    assert (4, 0) not in region
    assert (4, 0) not in owners


def test_the_shared_boundary_centroid_lies_between_tracker_and_target() -> None:
    # symmetric about row 5: the centroid is on it and the goal is on the target's side
    region, owners = evader_cell(Grid(11, 11), (5, 5), [(0, 5), (10, 5)], 1.0, 1.0)
    share = shared_boundary(region, owners, 0)
    assert share is not None
    assert share.centroid[1] == pytest.approx(5.5)
    assert share.goal[1] == 5
    assert 0 < share.goal[0] < 5
    assert share.goal in region
    assert all(owners[outside] == 0 and inside in region for inside, outside in share.pairs)


def test_a_tracker_with_a_shared_boundary_heads_for_its_centroid() -> None:
    mission = _mission(11, 11, [[0, 5], [10, 5]])
    trackers = {2: (0, 5), 3: (10, 5)}
    region, owners = evader_cell(Grid(11, 11), (5, 5), [(0, 5), (10, 5)], 1.0, 1.0)
    want = shared_boundary(region, owners, 0)
    assert want is not None
    choice = VoronoiPursuit(mission, 2, Grid(11, 11)).choose_goal(_observe(2, trackers, (5, 5)))
    assert (choice.goal, choice.role) == (want.goal, "support")
    assert choice.notes.virtual_target == want.goal


def test_a_tracker_shielded_by_another_heads_for_the_target() -> None:
    # a 1-cell corridor: tracker 3 stands between tracker 2 and the target
    mission = _mission(11, 1, [[0, 0], [2, 0]])
    trackers = {2: (0, 0), 3: (2, 0)}
    grid = Grid(11, 1)
    shielded = VoronoiPursuit(mission, 2, grid).choose_goal(_observe(2, trackers, (8, 0)))
    assert (shielded.goal, shielded.role) == ((8, 0), "main")
    front = VoronoiPursuit(mission, 3, grid).choose_goal(_observe(3, trackers, (8, 0)))
    assert (front.goal, front.role) == ((6, 0), "support")  # the boundary is between 5 and 6


def test_one_step_from_capture_it_heads_for_the_target() -> None:
    mission = _mission(11, 11, [[3, 5]])
    choice = VoronoiPursuit(mission, 2, Grid(11, 11)).choose_goal(_observe(2, {2: (3, 5)}, (5, 5)))
    assert (choice.goal, choice.role) == ((5, 5), "main")


def test_no_target_is_an_error() -> None:
    mission = _mission(5, 5, [[0, 0]])
    observation = Observation(step=0, time_s=0.0, own=VehicleObs(sysid=2, x=0.5, y=0.5))
    with pytest.raises(ValueError, match="no target"):
        VoronoiPursuit(mission, 2, Grid(5, 5)).choose_goal(observation)


def test_the_registry_builds_it_for_strategy_voronoi() -> None:
    mission = _mission(5, 5, [[0, 0]])
    assert STRATEGIES["voronoi"] is VoronoiPursuit
    assert isinstance(goal_source_for(mission, 2, Grid(5, 5)), VoronoiPursuit)
