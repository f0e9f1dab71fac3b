"""The serve loop's two times: simulated seconds (the world's) and wall seconds (the link's)."""

from __future__ import annotations

import time


class Clock:
    """``sim_s`` is advanced by the serve loop (already scaled by ``--speed``); ``wall_s()`` is
    real time since the clock was made, for stream rates and rate limits."""

    def __init__(self) -> None:
        self.sim_s = 0.0
        self._wall0 = time.monotonic()

    def wall_s(self) -> float:
        return time.monotonic() - self._wall0
