"""Condition and action behaviours of the pursuit trees (paper Fig. 2).

Leaves read the tick's observation from the blackboard and write what they decide back to it;
they hold references to their collaborators (a ``PathSource``, a ``GoalSource``) the way a
py_trees_ros action client holds its client. ``update()`` never raises: a failure is
``Status.FAILURE`` with a ``feedback_message``, so one broken collaborator ends a branch, never
the tick. Planning runs inside ``update()`` within the expansion/wall-clock budget the pursuer
passes in, so a tick stays bounded; a search that has not finished reports ``RUNNING`` and
continues on the next tick.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import py_trees
from py_trees.common import Access, Status

from companion.core.behaviour import keys
from companion.core.decision import GoalSource, PathSource, PlanAttempt
from companion.core.grid import Cell
from companion.core.mission import AreaKind
from companion.core.observation import Observation
from companion.core.planning.base import Budget, PlanStatus


class _Leaf(py_trees.behaviour.Behaviour):
    """A behaviour whose ``update`` turns any exception into FAILURE with a message."""

    def __init__(self, name: str, namespace: str) -> None:
        super().__init__(name=name)
        self.blackboard = self.attach_blackboard_client(name=name, namespace=namespace)

    def update(self) -> Status:
        """Run ``step`` and report an unexpected error as FAILURE instead of raising."""
        try:
            return self.step()
        except Exception as exc:  # the tree must keep ticking; the pursuer reports the message
            self.feedback_message = f"error: {type(exc).__name__}: {exc}"
            return Status.FAILURE

    def step(self) -> Status:
        """The behaviour's work; may raise."""
        raise NotImplementedError

    def _observation(self) -> Observation:
        observation: Observation = self.blackboard.get(keys.OBSERVATION)
        return observation


class TargetCaught(_Leaf):
    """Condition "target caught?": SUCCESS when any tracker is within the capture radius.

    Peers count too: the chase ends for everyone once one tracker has the target.
    Live, a peer's position is a few ticks old, so ``count_peers=False`` leaves a peer's capture
    to that peer's own announcement (the MQTT ``events`` topic) instead of a stale guess.
    """

    def __init__(
        self, namespace: str, capture_radius_cells: float, *, count_peers: bool = True
    ) -> None:
        super().__init__("Target caught?", namespace)
        self.capture_radius_cells = capture_radius_cells
        self.count_peers = count_peers
        self.blackboard.register_key(keys.OBSERVATION, access=Access.READ)
        self.blackboard.register_key(keys.CAUGHT_BY, access=Access.WRITE)

    def step(self) -> Status:
        """Compare every tracker's distance to the target with the capture radius."""
        observation = self._observation()
        target = observation.target
        if target is None:
            self.feedback_message = "target not observed"
            return Status.FAILURE
        trackers = [(observation.own.sysid, observation.own.x, observation.own.y)]
        if self.count_peers:
            trackers += sorted((p.sysid, p.x, p.y) for p in observation.peers)
        for sysid, x, y in trackers:
            if math.hypot(x - target.x, y - target.y) <= self.capture_radius_cells:
                self.blackboard.set(keys.CAUGHT_BY, sysid)
                self.feedback_message = f"caught by {sysid}"
                return Status.SUCCESS
        self.feedback_message = "not caught"
        return Status.FAILURE


class TargetInArea(_Leaf):
    """Condition "target in the area of interest?": observed and over the map."""

    def __init__(self, namespace: str, width: int, height: int) -> None:
        super().__init__("Target in area?", namespace)
        self.width = width
        self.height = height
        self.blackboard.register_key(keys.OBSERVATION, access=Access.READ)

    def step(self) -> Status:
        """SUCCESS when the target estimate lies on the map."""
        target = self._observation().target
        if target is None:
            self.feedback_message = "target not observed"
            return Status.FAILURE
        if not (0.0 <= target.x < self.width and 0.0 <= target.y < self.height):
            self.feedback_message = f"target at ({target.x:.1f}, {target.y:.1f}) is off the map"
            return Status.FAILURE
        self.feedback_message = "target on the map"
        return Status.SUCCESS


class GetTargetPosition(_Leaf):
    """Action "get target position": decide the goal (target or virtual target) and role."""

    def __init__(self, namespace: str, goals: GoalSource) -> None:
        super().__init__("Get target position", namespace)
        self.goals = goals
        self.blackboard.register_key(keys.OBSERVATION, access=Access.READ)
        self.blackboard.register_key(keys.GOAL, access=Access.WRITE)
        self.blackboard.register_key(keys.GOAL_CHOICE, access=Access.WRITE)

    def step(self) -> Status:
        """Write the goal cell and the whole choice to the blackboard."""
        choice = self.goals.choose_goal(self._observation())
        self.blackboard.set(keys.GOAL, choice.goal)
        self.blackboard.set(keys.GOAL_CHOICE, choice)
        self.feedback_message = f"{choice.role} → {choice.goal}"
        return Status.SUCCESS


class TargetInAreaKind(_Leaf):
    """Condition "is the target in an <open|known|unknown> area?" (the paper picks by the
    target's area, so the column of the target's position decides)."""

    def __init__(
        self, namespace: str, kind: AreaKind, area_at: Callable[[int], AreaKind | None]
    ) -> None:
        super().__init__(f"Target in {kind} area?", namespace)
        self.kind = kind
        self.area_at = area_at
        self.blackboard.register_key(keys.OBSERVATION, access=Access.READ)

    def step(self) -> Status:
        """SUCCESS when the area of the target's column is this leaf's kind."""
        target = self._observation().target
        if target is None:
            self.feedback_message = "target not observed"
            return Status.FAILURE
        area = self.area_at(math.floor(target.x))
        self.feedback_message = f"target area: {area}"
        return Status.SUCCESS if area == self.kind else Status.FAILURE


class PlanPath(_Leaf):
    """Action: run one planner from the start cell to the goal cell within the budget.

    SUCCESS with a complete path, RUNNING while the search is unfinished (the planner keeps its
    state and the pursuer keeps the previous path), FAILURE when there is no path (for Straight:
    a known obstacle on the segment, so a fallback sibling takes over).
    """

    def __init__(self, name: str, namespace: str, source: PathSource, budget: Budget) -> None:
        super().__init__(name, namespace)
        self.source = source
        self.budget = budget
        self.blackboard.register_key(keys.START, access=Access.READ)
        self.blackboard.register_key(keys.GOAL, access=Access.READ)
        self.blackboard.register_key(keys.PLAN_ATTEMPTS, access=Access.WRITE)

    def step(self) -> Status:
        """Plan, record the attempt, and map the plan status onto a behaviour status."""
        start: Cell = self.blackboard.get(keys.START)
        goal: Cell | None = self.blackboard.get(keys.GOAL)
        if goal is None:
            self.feedback_message = "no goal on the blackboard"
            return Status.FAILURE
        plan = self.source.replan(start, goal, self.budget)
        attempts: tuple[PlanAttempt, ...] = self.blackboard.get(keys.PLAN_ATTEMPTS)
        attempt = PlanAttempt(node=self.name, planner=self.source.name, plan=plan)
        self.blackboard.set(keys.PLAN_ATTEMPTS, (*attempts, attempt))
        self.feedback_message = f"{plan.status.value}, {plan.expansions} expansions"
        if plan.status is PlanStatus.OK and plan.path:
            return Status.SUCCESS
        if plan.status is PlanStatus.BUDGET_EXHAUSTED:
            return Status.RUNNING
        return Status.FAILURE
