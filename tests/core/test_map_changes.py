"""The obstacle-change schedule: a pure function of the mission, and every rule it keeps."""

from __future__ import annotations

import itertools
import random
from collections import deque
from typing import Any

import numpy as np
import pytest

from companion.core.grid import Cell, Grid
from companion.core.map_changes import (
    ChangePlayer,
    ObstacleChange,
    change_schedule,
    keeps_connected,
    protected_cells,
)
from companion.core.mission import ConfigError, Mission, parse_mission_dict
from companion.core.mission_maps import build_maps


def _mission(seed: int = 0, **changes: Any) -> Mission:
    rng = random.Random(seed)
    width, height = rng.randint(14, 24), rng.randint(6, 12)
    spec = {
        "enabled": True,
        "first_step": rng.randint(1, 4),
        "period_steps": rng.randint(1, 4),
        "cells_per_change": rng.randint(1, 5),
        "min_duration_steps": 2,
        "max_duration_steps": rng.randint(2, 12),
        "max_active": rng.randint(1, 12),
        **changes,
    }
    return parse_mission_dict(
        {
            "mission": {"name": "changes", "seed": seed, "max_steps": 60},
            "map": {
                "width": width,
                "height": height,
                "areas": [
                    {"kind": "open", "x": [0, 4]},
                    {"kind": "unknown", "x": [4, width], "generator": {"density": 0.25}},
                ],
                "changes": spec,
            },
            "target": {
                "start": [2, height // 2],
                "route": {"kind": "waypoints", "waypoints": [[width - 1, height // 2]]},
            },
            "pursuers": {"count": 1, "starts": [[0, 0]]},
        },
        source="changes.toml",
    )


def _route(mission: Mission) -> list[tuple[float, float]]:
    t = mission.target
    return [(t.start[0] + 0.5, t.start[1] + 0.5)] + [
        (w[0] + 0.5, w[1] + 0.5) for w in t.route.waypoints
    ]


def _schedule(mission: Mission) -> tuple[ObstacleChange, ...]:
    maps = build_maps(mission)
    return change_schedule(mission, maps.truth, maps.area_kinds, _route(mission))


def _components(grid: Grid) -> dict[Cell, int]:
    """Component label of every free cell under the planners' moves."""
    labels: dict[Cell, int] = {}
    for y in range(grid.height):
        for x in range(grid.width):
            if (x, y) in labels or grid.is_blocked((x, y)):
                continue
            label = len(labels)
            labels[(x, y)] = label
            queue = deque([grid.index(x, y)])
            while queue:
                for j, _ in grid.neighbours(queue.popleft()):
                    cell = grid.cell(j)
                    if cell not in labels:
                        labels[cell] = label
                        queue.append(j)
    return labels


def _same_partition(a: dict[Cell, int], b: dict[Cell, int]) -> bool:
    """Whether two cells joined in ``a`` are joined in ``b`` (over the cells ``b`` labels)."""
    first: dict[int, int] = {}
    return all(first.setdefault(a[cell], label) == label for cell, label in b.items())


@pytest.mark.parametrize("seed", range(10))
def test_the_schedule_is_a_pure_function_of_mission_and_seed(seed: int) -> None:
    mission = _mission(seed)
    assert _schedule(mission) == _schedule(mission)
    other = mission.with_overrides(mission={"seed": seed + 1000})
    pinned = {**mission.map.changes.model_dump(), "seed": 5}
    pinned_a = mission.with_overrides(map={"changes": pinned})
    pinned_b = other.with_overrides(map={"changes": pinned})
    maps = build_maps(mission)
    same_map = change_schedule(pinned_b, maps.truth, maps.area_kinds, _route(mission))
    assert change_schedule(pinned_a, maps.truth, maps.area_kinds, _route(mission)) == same_map


@pytest.mark.parametrize("seed", range(20))
def test_every_change_keeps_the_rules(seed: int) -> None:
    mission = _mission(seed)
    spec = mission.map.changes
    maps = build_maps(mission)
    schedule = _schedule(mission)
    protected = protected_cells(mission, _route(mission))
    rounds = range(spec.first_step, mission.mission.max_steps + 1, spec.period_steps)
    assert schedule, "a 25 % map with room to spare gets changes"
    for change in schedule:
        x, y = change.cell
        assert maps.area_kinds[x] == "unknown"
        assert not maps.truth[y, x]
        assert change.cell not in protected
        assert change.on_step in rounds
        duration = change.off_step - change.on_step
        assert spec.min_duration_steps <= duration <= spec.max_duration_steps
    per_cell: dict[Cell, list[ObstacleChange]] = {}
    for change in schedule:
        per_cell.setdefault(change.cell, []).append(change)
    for changes in per_cell.values():
        for a, b in itertools.pairwise(changes):
            assert a.off_step <= b.on_step, "one cell, two changes at once"
    static = _components(Grid.from_array(maps.truth))
    # the blocked cells only change on the steps of the schedule
    for step in sorted({c.on_step for c in schedule} | {c.off_step for c in schedule}):
        active = [c.cell for c in schedule if c.on_step <= step < c.off_step]
        assert len(active) <= spec.max_active
        assert sum(c.on_step == step for c in schedule) <= spec.cells_per_change
        grid = Grid.from_array(maps.truth)
        grid.set_blocked(active)
        assert _same_partition(static, _components(grid)), f"step {step} cuts the map"


def test_off_is_no_schedule() -> None:
    mission = _mission(3, enabled=False)
    assert _schedule(mission) == ()


def test_the_target_route_and_the_starts_stay_clear() -> None:
    mission = _mission(1)
    route = _route(mission)
    cells = protected_cells(mission, route)
    y = mission.target.start[1]
    assert {(x, y) for x in range(1, mission.map.width)} <= cells
    assert {(x, y + 1) for x in range(1, mission.map.width)} <= cells
    assert (0, 0) in cells, "the tracker's start"
    assert (1, 1) in cells, "a neighbour of the tracker's start"


@pytest.mark.parametrize("seed", range(30))
def test_keeps_connected_is_exact_where_it_allows(seed: int) -> None:
    rng = random.Random(seed)
    width, height = rng.randint(4, 9), rng.randint(4, 9)
    blocked = np.array([[rng.random() < 0.35 for _ in range(width)] for _ in range(height)])
    grid = Grid.from_array(blocked)
    before = _components(grid)
    for cell in list(before):
        if not keeps_connected(grid, cell):
            continue
        grid.set_blocked((cell,))
        after = _components(grid)
        grid.set_blocked((cell,), blocked=False)
        assert _same_partition(before, after), f"blocking {cell} cut the free cells"


def test_keeps_connected_refuses_a_corridor_cell() -> None:
    grid = Grid(5, 3, [(x, y) for x in range(5) for y in (0, 2)])
    assert not keeps_connected(grid, (2, 1))
    assert keeps_connected(grid, (0, 1)), "the end of a corridor cuts nothing off"


def test_the_player_applies_clears_and_skips_near_a_tracker() -> None:
    grid = Grid(20, 5)
    schedule = (
        ObstacleChange((15, 2), 1, 3),
        ObstacleChange((3, 2), 1, 2),  # within range of the tracker at (2.5, 2.5): skipped
        ObstacleChange((15, 2), 3, 5),  # the same cell again once it cleared
    )
    player = ChangePlayer(schedule, grid, clear_range_cells=3.0)
    assert player.play_through(1, [(2.5, 2.5)]) == [(1, (15, 2), True)]
    assert grid.is_blocked((15, 2))
    assert grid.is_free((3, 2))
    assert player.play_through(2, [(2.5, 2.5)]) == [], "the skipped cell has nothing to clear"
    assert player.play_through(4, [(2.5, 2.5)]) == [(3, (15, 2), False), (3, (15, 2), True)]
    assert player.active == {(15, 2)}
    assert player.play_through(9, []) == [(5, (15, 2), False)]
    assert grid.blocked_count() == 0


def test_the_player_skips_a_cut_the_schedule_did_not_foresee() -> None:
    grid = Grid(5, 3, [(x, y) for x in range(5) for y in (0, 2)])
    player = ChangePlayer((ObstacleChange((2, 1), 1, 4),), grid, clear_range_cells=0.5)
    assert player.play_through(1, []) == []
    assert grid.is_free((2, 1))


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        pytest.param({"min_duration_steps": 9, "max_duration_steps": 3}, "min_duration_steps"),
        pytest.param({"period_steps": 0}, "period_steps"),
        pytest.param({"max_active": 5000}, "max_active"),
        pytest.param({"enabled": 1}, "enabled"),
        pytest.param({"cells_per_change": 4.0}, "cells_per_change"),
        pytest.param({"typo": 1}, "typo"),
    ],
    ids=["durations", "period", "active", "strict-bool", "strict-int", "unknown-key"],
)
def test_bad_options_name_the_file_and_the_dotted_key(changes: dict[str, Any], key: str) -> None:
    with pytest.raises(ConfigError) as error:
        _mission(0, **changes)
    assert error.value.source == "changes.toml"
    assert error.value.key == f"map.changes.{key}"


def test_changes_need_an_unknown_area() -> None:
    data = _mission(0).model_dump(mode="python")
    data["map"]["areas"] = [{"kind": "open", "x": [0, data["map"]["width"]]}]
    with pytest.raises(ConfigError, match=r"map\.changes\.enabled: .*unknown areas"):
        parse_mission_dict(data, source="changes.toml")


def test_the_schedule_size_is_bounded() -> None:
    data = _mission(0).model_dump(mode="python")
    data["mission"]["max_steps"] = 100_000
    data["map"]["changes"].update(period_steps=1, cells_per_change=2)
    with pytest.raises(ConfigError, match=r"map\.changes: .* at most 100000"):
        parse_mission_dict(data, source="changes.toml")
