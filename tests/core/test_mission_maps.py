"""The map layers: truth and known masks from cells, rows and generators; starts stay free."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from companion.core.mission_loader import load_mission, parse_mission
from companion.core.mission_maps import build_maps

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = sorted((ROOT / "mission_configs").glob("*.toml"))

MINIMAL = """
[mission]
name = "t"
[map]
width = 20
height = 10
[[map.areas]]
kind = "open"
x = [0, 8]
[[map.areas]]
kind = "known"
x = [8, 14]
cells = [[9, 2], [10, 2]]
rows = ["..#...", "......"]
[[map.areas]]
kind = "unknown"
x = [14, 20]
generator = { density = 0.3, seed = 5 }
[target]
start = [3, 5]
[pursuers]
count = 1
starts = [[0, 5]]
"""


@pytest.mark.parametrize("path", MISSIONS, ids=[p.stem for p in MISSIONS])
def test_every_shipped_mission_loads_and_builds(path: Path) -> None:
    mission = load_mission(path)
    maps = build_maps(mission)
    assert maps.truth.shape == (mission.map.height, mission.map.width)
    assert len(maps.area_kinds) == mission.map.width
    # Trackers are only told about obstacles in known areas.
    for x, kind in enumerate(maps.area_kinds):
        if kind != "known":
            assert not maps.known[:, x].any()
        if kind == "open":
            assert not maps.truth[:, x].any()
    for start in mission.pursuers.starts:
        assert not maps.truth[start[1], start[0]]


def test_layers_from_cells_rows_and_generator() -> None:
    mission = parse_mission(MINIMAL, source="t.toml")
    maps = build_maps(mission)
    assert maps.truth[2, 9]
    assert maps.truth[2, 10]
    # rows are written north first: the first string is y = 1, its '#' at x = 8 + 2.
    assert maps.truth[1, 10]
    assert maps.known[2, 9]
    assert maps.known[1, 10]
    hidden = maps.hidden
    assert hidden[:, 14:].sum() > 0
    assert not hidden[:, :14].any()
    assert maps.area_at(0) == "open"
    assert maps.area_at(8) == "known"
    assert maps.area_at(19) == "unknown"
    assert maps.area_at(20) is None


def test_generator_is_deterministic_and_seeded() -> None:
    a = build_maps(parse_mission(MINIMAL)).truth
    b = build_maps(parse_mission(MINIMAL)).truth
    assert np.array_equal(a, b)
    other = build_maps(parse_mission(MINIMAL.replace("seed = 5", "seed = 6"))).truth
    assert not np.array_equal(a, other)


def test_generator_density_is_close_to_requested() -> None:
    mission = load_mission(ROOT / "mission_configs" / "three_areas.toml")
    maps = build_maps(mission)
    known_cols = [x for x, k in enumerate(maps.area_kinds) if k == "known"]
    density = maps.truth[:, known_cols].mean()
    assert 0.18 <= density <= 0.26


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("sizes", [(1, 1), (1, 3), (2, 3)], ids=["1x1", "1-3", "2-3"])
def test_generated_obstacles_never_cover_a_start_or_a_waypoint(
    seed: int, sizes: tuple[int, int]
) -> None:
    # Validation checks the starts against explicit obstacles only; this is why that suffices.
    text = (
        MINIMAL.replace('kind = "open"', 'kind = "unknown"', 1)
        .replace("generator = { density = 0.3, seed = 5 }", "")
        .replace(
            '[[map.areas]]\nkind = "unknown"\nx = [0, 8]',
            '[[map.areas]]\nkind = "unknown"\nx = [0, 8]\n'
            f"generator = {{ density = 0.6, seed = {seed}, min_size = {sizes[0]}, "
            f"max_size = {sizes[1]} }}",
        )
        .replace("start = [3, 5]", "start = [3, 5]\nroute = { waypoints = [[6, 1]] }")
        .replace("count = 1\nstarts = [[0, 5]]", "count = 2\nstarts = [[0, 5], [7, 9]]")
    )
    mission = parse_mission(text)
    assert mission.map.areas[0].generator is not None
    truth = build_maps(mission).truth
    assert truth[:, :8].mean() > 0.1  # crowded, so the keep-clear rule is exercised
    for x, y in [(3, 5), (6, 1), (0, 5), (7, 9)]:
        around = truth[max(0, y - 1) : y + 2, max(0, x - 1) : x + 2]
        assert not around.any()
