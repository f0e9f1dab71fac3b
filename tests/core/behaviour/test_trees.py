"""The BT-OPP and OPP trees ticked with scripted planners: statuses, fallback, rendering."""

from __future__ import annotations

import math

import py_trees
import pytest
from py_trees.common import Access, Status

from companion.core.behaviour import create_bt_opp_tree, create_opp_tree, keys, render_tree
from companion.core.behaviour.trees import TreeContext
from companion.core.decision import GoalChoice, GoalSource, PlanAttempt
from companion.core.grid import Cell
from companion.core.mission import AreaKind
from companion.core.observation import Observation, PeerObs, TargetObs, VehicleObs
from companion.core.planning.base import Budget, Plan, PlanStatus

AREAS: tuple[AreaKind, ...] = ("open",) * 10 + ("known",) * 10 + ("unknown",) * 10


class Scripted:
    """A PathSource returning a fixed status (a one-step path to the goal when OK)."""

    def __init__(self, name: str, status: PlanStatus = PlanStatus.OK) -> None:
        self._name = name
        self.status = status
        self.calls: list[tuple[Cell, Cell]] = []

    @property
    def name(self) -> str:
        return self._name

    def replan(self, start: Cell, goal: Cell, budget: Budget) -> Plan:
        self.calls.append((start, goal))
        ok = self.status is PlanStatus.OK
        return Plan(self.status, (start, goal) if ok else (), 1 if ok else None, 3, 1.0, self._name)


def area_at(x: int) -> AreaKind | None:
    return AREAS[x] if 0 <= x < len(AREAS) else None


class TargetCellGoals:
    """A GoalSource aiming at the target's cell, solo."""

    def choose_goal(self, observation: Observation) -> GoalChoice:
        assert observation.target is not None
        return GoalChoice(
            goal=(math.floor(observation.target.x), math.floor(observation.target.y)), role="solo"
        )


class BrokenGoals:
    """A GoalSource that always raises."""

    def choose_goal(self, observation: Observation) -> GoalChoice:
        raise RuntimeError("no goal today")


def context(goals: GoalSource | None = None) -> TreeContext:
    return TreeContext(
        namespace="/test",
        width=30,
        height=10,
        capture_radius_cells=1.0,
        area_at=area_at,
        goals=TargetCellGoals() if goals is None else goals,
        budget=Budget(max_expansions=100),
    )


def blackboard_for(
    target: tuple[float, float] | None, own: tuple[float, float] = (1.5, 5.5)
) -> py_trees.blackboard.Client:
    client = py_trees.blackboard.Client(name="test", namespace="/test")
    for key in keys.PER_TICK_KEYS:
        client.register_key(key, access=Access.WRITE)
    client.set(
        keys.OBSERVATION,
        Observation(
            step=0,
            time_s=0.0,
            own=VehicleObs(2, *own),
            target=None if target is None else TargetObs(*target),
            peers=(PeerObs(3, 0.5, 0.5),),
        ),
    )
    client.set(keys.START, (math.floor(own[0]), math.floor(own[1])))
    client.set(keys.GOAL, None)
    client.set(keys.GOAL_CHOICE, None)
    client.set(keys.PLAN_ATTEMPTS, ())
    client.set(keys.CAUGHT_BY, None)
    return client


def planners(**statuses: PlanStatus) -> dict[str, Scripted]:
    return {
        name: Scripted(name, statuses.get(name, PlanStatus.OK))
        for name in ("straight", "iara", "mtdstar")
    }


def bt_opp(
    sources: dict[str, Scripted], ctx: TreeContext | None = None
) -> py_trees.trees.BehaviourTree:
    return create_bt_opp_tree(
        ctx or context(),
        open_planner=sources["straight"],
        known_planner=sources["iara"],
        unknown_planner=sources["mtdstar"],
    )


@pytest.mark.parametrize(
    ("target", "called"),
    [
        pytest.param((5.5, 5.5), "straight", id="open"),
        pytest.param((15.5, 5.5), "iara", id="known"),
        pytest.param((25.5, 5.5), "mtdstar", id="unknown"),
    ],
)
def test_area_selects_the_planner(target: tuple[float, float], called: str) -> None:
    sources = planners()
    tree = bt_opp(sources)
    client = blackboard_for(target)
    tree.tick()
    assert tree.root.status is Status.SUCCESS
    assert {n: len(s.calls) for n, s in sources.items()} == {n: int(n == called) for n in sources}
    attempts: tuple[PlanAttempt, ...] = client.get(keys.PLAN_ATTEMPTS)
    assert [a.planner for a in attempts] == [called]
    assert client.get(keys.GOAL) == (math.floor(target[0]), 5)


def test_straight_failure_falls_back_to_the_known_planner() -> None:
    sources = planners(straight=PlanStatus.NO_PATH)
    tree = bt_opp(sources)
    client = blackboard_for((5.5, 5.5))
    tree.tick()
    assert tree.root.status is Status.SUCCESS
    assert [a.planner for a in client.get(keys.PLAN_ATTEMPTS)] == ["straight", "iara"]


@pytest.mark.parametrize(
    ("status", "tree_status"),
    [
        pytest.param(PlanStatus.BUDGET_EXHAUSTED, Status.RUNNING, id="unfinished-is-running"),
        pytest.param(PlanStatus.NO_PATH, Status.FAILURE, id="no-path-is-failure"),
    ],
)
def test_plan_status_maps_to_behaviour_status(status: PlanStatus, tree_status: Status) -> None:
    sources = planners(iara=status)
    tree = bt_opp(sources)
    blackboard_for((15.5, 5.5))
    tree.tick()
    assert tree.root.status is tree_status


@pytest.mark.parametrize(
    ("own", "target", "root_status", "caught_by"),
    [
        pytest.param((15.0, 5.0), (15.5, 5.5), Status.SUCCESS, 2, id="caught-by-self"),
        pytest.param((1.5, 5.5), (1.0, 0.9), Status.SUCCESS, 3, id="caught-by-peer"),
        pytest.param((1.5, 5.5), None, Status.FAILURE, None, id="target-unseen"),
        pytest.param((1.5, 5.5), (30.5, 5.5), Status.FAILURE, None, id="target-off-map"),
    ],
)
def test_caught_and_out_of_area_do_not_plan(
    own: tuple[float, float],
    target: tuple[float, float] | None,
    root_status: Status,
    caught_by: int | None,
) -> None:
    sources = planners()
    tree = bt_opp(sources)
    client = blackboard_for(target, own)
    tree.tick()
    assert tree.root.status is root_status
    assert client.get(keys.CAUGHT_BY) == caught_by
    assert all(not s.calls for s in sources.values())


def test_a_raising_goal_selector_is_a_failure_with_feedback() -> None:
    tree = bt_opp(planners(), context(BrokenGoals()))
    blackboard_for((5.5, 5.5))
    tree.tick()
    assert tree.root.status is Status.FAILURE
    leaf = next(n for n in tree.root.iterate() if n.name == "Get target position")
    assert leaf.feedback_message == "error: RuntimeError: no goal today"


@pytest.mark.parametrize(
    "target",
    [pytest.param((5.5, 5.5), id="open"), pytest.param((15.5, 5.5), id="known")],
)
def test_opp_uses_its_single_planner_everywhere(target: tuple[float, float]) -> None:
    planner = Scripted("mtdstar")
    tree = create_opp_tree(context(), planner=planner)
    blackboard_for(target)
    tree.tick()
    assert tree.root.status is Status.SUCCESS
    assert len(planner.calls) == 1


def test_ticking_twice_re_evaluates_from_the_root() -> None:
    sources = planners()
    tree = bt_opp(sources)
    client = blackboard_for((5.5, 5.5))
    tree.tick()
    client.set(keys.OBSERVATION, Observation(0, 0.0, VehicleObs(2, 1.5, 5.5), TargetObs(25.5, 5.5)))
    client.set(keys.PLAN_ATTEMPTS, ())
    tree.tick()
    assert [len(s.calls) for s in sources.values()] == [1, 0, 1]


@pytest.mark.parametrize(
    ("method", "names"),
    [
        pytest.param(
            "bt-opp",
            [
                "BT-OPP",
                "Target caught?",
                "Chase",
                "Target in area?",
                "Get target position",
                "Plan by target area",
                "Target in open area?",
                "Straight",
                "I-ARA* (fallback)",
                "Target in known area?",
                "I-ARA*",
                "Target in unknown area?",
                "MT-D* Lite",
            ],
            id="bt-opp",
        ),
        pytest.param(
            "opp",
            [
                "OPP",
                "Target caught?",
                "Chase",
                "Target in area?",
                "Get target position",
                "MT-D* Lite",
            ],
            id="opp",
        ),
    ],
)
def test_render_tree_names_every_node(method: str, names: list[str]) -> None:
    sources = planners()
    tree = (
        bt_opp(sources)
        if method == "bt-opp"
        else create_opp_tree(context(), planner=sources["mtdstar"])
    )
    text = render_tree(tree)
    for name in names:
        assert name in text
    if method == "opp":
        assert "Straight" not in text
    assert render_tree(tree.root) == text


def test_render_tree_with_status_shows_feedback() -> None:
    tree = bt_opp(planners())
    blackboard_for((5.5, 5.5))
    tree.tick()
    assert "target area: open" in render_tree(tree, show_status=True)
