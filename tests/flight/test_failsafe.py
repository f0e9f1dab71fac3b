"""The failsafe rules, with plain numbers: each test fails if its rule is removed."""

from __future__ import annotations

from dataclasses import replace

import pytest

from companion.flight.failsafe import (
    REENGAGE_WINDOW_S,
    Action,
    FailsafeMonitor,
    VehicleView,
)

OFFBOARD = 393216
HOLD = 50593792

TRACKING = VehicleView(
    link_alive=True, armed=True, custom_mode=OFFBOARD, mode_name="OFFBOARD", in_failsafe_hold=False
)
IN_HOLD = replace(TRACKING, custom_mode=HOLD, mode_name="AUTO.LOITER", in_failsafe_hold=True)


@pytest.fixture
def monitor() -> FailsafeMonitor:
    m = FailsafeMonitor(OFFBOARD, link_loss_timeout_s=10.0, speed=8.0)
    m.begin(TRACKING, None)
    return m


def test_tracking_goes_on_while_nothing_happens(monitor: FailsafeMonitor) -> None:
    for t in range(5):
        assert monitor.assess(float(t), TRACKING, None).action is Action.TRACK


def test_a_lost_link_holds_then_aborts_after_the_timeout(monitor: FailsafeMonitor) -> None:
    down = replace(TRACKING, link_alive=False)
    first = monitor.assess(100.0, down, None)
    assert first.action is Action.WAIT_FOR_LINK
    assert "waiting up to 10 s" in first.notices[0]
    assert monitor.assess(105.0, down, None) == monitor.assess(110.0, down, None)
    assert monitor.assess(110.0, down, None).action is Action.WAIT_FOR_LINK
    ended = monitor.assess(110.1, down, None)
    assert (ended.action, ended.reason) == (Action.ABORT, "autopilot link lost")


def test_a_link_back_in_time_resets_the_loss_timer(monitor: FailsafeMonitor) -> None:
    down = replace(TRACKING, link_alive=False)
    monitor.assess(0.0, down, None)
    monitor.assess(9.0, TRACKING, None)
    assert monitor.assess(15.0, down, None).action is Action.WAIT_FOR_LINK
    assert monitor.assess(24.0, down, None).action is Action.WAIT_FOR_LINK


def test_hold_after_an_outage_is_reengaged(monitor: FailsafeMonitor) -> None:
    back = replace(IN_HOLD, last_outage_end_s=50.0, last_outage_s=4.0)
    verdict = monitor.assess(50.5, back, None)
    assert verdict.action is Action.REENGAGE
    assert verdict.notices == ("autopilot link back after 4.0 s",)
    assert monitor.link_outages == 1
    monitor.reengaged()
    assert monitor.reengagements == 1
    assert not monitor.window_open(50.6)


def test_hold_after_the_window_is_a_mode_taken_away(monitor: FailsafeMonitor) -> None:
    monitor.assess(50.0, replace(TRACKING, last_outage_end_s=50.0, last_outage_s=4.0), None)
    late = replace(IN_HOLD, last_outage_end_s=50.0, last_outage_s=4.0)
    verdict = monitor.assess(50.0 + REENGAGE_WINDOW_S + 0.1, late, None)
    assert (verdict.action, verdict.reason) == (Action.ABORT, "mode taken away (AUTO.LOITER)")


def test_an_outage_before_tracking_began_opens_no_window() -> None:
    m = FailsafeMonitor(OFFBOARD, link_loss_timeout_s=10.0)
    before = replace(TRACKING, last_outage_end_s=1.0, last_outage_s=4.0)
    m.begin(before, None)
    verdict = m.assess(1.5, replace(IN_HOLD, last_outage_end_s=1.0), None)
    assert verdict.action is Action.ABORT
    assert m.link_outages == 0


@pytest.mark.parametrize(
    ("stall_wall_s", "expected"),
    [
        pytest.param(0.07, Action.REENGAGE, id="0.56-sim-s-stall-reengages"),
        pytest.param(0.05, Action.ABORT, id="0.4-sim-s-stall-is-too-short"),
    ],
)
def test_our_own_stall_opens_the_window_when_it_ends(
    monitor: FailsafeMonitor, stall_wall_s: float, expected: Action
) -> None:
    verdict = monitor.assess(20.0, IN_HOLD, (19.0, stall_wall_s))
    assert verdict.action is expected


def test_an_old_stall_opens_nothing(monitor: FailsafeMonitor) -> None:
    monitor.assess(20.0, TRACKING, (19.0, 0.2))
    later = monitor.assess(19.0 + REENGAGE_WINDOW_S + 1, IN_HOLD, (19.0, 0.2))
    assert later.action is Action.ABORT


def test_a_pilot_mode_inside_the_window_is_left_alone(monitor: FailsafeMonitor) -> None:
    manual = replace(TRACKING, custom_mode=65536, mode_name="MANUAL", last_outage_end_s=5.0)
    verdict = monitor.assess(5.1, manual, None)
    assert (verdict.action, verdict.reason) == (Action.ABORT, "mode taken away (MANUAL)")


@pytest.mark.parametrize(
    ("text", "reason", "collision"),
    [
        pytest.param(
            "Collision: crashed at 3,4",
            "vehicle disarmed in flight (Collision: crashed at 3,4)",
            True,
            id="collision",
        ),
        pytest.param(
            "Motor failure", "vehicle disarmed in flight (Motor failure)", False, id="failure"
        ),
        pytest.param(None, "vehicle disarmed in flight", False, id="silent"),
    ],
)
def test_disarmed_in_flight_quotes_the_autopilot(
    monitor: FailsafeMonitor, text: str | None, reason: str, collision: bool
) -> None:
    verdict = monitor.assess(3.0, replace(TRACKING, armed=False), None, text)
    assert (verdict.action, verdict.reason, verdict.collision) == (Action.ABORT, reason, collision)


def test_a_disarmed_vehicle_in_hold_is_not_reengaged(monitor: FailsafeMonitor) -> None:
    down = replace(IN_HOLD, armed=False, last_outage_end_s=5.0)
    assert monitor.assess(5.1, down, None).action is Action.ABORT


def test_a_failed_reengage_falls_back_to_the_mode_rule(monitor: FailsafeMonitor) -> None:
    back = replace(IN_HOLD, last_outage_end_s=5.0)
    assert monitor.assess(5.1, back, None).action is Action.REENGAGE
    verdict = monitor.after_failed_reengage(back)
    assert (verdict.action, verdict.reason) == (Action.ABORT, "mode taken away (AUTO.LOITER)")
