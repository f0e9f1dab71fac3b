"""PeerTable: what a tracker knows of the others, with the one staleness rule and extrapolation."""

from __future__ import annotations

import pytest

from companion.core.observation import ReportedCells
from companion.core.peers import JITTER_FLOOR_WALL_S, LIVE_TICKS, Freshness, PeerTable, Sighting
from companion.core.vtbt import VtAssignment

#: one tick is 0.2 simulated seconds: live for 3 ticks (0.6 s), assignments for 1.2 s
RULE = Freshness(tick_s=0.2, live_s=0.6, assignment_s=1.2)


@pytest.fixture
def table() -> PeerTable:
    return PeerTable(own_sysid=2, freshness=RULE)


@pytest.mark.parametrize(
    ("tick_s", "speed", "live_s"),
    [
        pytest.param(1.0, 1.0, LIVE_TICKS * 1.0, id="real-time-ticks"),
        pytest.param(0.5, 10.0, JITTER_FLOOR_WALL_S * 10.0, id="fast-sim-jitter-floor"),
        pytest.param(0.1, 1.0, JITTER_FLOOR_WALL_S, id="short-ticks-jitter-floor"),
    ],
)
def test_the_rule_is_three_ticks_never_under_half_a_wall_second(
    tick_s: float, speed: float, live_s: float
) -> None:
    rule = Freshness.for_mission(tick_s, speed)
    assert (rule.tick_s, rule.live_s, rule.assignment_s) == pytest.approx(
        (tick_s, live_s, 2 * live_s)
    )


@pytest.mark.parametrize(
    ("tick_s", "speed"),
    [pytest.param(0.0, 1.0, id="no-tick"), pytest.param(1.0, 0.0, id="no-speed")],
)
def test_the_rule_refuses_non_positive_times(tick_s: float, speed: float) -> None:
    with pytest.raises(ValueError, match="must be > 0"):
        Freshness.for_mission(tick_s, speed)


def test_own_reports_are_not_peers_and_offline_forgets(table: PeerTable) -> None:
    table.update_state(2, 1.0, 1.0, "main", 0.0)
    table.update_state(3, 5.0, 5.0, "support", 0.0)
    assert [p.sysid for p in table.live_peers(0.1)] == [3]
    table.set_offline(3)
    assert table.live_peers(0.1) == ()
    assert table.offline == {3}


def test_peers_are_projected_to_now_and_dropped_when_stale(table: PeerTable) -> None:
    table.update_state(3, 5.0, 5.0, "main", 10.0, velocity=(1.0, -0.5))
    # half a tick later the peer has moved half its per-step velocity
    (peer,) = table.live_peers(10.1)
    assert (peer.x, peer.y) == pytest.approx((5.5, 4.75))
    assert table.live_peers(10.0 + RULE.live_s) != ()
    assert table.live_peers(10.0 + RULE.live_s + 0.01) == ()


def test_a_state_dated_by_its_transit_is_projected_and_expires_sooner(table: PeerTable) -> None:
    table.update_state(3, 5.0, 5.0, "main", 10.0, velocity=(1.0, 0.0), age_s=0.4)
    (peer,) = table.live_peers(10.0)
    assert (peer.x, peer.age_steps) == (pytest.approx(7.0), 2)
    assert table.live_peers(10.21) == ()


def test_an_update_stale_on_arrival_is_ignored_and_displaces_nothing(table: PeerTable) -> None:
    table.update_state(3, 5.0, 5.0, "main", 10.0)
    table.set_offline(4)
    table.update_state(3, 9.0, 9.0, "main", 10.1, age_s=RULE.live_s + 0.01)
    table.update_state(4, 1.0, 1.0, "support", 10.1, age_s=RULE.live_s + 0.01)
    assert [(p.sysid, p.x) for p in table.live_peers(10.1)] == [(3, 5.0)]
    assert table.offline == {4}  # a late report does not bring a peer back


def test_target_sighting_is_extrapolated_and_newest_wins(table: PeerTable) -> None:
    table.update_sighting(Sighting(10.0, 5.0, 1.0, 0.0, source_sysid=2, as_of_s=100.0), 100.0)
    # A relayed sighting that is older than ours (dated by its age) does not replace it.
    table.update_sighting(Sighting(9.0, 5.0, 1.0, 0.0, source_sysid=3, as_of_s=99.9), 100.0)
    target = table.target(100.1)
    assert target is not None
    assert (target.x, target.y) == pytest.approx((10.5, 5.0))
    fresh = table.fresh_sighting(100.1)
    assert fresh is not None
    assert fresh.source_sysid == 2
    assert table.target(100.0 + RULE.live_s + 0.01) is None
    assert table.fresh_sighting(100.0 + RULE.live_s + 0.01) is None


def test_a_sighting_stale_on_arrival_is_ignored(table: PeerTable) -> None:
    table.update_sighting(Sighting(9.0, 5.0, None, None, source_sysid=3, as_of_s=99.0), 100.0)
    assert table.sighting is None


def test_assignments_latest_wins_but_not_a_late_duplicate_and_expire(table: PeerTable) -> None:
    table.update_assignment(VtAssignment(term=5, main=3, targets={2: (1, 1)}), 0.0)
    table.update_assignment(VtAssignment(term=4, main=3, targets={2: (2, 2)}), 0.05)
    assert table.assignment is not None
    assert table.assignment.targets[2] == (1, 1)  # an older term of the same main hunter
    # A new main hunter's term is its own election step: lower, but newer all the same.
    table.update_assignment(VtAssignment(term=4, main=4, targets={2: (9, 9)}), 0.1, age_s=0.1)
    fresh = table.fresh_assignment(0.5, step=7)
    assert fresh is not None
    assert (fresh.main, fresh.step, fresh.targets[2]) == (4, 7, (9, 9))
    # dated by its transit: received at 0.1, 0.1 s old, so it expires at 0.0 + 1.2
    assert table.fresh_assignment(RULE.assignment_s, step=8) is not None
    assert table.fresh_assignment(RULE.assignment_s + 0.01, step=8) is None


def test_an_assignment_stale_on_arrival_does_not_displace_the_held_one(table: PeerTable) -> None:
    table.update_assignment(VtAssignment(term=5, main=3, targets={2: (1, 1)}), 10.0)
    late = VtAssignment(term=9, main=4, targets={2: (9, 9)})
    table.update_assignment(late, 10.1, age_s=RULE.assignment_s + 0.01)
    held = table.fresh_assignment(10.1, step=3)
    assert held is not None
    assert held.main == 3


def test_obstacles_are_taken_once_in_order(table: PeerTable) -> None:
    table.add_obstacles(3, [(3, 1), (1, 2)])
    table.add_obstacles(3, [(1, 2)])
    table.add_obstacles(4, [(7, 7)])
    assert table.take_obstacles() == (
        ReportedCells(3, ((1, 2), (3, 1))),
        ReportedCells(4, ((7, 7),)),
    )
    assert table.take_obstacles() == ()


def test_pending_obstacles_are_bounded_and_the_excess_counted() -> None:
    table = PeerTable(own_sysid=2, freshness=RULE, max_pending_obstacles=100)
    table.add_obstacles(3, [(x, 0) for x in range(150)])
    table.add_obstacles(3, [(0, 0), (1, 0)])  # already held: not dropped
    held = sum(len(cells) for cells in table.pending_obstacles.values())
    assert (held, table.obstacles_dropped) == (100, 50)
    assert len(table.take_obstacles()[0].cells) == 100
    table.add_obstacles(4, [(500, 500)])
    assert table.take_obstacles() == (ReportedCells(4, ((500, 500),)),)


def test_the_first_end_announcement_wins(table: PeerTable) -> None:
    table.mark_ended("caught", 3)
    table.mark_ended("escaped", 4)
    assert table.ended == ("caught", 3)


def _heard_at(table: PeerTable, reports: dict[int, float]) -> None:
    for sysid, as_of_s in reports.items():
        table.update_state(sysid, 5.0, float(sysid), "support", as_of_s)


#: trackers 3 and 4 (and 5) last heard at these times; now is 10.0, live for 0.6 s
@pytest.mark.parametrize(
    ("reports", "offline", "heard", "quorum"),
    [
        pytest.param({3: 10.0, 4: 10.0}, set(), (3, 3), True, id="all-heard"),
        pytest.param({}, set(), (1, 1), True, id="alone-or-nobody-started-yet"),
        pytest.param({3: 10.0, 4: 9.0}, set(), (2, 3), True, id="one-silent-of-three"),
        pytest.param({3: 9.0, 4: 9.0}, set(), (1, 3), False, id="broker-down"),
        pytest.param({3: 9.0, 4: 9.0}, {3}, (1, 2), False, id="one-offline-one-silent"),
        pytest.param({3: 10.0, 4: 9.0}, {4}, (2, 2), True, id="one-killed-its-will-said-so"),
        pytest.param({3: 9.0}, set(), (1, 2), False, id="two-trackers-the-other-silent"),
        pytest.param({3: 10.0, 4: 9.0, 5: 9.0}, set(), (2, 4), False, id="a-split-two-two"),
        pytest.param({3: 10.0, 4: 10.0, 5: 9.0}, set(), (3, 4), True, id="a-split-three-one"),
    ],
)  # fmt: skip
def test_a_tracker_has_a_quorum_while_it_hears_a_majority_of_its_fleet(
    table: PeerTable,
    reports: dict[int, float],
    offline: set[int],
    heard: tuple[int, int],
    quorum: bool,
) -> None:
    _heard_at(table, reports)
    for sysid in offline:
        table.set_offline(sysid)
    assert table.heard(10.0) == heard
    assert table.has_quorum(10.0) is quorum


def test_a_peer_back_online_counts_again(table: PeerTable) -> None:
    _heard_at(table, {3: 10.0, 4: 10.0})
    table.set_offline(4)
    assert table.heard(10.1) == (2, 2)
    table.update_state(4, 5.0, 4.0, "support", 10.2)  # restarted, heard again
    assert table.heard(10.3) == (3, 3)
