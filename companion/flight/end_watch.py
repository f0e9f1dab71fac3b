"""When a chase has ended, from this tracker's own evidence: pure.

Caught: the pursuer's decision says so (its capture test, with the live margin). Escaped: the
target was last seen at the map's exit edge (or beyond it) and has not been seen for
``UNSEEN_TICKS`` ticks since; a target that merely drops out of sensor range mid-map has not
escaped.
"""

from __future__ import annotations

#: Ticks without a fresh sighting, after one at the exit edge, that make an escape.
UNSEEN_TICKS = 3
#: How close to the east edge (cells) a sighting counts as "at the exit".
EXIT_EDGE_CELLS = 1.5


class EscapeWatch:
    """Counts the ticks the target has gone unseen after it reached the exit edge."""

    def __init__(self, map_width_cells: int) -> None:
        self.map_width_cells = map_width_cells
        self._seen_near_exit = False
        self._unseen_ticks = 0

    def escaped(self, last_sighting_x: float | None, fresh: bool) -> bool:
        """Feed one tick: the last sighting's x (any age) and whether it is fresh."""
        if (
            last_sighting_x is not None
            and last_sighting_x >= self.map_width_cells - EXIT_EDGE_CELLS
        ):
            self._seen_near_exit = True
        self._unseen_ticks = 0 if fresh else self._unseen_ticks + 1
        return self._seen_near_exit and self._unseen_ticks >= UNSEEN_TICKS
