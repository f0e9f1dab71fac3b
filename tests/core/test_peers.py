"""PeerTable: what a tracker knows of the others, with staleness and extrapolation."""

from __future__ import annotations

import pytest

from companion.core.peers import PeerTable, Sighting
from companion.core.vtbt import VtAssignment


def test_own_reports_are_not_peers_and_offline_forgets() -> None:
    table = PeerTable(own_sysid=2)
    table.update_state(2, 1.0, 1.0, "main", 0.0)
    table.update_state(3, 5.0, 5.0, "support", 0.0)
    assert [p.sysid for p in table.live_peers(0.1, 1.0)] == [3]
    table.set_offline(3)
    assert table.live_peers(0.1, 1.0) == ()


def test_peers_are_projected_to_now_and_dropped_when_stale() -> None:
    table = PeerTable(own_sysid=2)
    table.update_state(3, 5.0, 5.0, "main", 10.0, velocity=(1.0, -0.5))
    # half a step later (tick = 0.2 s wall), the peer has moved half a cell per step of velocity
    (peer,) = table.live_peers(10.1, 1.0, tick_s=0.2)
    assert (peer.x, peer.y) == pytest.approx((5.5, 4.75))
    (unprojected,) = table.live_peers(10.1, 1.0)
    assert (unprojected.x, unprojected.y) == (5.0, 5.0)
    assert table.live_peers(11.5, 1.0, tick_s=0.2) == ()


def test_target_sighting_is_extrapolated_and_newest_wins() -> None:
    table = PeerTable(own_sysid=2)
    table.update_sighting(Sighting(10.0, 5.0, 1.0, 0.0, source_sysid=2, received_s=100.0))
    # A relayed sighting that is older than ours (dated by its age) does not replace it.
    table.update_sighting(Sighting(9.0, 5.0, 1.0, 0.0, source_sysid=3, received_s=99.9))
    target = table.target(100.5, 2.0, tick_s=1.0)
    assert target is not None
    assert (target.x, target.y) == pytest.approx((10.5, 5.0))
    assert table.target(103.0, 2.0, tick_s=1.0) is None


def test_assignments_latest_wins_but_not_a_late_duplicate_and_expire() -> None:
    table = PeerTable(own_sysid=2)
    table.update_assignment(VtAssignment(term=5, main=3, targets={2: (1, 1)}), 0.0)
    table.update_assignment(VtAssignment(term=4, main=3, targets={2: (2, 2)}), 0.05)
    assert table.assignment is not None
    assert table.assignment.targets[2] == (1, 1)  # an older term of the same main hunter
    # A new main hunter's term is its own election step: lower, but newer all the same.
    table.update_assignment(VtAssignment(term=4, main=4, targets={2: (9, 9)}), 0.1)
    fresh = table.fresh_assignment(0.5, 1.0, step=7)
    assert fresh is not None
    assert (fresh.main, fresh.step, fresh.targets[2]) == (4, 7, (9, 9))
    assert table.fresh_assignment(2.0, 1.0, step=8) is None


def test_obstacles_are_taken_once_in_order() -> None:
    table = PeerTable(own_sysid=2)
    table.add_obstacles([(3, 1), (1, 2)])
    table.add_obstacles([(1, 2)])
    assert table.take_obstacles() == ((1, 2), (3, 1))
    assert table.take_obstacles() == ()
