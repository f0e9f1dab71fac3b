"""Pursuit strategies: how a tracker picks its goal cell each tick (``pursuers.strategy``).

``paper`` is the paper's chase (the main hunter aims at the target, the others at VTB-T virtual
targets: ``companion.core.goal_selection``); every other strategy is a ``GoalSource`` built here
from the mission, the tracker's sysid and its belief grid (``voronoi``: shrink the target's
Voronoi cell, ``companion.core.strategies.voronoi``). The behaviour tree only ever sees a
``GoalSource``, so a strategy changes where the planners are sent, never how they plan or fly.
"""

from __future__ import annotations

from collections.abc import Callable

from companion.core.decision import GoalSource
from companion.core.goal_selection import GoalSelector
from companion.core.grid import Grid
from companion.core.mission import Mission
from companion.core.strategies.intercept import InterceptStrategy
from companion.core.strategies.voronoi import VoronoiPursuit

__all__ = ["STRATEGIES", "StrategyFactory", "goal_source_for"]

#: Builds a strategy's goal source from the mission, the tracker's sysid and its belief grid
#: (the grid the pursuer senses into; the strategy must only read it).
StrategyFactory = Callable[[Mission, int, Grid], GoalSource]

#: Every selectable strategy by its ``pursuers.strategy`` name.
STRATEGIES: dict[str, StrategyFactory] = {
    "paper": GoalSelector,
    "intercept": InterceptStrategy,
    "voronoi": VoronoiPursuit,
}


def goal_source_for(mission: Mission, sysid: int, belief: Grid) -> GoalSource:
    """The goal source of ``mission``'s strategy for tracker ``sysid``."""
    return STRATEGIES[mission.pursuers.strategy](mission, sysid, belief)
