"""Peers' "caught"/"escaped" claims: believed only when consistent with what we know."""

from __future__ import annotations

from dataclasses import replace

import pytest

from companion.core.plausibility.capture_claims import REJECTION_LOG_LENGTH, CaptureClaims
from companion.core.plausibility.limits import DatedPoint, FleetLimits

NOW = 100.0
TARGET = DatedPoint(20.0, 10.0, NOW)


@pytest.fixture
def claims(limits: FleetLimits) -> CaptureClaims:
    return CaptureClaims(limits, own_sysid=2)


@pytest.mark.parametrize(
    ("claim_by", "claim_as_of_s", "claimer", "target", "reason"),
    [
        pytest.param(3, NOW, DatedPoint(20.5, 10.5, NOW), TARGET, "plausible", id="on-target"),
        # 2 s old state: 3 cells of tracker travel; 1 s old target: 1 cell; radius+slack: 2.
        pytest.param(
            3, NOW, DatedPoint(14.5, 10.0, NOW - 2), DatedPoint(20.0, 10.0, NOW - 1),
            "plausible", id="allowing-for-ages",
        ),
        pytest.param(
            3, NOW, DatedPoint(13.5, 10.0, NOW - 2), DatedPoint(20.0, 10.0, NOW - 1),
            "too_far", id="beyond-ages-and-speeds",
        ),
        pytest.param(99, NOW, DatedPoint(20, 10, NOW), TARGET, "not_member", id="not-a-tracker"),
        pytest.param(2, NOW, DatedPoint(20, 10, NOW), TARGET, "claims_for_us", id="says-we-did"),
        pytest.param(3, NOW + 5, DatedPoint(20, 10, NOW), TARGET, "claim_from_future",
                     id="from-the-future"),
        pytest.param(3, NOW - 10, DatedPoint(20, 10, NOW), TARGET, "claim_too_old", id="old"),
        pytest.param(3, NOW, None, TARGET, "claimer_not_live", id="claimer-unknown"),
        pytest.param(3, NOW, DatedPoint(20, 10, NOW - 4), TARGET, "claimer_not_live",
                     id="claimer-stale"),
        pytest.param(3, NOW, DatedPoint(20, 10, NOW), None, "no_target_estimate", id="no-target"),
        pytest.param(3, NOW, DatedPoint(20, 10, NOW), DatedPoint(20, 10, NOW - 9),
                     "no_target_estimate", id="target-stale"),
    ],
)  # fmt: skip
def test_a_capture_claim_is_judged_on_our_own_view(
    claims: CaptureClaims,
    claim_by: int,
    claim_as_of_s: float,
    claimer: DatedPoint | None,
    target: DatedPoint | None,
    reason: str,
) -> None:
    verdict = claims.judge(claim_by, claim_as_of_s, NOW, claimer, target)
    assert verdict.reason == reason
    assert verdict.accepted is (reason == "plausible")
    assert claims.drops == ({} if verdict.accepted else {reason: 1})


@pytest.mark.parametrize(
    ("claimer", "target", "reason"),
    [
        pytest.param(DatedPoint(20.5, 10.5, NOW - 5.2), DatedPoint(20.0, 10.0, NOW - 5.1),
                     "plausible", id="all-read-late"),
        pytest.param(DatedPoint(20.5, 10.5, NOW - 5.2), DatedPoint(22.0, 10.0, NOW),
                     "plausible", id="target-seen-since"),
        pytest.param(DatedPoint(20.5, 10.5, NOW - 9), TARGET, "claimer_not_live",
                     id="claimer-stale-at-the-claim"),
        pytest.param(DatedPoint(20.5, 10.5, NOW - 5.2), DatedPoint(20.0, 10.0, NOW - 9),
                     "no_target_estimate", id="target-stale-at-the-claim"),
    ],
)  # fmt: skip
def test_a_claim_read_late_is_judged_at_its_own_time(
    limits: FleetLimits, claimer: DatedPoint, target: DatedPoint, reason: str
) -> None:
    """This tracker stalled 5 s (longer than the 3 s staleness bound): the claim made 5 s ago
    and the claimer's states are all read now, dated by their transit."""
    claims = CaptureClaims(replace(limits, claim_age_s=20.0), own_sysid=2)
    assert claims.judge(3, NOW - 5, NOW, claimer, target).reason == reason


@pytest.mark.parametrize(
    ("age_s", "reason"),
    [(19.9, "plausible"), (20.0, "claim_too_old"), (25.0, "claim_too_old")],
    ids=["inside-the-dating", "at-the-transit-cap", "beyond"],
)
def test_a_claim_older_than_its_dating_can_tell_is_refused(
    limits: FleetLimits, age_s: float, reason: str
) -> None:
    claims = CaptureClaims(replace(limits, claim_age_s=20.0), own_sysid=2)
    then = NOW - age_s
    assert (
        claims.judge(3, then, NOW, DatedPoint(20, 10, then), DatedPoint(20, 10, then)).reason
        == reason
    )


def test_rejections_are_logged_in_a_bounded_log(claims: CaptureClaims) -> None:
    for i in range(REJECTION_LOG_LENGTH + 5):
        claims.judge(99, NOW, NOW + i, None, None)
    assert len(claims.rejections) == REJECTION_LOG_LENGTH
    assert claims.rejections[-1].reason == "not_member"
    assert claims.drops["not_member"] == REJECTION_LOG_LENGTH + 5


@pytest.mark.parametrize(
    ("target", "accepted"),
    [
        pytest.param(DatedPoint(20.0, 10.0, NOW), False, id="mid-map"),
        pytest.param(DatedPoint(39.5, 10.0, NOW - 1), True, id="at-the-edge"),
        pytest.param(DatedPoint(41.0, 10.0, NOW), True, id="already-off"),
        pytest.param(None, False, id="no-target"),
    ],
)
def test_an_escape_claim_needs_a_target_that_could_have_left(
    claims: CaptureClaims, target: DatedPoint | None, accepted: bool
) -> None:
    assert claims.judge_escape(3, NOW, NOW, target).accepted is accepted
