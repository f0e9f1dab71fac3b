"""Flights that crashed with line-of-sight shortcuts over the belief grid, flown again.

With shortcuts over the belief (unsensed cells free), a tracker beside an obstacle face cut its
corner through cells it had never seen and hit hidden obstacles: on the paper's map, in the
Fig. 5 sweep's "direct" route (``tools/reproduce_paper.py``), these three runs ended aborted at
the points given. Neither way of flying a path may crash there now.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

from companion.core.mission_sections import Method, PathFollowing
from sitl_mock.lockstep import run_lockstep

ROOT = Path(__file__).resolve().parents[2]


def _load_tool(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def reproduce_paper() -> ModuleType:
    return _load_tool("reproduce_paper")


@pytest.mark.parametrize("mode", ["any_angle", "cell_centres"])
@pytest.mark.parametrize(
    ("method", "speed_ratio", "distance", "seed"),
    [
        # crashed at step 85 at (86.04, 30.0), the unknown area's first obstacles
        pytest.param("bt-opp", 1.0, 12, 3, id="bt-opp-a1-d12-seed3"),
        # crashed at step 88 at (89.33, 30.0)
        pytest.param("bt-opp", 1.0, 28, 3, id="bt-opp-a1-d28-seed3"),
        # crashed at step 51 at (65.36, 38.0): OPP has no map, the known area is unknown to it
        pytest.param("opp", 1.25, 28, 2, id="opp-a1.25-d28-seed2"),
    ],
)
def test_the_shortcut_crash_cases_fly_without_a_collision(
    reproduce_paper: ModuleType,
    method: Method,
    speed_ratio: float,
    distance: int,
    seed: int,
    mode: PathFollowing,
) -> None:
    config = reproduce_paper.Config(
        "fig5", method, speed_ratio, distance, 1, seed, vtbt=False, route="direct"
    )
    mission = reproduce_paper.build_mission(config).with_overrides(
        planners={"path_following": mode}
    )
    result = run_lockstep(mission).result
    assert result.uavs["2"].collisions == 0
    assert result.outcome in {"caught", "escaped"}
