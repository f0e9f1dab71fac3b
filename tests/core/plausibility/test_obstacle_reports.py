"""Peers' obstacle reports: only cells the reporter could have sensed, at a bounded rate/count."""

from __future__ import annotations

import pytest

from companion.core.grid import Cell
from companion.core.plausibility.limits import DatedPoint, FleetLimits
from companion.core.plausibility.obstacle_reports import MAX_CELLS_PER_REPORT, ObstacleReports

NOW = 20.0
AT_10_10 = DatedPoint(10.0, 10.0, NOW)


@pytest.fixture
def reports(limits: FleetLimits) -> ObstacleReports:
    return ObstacleReports(limits, own_sysid=2)


@pytest.mark.parametrize(
    ("reporter", "cells", "as_of_s", "state", "reason"),
    [
        pytest.param(3, [(12, 10)], NOW, AT_10_10, "plausible", id="in-range"),
        pytest.param(99, [(12, 10)], NOW, AT_10_10, "not_member", id="not-a-tracker"),
        pytest.param(2, [(12, 10)], NOW, AT_10_10, "not_member", id="in-our-name"),
        pytest.param(3, [(12, 10)], NOW + 1, AT_10_10, "from_future", id="from-the-future"),
        pytest.param(3, [(12, 10)], NOW - 9, AT_10_10, "stale", id="stale"),
        pytest.param(3, [(12, 10)], NOW, None, "reporter_not_live", id="reporter-unknown"),
        pytest.param(3, [(12, 10)], NOW, DatedPoint(10, 10, NOW - 5), "reporter_not_live",
                     id="reporter-stale"),
        pytest.param(3, [(30, 10)], NOW, AT_10_10, "no_plausible_cell", id="out-of-range"),
        pytest.param(3, [(-1, 10), (99, 99)], NOW, AT_10_10, "no_plausible_cell", id="off-map"),
        pytest.param(3, [(12, 10)] * (MAX_CELLS_PER_REPORT + 1), NOW, AT_10_10,
                     "too_many_cells", id="too-long"),
    ],
)  # fmt: skip
def test_a_report_is_judged_against_the_reporters_own_state(
    reports: ObstacleReports,
    reporter: int,
    cells: list[Cell],
    as_of_s: float,
    state: DatedPoint | None,
    reason: str,
) -> None:
    verdict = reports.judge(reporter, cells, as_of_s, NOW, state)
    assert (verdict.accepted, verdict.reason) == (reason == "plausible", reason)
    assert reports.drops == ({} if verdict.accepted else {reason: 1})


def test_the_range_allows_for_the_reporters_flight_since_its_state(
    reports: ObstacleReports,
) -> None:
    # Range 6 + slack 1 + half diagonal 0.71 + (2 s state age + 1 tick) x 1.5 cells = 12.2.
    old_state = DatedPoint(10.0, 10.0, NOW - 2)
    verdict = reports.judge(3, [(21, 10), (23, 10), (-1, 0)], NOW, NOW, old_state)
    assert verdict.cells == ((21, 10),)
    assert reports.cell_drops == {"out_of_range": 1, "off_map": 1}


def test_a_reporter_is_believed_about_a_bounded_number_of_cells(limits: FleetLimits) -> None:
    reports = ObstacleReports(limits, own_sysid=2, quota_cells=3)
    first = reports.judge(3, [(10, 10), (11, 10)], NOW, NOW, AT_10_10)
    second = reports.judge(3, [(10, 10), (12, 10), (13, 10)], NOW + 1, NOW + 1, AT_10_10)
    assert first.cells == ((10, 10), (11, 10))
    assert second.cells == ((10, 10), (12, 10))  # a cell already believed costs nothing
    assert reports.cell_drops == {"quota": 1}
    assert len(reports.believed(3)) == 3
    assert reports.believed(4) == frozenset()


def test_a_flood_of_reports_is_cut_to_the_rate(reports: ObstacleReports) -> None:
    kept = 0
    for k in range(190):  # 190 reports in one second
        t = NOW + k / 190
        kept += reports.judge(3, [(11, 11)], t, t, AT_10_10).accepted
    assert kept <= 6  # burst of 4 plus 2 per tick
    assert reports.drops["rate"] == 190 - kept
