"""The run result schema ``uavtrack.result/1``: the one definition of ``result.json``.

Every writer (the lockstep simulator, the SITL harness, the live companion) builds a
``RunResult`` through ``companion.core.recorder.RunRecorder``; ``sitl-mock check`` validates a
run folder against this model. What a step is, which files each kind of run folder holds and
which of them are byte-identical for the same mission and seed: docs/run-folders.md.

Positions are in cells (x East, y North, the map's lower-left corner at 0, 0). ``result.json``
is deterministic: wall-clock timings live in ``timings.json`` (``RunTimings``).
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
TIMINGS_SCHEMA = "uavtrack.timings/1"


class UavResult(BaseModel):
    """One tracker's part of a result."""

    model_config = ConfigDict(extra="forbid")

    track: list[Point] = Field(
        description="position in cells at steps 0..steps: exactly steps + 1 points"
    )
    speed_cells_per_step: float = Field(
        description="the tracker's speed, pursuers.speed_ratio * target.speed_cells_per_step"
    )
    path_length_cells: float = Field(description="length of the flown polyline, in cells")
    planner_ticks: dict[str, int] = Field(
        default_factory=dict, description="decisions per planner that produced the path"
    )
    collisions: int = Field(default=0, description="collisions with obstacles")
    roles: dict[str, int] = Field(
        default_factory=dict, description="decisions per behaviour-tree role"
    )
    vt_followed_ticks: int | None = Field(
        default=None,
        description=(
            "decisions that flew to a virtual target received from the main hunter over MQTT; "
            "absent where nobody counted it (the lockstep simulator shares the assignment "
            "in-process, so it has no received targets to count)"
        ),
        exclude_if=lambda value: value is None,
    )


class RunResult(BaseModel):
    """``result.json``: what one run did, from one point of view (``mode`` and ``options``)."""

    model_config = ConfigDict(extra="forbid")

    schema_: str = Field(default=SCHEMA, alias="schema", description="always uavtrack.result/1")
    mission: str = Field(description="mission.name of the mission file")
    mode: Literal["live", "lockstep"] = Field(
        description="lockstep: the in-process simulator; live: a companion or the SITL harness"
    )
    method: Literal["bt-opp", "opp"] = Field(description="pursuers.method")
    vtbt: bool = Field(description="pursuers.vtbt: virtual-target based tracking on")
    seed: int = Field(description="mission.seed")
    outcome: Outcome = Field(
        description=(
            "caught: a tracker came within capture_radius_cells; escaped: the target reached "
            "its route's end or left the map; timeout: steps reached mission.max_steps; "
            "aborted: the run ended otherwise (every tracker down, the autopilot lost, ...)"
        )
    )
    steps: int = Field(description="the last step recorded: tracks hold steps 0..steps")
    caught_step: int | None = Field(
        description="the first step at which the capture held (outcome caught), else null"
    )
    caught_by: int | None = Field(description="sysid of the catcher (outcome caught), else null")
    final_distance_cells: float = Field(
        description="0 when caught, else the smallest tracker-target distance at the last step"
    )
    tick_s: float = Field(description="simulated seconds per step (mission.tick_s)")
    capture_radius_cells: float = Field(description="mission.capture_radius_cells")
    target_speed_cells_per_step: float = Field(description="target.speed_cells_per_step")
    target_track: list[Point] = Field(
        description="the target's position at steps 0..steps (a companion: as it last heard)"
    )
    uavs: dict[str, UavResult] = Field(description="per tracker, keyed by sysid")
    clairvoyant_bound_steps: float | None = Field(
        default=None,
        description="earliest step any tracker could reach the target, route known in advance",
    )
    efficiency: float | None = Field(default=None, description="caught_step / clairvoyant bound")
    options: dict[str, object] = Field(
        default_factory=dict,
        description=(
            "the writer's settings and notes: the lockstep's pursuer options, the harness's "
            "source, a companion's link and failsafe counters (docs/run-folders.md)"
        ),
    )

    def to_json(self) -> str:
        """Serialise with the ``schema`` key first, as the file is documented."""
        return self.model_dump_json(by_alias=True, indent=1)


class RunTimings(BaseModel):
    """``timings.json``: the wall-clock side of a run, which no two runs share."""

    model_config = ConfigDict(extra="forbid")

    schema_: str = Field(
        default=TIMINGS_SCHEMA, alias="schema", description="always uavtrack.timings/1"
    )
    wall_time_s: float = Field(description="wall seconds the writer spent on the run")

    def to_json(self) -> str:
        """Serialise with the ``schema`` key first."""
        return self.model_dump_json(by_alias=True, indent=1)


def track_length_cells(track: Sequence[Point]) -> float:
    """Length of a polyline of positions in cells (``path_length_cells``)."""
    return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(track))
