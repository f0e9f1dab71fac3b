"""What the checkers of peer claims share: how fast things move, dated points, verdicts.

Every checker in this package is pure: times are simulated seconds on the caller's clock,
passed in; positions are continuous grid coordinates in cells; speeds are cells per step, and
``tick_s`` simulated seconds make one step. A datum is dated by when it was true
(``as_of_s``), the way ``companion/core/peers.py`` dates what arrives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.core.mission import Mission

__all__ = ["DatedPoint", "FleetLimits", "TokenBucket", "Verdict"]

#: Slack in cells for a position estimate (GPS, float32 on the wire, a cell's extent).
POSITION_SLACK_CELLS = 1.0


@dataclass(frozen=True, slots=True)
class DatedPoint:
    """A position in cells, true at ``as_of_s`` (simulated seconds)."""

    x: float
    y: float
    as_of_s: float

    def distance_to(self, other: DatedPoint) -> float:
        """Euclidean distance in cells (the dates are not compared)."""
        return math.hypot(self.x - other.x, self.y - other.y)


@dataclass(frozen=True, slots=True)
class Verdict:
    """A checker's decision: accepted, or rejected with the reason it was counted under."""

    accepted: bool
    reason: str

    @classmethod
    def accept(cls, reason: str = "plausible") -> Verdict:
        """An accepting verdict."""
        return cls(True, reason)

    @classmethod
    def reject(cls, reason: str) -> Verdict:
        """A rejecting verdict."""
        return cls(False, reason)


@dataclass(frozen=True, slots=True)
class FleetLimits:
    """How far anything can move, from the mission.

    Attributes:
        members: the trackers' sysids (the fleet).
        tick_s: simulated seconds per step.
        target_speed_cells_per_step: the target's top speed.
        tracker_speed_cells_per_step: a tracker's top speed (``speed_ratio`` × the target's).
        capture_radius_cells: the mission's capture radius.
        sensor_range_cells: a tracker's range-sensor reach.
        live_s: how old a peer's state or a sighting may be and still count (the staleness
            bound of ``companion/core/peers.py``).
        claim_age_s: how old an end-of-chase claim may be when it is judged (None: ``live_s``).
            A claim is dated by its sender's stamp against the fastest message from that
            sender, so one read late (this process stalled) is still dated right; only one
            older than the dating can tell is too old.
        width: map width in cells.
        height: map height in cells.
        slack_cells: allowance for position estimates.
    """

    members: frozenset[int]
    tick_s: float
    target_speed_cells_per_step: float
    tracker_speed_cells_per_step: float
    capture_radius_cells: float
    sensor_range_cells: float
    live_s: float
    width: int
    height: int
    slack_cells: float = POSITION_SLACK_CELLS
    claim_age_s: float | None = None

    def __post_init__(self) -> None:
        positive: tuple[float, ...] = (
            self.tick_s,
            self.target_speed_cells_per_step,
            self.tracker_speed_cells_per_step,
            self.capture_radius_cells,
            self.sensor_range_cells,
            self.live_s,
        )
        if self.claim_age_s is not None:
            positive += (self.claim_age_s,)
        if not all(math.isfinite(v) and v > 0 for v in positive) or self.slack_cells < 0:
            raise ValueError(f"fleet limits must be positive and finite, got {self}")

    @classmethod
    def for_mission(
        cls, mission: Mission, live_s: float, claim_age_s: float | None = None
    ) -> FleetLimits:
        """The limits of a mission, with the caller's staleness bound (``Freshness.live_s``)
        and the oldest claim it can date."""
        target_speed = mission.target.speed_cells_per_step
        return cls(
            members=frozenset(mission.pursuers.sysid_list()),
            tick_s=mission.mission.tick_s,
            target_speed_cells_per_step=target_speed,
            tracker_speed_cells_per_step=mission.pursuers.speed_ratio * target_speed,
            capture_radius_cells=mission.mission.capture_radius_cells,
            sensor_range_cells=mission.pursuers.sensor_range_cells,
            live_s=live_s,
            width=mission.map.width,
            height=mission.map.height,
            claim_age_s=claim_age_s,
        )

    def steps(self, seconds: float) -> float:
        """A duration in steps (its magnitude: dates may come in either order)."""
        return abs(seconds) / self.tick_s

    def target_reach_cells(self, seconds: float) -> float:
        """How far the target can fly in ``seconds``."""
        return self.target_speed_cells_per_step * self.steps(seconds)

    def tracker_reach_cells(self, seconds: float) -> float:
        """How far a tracker can fly in ``seconds``."""
        return self.tracker_speed_cells_per_step * self.steps(seconds)

    def on_map(self, x: float, y: float, margin_cells: float = 0.0) -> bool:
        """Whether ``(x, y)`` lies on the map grown by ``margin_cells`` on every side."""
        m = margin_cells
        return -m <= x < self.width + m and -m <= y < self.height + m


@dataclass
class TokenBucket:
    """A rate bound: ``capacity`` tokens, refilled at ``rate_per_s``; times passed in.

    The first call finds the bucket full. Time going backwards refills nothing.
    """

    capacity: float
    rate_per_s: float
    tokens: float = math.nan
    last_s: float = math.nan

    def take(self, now_s: float, cost: float = 1.0) -> bool:
        """Spend ``cost`` tokens at ``now_s`` if there are enough; whether they were spent."""
        if math.isnan(self.tokens):
            self.tokens, self.last_s = self.capacity, now_s
        elif now_s > self.last_s:
            self.tokens = min(self.capacity, self.tokens + (now_s - self.last_s) * self.rate_per_s)
            self.last_s = now_s
        if self.tokens < cost:
            return False
        self.tokens -= cost
        return True
