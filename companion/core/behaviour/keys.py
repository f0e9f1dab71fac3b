"""Blackboard key names of the pursuit trees, declared once.

Every pursuer gets its own namespace (``namespace_for``), because the py_trees blackboard is one
process-wide store and the lockstep simulator runs several pursuers in one process. The keys
below are relative to that namespace; each line says who writes the key and who reads it.
"""

from __future__ import annotations

import itertools

#: Observation of this tick. Written by the pursuer before the tick; read by every condition.
OBSERVATION = "observation"
#: Cell the planners start from (the own cell, moved onto the map / off an obstacle). Pursuer → planners.
START = "plan/start"
#: Goal cell of this tick (target or virtual target, free in the belief). Get-target-position → planners.
GOAL = "plan/goal"
#: The whole goal choice (goal, role, VTB-T assignment, notes). Get-target-position → pursuer.
GOAL_CHOICE = "chase/goal_choice"
#: Tuple of planner attempts made this tick, in order. Planner actions append; pursuer reads.
PLAN_ATTEMPTS = "plan/attempts"
#: Sysid of the tracker within the capture radius, or None. Target-caught condition → pursuer.
CAUGHT_BY = "chase/caught_by"

#: Keys the pursuer resets before every tick so nothing leaks from the previous one.
PER_TICK_KEYS = (OBSERVATION, START, GOAL, GOAL_CHOICE, PLAN_ATTEMPTS, CAUGHT_BY)

_serials = itertools.count(1)


def namespace_for(sysid: int) -> str:
    """A fresh blackboard namespace for one pursuer instance, e.g. ``/pursuer/2/1``.

    The serial keeps two instances with the same sysid (replays, determinism checks) apart; it
    only names storage and never influences a decision.
    """
    return f"/pursuer/{sysid}/{next(_serials)}"
