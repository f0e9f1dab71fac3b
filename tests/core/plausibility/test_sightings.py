"""Relayed target sightings: outliers dropped by reason; phantoms cannot move the estimate."""

from __future__ import annotations

import pytest

from companion.core.plausibility.limits import DatedPoint, FleetLimits
from companion.core.plausibility.sightings import SightingGate

NOW = 50.0
OWN_POSITION = DatedPoint(5.0, 5.0, NOW)
TRACKERS = {2: OWN_POSITION, 3: DatedPoint(30.0, 15.0, NOW), 4: DatedPoint(10.0, 10.0, NOW)}


@pytest.fixture
def gate(limits: FleetLimits) -> SightingGate:
    return SightingGate(limits, own_sysid=2)


@pytest.mark.parametrize(
    ("own", "sender", "sighting", "reason"),
    [
        pytest.param(DatedPoint(20, 10, NOW - 1), 3, DatedPoint(20.5, 10.5, NOW), "plausible",
                     id="agrees-with-own"),
        pytest.param(DatedPoint(20, 10, NOW - 1), 3, DatedPoint(25, 10, NOW), "disagrees_with_own",
                     id="disagrees-with-own"),
        pytest.param(None, 3, DatedPoint(30.2, 15.2, NOW), "on_tracker", id="on-a-tracker"),
        pytest.param(None, 3, DatedPoint(60, 10, NOW), "off_map", id="off-the-map"),
        pytest.param(None, 3, DatedPoint(40.5, 10, NOW), "plausible", id="just-past-the-edge"),
        pytest.param(None, 9, DatedPoint(20, 10, NOW), "not_member", id="not-a-tracker"),
        pytest.param(None, 2, DatedPoint(20, 10, NOW), "not_member", id="in-our-name"),
        pytest.param(None, 3, DatedPoint(20, 10, NOW + 1), "from_future", id="from-the-future"),
        pytest.param(None, 3, DatedPoint(20, 10, NOW - 10), "stale", id="stale"),
    ],
)  # fmt: skip
def test_a_relayed_sighting_is_weighed_against_what_we_hold(
    gate: SightingGate,
    own: DatedPoint | None,
    sender: int,
    sighting: DatedPoint,
    reason: str,
) -> None:
    if own is not None:
        gate.own(own)
    verdict = gate.judge(sender, sighting, NOW, TRACKERS, OWN_POSITION)
    assert (verdict.accepted, verdict.reason) == (reason == "plausible", reason)
    assert gate.drops == ({} if verdict.accepted else {reason: 1})


def test_a_jump_faster_than_the_target_flies_is_dropped(gate: SightingGate) -> None:
    assert gate.judge(4, DatedPoint(20, 10, NOW - 2), NOW, TRACKERS, OWN_POSITION).accepted
    # 2 s later the target can be 2 cells (+1 slack) away, not 5.
    verdict = gate.judge(3, DatedPoint(25, 10, NOW), NOW, TRACKERS, OWN_POSITION)
    assert verdict.reason == "too_fast"
    assert gate.judge(3, DatedPoint(22.5, 10, NOW), NOW, TRACKERS, OWN_POSITION).accepted


def test_a_sighting_on_a_tracker_out_of_our_adsb_reach_is_kept(limits: FleetLimits) -> None:
    gate = SightingGate(limits, own_sysid=2, detection_range_cells=10.0)
    verdict = gate.judge(4, DatedPoint(30.2, 15.2, NOW), NOW, TRACKERS, OWN_POSITION)
    assert verdict.accepted


@pytest.mark.parametrize("own_adsb", [True, False], ids=["with-own-adsb", "relayed-only"])
def test_a_100_hz_phantom_stream_from_one_peer_does_not_move_the_estimate(
    gate: SightingGate, own_adsb: bool
) -> None:
    phantoms = 0
    for tick in range(10):
        t = NOW + tick
        genuine = DatedPoint(10.0 + tick, 14.0, t)
        if own_adsb:
            gate.own(genuine)
        else:
            assert gate.judge(4, genuine, t, TRACKERS, OWN_POSITION).accepted
        for k in range(100):  # 100 Hz, 20 cells away from the genuine track
            phantom = DatedPoint(30.0 + tick, 2.0 + k * 0.01, t + k * 0.01)
            assert not gate.judge(3, phantom, t + k * 0.01, TRACKERS, OWN_POSITION).accepted
            phantoms += 1
        assert gate.estimate == genuine
    assert gate.drops.total() == phantoms
    assert gate.drops["rate"] > 0.9 * phantoms
