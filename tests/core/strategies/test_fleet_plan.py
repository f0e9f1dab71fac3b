"""The fleet's plan: cut-off candidates beside the track, and support slots whose ways keep
clear of the main hunter's."""

from __future__ import annotations

import pytest

from companion.core.geometry import Point
from companion.core.grid import Grid
from companion.core.strategies.arrival import ArrivalTimes
from companion.core.strategies.fleet_plan import Meeting, cut_off_points, support_slots
from companion.core.strategies.target_prediction import PredictedTrack, Quality

SPEED = 1.5
#: The separation guard's yield distance at this speed (1-cell separation, as in the benchmark).
PASSING_CELLS = 1.0 + 0.5 + 0.5 * SPEED * 1.5
MAIN_START: Point = (5.5, 20.5)
MAIN_MEETING: Point = (20.5, 20.5)
#: A cut-off point the support's way to converges on the main hunter's way in.
CONVERGING: Point = (30.5, 21.5)
#: One whose way leads away from it, a little longer.
DIVERGING: Point = (30.5, 30.5)
#: One straight ahead of a support that flies beside the main hunter and stays as close.
PARALLEL: Point = (30.5, 22.5)


def test_each_level_offers_the_track_and_one_and_two_spacings_either_side() -> None:
    points = tuple((10.5 + k, 20.5) for k in range(30))
    track = PredictedTrack(points, (1.0, 0.0), Quality.GOOD)
    candidates = cut_off_points(track, 5, 3.0, 1)
    assert {k for _, k in candidates} == {8}
    assert sorted(p[1] for p, _ in candidates) == [14.5, 17.5, 20.5, 23.5, 26.5]


def slot(support_start: Point, candidates: list[Point], passing_cells: float) -> Point:
    grid = Grid(60, 40)
    arrivals = {
        2: ArrivalTimes(grid, MAIN_START, SPEED),
        3: ArrivalTimes(grid, support_start, SPEED),
    }
    meetings = {3: Meeting(support_start, 0, 99.0, in_time=False)}
    slots = support_slots(
        grid,
        arrivals,
        [3],
        [(p, 16) for p in candidates],
        meetings,
        (MAIN_START, MAIN_MEETING),
        2.4,
        passing_cells,
    )
    return slots[3][0]


@pytest.mark.parametrize(
    ("passing_cells", "expected"),
    [
        pytest.param(0.0, CONVERGING, id="no-passing-rule-the-nearest"),
        pytest.param(PASSING_CELLS, DIVERGING, id="clear-of-the-main-hunter"),
    ],
)
def test_a_support_whose_way_closes_in_on_the_main_hunter_takes_another_slot(
    passing_cells: float, expected: Point
) -> None:
    # Four cells beside the main hunter, the support's way to CONVERGING ends about two cells
    # from the main hunter's meeting point as it gets there: the guard would make one give way.
    assert slot((5.5, 24.5), [CONVERGING, DIVERGING], passing_cells) == expected


def test_a_support_already_close_may_stay_as_close() -> None:
    # Two cells beside the main hunter and flying parallel: the guard does not hold it back,
    # so neither does the plan.
    assert slot((5.5, 22.5), [PARALLEL, DIVERGING], PASSING_CELLS) == PARALLEL
