"""What one pursuer tick decides, and the two services its behaviour tree asks for.

``Decision`` is the output of ``Pursuer.tick``: the polyline to fly plus typed fields saying how
it came about (who caught the target, where the path came from, how the goal was chosen, what
the tree did). ``GoalSource`` and ``PathSource`` are what the tree's leaves call: the pursuer
hands them objects implementing these, so the behaviour package never imports the pursuer.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal, Protocol

from companion.core.geometry import Point
from companion.core.grid import Cell
from companion.core.mission import AreaKind
from companion.core.observation import Observation
from companion.core.planning.base import Budget, Plan, PlanStatus
from companion.core.vtbt import VtAssignment

__all__ = [
    "Decision",
    "GoalChoice",
    "GoalNotes",
    "GoalSource",
    "PathFrom",
    "PathSource",
    "PlanAttempt",
    "Role",
    "TickTrace",
    "VtSource",
]

#: ``main`` chases the target itself, ``support`` flies to a virtual target, ``solo`` has no
#: VTB-T partner (VTB-T off, or no peer known).
Role = Literal["main", "support", "solo"]


class VtSource(enum.StrEnum):
    """Which VTB-T assignment a support tracker's virtual target came from."""

    #: Not a support tracker this tick: no virtual target.
    NONE = "none"
    #: This tracker's own assignment (none received, or the received one unusable).
    OWN = "own"
    #: The fresh assignment the main hunter published.
    RECEIVED = "received"


class PathFrom(enum.StrEnum):
    """Where a decision's path comes from."""

    #: The planner run of this tick finished with a path.
    NEW = "new"
    #: The rest of the previous path (planner unfinished or failed, target lost).
    KEPT = "kept"
    #: No path: hold position.
    HOLD = "hold"


@dataclass(frozen=True, slots=True)
class GoalNotes:
    """How a goal was chosen.

    Attributes:
        main: the main hunter elected this tick (VTB-T with peers only).
        term: the step of the election that made ``main`` the main hunter.
        lead_steps: how many steps ahead of the target the aim is (``prediction`` only).
        vt_source: where a support tracker's virtual target came from.
        vt_received_from: the main hunter whose received assignment gave the virtual target.
        virtual_target: a support tracker's virtual target cell, before it is moved onto a
            free cell.
        prediction: how far the target's predicted track was trusted (``intercept`` only:
            ``good``, or ``turning``/``slowed`` for a pure-pursuit fallback).
    """

    main: int | None = None
    term: int | None = None
    lead_steps: int | None = None
    vt_source: VtSource = VtSource.NONE
    vt_received_from: int | None = None
    virtual_target: Cell | None = None
    prediction: str | None = None


@dataclass(frozen=True, slots=True)
class GoalChoice:
    """What the get-target-position action decided this tick.

    Attributes:
        goal: the cell to plan to (free in the belief).
        role: this tracker's role.
        vt_assignment: the VTB-T assignment this tracker computed, set only for the main hunter
            (it is the one that publishes it).
        notes: how the goal was chosen.
    """

    goal: Cell
    role: Role
    vt_assignment: VtAssignment | None = None
    notes: GoalNotes = GoalNotes()


@dataclass(frozen=True, slots=True)
class PlanAttempt:
    """One planner call made by a planner action during a tick."""

    node: str
    planner: str
    plan: Plan


@dataclass(frozen=True, slots=True)
class TickTrace:
    """What the tick did, for logs and tests.

    Attributes:
        own_cell: the cell of the own position.
        start_cell: the cell the planners started from (``own_cell`` moved onto a free cell).
        sensed_new: how many cells this tick's sensing changed in the belief.
        bt_status: the tree root's status (``SUCCESS``, ``FAILURE``, ``RUNNING``).
        attempts: the planner calls of this tick, in order.
        feedback: feedback messages of the nodes ticked this time (node name → message).
        target_cell: the cell of the target estimate, None without one.
        target_area: the area kind of the target's column, None without a target or off the map.
    """

    own_cell: Cell
    start_cell: Cell
    sensed_new: int
    bt_status: str
    attempts: tuple[PlanAttempt, ...] = ()
    feedback: Mapping[str, str] = field(default_factory=dict)
    target_cell: Cell | None = None
    target_area: AreaKind | None = None


@dataclass(frozen=True, slots=True)
class Decision:
    """What the vehicle should do next.

    Attributes:
        waypoints: the polyline to fly next, points in cells: the centres of the path's cells
            after the current one (the first is the next cell's centre). When holding, one point:
            the own position (moved onto the map if it was off it).
        path: the cells of the path being flown, from the current cell.
        role: this tracker's role.
        goal: the cell planned to this tick (target or virtual target), None if none.
        planner: the planner the tree ran this tick (the last one, after a Straight fallback),
            None if none ran. ``plan_status``/``expansions``/``bound`` describe that run;
            ``path_from`` says whether ``path`` is its result or the kept one.
        plan_status: the status of that planner run.
        expansions: states expanded this tick, over all planner runs.
        bound: the suboptimality bound of that run's plan (None if no planner ran).
        caught_by: the tracker within the capture radius of the target, None if none.
        in_area: the target was observed on the map.
        vt_assignment: the VTB-T assignment, set when this tracker is the main hunter.
        path_from: whether ``path`` is new, kept from the previous tick, or a hold.
        goal_notes: how the goal was chosen (empty when no goal was chosen).
        trace: what the tick did (cells, sensing, planner attempts, tree status, messages).
    """

    waypoints: tuple[Point, ...]
    path: tuple[Cell, ...]
    role: Role
    goal: Cell | None
    planner: str | None
    plan_status: PlanStatus | None
    expansions: int
    bound: float | None
    caught_by: int | None
    in_area: bool
    vt_assignment: VtAssignment | None
    path_from: PathFrom
    goal_notes: GoalNotes
    trace: TickTrace

    @property
    def caught(self) -> bool:
        """The target is within the capture radius of this or another tracker."""
        return self.caught_by is not None


class PathSource(Protocol):
    """A planner as the tree sees it: a name and one bounded replan per call.

    The pursuer's planner slots implement it; they also deliver the belief changes the planner
    has not seen yet, so a leaf never needs to know about sensing.
    """

    @property
    def name(self) -> str:
        """Registry name of the planner (``straight``, ``iara``, ``mtdstar``, ``astar``)."""
        ...

    def replan(self, start: Cell, goal: Cell, budget: Budget) -> Plan:
        """Plan from start to goal on the current belief within the budget."""
        ...


class GoalSource(Protocol):
    """The goal and role decision as the tree sees it (target or VTB-T virtual target)."""

    def choose_goal(self, observation: Observation) -> GoalChoice:
        """The goal for an observation with a target; may raise (the leaf reports a failure)."""
        ...
