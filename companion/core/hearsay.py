"""Obstacle cells the belief holds on a peer's word, and the rules that keep them in check.

A tracker's belief grid blocks three kinds of cells: the mission's known obstacles, the cells
its own range sensor found, and cells peers reported (hearsay). Only hearsay can be wrong on
purpose, so the ledger remembers which blocked cells are hearsay and applies two rules:

* **Sensed free wins over hearsay.** A hearsay cell our own sensor later sees free is unblocked,
  and a cell we have seen free is never blocked on a peer's word again. Our own sensor seeing
  a cell blocked makes it our evidence (no longer hearsay).
* **Reports alone never cut us off from the target.** Each reporter's batch is applied in turn;
  a batch after which no path joins our start cell to the target's cell, when one did before,
  is refused whole (``disconnects``). A wall that really is there is sensed by our own sensor
  when we reach it, and own evidence is never refused.

The rule is a connectivity check rather than hearsay as a soft cost because every planner
plans on a binary grid (incremental repair is keyed on blocked/free flips); a cost layer would
change all four planners and the lockstep results, where a refused batch only skips a flip.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence

from companion.core.grid import Cell, Grid, connected
from companion.core.observation import ReportedCells

__all__ = ["HearsayLedger"]


class HearsayLedger:
    """The hearsay cells of one belief grid.

    Args:
        belief: the pursuer's belief grid (changed in place).

    Attributes:
        hearsay: blocked cells that only peers reported.
        seen_free: cells our own sensor saw free.
        drops: reported cells not applied, by reason: ``seen_free``, ``own_cell``,
            ``disconnects``.
    """

    def __init__(self, belief: Grid) -> None:
        self._belief = belief
        self.hearsay: set[Cell] = set()
        self.seen_free: set[Cell] = set()
        self.drops: Counter[str] = Counter()

    def own_blocked(self, cells: Iterable[Cell]) -> None:
        """Our sensor found these cells blocked (the caller blocks them): our evidence now."""
        for cell in cells:
            self.hearsay.discard(cell)
            self.seen_free.discard(cell)

    def own_free(self, cells: Iterable[Cell]) -> list[Cell]:
        """Our sensor saw these cells free; returns the hearsay cells it unblocked."""
        cleared: list[Cell] = []
        belief, seen_free, hearsay = self._belief, self.seen_free, self.hearsay
        width, height = belief.width, belief.height
        for cell in cells:
            if not (0 <= cell[0] < width and 0 <= cell[1] < height):
                continue
            seen_free.add(cell)
            if cell in hearsay:
                hearsay.discard(cell)
                cleared.extend(belief.set_blocked((cell,), blocked=False))
        return cleared

    def apply_reports(
        self, reports: Sequence[ReportedCells], own_cell: Cell, start: Cell, target: Cell | None
    ) -> list[Cell]:
        """Block the reported cells that pass the rules; returns the cells newly blocked.

        Args:
            reports: the batches, applied in reporter order.
            own_cell: the cell we are in (free, whatever anyone says).
            start: the cell our planners start from.
            target: the target's cell moved onto a free cell, None when there is no target (the
                connectivity rule then has nothing to protect).
        """
        belief = self._belief
        changed: list[Cell] = []
        reachable: bool | None = None  # before any report of this call; found when needed
        for report in sorted(reports, key=lambda r: r.reporter):
            batch: list[Cell] = []
            for cell in report.cells:
                if not belief.in_bounds(cell) or belief.is_blocked(cell):
                    continue
                if cell == own_cell:
                    self.drops["own_cell"] += 1
                elif cell in self.seen_free:
                    self.drops["seen_free"] += 1
                else:
                    batch.append(cell)
            if not batch:
                continue
            if reachable is None:
                reachable = target is not None and connected(belief, start, target)
            newly = belief.set_blocked(batch)
            if reachable and target is not None and not connected(belief, start, target):
                belief.set_blocked(newly, blocked=False)
                self.drops["disconnects"] += len(newly)
                continue
            self.hearsay.update(newly)
            changed.extend(newly)
        return changed
