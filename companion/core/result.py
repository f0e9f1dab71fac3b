"""The run result schema ``uavtrack.result/1`` (DESIGN §8), shared by live and lockstep runs.

A run folder holds ``result.json`` (this model), ``world.npz`` (the true map) and a trajectory
plot, so anyone can judge a run from its folder alone.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from companion.core.geometry import Point
from companion.core.outcome import Outcome

SCHEMA = "uavtrack.result/1"


class UavResult(BaseModel):
    """One tracker's part of a result."""

    model_config = ConfigDict(extra="forbid")

    track: list[Point] = Field(description="position in cells per step, from step 0")
    speed_cells_per_step: float
    path_length_cells: float
    planner_ticks: dict[str, int] = Field(default_factory=dict)
    collisions: int = 0
    roles: dict[str, int] = Field(default_factory=dict, description="ticks spent per role")


class RunResult(BaseModel):
    """``result.json``."""

    model_config = ConfigDict(extra="forbid")

    schema_: str = Field(default=SCHEMA, alias="schema")
    mission: str
    mode: Literal["live", "lockstep"]
    method: Literal["bt-opp", "opp"]
    vtbt: bool
    seed: int
    outcome: Outcome
    steps: int
    caught_step: int | None
    caught_by: int | None
    final_distance_cells: float
    tick_s: float
    capture_radius_cells: float
    target_speed_cells_per_step: float
    target_track: list[Point]
    uavs: dict[str, UavResult]
    clairvoyant_bound_steps: float | None = Field(
        default=None,
        description="earliest step any tracker could reach the target, route known in advance",
    )
    efficiency: float | None = Field(default=None, description="caught_step / clairvoyant bound")
    options: dict[str, object] = Field(default_factory=dict)
    wall_time_s: float | None = None

    def to_json(self) -> str:
        """Serialise with the ``schema`` key first, as the file is documented."""
        return self.model_dump_json(by_alias=True, indent=1)


def track_length_cells(track: Sequence[Point]) -> float:
    """Length of a polyline of positions in cells (``path_length_cells``)."""
    return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(track))
