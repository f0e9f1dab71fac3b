"""PursuitTree: per-tick keys reset, current feedback only, what the tick decided, release."""

from __future__ import annotations

import math

import py_trees

from companion.core.behaviour import create_opp_tree, keys
from companion.core.behaviour.runner import PursuitTree
from companion.core.behaviour.trees import TreeContext
from companion.core.decision import GoalChoice
from companion.core.grid import Cell
from companion.core.observation import Observation, TargetObs, VehicleObs
from companion.core.planning.base import Budget, Plan, PlanStatus

NAMESPACE = "/runner"


class OneStep:
    """A PathSource planning one step straight to the goal."""

    name = "mtdstar"

    def replan(self, start: Cell, goal: Cell, budget: Budget) -> Plan:
        return Plan(PlanStatus.OK, (start, goal), 1, 5, 1.0, self.name)


class TargetCell:
    """A GoalSource aiming at the target's cell."""

    def choose_goal(self, observation: Observation) -> GoalChoice:
        assert observation.target is not None
        target = observation.target
        return GoalChoice(goal=(math.floor(target.x), math.floor(target.y)), role="solo")


def pursuit_tree() -> PursuitTree:
    context = TreeContext(
        namespace=NAMESPACE,
        width=20,
        height=10,
        capture_radius_cells=1.0,
        area_at=lambda x: "unknown" if 0 <= x < 20 else None,
        goals=TargetCell(),
        budget=Budget(max_expansions=10),
    )
    return PursuitTree(create_opp_tree(context, planner=OneStep()), NAMESPACE)


def observe(target: tuple[float, float]) -> Observation:
    return Observation(step=0, time_s=0.0, own=VehicleObs(2, 1.5, 1.5), target=TargetObs(*target))


def test_a_chasing_tick_reports_the_choice_and_the_attempt() -> None:
    tree = pursuit_tree()
    ticked = tree.tick(observe((9.5, 4.5)), (1, 1))
    assert (ticked.caught_by, ticked.status) == (None, "SUCCESS")
    assert ticked.choice is not None
    assert ticked.choice.goal == (9, 4)
    assert [a.plan.path for a in ticked.attempts] == [((1, 1), (9, 4))]
    assert ticked.feedback["MT-D* Lite"] == "ok, 5 expansions"
    tree.close()


def test_nothing_leaks_from_the_previous_tick() -> None:
    tree = pursuit_tree()
    tree.tick(observe((9.5, 4.5)), (1, 1))
    caught = tree.tick(observe((1.6, 1.6)), (1, 1))
    assert (caught.caught_by, caught.choice, caught.attempts) == (2, None, ())
    assert "MT-D* Lite" not in caught.feedback  # not visited this tick
    assert caught.feedback["Target caught?"] == "caught by 2"
    tree.close()


def test_close_releases_the_keys_and_is_idempotent() -> None:
    tree = pursuit_tree()
    tree.tick(observe((9.5, 4.5)), (1, 1))
    storage = py_trees.blackboard.Blackboard.storage
    assert f"{NAMESPACE}/{keys.OBSERVATION}" in storage
    tree.close()
    tree.close()
    assert not any(key.startswith(NAMESPACE + "/") for key in storage)
