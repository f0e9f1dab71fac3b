"""Fleet limits of a small mission: trackers 2, 3, 4; target 1 cell/step; trackers 1.5."""

from __future__ import annotations

import pytest

from companion.core.plausibility.limits import FleetLimits


@pytest.fixture
def limits() -> FleetLimits:
    return FleetLimits(
        members=frozenset({2, 3, 4}),
        tick_s=1.0,
        target_speed_cells_per_step=1.0,
        tracker_speed_cells_per_step=1.5,
        capture_radius_cells=1.0,
        sensor_range_cells=6.0,
        live_s=3.0,
        width=40,
        height=20,
    )
