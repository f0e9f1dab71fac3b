"""The result schema uavtrack.result/1: one definition, every field documented, deterministic."""

from __future__ import annotations

import json

import pytest
from pydantic import BaseModel, ValidationError

from companion.core.result import SCHEMA, RunResult, RunTimings, UavResult, track_length_cells

MINIMAL = {
    "schema": SCHEMA,
    "mission": "m",
    "mode": "lockstep",
    "method": "bt-opp",
    "vtbt": False,
    "seed": 1,
    "outcome": "timeout",
    "steps": 1,
    "caught_step": None,
    "caught_by": None,
    "final_distance_cells": 2.0,
    "tick_s": 1.0,
    "capture_radius_cells": 1.0,
    "target_speed_cells_per_step": 1.0,
    "target_track": [[3.0, 0.0], [4.0, 0.0]],
    "uavs": {
        "2": {
            "track": [[0.0, 0.0], [2.0, 0.0]],
            "speed_cells_per_step": 2.0,
            "path_length_cells": 2.0,
        }
    },
}


@pytest.mark.parametrize("model", [RunResult, UavResult, RunTimings], ids=lambda m: m.__name__)
def test_every_field_is_documented(model: type[BaseModel]) -> None:
    undocumented = [n for n, f in model.model_fields.items() if not f.description]
    assert undocumented == []


def test_the_file_round_trips_with_the_schema_key_first() -> None:
    result = RunResult.model_validate(MINIMAL)
    text = result.to_json()
    assert text.startswith('{\n "schema": "uavtrack.result/1"')
    assert RunResult.model_validate_json(text) == result
    assert "vt_followed_ticks" not in text  # not counted: left out, not null


@pytest.mark.parametrize(
    ("change", "where"),
    [
        ({"wall_time_s": 0.2}, "wall_time_s"),
        ({"outcome": "won"}, "outcome"),
        ({"mode": "replay"}, "mode"),
    ],
    ids=["wall-time-is-not-part-of-the-result", "unknown-outcome", "unknown-mode"],
)
def test_the_schema_refuses(change: dict[str, object], where: str) -> None:
    with pytest.raises(ValidationError) as info:
        RunResult.model_validate(MINIMAL | change)
    assert where in str(info.value)


def test_timings_are_their_own_file() -> None:
    text = RunTimings(wall_time_s=0.25).to_json()
    assert json.loads(text) == {"schema": "uavtrack.timings/1", "wall_time_s": 0.25}


def test_track_length_is_the_polyline_length() -> None:
    assert track_length_cells([(0.0, 0.0), (3.0, 4.0), (3.0, 5.0)]) == 6.0
    assert track_length_cells([(1.0, 1.0)]) == 0.0
