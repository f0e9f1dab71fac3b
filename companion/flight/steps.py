"""Steps on the autopilot's clock: the one definition of "step" the companion and the mock share.

Step k is the instant ``k * tick_s`` after tracking began, measured on the autopilot's own boot
clock (``time_boot_ms`` of LOCAL_POSITION_NED). On a real vehicle that clock runs at wall speed;
in the mock it is the simulated clock that also counts the world's steps, so a loaded machine
that slows the simulation slows the companion's steps with it instead of letting the two drift
apart. Pure: the caller passes the times in.
"""

from __future__ import annotations

import math

from companion.flight.fleet_steps import join_chase_s


class StepClock:
    """Maps autopilot boot times (ms) to steps of ``tick_s`` since ``start_ms``.

    Steps never go backwards: an autopilot clock that jumps back (a reboot) holds the step where
    it was until its time catches up again.
    """

    def __init__(self, tick_s: float, start_ms: int) -> None:
        if not (math.isfinite(tick_s) and tick_s > 0):
            raise ValueError(f"tick_s must be finite and > 0, got {tick_s}")
        self.tick_ms = tick_s * 1000.0
        self.start_ms = start_ms
        self._last_step = 0
        #: whether this clock joined its fleet's (once at most: ``join_fleet``)
        self.joined = False

    def step_at(self, time_ms: int) -> int:
        """The step the autopilot's clock is in at ``time_ms`` (never less than the last one)."""
        # A hair of slack so a sample stamped exactly on a boundary counts for that step.
        step = math.floor((time_ms - self.start_ms) / self.tick_ms + 1e-9)
        self._last_step = max(self._last_step, step)
        return self._last_step

    def chase_s(self, time_ms: int) -> float:
        """Simulated seconds since step 0 at autopilot time ``time_ms``."""
        return (time_ms - self.start_ms) / 1000.0

    def join(self, chase_s: float, time_ms: int) -> bool:
        """Count from an earlier start, so that ``time_ms`` is ``chase_s`` into the chase (a
        tracker that started tracking after its fleet joins the fleet's clock). Never moves
        the start later.

        Returns:
            Whether the start moved.
        """
        start_ms = round(time_ms - chase_s * 1000.0)
        if start_ms >= self.start_ms:
            return False
        self.start_ms = start_ms
        return True

    def join_fleet(self, time_ms: int, fleet_chase_s: float | None) -> float | None:
        """Join the fleet's chase clock once, by ``fleet_steps.join_chase_s``'s rule (early,
        forward, bounded); the chase time joined, or None."""
        if self.joined:
            return None
        tick_s = self.tick_ms / 1000.0
        joined = join_chase_s(self.step_at(time_ms), self.chase_s(time_ms), fleet_chase_s, tick_s)
        if joined is not None:
            self.join(joined, time_ms)
            self.joined = True
        return joined

    def boundary_ms(self, step: int) -> float:
        """The autopilot time at which ``step`` begins."""
        return self.start_ms + step * self.tick_ms
