"""The planner protocol every planner implements, and the plan it returns.

A planner is built on the tracker's (belief) grid and keeps a reference to it. The caller owns the
grid: it flips cells (``Grid.apply_sensed``) and passes the cells that changed to the next
``replan`` call, so incremental planners can repair only what changed.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from companion.core.grid import Cell, Grid


class PlanStatus(enum.Enum):
    """Outcome of one ``replan`` call."""

    OK = "ok"
    NO_PATH = "no_path"
    BUDGET_EXHAUSTED = "budget_exhausted"


@dataclass(frozen=True, slots=True)
class Budget:
    """How much work one ``replan`` call may do.

    In the lockstep simulator the budget is a deterministic expansion count; live, it is a
    wall-clock allowance measured with an injected monotonic clock (the core never reads time).
    Either or both may be set; None means unlimited.
    """

    max_expansions: int | None = None
    time_s: float | None = None
    clock: Callable[[], float] | None = None

    def __post_init__(self) -> None:
        if self.max_expansions is not None and self.max_expansions < 1:
            raise ValueError(f"max_expansions must be >= 1, got {self.max_expansions}")
        if self.time_s is not None:
            if not math.isfinite(self.time_s) or self.time_s <= 0:
                raise ValueError(f"time_s must be a positive finite number, got {self.time_s}")
            if self.clock is None:
                raise ValueError("a time budget needs a clock")


UNLIMITED = Budget()


@dataclass(frozen=True, slots=True)
class Plan:
    """The result of one ``replan`` call.

    Attributes:
        status: ok, no_path, or budget_exhausted (the search is unfinished; the planner keeps its
            state so the next call continues the work).
        path: cells from start to goal inclusive; empty when there is none (yet).
        cost: integer cost of ``path`` in grid cost units, None when there is no path.
        expansions: states expanded by this call (including repair work the planner counts).
        bound: suboptimality bound, ``cost <= bound * optimal``; 1.0 for optimal planners,
            ``inf`` when nothing is guaranteed (e.g. Straight, or an unfinished search).
        planner: the registry name of the planner that produced it.
    """

    status: PlanStatus
    path: tuple[Cell, ...]
    cost: int | None
    expansions: int
    bound: float
    planner: str

    @property
    def ok(self) -> bool:
        """Whether the plan holds a complete path to the goal."""
        return self.status is PlanStatus.OK


class Planner(Protocol):
    """What every planner offers (see ``companion.core.planning.PLANNERS``)."""

    name: str
    grid: Grid

    def replan(
        self,
        start: Cell,
        goal: Cell,
        changed_cells: Sequence[Cell] = (),
        budget: Budget = UNLIMITED,
    ) -> Plan:
        """Plan from ``start`` to ``goal`` on the grid as it is now.

        Args:
            start: the tracker's cell (must be on the map).
            goal: the target's cell (must be on the map).
            changed_cells: cells whose blocked state changed since the previous call.
            budget: how much work this call may do.

        Raises:
            ValueError: start or goal lies off the map.
        """
        ...

    def reset(self) -> None:
        """Forget all search state (the next call plans from scratch)."""
        ...


PlannerFactory = Callable[..., Planner]
