"""Whether a peer's "caught" (or "escaped") announcement can be believed.

A mission ends as caught on this tracker's own evidence, or on a peer's claim that agrees with
what this tracker knows. A claim "``by`` caught the target at ``claim_as_of_s``" is plausible
when ``by`` is a fleet member whose state was live at the claimed time, we had a target estimate
live at that time, and the two could have been within the capture radius then: their distance
is at most

    capture radius + slack
    + tracker speed × |claim time − claimer's state time|
    + target speed × |claim time − target estimate's time|

(speeds in cells per step, times made steps by ``tick_s``). Liveness is judged at the claim's
time, not at the time we read it: a capture is a fact that stays true, and a tracker that
stalled for longer than the staleness bound (a loaded companion computer) reads the claim and
the claimer's last states late, all dated by their transit, and must still believe a capture
that its view bore out when it happened. An "escaped" claim is plausible when
the target as we last saw it could have left the map by the claimed time. A rejected claim is
counted by reason and kept in a short log (``rejections``) for the caller to report; the chase
goes on.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass

from companion.core.plausibility.limits import DatedPoint, FleetLimits, Verdict

__all__ = ["CaptureClaims", "ClaimRejection"]

#: How many rejected claims ``CaptureClaims.rejections`` keeps (the oldest are forgotten).
REJECTION_LOG_LENGTH = 32


@dataclass(frozen=True, slots=True)
class ClaimRejection:
    """One rejected claim, for the log."""

    event: str
    claim_by: int
    claim_as_of_s: float
    now_s: float
    reason: str


class CaptureClaims:
    """The judge of peers' end-of-chase claims for one tracker.

    Args:
        limits: the mission's speeds, radius, fleet and staleness bound.
        own_sysid: this tracker (a peer cannot end the chase by saying *we* caught it: our own
            evidence decides that).

    Attributes:
        drops: rejected claims by reason: ``not_member``, ``claims_for_us``,
            ``claim_from_future``, ``claim_too_old``, ``claimer_not_live``,
            ``no_target_estimate``, ``too_far`` (caught) and ``still_inside`` (escaped).
        rejections: the last ``REJECTION_LOG_LENGTH`` rejected claims.
    """

    def __init__(self, limits: FleetLimits, own_sysid: int) -> None:
        self._limits = limits
        self._own_sysid = own_sysid
        self.drops: Counter[str] = Counter()
        self.rejections: deque[ClaimRejection] = deque(maxlen=REJECTION_LOG_LENGTH)

    def judge(
        self,
        claim_by: int,
        claim_as_of_s: float,
        now_s: float,
        claimer: DatedPoint | None,
        target: DatedPoint | None,
    ) -> Verdict:
        """Judge "``claim_by`` caught the target at ``claim_as_of_s``".

        Args:
            claim_by: the tracker said to have caught the target.
            claim_as_of_s: when the capture is said to have happened (arrival minus transit).
            now_s: now.
            claimer: the claimer's last state as this tracker holds it, None if none.
            target: this tracker's last target estimate (own or accepted sighting), None if none.
        """
        verdict = self._judge_caught(claim_by, claim_as_of_s, now_s, claimer, target)
        return self._count("caught", claim_by, claim_as_of_s, now_s, verdict)

    def judge_escape(
        self, claim_by: int, claim_as_of_s: float, now_s: float, target: DatedPoint | None
    ) -> Verdict:
        """Judge "the target escaped at ``claim_as_of_s``" (announced by ``claim_by``)."""
        verdict = self._judge_common(claim_by, claim_as_of_s, now_s)
        if verdict is None:
            verdict = self._target_check(target, claim_as_of_s)
        if verdict is None and target is not None:
            limits = self._limits
            reach = limits.target_reach_cells(claim_as_of_s - target.as_of_s) + limits.slack_cells
            inside = limits.on_map(target.x, target.y, margin_cells=0.0)
            edge = min(target.x, target.y, limits.width - target.x, limits.height - target.y)
            if inside and edge > reach:
                verdict = Verdict.reject("still_inside")
        return self._count("escaped", claim_by, claim_as_of_s, now_s, verdict or Verdict.accept())

    # -- the rules ----------------------------------------------------------------------------

    def _judge_caught(
        self,
        claim_by: int,
        claim_as_of_s: float,
        now_s: float,
        claimer: DatedPoint | None,
        target: DatedPoint | None,
    ) -> Verdict:
        limits = self._limits
        common = self._judge_common(claim_by, claim_as_of_s, now_s)
        if common is not None:
            return common
        if claimer is None or claim_as_of_s - claimer.as_of_s > limits.live_s:
            return Verdict.reject("claimer_not_live")
        target_check = self._target_check(target, claim_as_of_s)
        if target_check is not None:
            return target_check
        assert target is not None
        allowance = (
            limits.capture_radius_cells
            + limits.slack_cells
            + limits.tracker_reach_cells(claim_as_of_s - claimer.as_of_s)
            + limits.target_reach_cells(claim_as_of_s - target.as_of_s)
        )
        if claimer.distance_to(target) > allowance:
            return Verdict.reject("too_far")
        return Verdict.accept()

    def _judge_common(self, claim_by: int, claim_as_of_s: float, now_s: float) -> Verdict | None:
        if claim_by == self._own_sysid:
            return Verdict.reject("claims_for_us")
        if claim_by not in self._limits.members:
            return Verdict.reject("not_member")
        if claim_as_of_s > now_s:
            return Verdict.reject("claim_from_future")
        age_s, cap_s = now_s - claim_as_of_s, self._limits.claim_age_s
        # at the cap the transit was capped: the claim is older than its date says
        if age_s > self._limits.live_s if cap_s is None else age_s >= cap_s:
            return Verdict.reject("claim_too_old")
        return None

    def _target_check(self, target: DatedPoint | None, claim_as_of_s: float) -> Verdict | None:
        """A target estimate from no longer than the staleness bound before the claim (a newer
        one is fine: the reach allowance covers the target's flight since)."""
        if target is None or claim_as_of_s - target.as_of_s > self._limits.live_s:
            return Verdict.reject("no_target_estimate")
        return None

    def _count(
        self, event: str, claim_by: int, claim_as_of_s: float, now_s: float, verdict: Verdict
    ) -> Verdict:
        if not verdict.accepted:
            self.drops[verdict.reason] += 1
            self.rejections.append(
                ClaimRejection(event, claim_by, claim_as_of_s, now_s, verdict.reason)
            )
        return verdict
