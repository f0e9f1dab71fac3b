"""The main hunter's lease: renewed by the peers heard, lapsing when none was heard for it."""

from __future__ import annotations

import pytest

from companion.core.lease import LeaderLease


def test_nothing_is_held_before_a_peer_is_heard() -> None:
    assert not LeaderLease(2.0).holds(0)


@pytest.mark.parametrize(
    ("ages", "later_steps", "holds"),
    [
        pytest.param([0], 1, True, id="fresh-report-holds"),
        pytest.param([0], 2, False, id="lapses-a-lease-after-the-report-may-have-been-true"),
        pytest.param([0, 5], 1, True, id="the-newest-report-counts"),
        pytest.param([1], 0, True, id="a-step-old-report-still-holds"),
        pytest.param([2], 0, False, id="a-report-older-than-the-lease-does-not"),
    ],
)
def test_the_newest_report_renews_the_lease(ages: list[int], later_steps: int, holds: bool) -> None:
    lease = LeaderLease(2.0)
    lease.hear(10, ages)
    assert lease.holds(10 + later_steps) is holds


def test_an_older_report_never_shortens_the_lease() -> None:
    lease = LeaderLease(2.0)
    lease.hear(10, [0])
    lease.hear(10, [3])
    assert lease.heard_step == 9.0


def test_the_lockstep_never_lapses() -> None:
    """Every peer heard at age 0 every step: even the shortest lease holds."""
    lease = LeaderLease.of_seconds(0.1, tick_s=1.0)
    for step in range(100):
        lease.hear(step, [0, 0])
        assert lease.holds(step)


def test_a_lapse_is_counted_once_until_the_role_is_held_again() -> None:
    lease = LeaderLease(2.0)
    assert lease.step_down()
    assert not lease.step_down()
    lease.renewed()
    assert lease.step_down()
    assert lease.stepdowns == 2


@pytest.mark.parametrize("steps", [0.0, -1.0, float("nan"), float("inf")], ids=str)
def test_a_lease_must_be_positive_and_finite(steps: float) -> None:
    with pytest.raises(ValueError, match="lease_steps"):
        LeaderLease(steps)
