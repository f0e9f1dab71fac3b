"""Who is the main hunter: the paper's election (Algorithm 2) with hysteresis and a term.

Every tracker runs the election itself on its own view of the positions. Live, those views are
slightly stale and differ a little between trackers, so the plain "nearest tracker" rule would
let two near-equal trackers both elect themselves and swap the role back and forth. Two rules,
beyond the paper, keep the claims steady and make them converge:

* the incumbent keeps the role unless another tracker is nearer to the target by more than
  ``MAIN_SWITCH_MARGIN_CELLS``;
* when a fresh received assignment names another main hunter, the lower sysid of the two claims
  is the incumbent on every tracker;
* when the incumbent vanished (killed, cut off), the survivors elect at once on views that
  differ a little, and two near-equal trackers would each elect the other and neither take the
  role: the role goes to the lowest sysid among the trackers within the margin of the nearest.

Terms order the assignments for the followers (``companion.core.goal_selection`` drops one from
an older term than one it already obeyed): a term is the step of the election that gave the role,
and a main hunter that keeps the role against a rival's claim of the same or a newer term renews
its term to this step, so its assignments are never older than the rival's. A main hunter whose
lease lapsed (``companion.core.lease``) gives the role up with ``step_down``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping

from companion.core.geometry import Point
from companion.core.vtbt import VtAssignment, nearest_tracker

__all__ = [
    "MAIN_SWITCH_MARGIN_CELLS",
    "VT_ASSIGNMENT_MAX_AGE_STEPS",
    "MainHunterElection",
    "assignment_is_fresh",
]

#: A received VTB-T assignment older than this (in steps) is ignored in favour of our own.
VT_ASSIGNMENT_MAX_AGE_STEPS = 2
#: The main hunter changes only when another tracker is nearer to the target by more than this.
MAIN_SWITCH_MARGIN_CELLS = 1.0


def assignment_is_fresh(assignment: VtAssignment, step: int) -> bool:
    """Whether a received assignment is at most ``VT_ASSIGNMENT_MAX_AGE_STEPS`` old (and not
    from the future)."""
    return 0 <= step - assignment.step <= VT_ASSIGNMENT_MAX_AGE_STEPS


class MainHunterElection:
    """One tracker's running election: the main hunter it elected last and since when.

    Attributes:
        main: the main hunter elected last, None before the first election.
        term: the step of the election that made ``main`` the main hunter: monotonic, and the
            same on every tracker that saw the same positions.
    """

    def __init__(self) -> None:
        self.main: int | None = None
        self.term = 0
        # (step, main) of the last elections, as long as a received assignment stays fresh.
        self._history: deque[tuple[int, int]] = deque(maxlen=VT_ASSIGNMENT_MAX_AGE_STEPS + 1)

    def elected_since(self, main: int, step: int) -> bool:
        """Whether this tracker elected ``main`` at an election held at ``step`` or later.

        An assignment made at ``step`` is the elected main hunter's when this tracker elected
        its author then or since: one that was computed just before a handover still is.
        """
        return any(s >= step and m == main for s, m in self._history)

    def elect(
        self,
        positions: Mapping[int, Point],
        target: Point,
        received: VtAssignment | None,
        step: int,
    ) -> int:
        """Elect the main hunter for this step and remember it.

        Args:
            positions: every known tracker's position in cells, this one included.
            target: the point the trackers are measured against.
            received: the assignment last received from a main hunter, if any.
            step: this step.

        Returns:
            The main hunter's sysid.
        """
        main = self._winner(positions, target, received, step)
        rival = (
            received is not None
            and assignment_is_fresh(received, step)
            and received.main != main
            and received.main in positions
            and received.term >= self.term
        )
        if main != self.main or rival:
            self.main = main
            self.term = step
        self._history.append((step, main))
        return main

    def step_down(self) -> None:
        """Forget the incumbency: the next election is held afresh, as by a newcomer."""
        self.main = None
        self._history.clear()

    def _winner(
        self,
        positions: Mapping[int, Point],
        target: Point,
        received: VtAssignment | None,
        step: int,
    ) -> int:
        nearest = nearest_tracker(positions, target)
        claims = {m for m in (self.main,) if m is not None and m in positions}
        fresh = received is not None and assignment_is_fresh(received, step)
        if fresh and received is not None and received.main in positions:
            claims.add(received.main)

        def distance(sysid: int) -> float:
            x, y = positions[sysid]
            return math.hypot(x - target[0], y - target[1])

        if not claims:
            if self.main is not None and self.main not in positions:
                best = distance(nearest) + MAIN_SWITCH_MARGIN_CELLS
                return min(s for s in positions if distance(s) <= best)
            return nearest
        incumbent = min(claims)
        if incumbent == nearest:
            return nearest

        if distance(nearest) < distance(incumbent) - MAIN_SWITCH_MARGIN_CELLS:
            return nearest
        return incumbent
