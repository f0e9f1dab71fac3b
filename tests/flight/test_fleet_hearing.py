"""companion/flight/fleet_hearing.py: a tracker that loses its fleet holds, says so once each
way, and counts the decisions it held."""

from __future__ import annotations

from companion.flight.fleet_hearing import FleetHearing


def test_a_tracker_that_loses_its_fleet_says_so_once_each_way_and_counts_its_holds() -> None:
    hearing = FleetHearing()
    assert hearing.assess(10, (3, 3)) == (False, None)
    down = [hearing.assess(s, (1, 3)) for s in (11, 12, 13)]  # the broker went down
    assert down == [
        (True, "step 11: hearing 1 of 3 trackers: holding until the fleet is heard again"),
        (True, None),
        (True, None),
    ]
    assert hearing.assess(14, (3, 3)) == (False, "step 14: hearing 3 of 3 trackers: flying on")
    assert hearing.held_decisions == 3


def test_two_of_three_fly_on_and_half_of_four_holds() -> None:
    assert not FleetHearing().assess(0, (2, 3))[0]
    assert FleetHearing().assess(0, (2, 4))[0]
