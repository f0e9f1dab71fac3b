"""One planner instance as the tree sees it, plus the belief changes it has not been told about."""

from __future__ import annotations

from collections.abc import Iterable

from companion.core.grid import Cell
from companion.core.planning.base import Budget, Plan, Planner

__all__ = ["PlannerSlot"]


class PlannerSlot:
    """One planner instance plus the belief changes it has not been told about yet.

    Implements the tree's ``PathSource``. Changes are queued for every slot when they happen and
    handed over on the slot's next ``replan``, so a planner that sat idle while the target was in
    another area still repairs its search state before planning again.
    """

    def __init__(self, name: str, planner: Planner) -> None:
        self._name = name
        self.planner = planner
        self.pending: list[Cell] = []
        self.calls = 0

    @property
    def name(self) -> str:
        """Registry name of the planner."""
        return self._name

    def notify(self, changed_cells: Iterable[Cell]) -> None:
        """Queue cells whose blocked state changed."""
        self.pending.extend(changed_cells)

    def replan(self, start: Cell, goal: Cell, budget: Budget) -> Plan:
        """Replan, delivering the queued changes; on error reset the planner and re-raise."""
        changed = tuple(self.pending)
        self.pending.clear()
        self.calls += 1
        try:
            return self.planner.replan(start, goal, changed, budget)
        except Exception:
            # Its state may be half-updated; from scratch it reads the whole (current) grid.
            self.planner.reset()
            raise
