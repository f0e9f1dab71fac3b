"""Which obstacle cells a peer may report: those its own sensor could have seen.

A report "``reporter`` found these cells blocked" is dated (``report_as_of_s``: arrival minus
transit) and judged against the reporter's own last state as this tracker holds it:

* the reporter must be a fleet member with a live state (``not_member``,
  ``reporter_not_live``), the report not from the future nor stale (``from_future``,
  ``stale``);
* a reporter sends one report a tick; at most ``RATE_PER_TICK`` on average and ``BURST`` back to
  back are looked at (``rate``), and a report longer than ``MAX_CELLS_PER_REPORT`` is refused
  whole (``too_many_cells``): one tick's scan of 72 rays finds at most 72 cells;
* each cell must be on the map (``off_map``) and its centre within the sensor range of the
  reporter's position, allowing for the reporter's flight between its state and the report plus
  the tick the scan spans (``out_of_range``);
* a reporter is believed about at most ``quota_cells`` distinct cells over the mission, by
  default a quarter of the map (``quota``): a real map is mostly free, and the trackers share
  the work of mapping it.

``drops`` counts refused reports by reason (a report none of whose cells passed counts as
``no_plausible_cell``); ``cell_drops`` counts the cells refused inside kept reports. The cells
kept are hearsay: the pursuer still overrules them (``companion.core.hearsay``).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

from companion.core.grid import Cell
from companion.core.plausibility.limits import DatedPoint, FleetLimits, TokenBucket
from companion.core.sensing import SECTORS

__all__ = ["BURST", "MAX_CELLS_PER_REPORT", "RATE_PER_TICK", "ObstacleReports", "ReportVerdict"]

#: Reports per tick a reporter may average (it sends one a tick).
RATE_PER_TICK = 2.0
#: Reports a reporter may send back to back.
BURST = 4.0
#: Cells one report may carry: four ticks of a full 72-ray scan.
MAX_CELLS_PER_REPORT = 4 * SECTORS
#: Half a cell's diagonal: a cell is in range when any of it may be.
_CELL_HALF_DIAGONAL = math.sqrt(0.5)


@dataclass(frozen=True, slots=True)
class ReportVerdict:
    """The cells of a report kept (sorted), and the report's reason (``plausible`` if any)."""

    cells: tuple[Cell, ...]
    reason: str

    @property
    def accepted(self) -> bool:
        """Whether any cell was kept."""
        return bool(self.cells)


class ObstacleReports:
    """The judge of peers' obstacle reports for one tracker.

    Args:
        limits: the mission's map, sensor range, speeds, fleet and staleness bound.
        own_sysid: this tracker (our own reports are not hearsay).
        quota_cells: distinct cells one reporter may be believed about; default a quarter of
            the map.

    Attributes:
        drops: refused reports by reason (see the module docstring).
        cell_drops: refused cells of kept reports by reason.
    """

    def __init__(
        self, limits: FleetLimits, own_sysid: int, *, quota_cells: int | None = None
    ) -> None:
        self._limits = limits
        self._own_sysid = own_sysid
        self._quota_cells = (
            quota_cells if quota_cells is not None else (limits.width * limits.height) // 4
        )
        self._buckets: dict[int, TokenBucket] = {}
        self._believed: dict[int, set[Cell]] = {}
        self.drops: Counter[str] = Counter()
        self.cell_drops: Counter[str] = Counter()

    def believed(self, reporter: int) -> frozenset[Cell]:
        """The cells ``reporter`` has been believed about."""
        return frozenset(self._believed.get(reporter, ()))

    def judge(
        self,
        reporter: int,
        cells: Sequence[Cell],
        report_as_of_s: float,
        now_s: float,
        reporter_state: DatedPoint | None,
    ) -> ReportVerdict:
        """Judge one report; returns the cells to hand the pursuer as ``reporter``'s hearsay.

        Args:
            reporter: the peer that sent it.
            cells: the cells it reports blocked.
            report_as_of_s: when the report was true (arrival minus transit).
            now_s: now.
            reporter_state: the reporter's last state as this tracker holds it, None if none.
        """
        limits = self._limits
        refused = self._refuse(reporter, cells, report_as_of_s, now_s)
        if refused is not None:
            return self._drop(refused)
        if reporter_state is None or now_s - reporter_state.as_of_s > limits.live_s:
            return self._drop("reporter_not_live")
        reach = (
            limits.sensor_range_cells
            + limits.slack_cells
            + _CELL_HALF_DIAGONAL
            + limits.tracker_reach_cells(
                abs(report_as_of_s - reporter_state.as_of_s) + limits.tick_s
            )
        )
        believed = self._believed.setdefault(reporter, set())
        kept: set[Cell] = set()
        new_cells = 0
        for cell in cells:
            x, y = cell
            if not (0 <= x < limits.width and 0 <= y < limits.height):
                self.cell_drops["off_map"] += 1
            elif math.hypot(x + 0.5 - reporter_state.x, y + 0.5 - reporter_state.y) > reach:
                self.cell_drops["out_of_range"] += 1
            elif cell in believed or cell in kept:
                kept.add(cell)
            elif len(believed) + new_cells >= self._quota_cells:
                self.cell_drops["quota"] += 1
            else:
                kept.add(cell)
                new_cells += 1
        if not kept:
            return self._drop("no_plausible_cell")
        believed |= kept
        return ReportVerdict(tuple(sorted(kept)), "plausible")

    def _drop(self, reason: str) -> ReportVerdict:
        self.drops[reason] += 1
        return ReportVerdict((), reason)

    def _refuse(
        self,
        reporter: int,
        cells: Sequence[Cell],
        report_as_of_s: float,
        now_s: float,
    ) -> str | None:
        limits = self._limits
        if reporter not in limits.members or reporter == self._own_sysid:
            return "not_member"
        if report_as_of_s > now_s:
            return "from_future"
        if now_s - report_as_of_s > limits.live_s:
            return "stale"
        bucket = self._buckets.get(reporter)
        if bucket is None:
            bucket = TokenBucket(BURST, RATE_PER_TICK / limits.tick_s)
            self._buckets[reporter] = bucket
        if not bucket.take(now_s):
            return "rate"
        if len(cells) > MAX_CELLS_PER_REPORT:
            return "too_many_cells"
        return None
