"""Whether a live tracker may declare the capture: only from a fresh, same-instant view.

Live, the own position and the target sighting each have an age, and not the same one: the
own position is the last telemetry to arrive, the sighting the last ADS-B report (own or a
peer's) that got through. Comparing the one with the other moved on to now mixes two instants,
and over a lossy link the gap between them grows until a tracker "catches" a target the world
never saw inside the radius (docs/across-hosts.md). So the judgement moves the target to the
own position's instant by its velocity, and keeps what that cannot know — how far the target
may have strayed from its straight line in the gap — as a margin against the radius. A view
too old to judge from defers the judgement to a fresher one; it never declares.

PURE: positions in cells, times in simulated seconds on one clock, all as inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

#: Neither the own position nor the sighting may be older than this many ticks when a capture
#: is declared: a tick is what a sighting is extrapolated over at most in the decision itself.
MAX_VIEW_AGE_TICKS = 1.0


class Verdict(Enum):
    """What the view says about a capture."""

    CAUGHT = "caught"
    NOT_CAUGHT = "not caught"
    DEFERRED = "deferred"


@dataclass(frozen=True, slots=True)
class DatedPosition:
    """A position (cells) with when it held (simulated seconds) and, if known, its velocity
    (cells per step)."""

    x: float
    y: float
    as_of_s: float
    vx: float | None = None
    vy: float | None = None


@dataclass(frozen=True, slots=True)
class CaptureJudgement:
    """The verdict and what it was made from.

    Attributes:
        verdict: caught, not caught, or deferred (the view is stale or too uncertain).
        distance_cells: own position to the target at the own position's instant.
        uncertainty_cells: how far the target may be from its estimate at that instant.
        reason: why it is not a capture ("" when caught).
    """

    verdict: Verdict
    distance_cells: float
    uncertainty_cells: float
    reason: str = ""


def judge_capture(
    own: DatedPosition,
    target: DatedPosition,
    now_s: float,
    *,
    tick_s: float,
    radius_cells: float,
    target_speed_cells_per_step: float,
) -> CaptureJudgement:
    """Judge a capture from the own position and the target sighting as they were reported.

    Args:
        own: this tracker's last reported position.
        target: the last target sighting (with its velocity when the report had one).
        now_s: when the judgement is made.
        tick_s: one step in seconds.
        radius_cells: the radius to be inside (the capture radius less the live margin).
        target_speed_cells_per_step: how fast the target can move: the bound on its straying.
    """
    max_age_s = MAX_VIEW_AGE_TICKS * tick_s
    gap_steps = (own.as_of_s - target.as_of_s) / tick_s
    tx, ty = target.x, target.y
    if target.vx is not None and target.vy is not None:
        tx, ty = tx + target.vx * gap_steps, ty + target.vy * gap_steps
    distance = math.hypot(own.x - tx, own.y - ty)
    uncertainty = target_speed_cells_per_step * abs(gap_steps)
    for name, as_of_s in (("own position", own.as_of_s), ("target sighting", target.as_of_s)):
        age_s = now_s - as_of_s
        if age_s > max_age_s:
            return CaptureJudgement(
                Verdict.DEFERRED, distance, uncertainty, f"{name} {age_s:.2f} s old"
            )
    if distance + uncertainty <= radius_cells:
        return CaptureJudgement(Verdict.CAUGHT, distance, uncertainty)
    if distance - uncertainty > radius_cells:
        return CaptureJudgement(Verdict.NOT_CAUGHT, distance, uncertainty, "outside the radius")
    return CaptureJudgement(
        Verdict.DEFERRED, distance, uncertainty, f"within {uncertainty:.2f} cells of the radius"
    )
