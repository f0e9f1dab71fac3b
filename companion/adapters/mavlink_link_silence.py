"""How long the autopilot has been silent, in the vehicle's seconds, not counting our own lag.

The heartbeat alone cannot tell a lost radio in time: it comes at 1 Hz of wall time (PX4's and
the mock's stream rates are wall rates), so a silence of 1.5 s of the vehicle's time (the bound
docs/architecture.md's T3 asks) is 0.375 wall seconds at ``--speed 4``, less than one heartbeat
period. Every accepted packet from the autopilot proves the link, and telemetry comes at 10 Hz
or more, so the silence counted here is since the last accepted packet of any kind.

Measured in the vehicle's time: at a speed factor K a wall second of silence is K seconds the
vehicle flew on without us. But a loaded companion whose loop stalls 0.4 s has not heard the
radio for 0.4 s either, and that is not the radio's fault: the watchdog credits each of its
ticks at most its period plus ``LAG_ALLOWANCE_S`` (a loaded machine's ordinary lateness), so a
stall of our own loop adds at most that much silence. And
no timeout is shorter than ``MIN_TIMEOUT_WALL_S`` of wall time: on a sped-up mock the vehicle's
own process is scheduled by the same loaded machine, and a quarter-second hiccup of either is a
scheduler's, not a radio's.

Pure: fed with times by ``MavlinkLink``'s reader and watchdog; no clock, no I/O. The two
functions at the end say what a packet or a tick does to the folded ``VehicleState``.
"""

from __future__ import annotations

import math
from dataclasses import replace

from companion.protocol.vehicle_state import VehicleState

#: Silence (vehicle seconds) that flags a lost link: with the watchdog's tick and the way to the
#: flight's log, flagged within the 1.5 s docs/architecture.md (T3) asks.
LINK_TIMEOUT_S = 1.2
#: The shortest wall-time silence ever called a lost link (see the module docstring).
MIN_TIMEOUT_WALL_S = 0.25
#: How late (wall seconds) a watchdog tick may come and still count in full: a loaded machine
#: delays every tick a little (counted, or a cut would never be flagged there), a stall of
#: this process delays one tick a lot (not counted beyond this).
LAG_ALLOWANCE_S = 0.1
#: A silence this long (vehicle seconds) counts as an outage once it ends, even if too short to
#: be flagged: the vehicle's offboard-loss timer (PX4's COM_OF_LOSS_T, 1 s) may have run out
#: meanwhile (the same bound as our own stream stalls, companion/flight/failsafe.py).
OUTAGE_S = 0.5


class SilenceWatch:
    """The autopilot's silence since its last accepted packet.

    Args:
        timeout_s: silence (vehicle seconds) after which the link counts as lost.
        speed: vehicle seconds per wall second (the simulation speed; 1 on a real vehicle).
        tick_s: the watchdog's period (wall seconds); a tick that comes later than this plus
            ``LAG_ALLOWANCE_S`` is credited only that much.
        outage_s: see ``OUTAGE_S``.

    Attributes:
        silent: the silence reached ``timeout_s`` (until the next packet).
        silence_s: the silence so far, vehicle seconds (our own lag left out).
    """

    def __init__(
        self,
        timeout_s: float = LINK_TIMEOUT_S,
        *,
        speed: float = 1.0,
        tick_s: float = 0.02,
        outage_s: float = OUTAGE_S,
    ) -> None:
        for name, value in (("timeout_s", timeout_s), ("speed", speed), ("tick_s", tick_s)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        self.timeout_s = timeout_s
        self.speed = speed
        self.tick_s = tick_s
        self.outage_s = outage_s
        self.timeout_wall_s = max(timeout_s / speed, MIN_TIMEOUT_WALL_S)
        self.silent = False
        self._credited_wall_s = 0.0
        self._last_tick_s: float | None = None
        self._heard_once = False

    @property
    def silence_s(self) -> float:
        return self._credited_wall_s * self.speed

    def heard(self, now_s: float) -> float | None:
        """A packet was accepted at ``now_s``; the silence it ended (vehicle seconds) if that
        counts as an outage (``outage_s`` or longer), else None."""
        ended = self.silence_s if self._heard_once else 0.0
        self._heard_once = True
        self._credited_wall_s = 0.0
        self._last_tick_s = now_s
        self.silent = False
        return ended if ended >= self.outage_s else None

    def tick(self, now_s: float) -> bool:
        """The watchdog's tick at ``now_s``; True when the silence has just reached the
        timeout (once per silence)."""
        if not self._heard_once or self._last_tick_s is None:
            self._last_tick_s = now_s
            return False
        elapsed_s = max(0.0, now_s - self._last_tick_s)
        self._last_tick_s = now_s
        self._credited_wall_s += min(elapsed_s, self.tick_s + LAG_ALLOWANCE_S)
        if not self.silent and self._credited_wall_s >= self.timeout_wall_s:
            self.silent = True
            return True
        return False


def watch_for_link(
    timeout_s: float, *, speed: float, watchdog_period_s: float
) -> tuple[SilenceWatch, float]:
    """A watch for a link whose watchdog ticks every ``watchdog_period_s``, and the period the
    watchdog must tick at instead: ten ticks per timeout at least, so a silence is flagged
    within a tenth of the timeout of its reaching it."""
    watch = SilenceWatch(timeout_s, speed=speed, tick_s=watchdog_period_s)
    watch.tick_s = min(watchdog_period_s, watch.timeout_wall_s / 10)
    return watch, watch.tick_s


def after_packet(
    watch: SilenceWatch, state: VehicleState, now_s: float, *, closed: bool
) -> tuple[VehicleState, bool]:
    """An accepted packet at ``now_s`` after ``state``: the state it leaves (a long silence is
    an outage even though no heartbeat was missed) and whether it brought the link back."""
    was_silent = watch.silent
    outage_s = watch.heard(now_s)
    if state.heartbeats == 0 or closed:
        return state, False
    if outage_s is not None:
        # the packet proves the link as a heartbeat would: the next heartbeat's gap is
        # counted from here, so the same silence is not recorded twice
        state = replace(
            state,
            last_outage_end_s=now_s,
            last_outage_s=outage_s / watch.speed,
            last_heartbeat_s=now_s,
        )
    revived = was_silent and not state.link_alive
    if revived:
        state = replace(state, link_alive=True)
    return state, revived


def after_tick(watch: SilenceWatch, state: VehicleState, now_s: float) -> VehicleState | None:
    """The watchdog's tick at ``now_s``: the state with the link lost if the silence has just
    reached the timeout (and the link was up), else None."""
    if not watch.tick(now_s) or state.heartbeats == 0 or not state.link_alive:
        return None
    return replace(state, link_alive=False)
