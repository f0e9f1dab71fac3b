"""The separation and fence guard: the fence, the right of way, yielding without deadlock."""

from __future__ import annotations

import itertools
import math

import pytest

from companion.core.geometry import Point
from companion.core.mission_loader import load_mission, shipped_missions_dir
from companion.core.separation import (
    KEEP_OUT_FRACTION,
    Fence,
    Neighbour,
    SeparationGuard,
    rank,
)

FENCE = Fence.for_map(40, 30, 1.0)
SPEED = 1.0
GUARD = SeparationGuard(separation_cells=2.0, fence=FENCE, speed_cells_per_step=SPEED)


def _step_towards(p: Point, goal: Point, distance: float) -> Point:
    d = math.dist(p, goal)
    if d <= distance:
        return goal
    f = distance / d
    return (p[0] + (goal[0] - p[0]) * f, p[1] + (goal[1] - p[1]) * f)


def _fly(
    starts: dict[int, Point],
    goals: dict[int, Point],
    target: Point | None,
    *,
    steps: int = 60,
    guard: SeparationGuard = GUARD,
) -> tuple[dict[int, Point], float, int]:
    """Everyone flies straight for its goal through the guard, one decision per step, all on
    the same snapshot (as the lockstep does); the positions at the end, the least distance
    between two of them (checked at tenths of a step) and the steps until all arrived."""
    pos = dict(starts)
    vel = dict.fromkeys(pos, (0.0, 0.0))
    least = math.inf
    arrived_at = -1
    for k in range(steps):
        plans = {
            s: guard.apply(
                s,
                pos[s],
                [goals[s]],
                [Neighbour(q, *pos[q], *vel[q]) for q in pos if q != s],
                target,
            ).waypoints[0]
            for s in pos
        }
        before = dict(pos)
        for tenth in range(1, 11):
            now = {s: _step_towards(before[s], plans[s], SPEED * tenth / 10) for s in pos}
            least = min(
                [least] + [math.dist(now[a], now[b]) for a, b in itertools.combinations(now, 2)]
            )
        pos = now
        vel = {s: (pos[s][0] - before[s][0], pos[s][1] - before[s][1]) for s in pos}
        if arrived_at < 0 and all(math.dist(pos[s], goals[s]) < 1e-6 for s in pos):
            arrived_at = k + 1
    return pos, least, arrived_at


def test_waypoints_outside_the_fence_are_moved_onto_it() -> None:
    verdict = GUARD.apply(2, (5.0, 5.0), [(0.2, 5.0), (45.0, 31.0), (20.0, 10.0)], [], None)
    assert verdict.waypoints == ((1.0, 5.0), (39.0, 29.0), (20.0, 10.0))
    assert verdict.action == "fenced"


def test_a_fence_that_leaves_no_room_is_refused() -> None:
    with pytest.raises(ValueError, match="no room"):
        Fence.for_map(10, 4, 2.5)


@pytest.mark.parametrize(
    ("a", "b", "target", "first"),
    [
        pytest.param((10.0, 10.0), (14.0, 10.0), (20.0, 10.0), 3, id="nearer-goes-first"),
        pytest.param(
            (10.0, 10.0), (10.0, 12.0), (20.0, 11.0), 2, id="a-tie-goes-to-the-lower-sysid"
        ),
        pytest.param((10.0, 10.0), (14.0, 10.0), None, 2, id="no-target-lower-sysid"),
    ],
)
def test_the_right_of_way_is_one_order(
    a: Point, b: Point, target: Point | None, first: int
) -> None:
    assert min((rank(2, a, target), 2), (rank(3, b, target), 3))[1] == first


def test_of_two_trackers_head_on_exactly_one_yields() -> None:
    own, peer = (10.0, 10.0), (13.0, 10.0)
    target = (11.5, 20.0)  # as far from both: the lower sysid goes first
    to_peer = GUARD.apply(2, own, [peer], [Neighbour(3, *peer)], target)
    to_own = GUARD.apply(3, peer, [own], [Neighbour(2, *own)], target)
    assert to_peer.action == "clear"
    assert to_own.action in ("hold", "sidestep", "evade")
    assert to_own.yielded_to == (2,)


@pytest.mark.parametrize("order", ["clear-first", "in-the-way-first"])
def test_a_peer_listed_twice_is_kept_away_from_at_both_places(order: str) -> None:
    """A peer whose report is overdue is listed where it would be and where it would hold:
    the guard yields if either place is in the way, whichever comes last."""
    own, target = (10.0, 10.0), (20.0, 10.0)
    # Farther from the target than the peer: this tracker yields to it.
    # Both places are near enough to be weighed; only the second is in the way.
    places = [Neighbour(3, 10.0, 14.5), Neighbour(3, 12.0, 10.0)]
    if order == "in-the-way-first":
        places.reverse()
    verdict = GUARD.apply(2, own, [(13.0, 10.0)], places, target)
    assert verdict.action in ("hold", "sidestep", "evade")
    assert verdict.yielded_to == (3,)
    alone = GUARD.apply(2, own, [(13.0, 10.0)], [Neighbour(3, 10.0, 14.5)], target)
    assert alone.action == "clear"


def test_the_tracker_nearest_the_target_is_never_held_back() -> None:
    target = (20.0, 10.0)
    main, support = (17.0, 10.0), (16.0, 11.0)  # the support is within the separation
    verdict = GUARD.apply(2, main, [target], [Neighbour(3, *support)], target)
    assert verdict.action == "clear"
    assert verdict.waypoints == (target,)


@pytest.mark.parametrize(
    ("peer", "velocity"),
    [
        pytest.param((11.5, 10.0), (0.0, 0.0), id="holding-in-the-way"),
        pytest.param((12.5, 10.0), (-1.0, 0.0), id="coming-head-on"),
        pytest.param((11.5, 10.0), (1.0, 0.0), id="moving-off-but-may-stop"),
    ],
)
def test_the_first_in_order_does_not_fly_into_a_peer_behind_it(
    peer: Point, velocity: Point
) -> None:
    """A tracker with the right of way heading through a peer that yields to it (down a
    corridor one cell wide, where the peer cannot step aside) keeps out of contact with it."""
    own, goal = (10.0, 10.0), (16.0, 10.0)
    neighbour = Neighbour(3, *peer, *velocity)
    verdict = GUARD.apply(2, own, [goal], [neighbour], None, corridor=lambda _a, _b: False)
    assert verdict.action != "clear"
    assert verdict.yielded_to == (3,)
    keep_out = KEEP_OUT_FRACTION * GUARD.separation_cells
    end = verdict.waypoints[-1]
    assert math.dist(end, peer) >= min(keep_out, math.dist(own, peer)) - 1e-9
    # the peer's guard, for its part, does not close on the first either
    back = GUARD.apply(3, peer, [own], [Neighbour(2, *own)], None, corridor=lambda _a, _b: False)
    assert back.waypoints == (peer,)


@pytest.mark.parametrize(
    ("starts", "goals"),
    [
        pytest.param(
            {2: (5.0, 10.0), 3: (15.0, 10.0)}, {2: (15.0, 10.0), 3: (5.0, 10.0)}, id="swap"
        ),
        pytest.param(
            {2: (5.0, 15.0), 3: (25.0, 15.0), 4: (15.0, 5.0), 5: (15.0, 25.0)},
            {2: (25.0, 15.0), 3: (5.0, 15.0), 4: (15.0, 25.0), 5: (15.0, 5.0)},
            id="four-through-one-point",
        ),
        pytest.param(
            {2: (5.0, 10.0), 3: (5.0, 13.0)}, {2: (30.0, 14.0), 3: (30.0, 9.0)}, id="merging"
        ),
    ],
)
def test_crossing_trackers_keep_apart_and_all_get_through(
    starts: dict[int, Point], goals: dict[int, Point]
) -> None:
    _, least, arrived_at = _fly(starts, goals, target=None)
    assert least >= GUARD.separation_cells
    assert 0 < arrived_at < 60  # nobody waits for ever


def test_without_the_guard_the_same_crossing_would_collide() -> None:
    off = SeparationGuard(separation_cells=0.0, fence=FENCE, speed_cells_per_step=SPEED)
    _, least, _ = _fly(
        {2: (5.0, 10.0), 3: (15.0, 10.0)}, {2: (15.0, 10.0), 3: (5.0, 10.0)}, None, guard=off
    )
    assert least < 0.5


def test_trackers_converging_on_the_target_keep_apart_and_one_reaches_it() -> None:
    target = (20.0, 15.0)
    starts = {2: (5.0, 15.0), 3: (35.0, 15.0), 4: (20.0, 2.0), 5: (20.0, 28.0), 6: (5.0, 5.0)}
    pos, least, _ = _fly(starts, dict.fromkeys(starts, target), target)
    assert least >= GUARD.separation_cells
    assert min(math.dist(p, target) for p in pos.values()) < 1e-6  # the first in line is there


def test_a_yielding_tracker_sidesteps_only_along_its_corridor() -> None:
    own, peer = (10.0, 10.0), (13.0, 10.0)
    target = (11.5, 20.0)
    verdict = GUARD.apply(
        3, peer, [own], [Neighbour(2, *own, 1.0, 0.0)], target, corridor=lambda _a, _b: False
    )
    assert verdict.waypoints == (peer,)  # nowhere known free to go: it holds


def test_a_mission_gives_its_separation_fence_and_speed() -> None:
    mission = load_mission(shipped_missions_dir() / "open_3uav.toml").with_overrides(
        pursuers={"separation_m": 12.5}, map={"fence_margin_m": 7.5}
    )
    guard = SeparationGuard.for_mission(mission)
    assert guard.separation_cells == pytest.approx(2.5)
    assert guard.fence == Fence(1.5, 1.5, 58.5, 58.5)
    assert guard.speed_cells_per_step == pytest.approx(1.25)


@pytest.mark.parametrize(
    ("own", "held_at"),
    [
        pytest.param((10.0, 10.0), (10.0, 10.0), id="where-it-is"),
        pytest.param((0.5, 10.0), (1.0, 10.0), id="inside-the-fence"),
    ],
)
def test_a_blind_tracker_holds_whatever_it_decided(own: Point, held_at: Point) -> None:
    """No peer in sight is no licence: a tracker that does not hear its fleet cannot know
    where it flies (``PeerTable.has_quorum``)."""
    verdict = GUARD.apply(2, own, [(20.0, 10.0)], [], (25.0, 10.0), blind=True)
    assert (verdict.waypoints, verdict.action) == ((held_at,), "blind")


def test_blindness_holds_no_one_where_separation_is_off() -> None:
    off = SeparationGuard(separation_cells=0.0, fence=FENCE, speed_cells_per_step=SPEED)
    verdict = off.apply(2, (10.0, 10.0), [(20.0, 10.0)], [], None, blind=True)
    assert (verdict.waypoints, verdict.action) == (((20.0, 10.0),), "clear")
