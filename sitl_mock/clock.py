"""The serve loop's two times: simulated seconds (the world's) and wall seconds (the link's)."""

from __future__ import annotations

import time
from collections.abc import Callable


class Clock:
    """``sim_s`` is advanced by the serve loop (already scaled by ``--speed``); ``wall_s()`` is
    real time since the clock was made, for stream rates and rate limits.

    Args:
        wall: the wall clock (monotonic seconds); the serve loop passes its event loop's clock,
            so a test's fast-forwarded loop drives the whole vehicle in virtual time.
    """

    def __init__(self, wall: Callable[[], float] = time.monotonic) -> None:
        self.sim_s = 0.0
        self._wall = wall
        self._wall0 = wall()

    def wall_s(self) -> float:
        return self._wall() - self._wall0
