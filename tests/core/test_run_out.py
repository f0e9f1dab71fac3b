"""The run-out past a tracker's last waypoint: it flies on only where that is known free."""

from __future__ import annotations

import numpy as np
import pytest

from companion.core.geometry import Point
from companion.core.grid import Grid
from companion.core.known_free import KnownFree
from companion.core.mission_loader import load_mission, shipped_missions_dir
from companion.core.run_out import RunOut

#: The default acceleration (3 m/s^2) from the goal's speed (5 m/s), 5 m cells: 25/6 m.
DEFAULT_RUN_OUT_CELLS = 25 / 6 / 5


@pytest.fixture
def known() -> KnownFree:
    """A 10 x 6 map known free but for column 7 (never seen) and cell (4, 4) (blocked)."""
    grid = Grid(10, 6, [(4, 4)])
    free = np.ones((6, 10), dtype=bool)
    free[:, 7] = False
    return KnownFree(grid, free)


@pytest.mark.parametrize(
    ("overrides", "cells"),
    [
        pytest.param({}, DEFAULT_RUN_OUT_CELLS, id="default-acceleration"),
        pytest.param({"acceleration_mps2": 6.0}, DEFAULT_RUN_OUT_CELLS / 2, id="harder-braking"),
        pytest.param({"acceleration_mps2": "unlimited"}, 0.0, id="unlimited-stops-dead"),
        pytest.param(
            {"speed_ratio": 0.5, "acceleration_mps2": 3.0}, DEFAULT_RUN_OUT_CELLS / 4, id="slower"
        ),
    ],
)
def test_the_run_out_is_the_braking_distance_from_the_meeting_speed(
    overrides: dict[str, object], cells: float
) -> None:
    mission = load_mission(shipped_missions_dir() / "open_3uav.toml").with_overrides(
        pursuers=overrides
    )
    assert RunOut.for_mission(mission).cells == pytest.approx(cells)


@pytest.mark.parametrize(
    ("own", "waypoints", "stops"),
    [
        pytest.param((1.5, 1.5), [(3.5, 1.5)], False, id="open-ahead-flies-on"),
        pytest.param((4.5, 1.5), [(6.5, 1.5)], True, id="unseen-cells-ahead"),
        pytest.param((1.5, 1.5), [(6.5, 1.5), (6.5, 2.5)], False, id="last-leg-turns-away"),
        pytest.param((4.5, 1.5), [(4.5, 3.5)], True, id="blocked-cell-ahead"),
        pytest.param((2.5, 1.5), [(2.5, 0.5)], True, id="off-the-map-ahead"),
        pytest.param((2.5, 2.5), [(2.5, 2.5)], True, id="a-hold-has-no-direction"),
        pytest.param((2.5, 2.5), [], False, id="nothing-to-fly"),
    ],
)
def test_a_tracker_stops_where_its_run_out_is_not_known_free(
    known: KnownFree, own: Point, waypoints: list[Point], stops: bool
) -> None:
    run_out = RunOut(DEFAULT_RUN_OUT_CELLS)
    assert run_out.stops(own, waypoints, known.corridor_clear) is stops


def test_without_a_run_out_nothing_stops(known: KnownFree) -> None:
    assert not RunOut(0.0).stops((4.5, 1.5), [(6.5, 1.5)], known.corridor_clear)
