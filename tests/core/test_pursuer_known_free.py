"""The pursuer's known-free record (prior map, own sensing) and the flight it allows."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from companion.core.grid import Cell
from companion.core.mission import Mission, parse_mission_dict
from companion.core.mission_sections import Method, PathFollowing
from companion.core.observation import Observation, TargetObs, VehicleObs
from companion.core.pursuer import Pursuer

# Open x 0..3, known x 4..7 with a known obstacle at (5, 1), unknown x 8..19.
KNOWN_OBSTACLE = (5, 1)


def _mission(method: Method, path_following: PathFollowing = "any_angle") -> Mission:
    return parse_mission_dict(
        {
            "mission": {"name": "known-free"},
            "map": {
                "width": 20,
                "height": 5,
                "areas": [
                    {"kind": "open", "x": [0, 4]},
                    {"kind": "known", "x": [4, 8], "cells": [list(KNOWN_OBSTACLE)]},
                    {"kind": "unknown", "x": [8, 20]},
                ],
            },
            "target": {"start": [18, 2]},
            "pursuers": {
                "count": 1,
                "sysids": [2],
                "starts": [[9, 2]],
                "method": method,
                "vtbt": False,
            },
            "planners": {"path_following": path_following},
        }
    )


@pytest.fixture
def made() -> Iterator[list[Pursuer]]:
    pursuers: list[Pursuer] = []
    yield pursuers
    for pursuer in pursuers:
        pursuer.close()


def _pursuer(
    made: list[Pursuer], method: Method = "opp", path_following: PathFollowing = "any_angle"
) -> Pursuer:
    made.append(Pursuer(_mission(method, path_following), 2))
    return made[-1]


def _obs(step: int, free: tuple[Cell, ...] = (), sensed: tuple[Cell, ...] = ()) -> Observation:
    return Observation(
        step=step,
        time_s=float(step),
        own=VehicleObs(2, 9.5, 2.5),
        target=TargetObs(18.5, 2.5),
        sensed_cells=sensed,
        free_cells=free,
    )


def test_bt_opp_knows_the_open_and_known_areas_free_but_for_known_obstacles(
    made: list[Pursuer],
) -> None:
    known = _pursuer(made, "bt-opp").known_free.to_array()
    expected = np.zeros((5, 20), dtype=bool)
    expected[:, :8] = True
    expected[KNOWN_OBSTACLE[1], KNOWN_OBSTACLE[0]] = False
    assert (known == expected).all()


def test_opp_has_no_map_so_knows_no_cell_free(made: list[Pursuer]) -> None:
    assert not _pursuer(made, "opp").known_free.to_array().any()


def test_own_free_cells_join_the_record_and_sensed_obstacles_leave_it(
    made: list[Pursuer],
) -> None:
    pursuer = _pursuer(made)
    pursuer.tick(_obs(0, free=((9, 2), (10, 2), (11, 2))))
    pursuer.tick(_obs(1, sensed=((11, 2),)))
    known = pursuer.known_free
    assert known.is_known_free((10, 2))
    assert not known.is_known_free((11, 2))


@pytest.mark.parametrize("method", ["bt-opp", "opp"])
def test_any_angle_stops_at_the_edge_of_what_it_has_seen(
    made: list[Pursuer], method: Method
) -> None:
    # Only the own cell seen in the unknown area: the path east enters an unseen cell.
    decision = _pursuer(made, method).tick(_obs(0, free=((9, 2),)))
    assert decision.path[:2] == ((9, 2), (10, 2))
    assert len(decision.waypoints) == 1
    assert decision.waypoints[0] == pytest.approx((9.95, 2.5))


def test_any_angle_flies_straight_across_what_it_has_seen(made: list[Pursuer]) -> None:
    row = tuple((x, y) for x in range(8, 20) for y in range(5))
    decision = _pursuer(made).tick(_obs(0, free=row))
    assert decision.waypoints == ((18.5, 2.5),)


def test_cell_centres_fly_into_cells_not_seen(made: list[Pursuer]) -> None:
    decision = _pursuer(made, path_following="cell_centres").tick(_obs(0, free=((9, 2),)))
    assert decision.waypoints[:2] == ((10.5, 2.5), (11.5, 2.5))
