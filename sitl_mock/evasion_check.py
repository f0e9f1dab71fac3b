"""What ``sitl-mock check`` asks of the end of a run with an evasive target (``sitl_mock.evasion``).

An evasive target has no route to compare the track with and no exit: instead its track must
never escape and never jump farther in a step than its speed allows. A companion's folder holds
the target as that companion heard it (sightings can be late or missing), so it is not judged.
"""

from __future__ import annotations

import itertools
import math
from typing import Literal

from companion.core.mission import Mission
from companion.core.result import RunResult
from sitl_mock.check_report import LIVE_STEP_TOLERANCE, TRUTH_TOLERANCE_CELLS

__all__ = ["evasive_end_problems"]


def evasive_end_problems(
    result: RunResult, mission: Mission, kind: Literal["lockstep", "harness", "companion"]
) -> list[str]:
    """The problems of an evasive target's end and track (empty: it fits the mission)."""
    problems: list[str] = []
    if result.outcome == "escaped":
        problems.append("an evasive target has no exit, yet the outcome is escaped")
    if kind == "companion":
        return problems
    # The truth's snapshots can skip a step under load: the recorder then repeats the last one,
    # so the next step carries two steps of motion.
    steps = 1 if kind == "lockstep" else 1 + LIVE_STEP_TOLERANCE
    most = mission.target.speed_cells_per_step * steps + TRUTH_TOLERANCE_CELLS
    for k, (a, b) in enumerate(itertools.pairwise(result.target_track), start=1):
        moved = math.hypot(b[0] - a[0], b[1] - a[1])
        if moved > most:
            problems.append(f"the target moved {moved:.3f} cells in step {k}, more than {most:.3f}")
            break
    return problems
