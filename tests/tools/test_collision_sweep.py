"""The collision sweep's random maps: the default follower never hits a hidden obstacle.

The test flies the first ``SEEDS`` maps of ``tools/collision_sweep.py`` (about 10 s on an idle
2-core box, twice that when it is loaded). Seeds 31, 47, 59, 76 and 88 among them crashed with
shortcuts over the belief grid; the tool itself runs 1000 and more.
"""

from __future__ import annotations

from types import ModuleType

import pytest

from tests.tools.tool_loader import load_tool

SEEDS = 200


@pytest.fixture(scope="module")
def sweep_tool() -> ModuleType:
    return load_tool("collision_sweep")


def test_random_maps_are_seeded_and_have_an_unknown_area(sweep_tool: ModuleType) -> None:
    a, b = sweep_tool.random_mission(5), sweep_tool.random_mission(5)
    assert a == b
    assert a != sweep_tool.random_mission(6)
    assert a.map.areas[-1].kind == "unknown"
    assert a.map.areas[-1].generator is not None


def test_the_default_follower_never_collides_on_random_maps(sweep_tool: ModuleType) -> None:
    rows = sweep_tool.sweep(range(SEEDS), ("any_angle",), workers=1)
    assert len(rows) == SEEDS
    crashed = [(r.seed, r.crash) for r in rows if r.collisions]
    assert crashed == []
    # the maps are chases, not walkovers: many are caught, some are not (a tracker brakes
    # before cells it has not seen, companion.core.run_out, so short sensors catch fewer)
    caught = sum(r.caught_step is not None for r in rows)
    assert SEEDS // 3 < caught < SEEDS


def test_the_table_has_a_line_per_mode_and_method(
    sweep_tool: ModuleType, capsys: pytest.CaptureFixture[str]
) -> None:
    assert sweep_tool.main(["--runs", "2", "--seed", "31"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].split()[:3] == ["mode", "method", "runs"]
    assert any(line.split()[:3] == ["any_angle", "all", "2"] for line in lines)
    assert any(line.split()[:3] == ["cell_centres", "all", "2"] for line in lines)
