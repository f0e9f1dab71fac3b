"""A capture is declared only from a fresh view at one instant; a stale one defers."""

from __future__ import annotations

import pytest

from companion.core.capture_judgement import DatedPosition, Verdict, judge_capture

TICK_S = 1.0
RADIUS = 0.7  # a capture radius of 1 less the live margin


def judge(own: DatedPosition, target: DatedPosition, now_s: float) -> Verdict:
    return judge_capture(
        own,
        target,
        now_s,
        tick_s=TICK_S,
        radius_cells=RADIUS,
        target_speed_cells_per_step=1.0,
    ).verdict


@pytest.mark.parametrize(
    ("own", "target", "now_s", "verdict"),
    [
        pytest.param(
            DatedPosition(10.0, 5.0, 100.0),
            DatedPosition(10.4, 5.0, 100.0, 1.0, 0.0),
            100.05,
            Verdict.CAUGHT,
            id="fresh-same-instant-inside",
        ),
        pytest.param(
            DatedPosition(10.0, 5.0, 100.0),
            DatedPosition(12.0, 5.0, 100.0, 1.0, 0.0),
            100.05,
            Verdict.NOT_CAUGHT,
            id="fresh-outside",
        ),
        pytest.param(
            # the sighting 0.7 steps before the own position, moved on by its velocity: 0.1
            # cells away, but the target may have strayed 0.7 cells since: not sure yet
            DatedPosition(10.0, 5.0, 100.0),
            DatedPosition(9.4, 5.0, 99.3, 1.0, 0.0),
            100.05,
            Verdict.DEFERRED,
            id="sighting-older-than-the-own-position",
        ),
        pytest.param(
            # both from the same instant, but that instant is over a tick ago
            DatedPosition(10.0, 5.0, 98.5),
            DatedPosition(10.1, 5.0, 98.5, 1.0, 0.0),
            100.0,
            Verdict.DEFERRED,
            id="stale-view",
        ),
        pytest.param(
            # a radio's delay ages both alike: judged at their own instant, still a capture
            DatedPosition(10.0, 5.0, 99.7),
            DatedPosition(9.9, 5.0, 99.65, 1.0, 0.0),
            100.0,
            Verdict.CAUGHT,
            id="delayed-alike-still-caught",
        ),
        pytest.param(
            DatedPosition(10.0, 5.0, 100.0),
            DatedPosition(10.0, 5.0, 99.8),
            100.05,
            Verdict.CAUGHT,
            id="no-velocity-near-enough",
        ),
    ],
)
def test_the_verdict(
    own: DatedPosition, target: DatedPosition, now_s: float, verdict: Verdict
) -> None:
    assert judge(own, target, now_s) is verdict


def test_the_target_is_moved_to_the_own_positions_instant() -> None:
    # seen 0.5 steps before the own position at 9.5 moving East 1 cell/step: at 10.0 then
    judgement = judge_capture(
        DatedPosition(10.0, 5.3, 100.0),
        DatedPosition(9.5, 5.0, 99.5, 1.0, 0.0),
        100.0,
        tick_s=TICK_S,
        radius_cells=1.0,
        target_speed_cells_per_step=1.0,
    )
    assert judgement.distance_cells == pytest.approx(0.3)
    assert judgement.uncertainty_cells == pytest.approx(0.5)
    assert judgement.verdict is Verdict.CAUGHT
