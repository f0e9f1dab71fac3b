"""A pursuer on a map whose obstacles change: own sensing clears and re-blocks, both ways reach
the planners, and unknown cells stay known free only while the sensor sees them."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from companion.core.grid import Cell
from companion.core.mission import Mission, parse_mission_dict
from companion.core.mission_sections import Method
from companion.core.observation import Observation, ReportedCells, TargetObs, VehicleObs
from companion.core.pursuer import Pursuer

# Open x 0..3, known x 4..7 with a known obstacle at (5, 1), unknown x 8..19.
KNOWN_OBSTACLE = (5, 1)
CELL = (12, 2)


def _mission(method: Method, changing: bool) -> Mission:
    return parse_mission_dict(
        {
            "mission": {"name": "changing"},
            "map": {
                "width": 20,
                "height": 5,
                "areas": [
                    {"kind": "open", "x": [0, 4]},
                    {"kind": "known", "x": [4, 8], "cells": [list(KNOWN_OBSTACLE)]},
                    {"kind": "unknown", "x": [8, 20]},
                ],
                "changes": {"enabled": changing},
            },
            "target": {"start": [18, 2]},
            "pursuers": {
                "count": 2,
                "sysids": [2, 3],
                "starts": [[9, 2], [0, 0]],
                "method": method,
                "vtbt": False,
            },
        }
    )


@pytest.fixture
def made() -> Iterator[list[Pursuer]]:
    pursuers: list[Pursuer] = []
    yield pursuers
    for pursuer in pursuers:
        pursuer.close()


def _pursuer(made: list[Pursuer], method: Method = "bt-opp", changing: bool = True) -> Pursuer:
    made.append(Pursuer(_mission(method, changing), 2))
    return made[-1]


def _obs(
    step: int,
    free: tuple[Cell, ...] = (),
    sensed: tuple[Cell, ...] = (),
    reported: tuple[ReportedCells, ...] = (),
) -> Observation:
    return Observation(
        step=step,
        time_s=float(step),
        own=VehicleObs(2, 9.5, 2.5),
        target=TargetObs(18.5, 2.5),
        sensed_cells=sensed,
        free_cells=free,
        reported_cells=reported,
    )


def _pending(pursuer: Pursuer) -> list[Cell]:
    """The changes queued for the planner that was not ticked (the target is unknown-area)."""
    return list(pursuer.slots["iara"].pending)


@pytest.mark.parametrize("method", ["bt-opp", "opp"])
def test_a_sensed_obstacle_seen_free_again_clears_and_can_come_back(
    made: list[Pursuer], method: Method
) -> None:
    pursuer = _pursuer(made, method)
    pursuer.tick(_obs(0, sensed=(CELL,)))
    assert pursuer.belief.is_blocked(CELL)
    decision = pursuer.tick(_obs(1, free=(CELL,)))
    assert pursuer.belief.is_free(CELL), "own sensing saw the obstacle gone"
    assert decision.trace.sensed_new == 1
    pursuer.tick(_obs(2, sensed=(CELL,)))
    assert pursuer.belief.is_blocked(CELL), "and saw it come back"


def test_both_directions_reach_a_planner_that_sat_idle(made: list[Pursuer]) -> None:
    pursuer = _pursuer(made)
    for step, obs in enumerate(
        (_obs(0, sensed=(CELL,)), _obs(1, free=(CELL,)), _obs(2, sensed=(CELL,)))
    ):
        assert obs.step == step
        pursuer.tick(obs)
    assert _pending(pursuer) == [CELL, CELL, CELL]


def test_without_changes_a_sensed_obstacle_stays(made: list[Pursuer]) -> None:
    pursuer = _pursuer(made, changing=False)
    pursuer.tick(_obs(0, sensed=(CELL,)))
    pursuer.tick(_obs(1, free=(CELL,)))
    assert pursuer.belief.is_blocked(CELL)


def test_a_known_obstacle_is_never_cleared(made: list[Pursuer]) -> None:
    pursuer = _pursuer(made)
    pursuer.tick(_obs(0, free=(KNOWN_OBSTACLE,)))
    assert pursuer.belief.is_blocked(KNOWN_OBSTACLE)


def test_a_peer_reported_cell_is_cleared_by_own_sensing(made: list[Pursuer]) -> None:
    pursuer = _pursuer(made)
    pursuer.tick(_obs(0, reported=(ReportedCells(3, (CELL,)),)))
    assert pursuer.belief.is_blocked(CELL)
    pursuer.tick(_obs(1, free=(CELL,)))
    assert pursuer.belief.is_free(CELL)


@pytest.mark.parametrize("changing", [True, False], ids=["changing", "static"])
def test_unknown_cells_stay_known_free_only_while_seen(made: list[Pursuer], changing: bool) -> None:
    pursuer = _pursuer(made, changing=changing)
    pursuer.tick(_obs(0, free=((9, 2), CELL, (2, 2))))
    assert pursuer.known_free.is_known_free(CELL)
    pursuer.tick(_obs(1, free=((9, 2),)))
    assert pursuer.known_free.is_known_free(CELL) is not changing
    assert pursuer.known_free.is_known_free((9, 2))
    assert pursuer.known_free.is_known_free((2, 2)), "the open area's prior stays"


def test_a_cell_sensed_blocked_leaves_the_known_free_record(made: list[Pursuer]) -> None:
    pursuer = _pursuer(made)
    pursuer.tick(_obs(0, free=(CELL,)))
    pursuer.tick(_obs(1, free=(CELL,), sensed=(CELL,)))
    assert not pursuer.known_free.is_known_free(CELL)


@pytest.mark.parametrize("changing", [True, False], ids=["changing", "static"])
def test_any_angle_flight_stops_where_the_latest_scan_ends(
    made: list[Pursuer], changing: bool
) -> None:
    pursuer = _pursuer(made, changing=changing)
    everything = tuple((x, y) for x in range(8, 20) for y in range(5))
    assert pursuer.tick(_obs(0, free=everything)).waypoints == ((18.5, 2.5),)
    # The next scan reaches only x <= 11 (the rest hidden from it): an obstacle may have
    # appeared beyond, so with changes the flight stops short of what it no longer sees.
    near = tuple(c for c in everything if c[0] <= 11)
    waypoints = pursuer.tick(_obs(1, free=near)).waypoints
    if changing:
        assert max(x for x, _ in waypoints) < 12.0
    else:
        assert waypoints == ((18.5, 2.5),)
