"""Tree factories for BT-OPP (paper Fig. 2) and the OPP baseline (§5.1), and ``render_tree``.

BT-OPP::

    [?] BT-OPP                                  selector: caught ends the chase
        (Target caught?)
        [→] Chase                               sequence
            (Target in area?)
            <Get target position>
            [?] Plan by target area             selector over the target's area
                [→] Open area
                    (Target in open area?)
                    [?] Straight, else known planner
                        <Straight>
                        <I-ARA* (fallback)>     Straight fails when a known obstacle is in the way
                [→] Known area
                    (Target in known area?)
                    <I-ARA*>
                [→] Unknown area
                    (Target in unknown area?)
                    <MT-D* Lite>

OPP has the same shape with a single planner action (MT-D* Lite everywhere) in place of the
area selector. All composites are memoryless, so every tick re-evaluates from the root: the tree
reacts at once to a caught target or an area change.

The planner is chosen by the *target's* area, as in the paper: the tracker plans toward where
the target is, and the area there says what is known about the obstacles near the goal. The
tracker's own area does not enter; the Straight fallback covers the case the paper glosses over
(target in the open area, but a known obstacle between it and the tracker).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import py_trees

from companion.core.behaviour.leaves import (
    GetTargetPosition,
    PlanPath,
    TargetCaught,
    TargetInArea,
    TargetInAreaKind,
)
from companion.core.decision import GoalSource, PathSource
from companion.core.mission import AreaKind
from companion.core.planning.base import Budget

#: How planners are named in the tree (registry name → node name).
PLANNER_NODE_NAMES: Mapping[str, str] = {
    "straight": "Straight",
    "iara": "I-ARA*",
    "mtdstar": "MT-D* Lite",
    "astar": "A*",
}


def planner_node_name(planner: str) -> str:
    """The display name of a planner's action node (the registry name if it has none)."""
    return PLANNER_NODE_NAMES.get(planner, planner)


@dataclass(frozen=True, slots=True)
class TreeContext:
    """What every pursuit tree needs from its pursuer.

    Attributes:
        namespace: the pursuer's blackboard namespace (``keys.namespace_for``).
        width: map width in cells.
        height: map height in cells.
        capture_radius_cells: distance at which the target counts as caught.
        peer_captures: whether a peer within the radius (by our view of it) ends the chase too.
        area_at: area kind of a column (None off the map).
        goals: the goal/role decision (target or VTB-T virtual target).
        budget: the planning budget of one planner call.
    """

    namespace: str
    width: int
    height: int
    capture_radius_cells: float
    area_at: Callable[[int], AreaKind | None]
    goals: GoalSource
    budget: Budget
    peer_captures: bool = True


def _chase_root(
    name: str, context: TreeContext, planning: py_trees.behaviour.Behaviour
) -> py_trees.trees.BehaviourTree:
    chase = py_trees.composites.Sequence(
        name="Chase",
        memory=False,
        children=[
            TargetInArea(context.namespace, context.width, context.height),
            GetTargetPosition(context.namespace, context.goals),
            planning,
        ],
    )
    root = py_trees.composites.Selector(
        name=name,
        memory=False,
        children=[
            TargetCaught(
                context.namespace, context.capture_radius_cells, count_peers=context.peer_captures
            ),
            chase,
        ],
    )
    return py_trees.trees.BehaviourTree(root)


def _plan_action(context: TreeContext, source: PathSource, suffix: str = "") -> PlanPath:
    return PlanPath(
        planner_node_name(source.name) + suffix, context.namespace, source, context.budget
    )


def create_bt_opp_tree(
    context: TreeContext,
    *,
    open_planner: PathSource,
    known_planner: PathSource,
    unknown_planner: PathSource,
) -> py_trees.trees.BehaviourTree:
    """The BT-OPP tree of paper Fig. 2.

    Args:
        context: the pursuer's namespace, map size, capture radius, area lookup, goal selector
            and budget.
        open_planner: planner for a target in the open area (Straight by default).
        known_planner: planner for the known area (I-ARA*); also Straight's fallback.
        unknown_planner: planner for the unknown area (MT-D* Lite).

    Returns:
        A tree ready to tick (its behaviours need no ``setup``).
    """
    open_branch = py_trees.composites.Sequence(
        name="Open area",
        memory=False,
        children=[
            TargetInAreaKind(context.namespace, "open", context.area_at),
            py_trees.composites.Selector(
                name=f"{planner_node_name(open_planner.name)}, else known planner",
                memory=False,
                children=[
                    _plan_action(context, open_planner),
                    _plan_action(context, known_planner, " (fallback)"),
                ],
            ),
        ],
    )
    known_branch = py_trees.composites.Sequence(
        name="Known area",
        memory=False,
        children=[
            TargetInAreaKind(context.namespace, "known", context.area_at),
            _plan_action(context, known_planner),
        ],
    )
    unknown_branch = py_trees.composites.Sequence(
        name="Unknown area",
        memory=False,
        children=[
            TargetInAreaKind(context.namespace, "unknown", context.area_at),
            _plan_action(context, unknown_planner),
        ],
    )
    by_area = py_trees.composites.Selector(
        name="Plan by target area",
        memory=False,
        children=[open_branch, known_branch, unknown_branch],
    )
    return _chase_root("BT-OPP", context, by_area)


def create_opp_tree(context: TreeContext, *, planner: PathSource) -> py_trees.trees.BehaviourTree:
    """The OPP baseline (paper §5.1): one planner (MT-D* Lite) whatever the area.

    Args:
        context: as for ``create_bt_opp_tree``.
        planner: the single planner.
    """
    return _chase_root("OPP", context, _plan_action(context, planner))


def render_tree(
    tree: py_trees.trees.BehaviourTree | py_trees.behaviour.Behaviour, *, show_status: bool = False
) -> str:
    """The tree as ASCII art (``py_trees.display.ascii_tree``), optionally with statuses.

    Args:
        tree: a tree or any subtree root.
        show_status: add each node's last status and feedback message.
    """
    root = tree.root if isinstance(tree, py_trees.trees.BehaviourTree) else tree
    text: str = py_trees.display.ascii_tree(root, show_status=show_status)
    return text
