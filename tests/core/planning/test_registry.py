"""The planner registry and the package's public surface."""

from __future__ import annotations

import pytest

import companion.core.planning as planning
from companion.core.grid import Grid
from companion.core.planning import PLANNERS, make_planner


def test_registry_names() -> None:
    assert set(PLANNERS) >= {"astar", "straight"}


@pytest.mark.parametrize("name", sorted(PLANNERS))
def test_every_registered_planner_follows_the_protocol(name: str) -> None:
    planner = make_planner(name, Grid(4, 4))
    assert planner.name == name
    plan = planner.replan((0, 0), (3, 3))
    assert plan.planner == name
    assert plan.ok
    planner.reset()


def test_unknown_name_lists_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="valid names: astar"):
        make_planner("dijkstra", Grid(4, 4))


def test_unknown_option_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="bad options"):
        make_planner("astar", Grid(4, 4), epsilon_start=3.0)


def test_reexports() -> None:
    for name in ("Plan", "PlanStatus", "Budget", "UNLIMITED", "Planner", "PLANNERS"):
        assert hasattr(planning, name)
