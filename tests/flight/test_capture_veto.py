"""The tracking loop ends the chase on a capture only if a fresh same-instant view bears it out.

The pursuer's own test compares the last own position with the target moved on to now; over a
lossy link the two can be from instants far apart. Here the pursuer declares a capture, and the
loop's veto is given the own position's age and the sighting's date on injected clocks.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from companion.core.mission import Mission
from companion.core.mission_loader import load_mission, shipped_missions_dir
from companion.core.observation import Observation, TargetObs, VehicleObs
from companion.core.peers import Sighting
from companion.core.pursuer import Pursuer
from companion.flight.tracking import TrackingLoop

SYSID = 2
OWN = (10.0, 5.5)
NOW_S = 100.0


class DatedExchange:
    """The peer exchange as the veto reads it: its clock and the last sighting."""

    def __init__(self, sighting: Sighting) -> None:
        self.sighting = sighting

    def now_s(self) -> float:
        return NOW_S

    def fresh_sighting(self) -> Sighting:
        return self.sighting


class AgedLink:
    """A link whose position arrived ``age_s`` wall seconds ago."""

    def __init__(self, age_s: float) -> None:
        self.age_s = age_s

    def position_age_s(self) -> float:
        return self.age_s


@pytest.fixture
def mission() -> Mission:
    return load_mission(shipped_missions_dir() / "open_field.toml")


@pytest.fixture
def pursuer(mission: Mission) -> Iterator[Pursuer]:
    p = Pursuer(mission, SYSID, capture_margin_cells=0.3, peer_captures=False)
    yield p
    p.close()


def _loop(mission: Mission, pursuer: Pursuer, sighting: Sighting, age_s: float) -> TrackingLoop:
    loop = TrackingLoop.__new__(TrackingLoop)
    loop.mission, loop.sysid, loop.pursuer = mission, SYSID, pursuer
    loop.exchange = DatedExchange(sighting)  # type: ignore[assignment]
    loop.link = AgedLink(age_s)  # type: ignore[assignment]
    loop.tick_wall_s = mission.mission.tick_s  # 1x
    loop.say = lambda _text: None
    return loop


@pytest.mark.parametrize(
    ("sighting", "own_age_s", "caught"),
    [
        pytest.param(
            Sighting(10.3, 5.5, 1.0, 0.0, SYSID, NOW_S - 0.05), 0.05, True, id="fresh-both"
        ),
        pytest.param(
            # seen 1.5 ticks ago 1.2 cells behind, moved on to now it is 0.3 cells away: the
            # pursuer calls it a capture, the stale sighting cannot back it
            Sighting(8.8, 5.5, 1.0, 0.0, SYSID, NOW_S - 1.5),
            0.05,
            False,
            id="stale-sighting",
        ),
        pytest.param(
            # the own position is 0.8 s old while the sighting is fresh: at the own position's
            # instant the target was 0.8 cells further back (0.5 away), and may have strayed
            # 0.8 cells from that estimate
            Sighting(10.3, 5.5, 1.0, 0.0, SYSID, NOW_S - 0.05),
            0.8,
            False,
            id="stale-own",
        ),
    ],
)
def test_a_capture_stands_only_on_a_fresh_view(
    mission: Mission, pursuer: Pursuer, sighting: Sighting, own_age_s: float, caught: bool
) -> None:
    tx, ty = sighting.x + 1.0 * (NOW_S - sighting.as_of_s), sighting.y
    observation = Observation(
        step=20,
        time_s=20.0,
        own=VehicleObs(SYSID, *OWN),
        target=TargetObs(tx, ty, 1.0, 0.0),
    )
    declared = pursuer.tick(observation)
    assert declared.caught  # what the pursuer alone would end the chase on
    decision = _loop(mission, pursuer, sighting, own_age_s)._vet_capture(
        20, declared, OWN, observation
    )
    assert decision.caught is caught
    if not caught:
        # it keeps closing in on the target instead of holding where it is
        assert decision.waypoints == ((tx, ty),)
