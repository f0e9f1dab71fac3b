"""Grid planners behind one protocol (``base.Planner``) and the registry of their names.

``PLANNERS`` maps each registry name to a factory ``factory(grid, **options) -> Planner``;
``make_planner`` is the checked way to build one by name (mission files name planners).
"""

from __future__ import annotations

import inspect
from typing import Any

from companion.core.grid import Grid
from companion.core.planning.astar import AStar, make_astar
from companion.core.planning.base import (
    UNLIMITED,
    Budget,
    Plan,
    Planner,
    PlannerFactory,
    PlanStatus,
)
from companion.core.planning.iara_star import IARAStar, make_iara
from companion.core.planning.mtdstar_lite import MTDStarLite, make_mtdstar
from companion.core.planning.straight import Straight, make_straight

PLANNERS: dict[str, PlannerFactory] = {
    "astar": make_astar,
    "mtdstar": make_mtdstar,
    "iara": make_iara,
    "straight": make_straight,
}


def make_planner(name: str, grid: Grid, **options: Any) -> Planner:
    """Build the planner registered as ``name`` on ``grid``.

    Args:
        name: a key of ``PLANNERS``.
        grid: the (belief) grid the planner plans on; the planner keeps a reference to it.
        **options: planner options (e.g. I-ARA*'s ``epsilon_start`` and ``epsilon_step``).

    Raises:
        ValueError: ``name`` is not registered (the message lists the valid names), or an option
            is not valid for that planner.
    """
    try:
        factory = PLANNERS[name]
    except KeyError:
        valid = ", ".join(sorted(PLANNERS))
        raise ValueError(f"unknown planner {name!r}; valid names: {valid}") from None
    try:
        # Bind first, so a TypeError raised inside a planner is not mistaken for a bad option.
        inspect.signature(factory).bind(grid, **options)
    except TypeError as error:
        raise ValueError(f"bad options for planner {name!r}: {error}") from None
    return factory(grid, **options)


__all__ = [
    "PLANNERS",
    "UNLIMITED",
    "AStar",
    "Budget",
    "IARAStar",
    "MTDStarLite",
    "Plan",
    "PlanStatus",
    "Planner",
    "PlannerFactory",
    "Straight",
    "make_planner",
]
