"""The separation sweep: a few of its seeded missions, guarded, keep the separation and the
fence; unguarded, the same missions do not."""

from __future__ import annotations

from types import ModuleType

import pytest

from tests.tools.tool_loader import load_tool

#: 60: a goal the fence moved in was met at the target's speed and flown past, over the fence
SEEDS = [0, 1, 2, 60]


@pytest.fixture(scope="module")
def tool() -> ModuleType:
    return load_tool("separation_sweep")


def test_the_missions_converge_from_opposite_sides(tool: ModuleType) -> None:
    for seed in SEEDS:
        mission = tool.sweep_mission(seed)
        xs = sorted(x for x, _ in mission.pursuers.starts)
        assert mission.pursuers.count == 5
        assert xs[0] < mission.target.start[0] < xs[-1]
        assert mission.pursuers.separation_m == tool.SEPARATION_M


def test_guarded_runs_keep_the_separation_and_the_fence(tool: ModuleType) -> None:
    rows = tool.sweep(SEEDS)
    guarded = [r for r in rows if r.guard]
    assert [r.seed for r in guarded] == SEEDS
    for r in guarded:
        assert r.min_distance_m >= tool.SEPARATION_M, r
        assert (r.near_misses, r.uav_collisions, r.fence_breaches) == (0, 0, 0), r
        assert r.outcome == "caught", r
    baseline = [r for r in rows if not r.guard]
    assert min(r.min_distance_m for r in baseline) < tool.SEPARATION_M  # the guard is needed
    assert "near misses" in tool.table(rows)
