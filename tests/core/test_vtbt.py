"""VTB-T (paper §4, Algorithms 1–3): election, slot counts, slot cells and assignment."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.grid import Grid
from companion.core.vtbt import (
    intercept_point,
    nearest_tracker,
    slot_cells,
    targets_above,
    virtual_targets,
)


def test_fig3_situation_uav2_main_uav1_above_uav3_below() -> None:
    # Paper Fig. 3: UAV1 at the top, UAV2 level with the target and nearest, UAV3 at the bottom.
    grid = Grid(60, 40)
    positions = {1: (5.5, 30.5), 2: (8.5, 20.5), 3: (5.5, 10.5)}
    result = virtual_targets(positions, (20, 20), grid, spacing_t=3)
    assert result.main == 2
    assert result.targets[2] == (20, 20)
    # Nearest rows sit in the target's column (x = x_target + |N_above - i| - 1 = x_target).
    assert result.targets[1] == (20, 23)
    assert result.targets[3] == (20, 17)
    assert result.base == (20, 20)


def test_five_trackers_make_a_chevron_ahead_of_the_target() -> None:
    grid = Grid(60, 40)
    positions = {s: (2.5, 2.0 + 4 * s) for s in range(1, 6)}
    positions[3] = (18.5, 20.5)  # the nearest
    result = virtual_targets(positions, (20, 20), grid, spacing_t=2)
    assert result.main == 3
    # Two above and two below, the outer rows one column further ahead (+x).
    assert result.targets == {1: (21, 24), 2: (20, 22), 3: (20, 20), 4: (20, 18), 5: (21, 16)}


@pytest.mark.parametrize(
    ("positions", "expected"),
    [
        pytest.param({1: (0.0, 0.0)}, 1, id="single"),
        pytest.param({4: (3.0, 0.0), 2: (0.0, 3.0), 9: (1.0, 1.0)}, 9, id="nearest-not-first"),
        pytest.param({5: (0.0, 2.0), 3: (2.0, 0.0)}, 3, id="tie-lowest-sysid"),
        pytest.param({5: (0.0, 2.0), 3: (2.0, 0.0), 1: (9.0, 9.0)}, 3, id="tie-ignores-far"),
    ],
)
def test_nearest_tracker(positions: dict[int, tuple[float, float]], expected: int) -> None:
    assert nearest_tracker(positions, (0.0, 0.0)) == expected


def test_nearest_tracker_updates_d_min() -> None:
    # The paper's literal "d_i < k_min" would keep replacing; the last (farthest) would win.
    positions = {1: (1.0, 0.0), 2: (5.0, 0.0), 3: (9.0, 0.0)}
    assert nearest_tracker(positions, (0.0, 0.0)) == 1


@pytest.mark.parametrize(
    "positions",
    [pytest.param({}, id="empty"), pytest.param({1: (math.nan, 0.0)}, id="nan")],
)
def test_nearest_tracker_rejects_bad_input(positions: dict[int, tuple[float, float]]) -> None:
    with pytest.raises(ValueError, match="tracker"):
        nearest_tracker(positions, (0.0, 0.0))


@pytest.mark.parametrize(
    ("n", "target_y", "height", "spacing_t", "expected"),
    [
        pytest.param(1, 20, 40, 1, 0, id="n1-middle"),
        pytest.param(1, 0, 40, 1, 0, id="n1-bottom"),
        pytest.param(1, 39, 40, 1, 0, id="n1-top"),
        pytest.param(2, 20, 40, 1, 1, id="n2-middle"),
        pytest.param(2, 39, 40, 1, 0, id="n2-top-moves-below"),
        pytest.param(2, 0, 40, 1, 1, id="n2-bottom"),
        pytest.param(5, 20, 40, 1, 2, id="n5-middle"),
        pytest.param(5, 38, 40, 1, 1, id="n5-one-row-above"),
        pytest.param(5, 39, 40, 1, 0, id="n5-top-all-below"),
        pytest.param(5, 1, 40, 1, 3, id="n5-one-row-below"),
        pytest.param(5, 0, 40, 1, 4, id="n5-bottom-all-above"),
        pytest.param(5, 36, 40, 3, 1, id="n5-spacing-limits-above"),
        pytest.param(5, 4, 40, 3, 3, id="n5-spacing-limits-below"),
        pytest.param(3, 2, 5, 3, 2, id="n3-map-too-short-overflows-above"),
    ],
)
def test_targets_above(n: int, target_y: int, height: int, spacing_t: int, expected: int) -> None:
    assert targets_above(n, target_y, height, spacing_t=spacing_t) == expected


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    n=st.integers(1, 12),
    height=st.integers(1, 40),
    spacing_t=st.integers(1, 5),
    data=st.data(),
)
def test_targets_above_respects_room_when_there_is_room(
    n: int, height: int, spacing_t: int, data: st.DataObject
) -> None:
    target_y = data.draw(st.integers(0, height - 1))
    n_above = targets_above(n, target_y, height, spacing_t=spacing_t)
    n_below = n - 1 - n_above
    room_above = (height - 1 - target_y) // spacing_t
    room_below = target_y // spacing_t
    assert 0 <= n_above <= n - 1
    if n - 1 <= room_above + room_below:
        assert n_above <= room_above
        assert n_below <= room_below


@pytest.mark.parametrize(
    "bad",
    [
        pytest.param({"n": 0, "target_y": 1, "height": 5}, id="n0"),
        pytest.param({"n": 2, "target_y": 5, "height": 5}, id="y-off-map"),
        pytest.param({"n": 2, "target_y": 1, "height": 5, "spacing_t": 0}, id="t0"),
    ],
)
def test_targets_above_rejects_bad_input(bad: dict[str, int]) -> None:
    with pytest.raises(ValueError, match=r"\d"):
        targets_above(**bad)


def test_obstacle_shifts_virtual_target_right() -> None:
    grid = Grid(30, 30, blocked_cells=[(10, 13), (11, 13), (10, 7)])
    cells = slot_cells(3, 1, (10, 10), grid, spacing_t=3)
    assert cells == [(12, 13), (11, 7)]


def test_obstacle_shift_stops_at_right_edge() -> None:
    grid = Grid(12, 30, blocked_cells=[(x, 13) for x in range(10, 12)])
    cells = slot_cells(3, 1, (10, 10), grid, spacing_t=3)
    assert cells[0] == (11, 13)  # still blocked: the pursuer moves its goal to a free cell
    assert grid.is_blocked(cells[0])


@pytest.mark.parametrize(
    ("target", "expected"),
    [
        pytest.param((5, 2), [(6, 4), (5, 4)], id="map-too-short-clamps-to-top"),
        pytest.param((11, 2), [(11, 4), (11, 4)], id="right-edge-clamps-x"),
    ],
)
def test_clamping(target: tuple[int, int], expected: list[tuple[int, int]]) -> None:
    grid = Grid(12, 5)
    n_above = targets_above(3, target[1], 5, spacing_t=3)
    assert slot_cells(3, n_above, target, grid, spacing_t=3) == expected


def test_clamp_bottom_edge() -> None:
    grid = Grid(20, 20)
    # Target on the bottom row with n=3, t=1: both slots go above (Algorithm 3).
    result = virtual_targets({1: (0.0, 0.0), 2: (5.0, 0.0), 3: (0.0, 5.0)}, (6, 0), grid, 1)
    assert result.main == 2
    assert sorted(result.targets[s] for s in (1, 3)) == [(6, 1), (7, 2)]
    assert all(grid.in_bounds(c) for c in result.targets.values())


def test_paper_order_is_by_sysid_top_down() -> None:
    grid = Grid(40, 40)
    # Sysid 2 is South and 4 North: the paper order still sends 2 to the top slot.
    positions = {2: (1.5, 10.5), 3: (1.5, 20.5), 4: (1.5, 30.5)}
    result = virtual_targets(positions, (5, 20), grid, 3)
    assert result.main == 3
    assert result.targets[2] == (5, 23)
    assert result.targets[4] == (5, 17)


def test_hungarian_avoids_crossing() -> None:
    grid = Grid(40, 40)
    positions = {2: (1.5, 10.5), 3: (1.5, 20.5), 4: (1.5, 30.5)}
    result = virtual_targets(positions, (5, 20), grid, 3, assignment="hungarian")
    assert result.targets[2] == (5, 17)
    assert result.targets[4] == (5, 23)


@pytest.mark.parametrize("seed", [pytest.param(s, id=f"seed{s}") for s in range(4)])
def test_hungarian_is_optimal_against_brute_force(seed: int) -> None:
    grid = Grid(40, 40, blocked_cells=[(21, 26), (22, 14)])
    # A small deterministic scatter of five trackers.
    positions = {
        sysid: (float((seed * 7 + sysid * 13) % 37) + 0.3, float((seed * 11 + sysid * 5) % 39))
        for sysid in range(2, 7)
    }
    result = virtual_targets(positions, (20, 20), grid, 2, assignment="hungarian")
    others = sorted(s for s in positions if s != result.main)
    slots = [result.targets[s] for s in others]

    def total(cells: tuple[tuple[int, int], ...]) -> float:
        return sum(
            math.dist(positions[s], (c[0] + 0.5, c[1] + 0.5))
            for s, c in zip(others, cells, strict=True)
        )

    best = min(total(p) for p in itertools.permutations(slots))
    assert total(tuple(slots)) == pytest.approx(best)
    # Same multiset of slots as the paper order: only who-goes-where changes.
    paper = virtual_targets(positions, (20, 20), grid, 2)
    assert sorted(paper.targets.values()) == sorted(result.targets.values())


def test_single_tracker_is_main_with_no_virtual_targets() -> None:
    result = virtual_targets({7: (0.0, 0.0)}, (3, 3), Grid(10, 10), 3, term=4)
    assert (result.main, dict(result.targets), result.term) == (7, {7: (3, 3)}, 4)


def test_virtual_targets_rejects_unknown_main() -> None:
    with pytest.raises(ValueError, match="main hunter"):
        virtual_targets({1: (0.0, 0.0)}, (3, 3), Grid(10, 10), 3, main=2)


@pytest.mark.parametrize(
    ("target", "velocity", "pursuer", "speed", "expected_point", "expected_k"),
    [
        pytest.param((10.0, 10.0), (1.0, 0.0), (10.0, 0.0), 2.0, (16.0, 10.0), 6, id="crossing"),
        pytest.param((10.0, 10.0), (0.0, 0.0), (10.0, 0.0), 2.0, (10.0, 10.0), 5, id="stationary"),
        pytest.param((18.0, 5.0), (1.0, 0.0), (0.0, 5.0), 2.0, (20.0, 5.0), 18, id="clamped"),
    ],
)
def test_intercept_point(
    target: tuple[float, float],
    velocity: tuple[float, float],
    pursuer: tuple[float, float],
    speed: float,
    expected_point: tuple[float, float],
    expected_k: int,
) -> None:
    result = intercept_point(target, velocity, pursuer, speed, 20, 20)
    assert result.lead_steps == expected_k
    assert result.point == pytest.approx(expected_point)
    assert math.floor(result.point[0]) < 20
