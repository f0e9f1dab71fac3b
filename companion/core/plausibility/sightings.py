"""Which relayed target sightings to believe: outliers are dropped and counted by reason.

This tracker's own ADS-B sightings are its evidence and always kept. A sighting relayed by a
peer is weighed against what this tracker already holds, in this order:

``not_member``
    the sender is not a tracker of the mission.
``from_future`` / ``stale``
    dated after now, or older than the staleness bound.
``rate``
    the sender relays more than ``RATE_PER_TICK`` sightings per tick (burst ``BURST``); a
    tracker relays one a tick, so a flood is cut to that before it is even looked at.
``off_map``
    farther off the map than the target can be while the chase is on (one step of flight).
``disagrees_with_own``
    our own fresh ADS-B sighting puts the target elsewhere: farther than the target can fly in
    the time between the two, plus the position slack.
``on_tracker``
    it lies within the capture radius of a tracker's fresh position, and our own sensors,
    which would see the target there (within ADS-B range of us), have no fresh sighting.
``too_fast``
    the target would have had to fly faster than its top speed from the last sighting kept.

The last sighting kept, own or relayed, is ``estimate``: the point every later one is weighed
against, so a stream of phantoms from one peer, however fast, cannot move it.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping

from companion.core.plausibility.limits import DatedPoint, FleetLimits, TokenBucket, Verdict

__all__ = ["BURST", "RATE_PER_TICK", "SightingGate"]

#: Relayed sightings per tick a sender may average; a tracker relays one per tick.
RATE_PER_TICK = 2.0
#: How many a sender may send back to back (a delayed batch after a network hiccup).
BURST = 4.0


class SightingGate:
    """The outlier filter of one tracker's target sightings.

    Args:
        limits: the mission's speeds, radius, map, fleet and staleness bound.
        own_sysid: this tracker.
        detection_range_cells: our ADS-B reach (``target.detection_range_cells``; None =
            unlimited), to tell "our sensors would see it there" from "out of our reach".

    Attributes:
        drops: dropped sightings by reason (see the module docstring).
        estimate: the last sighting kept, None before the first.
    """

    def __init__(
        self, limits: FleetLimits, own_sysid: int, detection_range_cells: float | None = None
    ) -> None:
        self._limits = limits
        self._own_sysid = own_sysid
        self._detection_range_cells = detection_range_cells
        self._own: DatedPoint | None = None
        self._buckets: dict[int, TokenBucket] = {}
        self.estimate: DatedPoint | None = None
        self.drops: Counter[str] = Counter()

    def own(self, sighting: DatedPoint) -> Verdict:
        """Our own ADS-B saw the target: always kept."""
        if self._own is None or sighting.as_of_s >= self._own.as_of_s:
            self._own = sighting
        self._keep(sighting)
        return Verdict.accept("own")

    def judge(
        self,
        sender: int,
        sighting: DatedPoint,
        now_s: float,
        trackers: Mapping[int, DatedPoint],
        own_position: DatedPoint | None,
    ) -> Verdict:
        """Judge a sighting relayed by ``sender``; a kept one becomes the estimate if newer.

        Args:
            sender: the peer that relayed it.
            sighting: where it says the target was, and when.
            now_s: now.
            trackers: the fleet's last positions as this tracker holds them (ours included).
            own_position: our own position now, None if unknown.
        """
        verdict = self._judge(sender, sighting, now_s, trackers, own_position)
        if verdict.accepted:
            self._keep(sighting)
        else:
            self.drops[verdict.reason] += 1
        return verdict

    # -- the rules ----------------------------------------------------------------------------

    def _judge(
        self,
        sender: int,
        sighting: DatedPoint,
        now_s: float,
        trackers: Mapping[int, DatedPoint],
        own_position: DatedPoint | None,
    ) -> Verdict:
        limits = self._limits
        if sender not in limits.members or sender == self._own_sysid:
            return Verdict.reject("not_member")
        if sighting.as_of_s > now_s:
            return Verdict.reject("from_future")
        if now_s - sighting.as_of_s > limits.live_s:
            return Verdict.reject("stale")
        bucket = self._buckets.get(sender)
        if bucket is None:
            bucket = TokenBucket(BURST, RATE_PER_TICK / limits.tick_s)
            self._buckets[sender] = bucket
        if not bucket.take(now_s):
            return Verdict.reject("rate")
        margin = limits.slack_cells + limits.target_speed_cells_per_step
        if not limits.on_map(sighting.x, sighting.y, margin_cells=margin):
            return Verdict.reject("off_map")
        own = self._fresh(self._own, now_s)
        if own is not None:
            if not self._reachable(own, sighting):
                return Verdict.reject("disagrees_with_own")
        elif self._on_tracker(sighting, now_s, trackers) and self._would_see(
            sighting, own_position
        ):
            return Verdict.reject("on_tracker")
        track = self._fresh(self.estimate, now_s)
        if track is not None and not self._reachable(track, sighting):
            return Verdict.reject("too_fast")
        return Verdict.accept()

    def _fresh(self, point: DatedPoint | None, now_s: float) -> DatedPoint | None:
        if point is None or now_s - point.as_of_s > self._limits.live_s:
            return None
        return point

    def _reachable(self, a: DatedPoint, b: DatedPoint) -> bool:
        limits = self._limits
        reach = limits.slack_cells + limits.target_reach_cells(b.as_of_s - a.as_of_s)
        return a.distance_to(b) <= reach

    def _on_tracker(
        self, sighting: DatedPoint, now_s: float, trackers: Mapping[int, DatedPoint]
    ) -> bool:
        radius = self._limits.capture_radius_cells
        return any(
            self._fresh(p, now_s) is not None and p.distance_to(sighting) <= radius
            for p in trackers.values()
        )

    def _would_see(self, sighting: DatedPoint, own_position: DatedPoint | None) -> bool:
        reach = self._detection_range_cells
        if reach is None:
            return True
        return own_position is not None and own_position.distance_to(sighting) <= reach

    def _keep(self, sighting: DatedPoint) -> None:
        if self.estimate is None or sighting.as_of_s >= self.estimate.as_of_s:
            self.estimate = sighting
