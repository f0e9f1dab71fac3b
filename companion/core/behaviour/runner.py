"""One pursuer's tree with its blackboard: tick it on an observation, read back what it decided.

The pursuer never touches py_trees: it hands ``PursuitTree.tick`` the observation and the start
cell and gets a ``TreeTick`` back. The wrapper resets the per-tick blackboard keys first, so
nothing leaks from the previous tick, and collects the feedback of the nodes this tick visited,
so a message from an earlier tick is never reported as current.
"""

from __future__ import annotations

from dataclasses import dataclass

import py_trees
from py_trees.common import Access

from companion.core.behaviour import keys
from companion.core.behaviour.trees import render_tree
from companion.core.decision import GoalChoice, PlanAttempt
from companion.core.grid import Cell
from companion.core.observation import Observation

__all__ = ["PursuitTree", "TreeTick"]


@dataclass(frozen=True, slots=True)
class TreeTick:
    """What one tick of the tree decided.

    Attributes:
        caught_by: the tracker the target-caught condition found within the radius, or None.
        choice: the get-target-position action's goal choice, None if it did not run.
        attempts: the planner calls made, in order.
        status: the root's status (``SUCCESS``, ``FAILURE``, ``RUNNING``).
        feedback: feedback messages of the nodes ticked this time (node name → message).
    """

    caught_by: int | None
    choice: GoalChoice | None
    attempts: tuple[PlanAttempt, ...]
    status: str
    feedback: dict[str, str]


class PursuitTree:
    """A pursuit tree (``create_bt_opp_tree``/``create_opp_tree``) and its blackboard client.

    Args:
        tree: the tree, built in ``namespace``.
        namespace: the pursuer's blackboard namespace (``keys.namespace_for``).
    """

    def __init__(self, tree: py_trees.trees.BehaviourTree, namespace: str) -> None:
        self.tree = tree
        self.namespace = namespace
        self._snapshot = py_trees.visitors.SnapshotVisitor()
        tree.add_visitor(self._snapshot)
        self._blackboard = py_trees.blackboard.Client(
            name=f"Pursuer {namespace}", namespace=namespace
        )
        for key in keys.PER_TICK_KEYS:
            self._blackboard.register_key(key, access=Access.WRITE)
        self._closed = False

    def tick(self, observation: Observation, start: Cell) -> TreeTick:
        """Tick the tree once on an observation, planning from ``start``."""
        bb = self._blackboard
        bb.set(keys.OBSERVATION, observation)
        bb.set(keys.START, start)
        bb.set(keys.GOAL, None)
        bb.set(keys.GOAL_CHOICE, None)
        bb.set(keys.PLAN_ATTEMPTS, ())
        bb.set(keys.CAUGHT_BY, None)
        self.tree.tick()
        caught_by: int | None = bb.get(keys.CAUGHT_BY)
        choice: GoalChoice | None = bb.get(keys.GOAL_CHOICE)
        attempts: tuple[PlanAttempt, ...] = bb.get(keys.PLAN_ATTEMPTS)
        return TreeTick(
            caught_by=caught_by,
            choice=choice,
            attempts=attempts,
            status=self.tree.root.status.value,
            feedback=self._feedback(),
        )

    def render(self, *, show_status: bool = False) -> str:
        """The tree as ASCII art, optionally with each node's last status and message."""
        return render_tree(self.tree, show_status=show_status)

    def close(self) -> None:
        """Release the blackboard keys and clients (the blackboard is process-wide)."""
        if self._closed:
            return
        self._closed = True
        self._blackboard.unregister(clear=True)
        for node in self.tree.root.iterate():
            for client in node.blackboards:
                client.unregister(clear=True)

    def _feedback(self) -> dict[str, str]:
        visited = self._snapshot.visited
        out: dict[str, str] = {}
        for node in self.tree.root.iterate():
            if node.id in visited and node.feedback_message:
                out[node.name] = node.feedback_message
        return out
