"""The failsafe rules, with plain numbers: each test fails if its rule is removed."""

from __future__ import annotations

from dataclasses import replace

import pytest

from companion.flight.failsafe import (
    MAX_FAILSAFE_REENGAGEMENTS,
    REENGAGE_WINDOW_S,
    TEXT_GRACE_SIM_S,
    Action,
    FailsafeMonitor,
    Stall,
    VehicleView,
    Verdict,
    is_offboard_loss_text,
)

OFFBOARD = 393216
HOLD = 50593792

TRACKING = VehicleView(
    link_alive=True, armed=True, custom_mode=OFFBOARD, mode_name="OFFBOARD", in_failsafe_hold=False
)
IN_HOLD = replace(TRACKING, custom_mode=HOLD, mode_name="AUTO.LOITER", in_failsafe_hold=True)
SPEED = 8.0
GRACE_S = TEXT_GRACE_SIM_S / SPEED
MOCK_TEXT = "Failsafe: offboard signal lost, switching to Hold"


@pytest.fixture
def monitor() -> FailsafeMonitor:
    m = FailsafeMonitor(OFFBOARD, link_loss_timeout_s=10.0, speed=SPEED)
    m.begin(TRACKING, ())
    return m


def settled(
    m: FailsafeMonitor, now_s: float, view: VehicleView, stalls: tuple[Stall, ...] = ()
) -> Verdict:
    """A Hold with no failsafe text: held for the grace, then the verdict after it."""
    assert m.assess(now_s, view, stalls).action is Action.SETTLE
    return m.assess(now_s + GRACE_S, view, stalls)


def test_tracking_goes_on_while_nothing_happens(monitor: FailsafeMonitor) -> None:
    for t in range(5):
        assert monitor.assess(float(t), TRACKING, ()).action is Action.TRACK


def test_a_lost_link_holds_then_aborts_after_the_timeout(monitor: FailsafeMonitor) -> None:
    down = replace(TRACKING, link_alive=False)
    first = monitor.assess(100.0, down, ())
    assert first.action is Action.WAIT_FOR_LINK
    assert "waiting up to 10 s" in first.notices[0]
    assert monitor.assess(105.0, down, ()) == monitor.assess(110.0, down, ())
    assert monitor.assess(110.0, down, ()).action is Action.WAIT_FOR_LINK
    ended = monitor.assess(110.1, down, ())
    assert (ended.action, ended.reason) == (Action.ABORT, "autopilot link lost")


def test_a_link_back_in_time_resets_the_loss_timer(monitor: FailsafeMonitor) -> None:
    down = replace(TRACKING, link_alive=False)
    monitor.assess(0.0, down, ())
    monitor.assess(9.0, TRACKING, ())
    assert monitor.assess(15.0, down, ()).action is Action.WAIT_FOR_LINK
    assert monitor.assess(24.0, down, ()).action is Action.WAIT_FOR_LINK


def test_hold_after_an_outage_is_reengaged(monitor: FailsafeMonitor) -> None:
    back = replace(IN_HOLD, last_outage_end_s=50.0, last_outage_s=4.0)
    verdict = monitor.assess(50.5, back, ())
    assert verdict.action is Action.REENGAGE
    assert verdict.notices == ("autopilot link back after 4.0 s",)
    assert monitor.link_outages == 1
    monitor.reengaged(50.6)
    assert monitor.reengagements == 1
    assert not monitor.window_open(50.6)


def test_hold_after_the_window_is_a_mode_taken_away(monitor: FailsafeMonitor) -> None:
    monitor.assess(50.0, replace(TRACKING, last_outage_end_s=50.0, last_outage_s=4.0), ())
    late = replace(IN_HOLD, last_outage_end_s=50.0, last_outage_s=4.0)
    verdict = settled(monitor, 50.0 + REENGAGE_WINDOW_S + 0.1, late)
    assert (verdict.action, verdict.reason) == (Action.ABORT, "mode taken away (AUTO.LOITER)")


def test_an_outage_before_offboard_was_engaged_opens_no_window() -> None:
    m = FailsafeMonitor(OFFBOARD, link_loss_timeout_s=10.0, speed=SPEED)
    before = replace(TRACKING, last_outage_end_s=1.0, last_outage_s=4.0)
    m.begin(before, (), engaged_since_s=2.0)
    verdict = settled(m, 5.0, replace(IN_HOLD, last_outage_end_s=1.0))
    assert verdict.action is Action.ABORT
    assert m.link_outages == 0


@pytest.mark.parametrize(
    "engaged_since_s",
    [pytest.param(None, id="engagement-unknown"), pytest.param(50.0, id="after-the-engagement")],
)
def test_an_outage_during_the_climb_counts_once_offboard_was_engaged(
    engaged_since_s: float | None,
) -> None:
    """The link came back in the last metres of the climb; the Hold shows after tracking began."""
    m = FailsafeMonitor(OFFBOARD, link_loss_timeout_s=10.0, speed=SPEED)
    climbing = replace(TRACKING, last_outage_end_s=55.0, last_outage_s=1.5)
    m.begin(climbing, (), engaged_since_s=engaged_since_s)
    verdict = m.assess(55.5, replace(IN_HOLD, last_outage_end_s=55.0, last_outage_s=1.5), ())
    expected = Action.SETTLE if engaged_since_s is None else Action.REENGAGE
    assert verdict.action is expected
    assert m.link_outages == (0 if engaged_since_s is None else 1)


@pytest.mark.parametrize(
    ("stall_end_s", "expected"),
    [
        pytest.param(49.0, Action.SETTLE, id="stall-on-the-ground-before-offboard"),
        pytest.param(54.9, Action.REENGAGE, id="stall-in-the-climb-just-before-tracking"),
    ],
)
def test_a_stall_before_tracking_counts_if_offboard_was_engaged(
    stall_end_s: float, expected: Action
) -> None:
    m = FailsafeMonitor(OFFBOARD, link_loss_timeout_s=10.0, speed=SPEED)
    stalls = ((stall_end_s, 0.194),)
    m.begin(TRACKING, stalls, engaged_since_s=50.0)
    assert m.assess(55.1, IN_HOLD, stalls).action is expected


def test_a_short_stall_after_a_long_one_does_not_hide_it(monitor: FailsafeMonitor) -> None:
    """Seen in a live run under load: a 0.194 s gap (1.55 s simulated), then a 0.042 s one,
    both before the next tick looked."""
    stalls = ((1.285, 0.194), (1.354, 0.042))
    verdict = monitor.assess(1.382, IN_HOLD, stalls)
    assert verdict.action is Action.REENGAGE
    assert verdict.notices == ("setpoint stream stalled for 0.19 s",)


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
    verdict = monitor.assess(20.0, IN_HOLD, ((19.0, stall_wall_s),))
    if expected is Action.ABORT:
        assert verdict.action is Action.SETTLE
        verdict = monitor.assess(20.0 + GRACE_S, IN_HOLD, ((19.0, stall_wall_s),))
    assert verdict.action is expected


def test_an_old_stall_opens_nothing(monitor: FailsafeMonitor) -> None:
    monitor.assess(20.0, TRACKING, ((19.0, 0.2),))
    later = settled(monitor, 19.0 + REENGAGE_WINDOW_S + 1, IN_HOLD, ((19.0, 0.2),))
    assert later.action is Action.ABORT


def test_a_pilot_mode_inside_the_window_is_left_alone(monitor: FailsafeMonitor) -> None:
    manual = replace(TRACKING, custom_mode=65536, mode_name="MANUAL", last_outage_end_s=5.0)
    verdict = monitor.assess(5.1, manual, ())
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
    verdict = monitor.assess(3.0, replace(TRACKING, armed=False), (), text)
    assert (verdict.action, verdict.reason, verdict.collision) == (Action.ABORT, reason, collision)


def test_a_disarmed_vehicle_in_hold_is_not_reengaged(monitor: FailsafeMonitor) -> None:
    down = replace(IN_HOLD, armed=False, last_outage_end_s=5.0)
    assert monitor.assess(5.1, down, ()).action is Action.ABORT


def test_a_failed_reengage_falls_back_to_the_mode_rule(monitor: FailsafeMonitor) -> None:
    back = replace(IN_HOLD, last_outage_end_s=5.0)
    assert monitor.assess(5.1, back, ()).action is Action.REENGAGE
    verdict = monitor.after_failed_reengage(back)
    assert (verdict.action, verdict.reason) == (Action.ABORT, "mode taken away (AUTO.LOITER)")


# -- the autopilot's word: an offboard-loss failsafe text (rule 5) ---------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        pytest.param(MOCK_TEXT, True, id="mock"),
        pytest.param("Failsafe enabled: no offboard", True, id="px4-before-1.14"),
        pytest.param("Failsafe enabled: no RC and no offboard", True, id="px4-no-rc-no-offboard"),
        pytest.param("Failsafe activated", False, id="px4-1.14-names-no-cause"),
        pytest.param("Failsafe: data link lost, switching to Hold", False, id="data-link"),
        pytest.param("Offboard mode rejected", False, id="not-a-failsafe"),
        pytest.param("Geofence violated", False, id="geofence"),
    ],
)
def test_which_texts_report_an_offboard_loss(text: str, expected: bool) -> None:
    assert is_offboard_loss_text(text) is expected


def test_a_hold_the_autopilot_announced_is_reengaged(monitor: FailsafeMonitor) -> None:
    """No stall or outage seen on our side (the starved process was the vehicle's, or the stall
    was missed): the autopilot's own failsafe text is the evidence."""
    verdict = monitor.assess(10.0, IN_HOLD, (), None, (9.9, MOCK_TEXT))
    assert (verdict.action, verdict.announced) == (Action.REENGAGE, True)
    monitor.reengaged(10.3, announced=True)
    assert (monitor.reengagements, monitor.failsafe_reengagements) == (1, 1)


def test_the_text_may_trail_the_heartbeat(monitor: FailsafeMonitor) -> None:
    assert monitor.assess(10.0, IN_HOLD, ()).action is Action.SETTLE
    late_word = monitor.assess(10.05, IN_HOLD, (), None, (10.02, MOCK_TEXT))
    assert late_word.action is Action.REENGAGE


@pytest.mark.parametrize(
    ("said_s", "now_s"),
    [
        pytest.param(9.0, 10.0, id="said-before-the-last-reengagement"),
        pytest.param(10.5, 10.5 + REENGAGE_WINDOW_S + 0.1, id="said-too-long-ago"),
    ],
)
def test_a_stale_failsafe_text_does_not_excuse_a_pilot(
    monitor: FailsafeMonitor, said_s: float, now_s: float
) -> None:
    monitor.reengaged(9.5, announced=True)
    text = (said_s, MOCK_TEXT)
    assert monitor.assess(now_s, IN_HOLD, (), None, text).action is Action.SETTLE
    verdict = monitor.assess(now_s + GRACE_S, IN_HOLD, (), None, text)
    assert (verdict.action, verdict.reason) == (Action.ABORT, "mode taken away (AUTO.LOITER)")


def test_a_failsafe_text_never_excuses_a_mode_other_than_hold(monitor: FailsafeMonitor) -> None:
    manual = replace(TRACKING, custom_mode=65536, mode_name="MANUAL")
    verdict = monitor.assess(10.0, manual, (), None, (9.9, MOCK_TEXT))
    assert (verdict.action, verdict.reason) == (Action.ABORT, "mode taken away (MANUAL)")


def test_announced_reengagements_are_bounded(monitor: FailsafeMonitor) -> None:
    for n in range(MAX_FAILSAFE_REENGAGEMENTS):
        now_s = 10.0 * (n + 1)
        verdict = monitor.assess(now_s, IN_HOLD, (), None, (now_s - 0.1, MOCK_TEXT))
        assert verdict.action is Action.REENGAGE
        monitor.reengaged(now_s + 0.3, announced=True)
    now_s = 10.0 * (MAX_FAILSAFE_REENGAGEMENTS + 1)
    verdict = monitor.assess(now_s, IN_HOLD, (), None, (now_s - 0.1, MOCK_TEXT))
    assert verdict.action is Action.ABORT
    assert verdict.reason == f"offboard lost {MAX_FAILSAFE_REENGAGEMENTS + 1} times (AUTO.LOITER)"


def test_a_pilots_hold_is_held_for_the_grace_then_left_alone(monitor: FailsafeMonitor) -> None:
    assert monitor.assess(10.0, IN_HOLD, ()).action is Action.SETTLE
    assert monitor.assess(10.0 + GRACE_S / 2, IN_HOLD, ()).action is Action.SETTLE
    verdict = monitor.assess(10.0 + GRACE_S, IN_HOLD, ())
    assert (verdict.action, verdict.reason) == (Action.ABORT, "mode taken away (AUTO.LOITER)")
