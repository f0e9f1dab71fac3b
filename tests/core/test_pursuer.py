"""Pursuer.tick: BT-OPP planner choice per area, OPP, keeping paths, sensing, VTB-T roles."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import py_trees
import pytest

from companion.core.decision import Decision, PathFrom, VtSource
from companion.core.grid import Cell, Grid
from companion.core.line_of_sight import segment_clear
from companion.core.mission import Mission, parse_mission_dict
from companion.core.observation import Observation, PeerObs, TargetObs, VehicleObs
from companion.core.planning import PLANNERS, make_planner
from companion.core.planning.base import UNLIMITED, Budget, Plan, PlanStatus
from companion.core.pursuer import Pursuer
from companion.core.vtbt import VtAssignment

# Map: open x 0..9, known x 10..19 with a wall at x=12 (y 2..9), unknown x 20..29 with a wall at
# x=25 (y 2..9, hidden). Rows y=0,1 and 10,11 are free, so the walls can be flown around.
KNOWN_WALL = [(12, y) for y in range(2, 10)]
HIDDEN_WALL = [(25, y) for y in range(2, 10)]


def make_mission(pursuers: dict[str, Any] | None = None, **planners: Any) -> Mission:
    pursuer_section: dict[str, Any] = {"count": 1, "sysids": [2], "starts": [[1, 6]], "vtbt": False}
    pursuer_section.update(pursuers or {})
    return parse_mission_dict(
        {
            "mission": {"name": "unit", "capture_radius_cells": 1.0},
            "map": {
                "width": 30,
                "height": 12,
                "areas": [
                    {"kind": "open", "x": [0, 10]},
                    {"kind": "known", "x": [10, 20], "cells": [list(c) for c in KNOWN_WALL]},
                    {"kind": "unknown", "x": [20, 30], "cells": [list(c) for c in HIDDEN_WALL]},
                ],
            },
            "target": {"start": [8, 6], "route": {"kind": "waypoints", "waypoints": [[29, 0]]}},
            "pursuers": pursuer_section,
            "planners": {"expansions_per_tick": 5000, **planners},
        }
    )


class Recorder:
    """A planner double: delegates to a real planner, records every call, can be forced."""

    def __init__(self, name: str, inner: Any) -> None:
        self.name = name
        self.inner = inner
        self.grid: Grid = inner.grid
        self.calls: list[tuple[Cell, Cell, tuple[Cell, ...], Budget]] = []
        self.resets = 0
        self.forced: PlanStatus | None = None
        self.explode = False

    def replan(
        self,
        start: Cell,
        goal: Cell,
        changed_cells: Sequence[Cell] = (),
        budget: Budget = UNLIMITED,
    ) -> Plan:
        self.calls.append((start, goal, tuple(changed_cells), budget))
        if self.explode:
            raise RuntimeError("planner blew up")
        if self.forced is not None:
            return Plan(self.forced, (), None, 7, math.inf, self.name)
        plan: Plan = self.inner.replan(start, goal, changed_cells, budget)
        return dataclasses.replace(plan, planner=self.name)

    def reset(self) -> None:
        self.resets += 1
        self.inner.reset()

    @property
    def changes_seen(self) -> list[Cell]:
        return [c for call in self.calls for c in call[2]]


def recording_factory(made: dict[str, Recorder]) -> Callable[..., Recorder]:
    """Wrap the registry's planners; a search planner not registered yet stands in as A*."""

    def factory(name: str, grid: Grid, **options: Any) -> Recorder:
        inner = (
            make_planner(name, grid, **options) if name in PLANNERS else make_planner("astar", grid)
        )
        made[name] = Recorder(name, inner)
        return made[name]

    return factory


@pytest.fixture
def build() -> Iterator[Callable[..., tuple[Pursuer, dict[str, Recorder]]]]:
    made: list[Pursuer] = []

    def _build(
        mission: Mission | None = None, sysid: int = 2, **kwargs: Any
    ) -> tuple[Pursuer, dict[str, Recorder]]:
        recorders: dict[str, Recorder] = {}
        pursuer = Pursuer(
            mission or make_mission(), sysid, planner_factory=recording_factory(recorders), **kwargs
        )
        made.append(pursuer)
        return pursuer, recorders

    yield _build
    for pursuer in made:
        pursuer.close()


def obs(
    step: int,
    own: tuple[float, float],
    target: tuple[float, float] | None,
    *,
    sysid: int = 2,
    sensed: Sequence[Cell] = (),
    peers: Sequence[PeerObs] = (),
    velocity: tuple[float, float] | None = None,
    vt: VtAssignment | None = None,
) -> Observation:
    target_obs = None
    if target is not None:
        vx, vy = velocity if velocity is not None else (None, None)
        target_obs = TargetObs(target[0], target[1], vx, vy)
    return Observation(
        step=step,
        time_s=float(step),
        own=VehicleObs(sysid, own[0], own[1]),
        target=target_obs,
        peers=tuple(peers),
        sensed_cells=tuple(sensed),
        vt_assignment=vt,
    )


def assert_legal(decision: Decision, grid: Grid) -> None:
    assert grid.path_cost(decision.path) is not None, decision.path


def assert_flyable(decision: Decision, grid: Grid, own: tuple[float, float]) -> None:
    """Waypoints are centres of the path's cells, in path order, each leg in line of sight."""
    centres = [(c[0] + 0.5, c[1] + 0.5) for c in decision.path[1:]]
    indices = [centres.index(p) for p in decision.waypoints]
    assert indices == sorted(indices)
    here = own
    for point in decision.waypoints:
        assert segment_clear(grid, here, point), (here, point)
        here = point


@pytest.mark.parametrize(
    ("target", "expected"),
    [
        pytest.param((7.5, 6.5), "straight", id="open-straight"),
        pytest.param((15.5, 6.5), "iara", id="known-iara"),
        pytest.param((27.5, 6.5), "mtdstar", id="unknown-mtdstar"),
    ],
)
def test_bt_opp_picks_the_planner_of_the_targets_area(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
    target: tuple[float, float],
    expected: str,
) -> None:
    pursuer, recorders = build()
    decision = pursuer.tick(obs(0, (1.5, 6.5), target))
    assert decision.planner == expected
    assert decision.plan_status is PlanStatus.OK
    assert {name: len(r.calls) for name, r in recorders.items()} == {
        name: int(name == expected) for name in ("straight", "iara", "mtdstar")
    }
    assert decision.goal == (math.floor(target[0]), math.floor(target[1]))
    assert decision.path[0] == (1, 6)
    assert decision.path[-1] == decision.goal
    assert_flyable(decision, pursuer.belief, (1.5, 6.5))
    assert decision.in_area
    assert not decision.caught
    assert decision.role == "solo"
    assert decision.path_from is PathFrom.NEW
    area = {"straight": "open", "iara": "known", "mtdstar": "unknown"}[expected]
    assert (decision.trace.target_cell, decision.trace.target_area) == (decision.goal, area)
    assert (decision.trace.own_cell, decision.trace.start_cell) == ((1, 6), (1, 6))
    assert_legal(decision, pursuer.belief)


def test_known_wall_is_in_the_bt_opp_belief(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, _ = build()
    decision = pursuer.tick(obs(0, (1.5, 6.5), (15.5, 6.5)))
    assert not set(decision.path) & set(KNOWN_WALL)
    assert not any(pursuer.belief.is_blocked(c) for c in HIDDEN_WALL)


def test_straight_falls_back_to_the_known_planner_when_a_known_obstacle_is_in_the_way(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, recorders = build()
    # Tracker east of the known wall, target in the open area west of it.
    decision = pursuer.tick(obs(0, (16.5, 6.5), (5.5, 6.5)))
    assert decision.planner == "iara"
    first = decision.trace.attempts[0]
    assert (first.planner, first.plan.status) == ("straight", PlanStatus.NO_PATH)
    assert [len(recorders[n].calls) for n in ("straight", "iara", "mtdstar")] == [1, 1, 0]
    assert decision.plan_status is PlanStatus.OK
    assert not set(decision.path) & set(KNOWN_WALL)
    assert_legal(decision, pursuer.belief)


@pytest.mark.parametrize(
    "target",
    [
        pytest.param((7.5, 6.5), id="open"),
        pytest.param((15.5, 6.5), id="known"),
        pytest.param((27.5, 6.5), id="unknown"),
    ],
)
def test_opp_always_uses_mtdstar(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]], target: tuple[float, float]
) -> None:
    pursuer, recorders = build(make_mission({"method": "opp"}))
    assert set(recorders) == {"mtdstar"}
    decision = pursuer.tick(obs(0, (1.5, 6.5), target))
    assert decision.planner == "mtdstar"
    assert len(recorders["mtdstar"].calls) == 1


def test_opp_ignores_known_obstacles_until_sensed(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, recorders = build(make_mission({"method": "opp"}))
    assert pursuer.belief.blocked_count() == 0
    first = pursuer.tick(obs(0, (1.5, 6.5), (15.5, 6.5)))
    assert (12, 6) in first.path  # straight through the wall it has not seen
    second = pursuer.tick(obs(1, (1.5, 6.5), (15.5, 6.5), sensed=KNOWN_WALL))
    assert not set(second.path) & set(KNOWN_WALL)
    assert recorders["mtdstar"].calls[1][2] == tuple(KNOWN_WALL)
    assert second.trace.sensed_new == len(KNOWN_WALL)


@pytest.mark.parametrize(
    ("own", "peers"),
    [
        pytest.param((14.8, 6.5), (), id="own"),
        pytest.param((1.5, 6.5), (PeerObs(3, 15.0, 7.0),), id="peer"),
    ],
)
def test_caught_ends_the_chase_without_planning(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
    own: tuple[float, float],
    peers: tuple[PeerObs, ...],
) -> None:
    pursuer, recorders = build()
    decision = pursuer.tick(obs(0, own, (15.5, 6.5), peers=peers))
    assert decision.caught
    assert decision.planner is None
    assert decision.expansions == 0
    assert all(not r.calls for r in recorders.values())
    assert decision.waypoints == (own,)
    assert decision.caught_by == (peers[0].sysid if peers else 2)


def test_target_not_observed_holds_then_keeps_the_last_path(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, recorders = build()
    hold = pursuer.tick(obs(0, (1.5, 6.5), None))
    assert hold.path == ((1, 6),)
    assert hold.waypoints == ((1.5, 6.5),)
    assert (hold.planner, hold.in_area, hold.path_from) == (None, False, PathFrom.HOLD)

    planned = pursuer.tick(obs(1, (1.5, 6.5), (7.5, 6.5)))
    lost = pursuer.tick(obs(2, (3.2, 6.4), None))
    assert lost.path_from is PathFrom.KEPT
    assert lost.path == planned.path[2:]
    assert_flyable(lost, pursuer.belief, (3.2, 6.4))
    assert lost.planner is None
    assert len(recorders["straight"].calls) == 1


def test_target_off_the_map_is_not_in_the_area(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, _ = build()
    decision = pursuer.tick(obs(0, (1.5, 6.5), (31.0, 6.5)))
    assert not decision.in_area
    assert decision.planner is None
    assert "off the map" in decision.trace.feedback["Target in area?"]


@pytest.mark.parametrize(
    "status",
    [
        pytest.param(PlanStatus.BUDGET_EXHAUSTED, id="budget-exhausted"),
        pytest.param(PlanStatus.NO_PATH, id="no-path"),
    ],
)
def test_unfinished_or_failed_plan_keeps_the_previous_path(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]], status: PlanStatus
) -> None:
    pursuer, recorders = build()
    first = pursuer.tick(obs(0, (1.5, 6.5), (15.5, 6.5)))
    assert first.plan_status is PlanStatus.OK
    recorders["iara"].forced = status
    on_path = first.path[1]
    second = pursuer.tick(obs(1, (on_path[0] + 0.5, on_path[1] + 0.5), (16.5, 6.5)))
    assert second.planner == "iara"
    assert second.plan_status is status
    assert second.expansions == 7
    assert second.path_from is PathFrom.KEPT
    assert second.path == first.path[1:]
    expected_tree = "RUNNING" if status is PlanStatus.BUDGET_EXHAUSTED else "FAILURE"
    assert second.trace.bt_status == expected_tree


def test_kept_path_stops_before_a_newly_sensed_obstacle(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, recorders = build()
    first = pursuer.tick(obs(0, (1.5, 6.5), (8.5, 6.5)))
    recorders["straight"].forced = PlanStatus.BUDGET_EXHAUSTED
    second = pursuer.tick(obs(1, (1.5, 6.5), (8.5, 6.5), sensed=[(5, 6)]))
    assert second.path == first.path[:4] == ((1, 6), (2, 6), (3, 6), (4, 6))


def test_off_path_with_no_plan_holds(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, recorders = build()
    pursuer.tick(obs(0, (1.5, 6.5), (8.5, 6.5)))
    recorders["straight"].forced = PlanStatus.BUDGET_EXHAUSTED
    decision = pursuer.tick(obs(1, (1.5, 9.5), (8.5, 6.5)))
    assert decision.path_from is PathFrom.HOLD
    assert decision.waypoints == ((1.5, 9.5),)


def test_a_planner_error_is_a_failure_not_an_exception(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, recorders = build()
    recorders["iara"].explode = True
    decision = pursuer.tick(obs(0, (1.5, 6.5), (15.5, 6.5)))
    assert decision.trace.bt_status == "FAILURE"
    assert "planner blew up" in decision.trace.feedback["I-ARA*"]
    assert recorders["iara"].resets == 1
    assert decision.path_from is PathFrom.HOLD


def test_sensed_cells_reach_every_planner_even_when_not_ticked(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, recorders = build()
    own = (1.5, 6.5)
    pursuer.tick(obs(0, own, (7.5, 6.5)))  # open: straight
    pursuer.tick(obs(1, own, (27.5, 6.5), sensed=[(25, 3), (40, 3)]))  # unknown; off-map ignored
    pursuer.tick(obs(2, own, (15.5, 6.5), sensed=[(25, 4), (25, 3)]))  # known: first iara call
    pursuer.tick(obs(3, own, (7.5, 6.5)))  # open again
    assert recorders["mtdstar"].changes_seen == [(25, 3)]
    assert recorders["iara"].changes_seen == [(25, 3), (25, 4)]
    assert recorders["straight"].changes_seen == [(25, 3), (25, 4)]
    assert all(not slot.pending for slot in pursuer.slots.values() if slot.name != "mtdstar")
    assert pursuer.slots["mtdstar"].pending == [(25, 4)]


def test_blocked_goal_moves_to_the_nearest_free_cell(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, _ = build()
    decision = pursuer.tick(obs(0, (1.5, 6.5), (12.5, 6.2)))  # on the known wall
    assert decision.goal is not None
    assert not pursuer.belief.is_blocked(decision.goal)
    assert decision.goal in {(11, 6), (13, 6)}


def test_wall_clock_budget_when_a_clock_is_injected(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, recorders = build(clock=lambda: 0.0)
    pursuer.tick(obs(0, (1.5, 6.5), (15.5, 6.5)))
    budget = recorders["iara"].calls[0][3]
    assert budget.time_s == pytest.approx(0.2)
    assert budget.clock is not None
    lockstep, lockstep_recorders = build()
    lockstep.tick(obs(0, (1.5, 6.5), (15.5, 6.5)))
    assert lockstep_recorders["iara"].calls[0][3] == Budget(max_expansions=5000)


def test_configured_planner_names_are_used(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, recorders = build(make_mission(known="astar"))
    assert set(recorders) == {"straight", "astar", "mtdstar"}
    assert pursuer.tick(obs(0, (1.5, 6.5), (15.5, 6.5))).planner == "astar"
    assert "A*" in pursuer.render_tree()


def script(sysid: int = 2) -> list[Observation]:
    """A target crossing all three areas while the tracker follows and senses the hidden wall."""
    out = []
    for step in range(8):
        target_x = 6.5 + 3.0 * step
        sensed = HIDDEN_WALL[:step] if step >= 4 else []
        out.append(obs(step, (1.5 + 2.0 * step, 6.5), (target_x, 6.5), sysid=sysid, sensed=sensed))
    return out


def test_two_pursuers_same_observations_same_decisions(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    a, _ = build()
    b, _ = build()
    decisions_a = [a.tick(o) for o in script()]
    decisions_b = [b.tick(o) for o in script()]
    assert decisions_a == decisions_b
    assert [d.planner for d in decisions_a] == ["straight"] * 2 + ["iara"] * 3 + ["mtdstar"] * 3


# -- VTB-T in the pursuer ------------------------------------------------------------------------


def three_uav_mission(**pursuers: Any) -> Mission:
    section = {
        "count": 3,
        "sysids": [2, 3, 4],
        "starts": [[1, 9], [1, 6], [1, 3]],
        "vtbt": True,
        "vt_spacing_cells": 2,
    }
    section.update(pursuers)
    return make_mission(section)


POSITIONS = {2: (1.5, 9.5), 3: (2.5, 6.5), 4: (1.5, 3.5)}


def obs_for(sysid: int, step: int = 0, **kwargs: Any) -> Observation:
    peers = [PeerObs(s, *p) for s, p in POSITIONS.items() if s != sysid]
    return obs(step, POSITIONS[sysid], (7.5, 6.5), sysid=sysid, peers=peers, **kwargs)


def test_vtbt_roles_agree_across_trackers(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    mission = three_uav_mission()
    decisions = {s: build(mission, s)[0].tick(obs_for(s)) for s in POSITIONS}
    assert {s: d.role for s, d in decisions.items()} == {2: "support", 3: "main", 4: "support"}
    main = decisions[3]
    assert main.vt_assignment is not None
    assert main.goal == (7, 6)
    assert dict(main.vt_assignment.targets) == {2: (7, 8), 3: (7, 6), 4: (7, 4)}
    assert decisions[2].goal == (7, 8)
    assert decisions[4].goal == (7, 4)
    assert decisions[2].vt_assignment is None
    assert decisions[2].goal_notes.vt_source is VtSource.OWN
    assert decisions[3].goal_notes.vt_source is VtSource.NONE


@pytest.mark.parametrize(
    ("received_step", "expected_goal", "source", "received_from"),
    [
        pytest.param(5, (9, 11), VtSource.RECEIVED, 3, id="fresh"),
        pytest.param(2, (7, 8), VtSource.OWN, None, id="stale"),
    ],
)
def test_support_prefers_a_fresh_received_assignment(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
    received_step: int,
    expected_goal: Cell,
    source: VtSource,
    received_from: int | None,
) -> None:
    pursuer, _ = build(three_uav_mission(), 2)
    received = VtAssignment(
        term=1, main=3, targets={2: (9, 11), 3: (7, 6), 4: (7, 4)}, step=received_step
    )
    decision = pursuer.tick(obs_for(2, step=5, vt=received))
    assert decision.goal == expected_goal
    notes = decision.goal_notes
    assert (notes.vt_source, notes.vt_received_from) == (source, received_from)
    assert notes.virtual_target == expected_goal


def test_single_tracker_known_is_solo_even_with_vtbt(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, _ = build(three_uav_mission(), 2)
    decision = pursuer.tick(obs(0, POSITIONS[2], (7.5, 6.5)))
    assert decision.role == "solo"
    assert decision.vt_assignment is None


def test_prediction_aims_ahead_of_the_target(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, _ = build(make_mission({"prediction": True, "speed_ratio": 2.0}))
    decision = pursuer.tick(obs(0, (1.5, 6.5), (5.5, 6.5), velocity=(1.0, 0.0)))
    # Meet where 4 + k = 2k: four steps ahead.
    assert decision.goal == (9, 6)
    assert decision.goal_notes.lead_steps == 4


def test_main_hunter_change_bumps_the_term(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, _ = build(three_uav_mission(), 3)
    first = pursuer.tick(obs_for(3, step=0))
    peers = [PeerObs(2, 5.0, 7.0), PeerObs(4, *POSITIONS[4])]
    second = pursuer.tick(obs(4, POSITIONS[3], (7.5, 6.5), sysid=3, peers=peers))
    assert first.role == "main"
    assert first.vt_assignment is not None
    assert first.vt_assignment.term == 0
    assert second.role == "support"
    assert second.goal_notes.term == 4


@pytest.mark.parametrize(
    ("call", "match"),
    [
        pytest.param(lambda: Pursuer(make_mission(), 9), "not a tracker", id="unknown-sysid"),
        pytest.param(
            lambda: Pursuer(make_mission(), 2, maps=np.zeros((3, 3), dtype=bool)),
            "shape",
            id="bad-mask",
        ),
        pytest.param(lambda: VehicleObs(2, math.nan, 0.0), "finite", id="nan-position"),
    ],
)
def test_bad_arguments_raise(call: Callable[[], object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()


def test_observation_for_another_sysid_raises(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    pursuer, _ = build()
    with pytest.raises(ValueError, match="sysid 3"):
        pursuer.tick(obs(0, (1.5, 6.5), None, sysid=3))


@pytest.mark.skipif(
    not {"iara", "mtdstar"} <= set(PLANNERS), reason="I-ARA* / MT-D* Lite not registered yet"
)
def test_real_planners_across_the_three_areas() -> None:
    pursuer = Pursuer(make_mission(), 2)
    try:
        decisions = [pursuer.tick(o) for o in script()]
    finally:
        pursuer.close()
    assert [d.planner for d in decisions] == ["straight"] * 2 + ["iara"] * 3 + ["mtdstar"] * 3
    for decision in decisions:
        if decision.path_from is PathFrom.NEW:
            assert_legal(decision, pursuer.belief)


def test_close_releases_the_blackboard() -> None:
    pursuer = Pursuer(make_mission(), 2, planner_factory=recording_factory({}))
    pursuer.tick(obs(0, (1.5, 6.5), (7.5, 6.5)))
    storage = py_trees.blackboard.Blackboard.storage
    assert any(key.startswith(pursuer.namespace + "/") for key in storage)
    pursuer.close()
    pursuer.close()  # idempotent
    assert not any(key.startswith(pursuer.namespace + "/") for key in storage)


def _positions_obs(
    sysid: int, step: int, positions: dict[int, tuple[float, float]], **kw: Any
) -> Observation:
    peers = [PeerObs(s, *p) for s, p in positions.items() if s != sysid]
    return obs(step, positions[sysid], (12.5, 6.5), sysid=sysid, peers=peers, **kw)


@pytest.mark.parametrize(
    ("lead_cells", "expected_role"),
    [
        pytest.param(0.5, "support", id="within-margin-keeps-incumbent"),
        pytest.param(1.5, "main", id="beyond-margin-switches"),
    ],
)
def test_main_hunter_changes_only_beyond_the_hysteresis_margin(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
    lead_cells: float,
    expected_role: str,
) -> None:
    pursuer, _ = build(three_uav_mission(), 3)
    first = {2: (8.5, 6.5), 3: (6.5, 6.5), 4: (1.5, 3.5)}  # 2 is nearest: it is main
    assert pursuer.tick(_positions_obs(3, 0, first)).role == "support"
    # 3 is now nearer than 2, by lead_cells.
    later = {2: (8.5, 6.5), 3: (8.5 + lead_cells, 6.5), 4: (1.5, 3.5)}
    assert pursuer.tick(_positions_obs(3, 1, later)).role == expected_role


def test_conflicting_main_claims_converge_on_the_lower_sysid(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
) -> None:
    mission = three_uav_mission()
    three, _ = build(mission, 3)
    four, _ = build(mission, 4)
    # Slightly different views: each thinks it is (just) the nearest.
    view3 = {2: (1.5, 9.5), 3: (9.6, 6.5), 4: (9.5, 6.0)}
    view4 = {2: (1.5, 9.5), 3: (9.4, 6.5), 4: (9.6, 6.0)}
    d3 = three.tick(_positions_obs(3, 0, view3))
    d4 = four.tick(_positions_obs(4, 0, view4))
    assert (d3.role, d4.role) == ("main", "main")
    assert d3.vt_assignment is not None
    assert d4.vt_assignment is not None
    # Each hears the other's claim; both settle on sysid 3 (the lower), none swaps.
    d3 = three.tick(_positions_obs(3, 1, view3, vt=replace(d4.vt_assignment, step=1)))
    d4 = four.tick(
        _positions_obs(4, 1, view4, vt=replace(d3.vt_assignment or d4.vt_assignment, step=1))
    )
    assert d3.role == "main"
    assert d4.role == "support"


@pytest.mark.parametrize(
    ("own", "peers", "kwargs", "caught"),
    [
        pytest.param((14.6, 6.5), (), {}, True, id="own-inside-radius"),
        pytest.param((14.6, 6.5), (), {"capture_margin_cells": 0.3}, False, id="own-inside-margin"),
        pytest.param((14.9, 6.5), (), {"capture_margin_cells": 0.3}, True, id="own-well-inside"),
        pytest.param((1.5, 6.5), (PeerObs(3, 15.0, 7.0),), {}, True, id="peer-counts"),
        pytest.param(
            (1.5, 6.5), (PeerObs(3, 15.0, 7.0),), {"peer_captures": False}, False, id="peer-ignored"
        ),
    ],
)
def test_live_capture_options(
    build: Callable[..., tuple[Pursuer, dict[str, Recorder]]],
    own: tuple[float, float],
    peers: tuple[PeerObs, ...],
    kwargs: dict[str, Any],
    caught: bool,
) -> None:
    pursuer, _ = build(**kwargs)
    assert pursuer.tick(obs(0, own, (15.5, 6.5), peers=peers)).caught is caught


def test_capture_margin_must_lie_inside_the_radius() -> None:
    with pytest.raises(ValueError, match="capture_margin_cells"):
        Pursuer(make_mission(), 2, capture_margin_cells=1.0)
