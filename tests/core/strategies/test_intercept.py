"""The interception strategy: roles, where the supports go, the fallback, received plans, and
a lockstep run that is caught the same way twice."""

from __future__ import annotations

from typing import Any

import pytest

from companion.core.decision import VtSource
from companion.core.grid import Grid
from companion.core.mission import Mission, parse_mission_dict
from companion.core.observation import Observation, PeerObs, TargetObs, VehicleObs
from companion.core.strategies import STRATEGIES, goal_source_for
from companion.core.strategies.intercept import InterceptStrategy, MeetingElection
from companion.core.vtbt import VtAssignment
from sitl_mock.lockstep import run_lockstep

WIDTH, HEIGHT = 60, 40


def mission(count: int = 3, **pursuers: Any) -> Mission:
    section: dict[str, Any] = {
        "count": count,
        "sysids": list(range(2, 2 + count)),
        "starts": [[1, 2 + 6 * i] for i in range(count)],
        "speed_ratio": 1.25,
        "strategy": "intercept",
        "vt_spacing_cells": 3,
    }
    section.update(pursuers)
    return parse_mission_dict(
        {
            "mission": {"name": "intercept", "max_steps": 120},
            "map": {"width": WIDTH, "height": HEIGHT, "areas": [{"kind": "open", "x": [0, WIDTH]}]},
            "target": {"start": [4, 20], "route": {"kind": "waypoints", "waypoints": [[59, 20]]}},
            "pursuers": section,
        }
    )


def observe(
    strategy: InterceptStrategy,
    own: tuple[int, float, float],
    peers: list[tuple[int, float, float]],
    target_points: list[tuple[float, float]],
    vt: VtAssignment | None = None,
) -> Any:
    """Feed the strategy a target flying through ``target_points`` (one per step); the choice
    of the last step."""
    choice = None
    for step, (x, y) in enumerate(target_points):
        px, py = target_points[max(0, step - 1)]
        observation = Observation(
            step=step,
            time_s=float(step),
            own=VehicleObs(own[0], own[1], own[2]),
            target=TargetObs(x, y, vx=x - px, vy=y - py),
            peers=tuple(PeerObs(s, x_, y_) for s, x_, y_ in peers),
            vt_assignment=vt if step == len(target_points) - 1 else None,
        )
        choice = strategy.choose_goal(observation)
    return choice


EASTBOUND = [(4.5 + k, 20.5) for k in range(8)]  # at (11.5, 20.5) heading east, 1 cell/step
#: Two trackers ahead of the target, north and south of its route: flanking starts.
FLANKERS = [(2, 25.5, 30.5), (3, 25.5, 10.5)]


def test_the_strategy_is_registered_under_its_mission_name() -> None:
    assert STRATEGIES["intercept"] is InterceptStrategy
    assert isinstance(goal_source_for(mission(), 2, Grid(WIDTH, HEIGHT)), InterceptStrategy)


@pytest.mark.parametrize("me", [0, 1], ids=["north", "south"])
def test_flanking_trackers_are_sent_ahead_of_the_target_never_behind(me: int) -> None:
    own, peer = FLANKERS[me], FLANKERS[1 - me]
    strategy = InterceptStrategy(mission(2), own[0], Grid(WIDTH, HEIGHT))
    choice = observe(strategy, own, [peer], EASTBOUND)
    target_x = EASTBOUND[-1][0]
    assert choice.role in {"main", "support"}
    assert choice.goal[0] > target_x + 5  # ahead, where the target will be
    # ... and on its own side of the route or on it: nobody crosses over to the other side.
    side = 1 if own[2] > 20.5 else -1
    assert side * (choice.goal[1] + 0.5 - 20.5) >= -0.5


def test_the_main_hunter_publishes_a_plan_that_keeps_both_ahead_and_apart() -> None:
    own, peer = FLANKERS
    north = InterceptStrategy(mission(2), 2, Grid(WIDTH, HEIGHT))
    south = InterceptStrategy(mission(2), 3, Grid(WIDTH, HEIGHT))
    a = observe(north, own, [peer], EASTBOUND)
    b = observe(south, peer, [own], EASTBOUND)
    assert {a.role, b.role} == {"main", "support"}
    main_choice = a if a.role == "main" else b
    plan = main_choice.vt_assignment
    assert plan is not None
    assert plan.main == main_choice.notes.main
    assert set(plan.targets) == {2, 3}
    assert all(cell[0] > EASTBOUND[-1][0] for cell in plan.targets.values())
    # every tracker computed the same plan: the support's own slot is the published one
    support = b if a.role == "main" else a
    assert support.notes.vt_source is VtSource.OWN
    assert support.notes.virtual_target == plan.targets[support_sysid(a, b)]


def support_sysid(a: Any, b: Any) -> int:
    return 3 if a.role == "main" else 2


def test_alone_a_tracker_meets_the_target_ahead_with_a_lead() -> None:
    strategy = InterceptStrategy(mission(1), 2, Grid(WIDTH, HEIGHT))
    choice = observe(strategy, (2, 25.5, 30.5), [], EASTBOUND)
    assert choice.role == "solo"
    assert choice.notes.prediction == "good"
    assert choice.notes.lead_steps is not None
    assert choice.notes.lead_steps > 5
    assert choice.goal[0] > EASTBOUND[-1][0] + 5


def test_in_a_sharp_turn_every_tracker_chases_the_target_itself() -> None:
    turned = [*EASTBOUND[:5], (8.5, 21.5)]  # east, then a step north
    strategy = InterceptStrategy(mission(2), 3, Grid(WIDTH, HEIGHT))
    choice = observe(strategy, FLANKERS[1], [FLANKERS[0]], turned)
    assert choice.notes.prediction == "turning"
    assert choice.goal == (8, 21)  # the target's own cell: pure pursuit
    assert choice.notes.lead_steps == 0


def test_a_tracker_late_everywhere_leads_the_target_instead_of_falling_in_behind() -> None:
    # Equal speed, behind and beside an eastbound target: no point of its track is reached in
    # time. Aiming at the target itself would end in a tail chase; the lead point of
    # constant-bearing pursuit (up to the prediction's horizon, clamped onto the map) is far
    # ahead of it on its line.
    strategy = InterceptStrategy(mission(1, speed_ratio=1.0), 2, Grid(WIDTH, HEIGHT))
    choice = observe(strategy, (2, 4.5, 26.5), [], EASTBOUND)
    assert choice.notes.prediction == "good"
    assert choice.goal == (WIDTH - 1, 20)


def test_a_tracker_late_everywhere_chases_the_target_when_a_wall_blocks_the_lead() -> None:
    # A wall across the way to the lead point: the planner would fly round it and lose the
    # bearing, so the tracker chases the target itself.
    wall = [(30, y) for y in range(10, 31)]
    belief = Grid(WIDTH, HEIGHT, wall)
    strategy = InterceptStrategy(mission(1, speed_ratio=1.0), 2, belief)
    choice = observe(strategy, (2, 4.5, 26.5), [], EASTBOUND)
    assert choice.notes.prediction == "good"
    assert choice.goal == (11, 20)  # the target's own cell


def test_a_support_flies_the_main_hunters_fresh_plan_and_drops_a_stale_one() -> None:
    own, peer = FLANKERS
    probe = InterceptStrategy(mission(2), 2, Grid(WIDTH, HEIGHT))
    main = observe(probe, own, [peer], EASTBOUND).notes.main
    me, other = (FLANKERS[1], FLANKERS[0]) if main == 2 else (FLANKERS[0], FLANKERS[1])
    last = len(EASTBOUND) - 1
    fresh = VtAssignment(term=0, main=main, targets={main: (30, 20), me[0]: (40, 20)}, step=last)
    strategy = InterceptStrategy(mission(2), me[0], Grid(WIDTH, HEIGHT))
    choice = observe(strategy, me, [other], EASTBOUND, vt=fresh)
    assert choice.role == "support"
    assert (choice.notes.vt_source, choice.goal) == (VtSource.RECEIVED, (40, 20))
    stale = VtAssignment(term=0, main=main, targets=fresh.targets, step=last - 5)
    strategy = InterceptStrategy(mission(2), me[0], Grid(WIDTH, HEIGHT))
    choice = observe(strategy, me, [other], EASTBOUND, vt=stale)
    assert choice.notes.vt_source is VtSource.OWN
    assert strategy.assignment_drops == {"stale": 1}


def test_the_incumbent_keeps_the_role_until_another_meets_the_target_clearly_sooner() -> None:
    election = MeetingElection()
    assert election.elect({2: 10.0, 3: 12.0}, None, 0) == 2
    assert election.elect({2: 10.5, 3: 10.0}, None, 1) == 2  # 0.5 steps sooner: not enough
    assert election.elect({2: 12.0, 3: 10.0}, None, 2) == 3
    assert (election.main, election.term) == (3, 2)
    assert election.elected_since(3, 2)
    assert not election.elected_since(2, 2)


def test_a_goal_needs_a_target() -> None:
    strategy = InterceptStrategy(mission(1), 2, Grid(WIDTH, HEIGHT))
    observation = Observation(step=0, time_s=0.0, own=VehicleObs(2, 1.5, 2.5))
    with pytest.raises(ValueError, match="no target"):
        strategy.choose_goal(observation)


def test_a_lockstep_run_is_caught_and_the_same_every_time() -> None:
    flanking = mission(2, starts=[[25, 30], [25, 10]], speed_ratio=1.0)
    first = run_lockstep(flanking).result
    second = run_lockstep(flanking).result
    assert first.outcome == "caught"
    assert first.to_json() == second.to_json()
    assert first.efficiency is not None
    assert first.efficiency < 1.3
