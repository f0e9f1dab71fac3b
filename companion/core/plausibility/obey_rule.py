"""Whether a support tracker obeys a received assignment: one rule for every strategy.

A received assignment (VTB-T's slots, or the interception strategy's plan, which travels in the
same message) is obeyed only when it is another tracker's, fresh, from the main hunter this
tracker elected itself, not from an older term than one already obeyed (followers never act on
two terms at once: ``companion.core.lease``), has a slot for this tracker on the map, and keeps
every pair of trackers apart (``companion.core.plausibility.assignments``). Anything else is
counted by reason and the tracker flies its own.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

from companion.core.election import assignment_is_fresh
from companion.core.grid import Grid
from companion.core.plausibility.assignments import (
    NOT_ELECTED_MAIN,
    SLOTS_TOO_CLOSE,
    crowded_slots,
)
from companion.core.vtbt import VtAssignment

__all__ = ["NO_SLOT", "OLDER_TERM", "STALE", "ObeyRule"]

#: Older than ``companion.core.election.VT_ASSIGNMENT_MAX_AGE_STEPS`` (or from the future).
STALE = "stale"
#: An assignment from an older term than one already obeyed.
OLDER_TERM = "older_term"
#: No slot for this tracker, or one off the map.
NO_SLOT = "no_slot"


class ObeyRule:
    """The obey decision of one support tracker, with its drop counts.

    Args:
        sysid: this tracker's sysid.
        belief: its belief grid (a slot must be on it).
        min_separation_cells: how far apart every two slots must be.

    Attributes:
        drops: received assignments not obeyed, by reason (``stale``, ``older_term``,
            ``not_elected_main``, ``no_slot``, ``slots_too_close``).
    """

    def __init__(self, sysid: int, belief: Grid, min_separation_cells: float) -> None:
        self._sysid = sysid
        self._belief = belief
        self._min_separation_cells = min_separation_cells
        self.drops: Counter[str] = Counter()
        #: the newest term of an assignment obeyed
        self._obeyed_term = -1

    def obeys(
        self, received: VtAssignment, step: int, elected_since: Callable[[int, int], bool]
    ) -> bool:
        """Whether to fly ``received`` at ``step``; ``elected_since(main, step)`` says whether
        this tracker has had ``main`` as its main hunter since that step. Our own is never
        obeyed (nor counted)."""
        if received.main == self._sysid:
            return False
        reason: str | None = None
        cell = received.targets.get(self._sysid)
        if not assignment_is_fresh(received, step):
            reason = STALE
        elif received.term < self._obeyed_term:
            reason = OLDER_TERM
        elif not elected_since(received.main, received.step):
            reason = NOT_ELECTED_MAIN
        elif cell is None or not self._belief.in_bounds(cell):
            reason = NO_SLOT
        elif crowded_slots(received.targets, self._min_separation_cells) is not None:
            reason = SLOTS_TOO_CLOSE
        if reason is not None:
            self.drops[reason] += 1
            return False
        self._obeyed_term = max(self._obeyed_term, received.term)
        return True
