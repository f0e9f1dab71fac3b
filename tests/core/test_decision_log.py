"""The decision log's lines: observations survive the JSON round trip exactly."""

from __future__ import annotations

import json

import pytest

from companion.core.decision_log import observation_from_json, observation_to_json
from companion.core.observation import (
    Observation,
    PeerObs,
    ReportedCells,
    TargetObs,
    VehicleObs,
)
from companion.core.vtbt import VtAssignment

FULL = Observation(
    step=7,
    time_s=7.0,
    own=VehicleObs(2, 10.123456789012345, 0.1 + 0.2, vx=0.5, vy=None),
    target=TargetObs(30.5, 12.25, vx=1.0, vy=6.123233995736766e-17, age_steps=2),
    peers=(PeerObs(3, 1.5, 2.5, "main", 1), PeerObs(4, 3.5, 4.5, None, 0)),
    sensed_cells=((1, 2), (3, 4)),
    vt_assignment=VtAssignment(
        term=3, main=3, targets={3: (30, 12), 2: (30, 16)}, base=(30, 12), step=6
    ),
    reported_cells=(ReportedCells(3, ((5, 6),)),),
    free_cells=((7, 8),),
)


@pytest.mark.parametrize(
    "observation",
    [
        pytest.param(FULL, id="everything"),
        pytest.param(Observation(0, 0.0, VehicleObs(2, 1.5, 1.5)), id="bare"),
    ],
)
def test_an_observation_round_trips_through_json_exactly(observation: Observation) -> None:
    line = json.dumps(observation_to_json(observation))
    assert observation_from_json(json.loads(line)) == observation
