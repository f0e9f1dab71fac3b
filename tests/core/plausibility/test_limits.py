"""Fleet limits from a mission, and the token bucket every rate bound uses."""

from __future__ import annotations

import dataclasses

import pytest

from companion.core.mission import parse_mission_dict
from companion.core.plausibility.limits import FleetLimits, TokenBucket


def test_limits_come_from_the_mission() -> None:
    mission = parse_mission_dict(
        {
            "mission": {"name": "limits", "tick_s": 0.5, "capture_radius_cells": 1.5},
            "map": {"width": 20, "height": 12, "areas": [{"kind": "open", "x": [0, 20]}]},
            "target": {"start": [8, 6], "speed_cells_per_step": 0.8},
            "pursuers": {"count": 2, "starts": [[1, 2], [1, 8]], "speed_ratio": 1.5},
        }
    )
    limits = FleetLimits.for_mission(mission, live_s=1.5)
    assert limits.members == {2, 3}
    assert limits.tracker_speed_cells_per_step == pytest.approx(1.2)
    assert (limits.width, limits.height, limits.capture_radius_cells) == (20, 12, 1.5)
    assert limits.target_reach_cells(-1.0) == pytest.approx(1.6)  # two steps, either order
    assert limits.on_map(-0.5, 3.0, margin_cells=1.0)
    assert not limits.on_map(20.0, 3.0)


def test_limits_must_be_positive(limits: FleetLimits) -> None:
    with pytest.raises(ValueError, match="positive"):
        dataclasses.replace(limits, tick_s=0.0)


def test_a_token_bucket_refills_with_time_and_never_backwards() -> None:
    bucket = TokenBucket(capacity=2, rate_per_s=1.0)
    assert [bucket.take(10.0) for _ in range(3)] == [True, True, False]
    assert not bucket.take(5.0)  # time going back refills nothing
    assert bucket.take(11.0)
    assert not bucket.take(11.0)
