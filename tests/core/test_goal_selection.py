"""GoalSelector alone: solo aim, the target requirement, and when a received assignment is used."""

from __future__ import annotations

from typing import Any

import pytest

from companion.core.decision import GoalNotes, VtSource
from companion.core.goal_selection import GoalSelector
from companion.core.grid import Grid
from companion.core.mission import Mission, parse_mission_dict
from companion.core.observation import Observation, PeerObs, TargetObs, VehicleObs
from companion.core.vtbt import VtAssignment


def mission(**pursuers: Any) -> Mission:
    section: dict[str, Any] = {
        "count": 2,
        "sysids": [2, 3],
        "starts": [[1, 2], [1, 8]],
        "vtbt": True,
        "vt_spacing_cells": 2,
    }
    section.update(pursuers)
    return parse_mission_dict(
        {
            "mission": {"name": "goals"},
            "map": {"width": 20, "height": 12, "areas": [{"kind": "open", "x": [0, 20]}]},
            "target": {"start": [8, 6], "route": {"kind": "waypoints", "waypoints": [[19, 6]]}},
            "pursuers": section,
        }
    )


TARGET = TargetObs(8.5, 6.5)


def observation(
    *, target: TargetObs | None = TARGET, vt: VtAssignment | None = None
) -> Observation:
    return Observation(
        step=5,
        time_s=5.0,
        own=VehicleObs(2, 1.5, 2.5),
        target=target,
        peers=(PeerObs(3, 6.5, 6.5),),
        vt_assignment=vt,
    )


def selector(**pursuers: Any) -> GoalSelector:
    return GoalSelector(mission(**pursuers), 2, Grid(20, 12))


def test_without_vtbt_the_tracker_aims_at_the_target_alone() -> None:
    choice = selector(vtbt=False).choose_goal(observation())
    assert (choice.goal, choice.role, choice.vt_assignment) == ((8, 6), "solo", None)
    assert choice.notes == GoalNotes()


def test_a_goal_needs_a_target() -> None:
    with pytest.raises(ValueError, match="no target"):
        selector().choose_goal(observation(target=None))


@pytest.mark.parametrize(
    ("received", "source", "goal"),
    [
        pytest.param(
            VtAssignment(term=0, main=3, targets={2: (8, 10), 3: (8, 6)}, step=5),
            VtSource.RECEIVED,
            (8, 10),
            id="fresh-from-the-main",
        ),
        pytest.param(
            VtAssignment(term=0, main=2, targets={2: (8, 10), 3: (8, 6)}, step=5),
            VtSource.OWN,
            (8, 8),
            id="our-own-claim",
        ),
        pytest.param(
            VtAssignment(term=0, main=3, targets={3: (8, 6)}, step=5),
            VtSource.OWN,
            (8, 8),
            id="no-slot-for-us",
        ),
        pytest.param(
            VtAssignment(term=0, main=3, targets={2: (30, 10), 3: (8, 6)}, step=5),
            VtSource.OWN,
            (8, 8),
            id="slot-off-the-map",
        ),
        pytest.param(None, VtSource.OWN, (8, 8), id="none-received"),
    ],
)
def test_a_support_tracker_uses_only_a_usable_received_assignment(
    received: VtAssignment | None, source: VtSource, goal: tuple[int, int]
) -> None:
    choice = selector().choose_goal(observation(vt=received))
    assert choice.role == "support"
    assert (choice.notes.vt_source, choice.goal) == (source, goal)
    assert choice.notes.main == 3


@pytest.mark.parametrize(
    ("received", "reason"),
    [
        pytest.param(
            VtAssignment(term=0, main=4, targets={2: (8, 10), 4: (8, 6)}, step=5),
            "not_elected_main",
            id="from-a-tracker-we-did-not-elect",
        ),
        pytest.param(
            VtAssignment(term=0, main=3, targets={2: (8, 6), 3: (8, 6)}, step=5),
            "slots_too_close",
            id="our-slot-on-the-main-hunter",
        ),
        pytest.param(
            VtAssignment(term=0, main=3, targets={2: (8, 10), 3: (8, 6)}, step=2),
            "stale",
            id="too-old",
        ),
        pytest.param(
            VtAssignment(term=0, main=3, targets={3: (8, 6)}, step=5),
            "no_slot",
            id="no-slot-for-us",
        ),
    ],
)
def test_an_assignment_not_obeyed_is_counted_by_reason(received: VtAssignment, reason: str) -> None:
    goals = selector()
    choice = goals.choose_goal(observation(vt=received))
    assert (choice.notes.vt_source, choice.goal) == (VtSource.OWN, (8, 8))
    assert goals.assignment_drops == {reason: 1}


def test_an_assignment_made_before_a_handover_is_still_the_elected_main_hunters() -> None:
    goals = selector()
    goals.choose_goal(observation())  # step 5: 3 is elected
    later = Observation(
        step=6,
        time_s=6.0,
        own=VehicleObs(2, 8.5, 6.0),  # now we are the nearest by far: we take over
        target=TARGET,
        peers=(PeerObs(3, 1.5, 1.5),),
        vt_assignment=VtAssignment(term=0, main=3, targets={2: (8, 10), 3: (8, 6)}, step=5),
    )
    assert goals.election.elected_since(3, 5)
    assert not goals.election.elected_since(3, 6)
    assert goals.choose_goal(later).role == "main"
