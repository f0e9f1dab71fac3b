"""Which virtual-target assignments a support tracker may obey.

An assignment moves a vehicle, so it must come from the main hunter this tracker elected itself
(``companion.core.election``), and it must not send two trackers onto one spot: every pair of
its cells, the main hunter's (the target's) included, must be at least ``min_separation_cells``
apart. A legitimate VTB-T formation keeps its rows ``vt_spacing_cells`` apart, so half that
spacing (never under one cell: distinct cells) separates a real formation from a forged one.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping

from companion.core.grid import Cell
from companion.core.mission import Mission
from companion.core.vtbt import VtAssignment

__all__ = [
    "NOT_AUTHOR",
    "NOT_ELECTED_MAIN",
    "SLOTS_TOO_CLOSE",
    "crowded_slots",
    "min_slot_separation_cells",
    "not_authored_by",
]

#: The assignment names another main hunter than the one this tracker elected.
NOT_ELECTED_MAIN = "not_elected_main"
#: Two of its cells are closer than the separation distance.
SLOTS_TOO_CLOSE = "slots_too_close"
#: Its ``main`` is not the sender that published it.
NOT_AUTHOR = "not_author"


def min_slot_separation_cells(mission: Mission) -> float:
    """The separation two slots of one assignment need: half the VTB-T spacing, at least 1."""
    return max(1.0, mission.pursuers.vt_spacing_cells / 2)


def crowded_slots(
    targets: Mapping[int, Cell], min_separation_cells: float
) -> tuple[int, int] | None:
    """The first pair of trackers (by sysid) whose cells are closer than the separation, or
    None when every pair is far enough apart (distances between cell centres)."""
    for (a, cell_a), (b, cell_b) in itertools.combinations(sorted(targets.items()), 2):
        if math.dist(cell_a, cell_b) < min_separation_cells:
            return (a, b)
    return None


def not_authored_by(assignment: VtAssignment, sender: int) -> str | None:
    """``NOT_AUTHOR`` when a published assignment names a main hunter other than its sender
    (only the main hunter publishes its assignment), else None."""
    return NOT_AUTHOR if assignment.main != sender else None
