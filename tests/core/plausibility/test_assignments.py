"""Assignment checks: the separation of slots and the authorship of a published assignment."""

from __future__ import annotations

from typing import Any

import pytest

from companion.core.grid import Cell
from companion.core.mission import parse_mission_dict
from companion.core.plausibility.assignments import (
    NOT_AUTHOR,
    crowded_slots,
    min_slot_separation_cells,
    not_authored_by,
)
from companion.core.vtbt import VtAssignment


def _mission(spacing: int) -> Any:
    return parse_mission_dict(
        {
            "mission": {"name": "slots"},
            "map": {"width": 20, "height": 12, "areas": [{"kind": "open", "x": [0, 20]}]},
            "target": {"start": [8, 6]},
            "pursuers": {"count": 2, "starts": [[1, 2], [1, 8]], "vt_spacing_cells": spacing},
        }
    )


@pytest.mark.parametrize(
    ("spacing", "separation"),
    [pytest.param(1, 1.0, id="never-under-a-cell"), pytest.param(4, 2.0, id="half-the-spacing")],
)
def test_the_separation_is_half_the_formation_spacing(spacing: int, separation: float) -> None:
    assert min_slot_separation_cells(_mission(spacing)) == separation


@pytest.mark.parametrize(
    ("targets", "crowded"),
    [
        pytest.param({2: (5, 5), 3: (5, 8), 4: (5, 2)}, None, id="a-formation"),
        pytest.param({2: (5, 5), 3: (5, 5)}, (2, 3), id="one-slot-for-two"),
        pytest.param({2: (5, 5), 3: (9, 9), 4: (6, 6)}, (2, 4), id="diagonal-neighbours"),
    ],
)
def test_crowded_slots_finds_the_first_pair_too_close(
    targets: dict[int, Cell], crowded: tuple[int, int] | None
) -> None:
    assert crowded_slots(targets, 1.5) == crowded


@pytest.mark.parametrize(
    ("sender", "reason"),
    [pytest.param(3, None, id="the-main-itself"), pytest.param(4, NOT_AUTHOR, id="another")],
)
def test_only_the_main_hunter_publishes_its_assignment(sender: int, reason: str | None) -> None:
    assignment = VtAssignment(term=0, main=3, targets={3: (1, 1)})
    assert not_authored_by(assignment, sender) == reason
