"""The pursuer with peers' obstacle reports, its own free space, and a belief with no free cell."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from companion.core.decision import PathFrom
from companion.core.grid import Cell
from companion.core.mission import Mission, parse_mission_dict
from companion.core.observation import Observation, ReportedCells, TargetObs, VehicleObs
from companion.core.planning.base import PlanStatus
from companion.core.pursuer import Pursuer

WIDTH, HEIGHT = 30, 12
WALL = tuple((10, y) for y in range(HEIGHT))


def _mission(method: str) -> Mission:
    return parse_mission_dict(
        {
            "mission": {"name": "hearsay"},
            "map": {"width": WIDTH, "height": HEIGHT, "areas": [{"kind": "unknown", "x": [0, 30]}]},
            "target": {"start": [20, 6]},
            "pursuers": {"count": 1, "sysids": [2], "starts": [[1, 6]], "method": method},
        }
    )


@pytest.fixture
def pursuers() -> Iterator[list[Pursuer]]:
    made: list[Pursuer] = []
    yield made
    for pursuer in made:
        pursuer.close()


def _pursuer(made: list[Pursuer], method: str = "opp", **kwargs: Any) -> Pursuer:
    made.append(Pursuer(_mission(method), 2, **kwargs))
    return made[-1]


def _obs(
    step: int,
    *,
    reported: tuple[ReportedCells, ...] = (),
    free: tuple[Cell, ...] = (),
) -> Observation:
    return Observation(
        step=step,
        time_s=float(step),
        own=VehicleObs(2, 1.5, 6.5),
        target=TargetObs(20.5, 6.5),
        reported_cells=reported,
        free_cells=free,
    )


EVERY_CELL = tuple((x, y) for x in range(WIDTH) for y in range(HEIGHT))


@pytest.mark.parametrize(
    ("cells", "refused"),
    [
        pytest.param(WALL, HEIGHT, id="a-wall-across"),
        pytest.param(EVERY_CELL, WIDTH * HEIGHT - 1, id="every-cell"),  # bar our own
    ],
)
def test_reports_that_cut_us_off_from_the_target_are_refused(
    pursuers: list[Pursuer], cells: tuple[Cell, ...], refused: int
) -> None:
    pursuer = _pursuer(pursuers)
    decision = pursuer.tick(_obs(0, reported=(ReportedCells(3, cells),)))
    assert decision.plan_status is PlanStatus.OK
    assert pursuer.belief.blocked_count() == 0
    assert pursuer.hearsay.drops["disconnects"] == refused


def test_a_reported_cell_our_sensor_sees_free_is_cleared_for_every_planner(
    pursuers: list[Pursuer],
) -> None:
    pursuer = _pursuer(pursuers)
    first = pursuer.tick(_obs(0, reported=(ReportedCells(3, ((5, 6),)),)))
    assert pursuer.belief.is_blocked((5, 6))
    assert first.trace.sensed_new == 1
    second = pursuer.tick(_obs(1, free=((5, 6), (4, 6))))
    assert pursuer.belief.is_free((5, 6))
    assert second.trace.sensed_new == 1
    assert pursuer.hearsay.hearsay == set()


@pytest.mark.parametrize("method", ["bt-opp", "opp"])
def test_a_belief_with_no_free_cell_holds_with_no_path(
    pursuers: list[Pursuer], method: str
) -> None:
    # BT-OPP is told every cell is a known obstacle; OPP (no prior map) has them all sensed.
    full = np.ones((HEIGHT, WIDTH), dtype=bool)
    pursuer = _pursuer(pursuers, method, maps=full)
    if method == "opp":
        pursuer.belief.set_blocked([(x, y) for x in range(WIDTH) for y in range(HEIGHT)])
    decision = pursuer.tick(_obs(0))
    assert decision.plan_status is PlanStatus.NO_PATH
    assert decision.path_from is PathFrom.HOLD
    assert decision.waypoints == ((1.5, 6.5),)
