"""The flight's failsafe state machine: pure, fed with what the link says and when.

Once per tick the tracking loop hands the machine a ``VehicleView`` (link alive, armed, mode, the
end of the last heartbeat silence) and the setpoint stream's last stall, with the time; it
answers with one ``Verdict``: track on, hold and wait for the link, take OFFBOARD back, or end
the flight and why. No clock, no I/O: every rule below is tested with plain numbers.

The rules, in the order they are applied:

1. **Link lost** (no heartbeat for the link's timeout): hold and wait up to
   ``link_loss_timeout_s``; radio links come back more often than not. Past it, abort.
2. **Outage over** (a heartbeat after a silence, whether the radio or this process was stalled):
   open the re-engage window of ``reengage_window_s`` from now.
3. **Our own stall** (the setpoint stream paused for ``stall_sim_s`` simulated seconds or more):
   the vehicle was starved just as by an outage, so open the same window from the stall's end.
4. **Offboard-loss Hold inside the window**: the autopilot's own failsafe, caused by the
   silence, not by a pilot: ask for OFFBOARD back (the sequencer proves the stream first).
5. **Disarmed in flight**: a crash, a kill switch, a failure; abort, quoting the autopilot.
6. **Any other mode**: a pilot or another failsafe has the vehicle: stop commanding, abort.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

#: After an outage ends, a switch to Hold seen this soon (wall seconds) is taken for the
#: autopilot's offboard-loss failsafe, not a pilot, and OFFBOARD is asked for again.
REENGAGE_WINDOW_S = 3.0
#: A setpoint-stream stall this long (simulated seconds) may have tripped the vehicle's
#: offboard-loss timeout (PX4's COM_OF_LOSS_T, 1 s by default) and opens the same window.
STREAM_STALL_SIM_S = 0.5


class Action(enum.Enum):
    """What the tracking loop does with this tick."""

    TRACK = "track"  # decide and fly
    WAIT_FOR_LINK = "wait_for_link"  # hold; the link is down
    REENGAGE = "reengage"  # take OFFBOARD back, then go on
    ABORT = "abort"  # end the flight (``Verdict.reason`` says why)


@dataclass(frozen=True)
class VehicleView:
    """The part of the vehicle state the failsafe rules read.

    Attributes:
        link_alive: a heartbeat was heard within the link's timeout.
        armed: the autopilot reports itself armed.
        custom_mode: the autopilot's current custom mode.
        mode_name: the mode's name, for messages.
        in_failsafe_hold: the current mode is the flavour's Hold (where PX4's offboard loss and
            ArduPilot's GUIDED timeout leave the vehicle).
        last_outage_end_s: when the last heartbeat silence ended (None: never one).
        last_outage_s: how long that silence was.
    """

    link_alive: bool
    armed: bool
    custom_mode: int
    mode_name: str
    in_failsafe_hold: bool
    last_outage_end_s: float | None = None
    last_outage_s: float = 0.0


#: A setpoint-stream stall: (start time, length in wall seconds), as the streamer records it.
Stall = tuple[float, float]


@dataclass(frozen=True)
class Verdict:
    """The machine's answer for one tick.

    Attributes:
        action: what to do.
        reason: why the flight ends (``ABORT`` only).
        notices: progress lines worth telling the operator, in order.
        collision: the abort is a crash the autopilot reported as a collision.
    """

    action: Action
    reason: str = ""
    notices: tuple[str, ...] = ()
    collision: bool = False


class FailsafeMonitor:
    """The outage / stall / re-engage rules for one flight.

    Args:
        engaged_mode: the custom mode the companion engaged (OFFBOARD or GUIDED).
        link_loss_timeout_s: how long a lost link may stay lost before the flight is given up.
        speed: simulation speed factor (a wall stall lasts ``speed`` times longer for the
            autopilot's simulated clock).
        reengage_window_s: see ``REENGAGE_WINDOW_S``.
        stall_sim_s: see ``STREAM_STALL_SIM_S``.

    Attributes:
        link_outages: outages survived (heartbeat silences that ended).
        reengagements: times OFFBOARD was taken back.
    """

    def __init__(
        self,
        engaged_mode: int,
        *,
        link_loss_timeout_s: float,
        speed: float = 1.0,
        reengage_window_s: float = REENGAGE_WINDOW_S,
        stall_sim_s: float = STREAM_STALL_SIM_S,
    ) -> None:
        self.engaged_mode = engaged_mode
        self.link_loss_timeout_s = link_loss_timeout_s
        self.speed = speed
        self.reengage_window_s = reengage_window_s
        self.stall_sim_s = stall_sim_s
        self.link_outages = 0
        self.reengagements = 0
        self._down_since: float | None = None
        self._seen_outage_end: float | None = None
        self._seen_stall: Stall | None = None
        self._window_until = -math.inf

    def begin(self, view: VehicleView, stall: Stall | None) -> None:
        """Start watching: outages and stalls before tracking began are not this flight's."""
        self._seen_outage_end = view.last_outage_end_s
        self._seen_stall = stall

    def window_open(self, now_s: float) -> bool:
        """Whether a Hold seen now would be taken for the offboard-loss failsafe."""
        return now_s <= self._window_until

    def assess(
        self,
        now_s: float,
        view: VehicleView,
        stall: Stall | None,
        critical_text: str | None = None,
    ) -> Verdict:
        """Apply the rules to this tick's view (see the module docstring)."""
        if not view.link_alive:
            return self._link_down(now_s)
        self._down_since = None
        notices: list[str] = []
        if view.last_outage_end_s is not None and view.last_outage_end_s != self._seen_outage_end:
            self._seen_outage_end = view.last_outage_end_s
            self._window_until = now_s + self.reengage_window_s
            self.link_outages += 1
            notices.append(f"autopilot link back after {view.last_outage_s:.1f} s")
        if stall is not None and stall != self._seen_stall:
            self._seen_stall = stall
            if stall[1] * self.speed >= self.stall_sim_s:
                self._window_until = max(self._window_until, stall[0] + self.reengage_window_s)
                notices.append(f"setpoint stream stalled for {stall[1]:.2f} s")
        engaged = view.custom_mode == self.engaged_mode
        if not engaged and view.armed and view.in_failsafe_hold and self.window_open(now_s):
            return Verdict(Action.REENGAGE, notices=tuple(notices))
        return self._after_reengage(view, critical_text, tuple(notices))

    def reengaged(self) -> None:
        """OFFBOARD is back: count it and close the window."""
        self.reengagements += 1
        self._window_until = -math.inf

    def after_failed_reengage(self, view: VehicleView, critical_text: str | None = None) -> Verdict:
        """The verdict when taking OFFBOARD back did not work: rules 5 and 6 decide."""
        return self._after_reengage(view, critical_text, ())

    def _after_reengage(
        self, view: VehicleView, critical_text: str | None, notices: tuple[str, ...]
    ) -> Verdict:
        if not view.armed:
            why = f" ({critical_text})" if critical_text else ""
            collision = critical_text is not None and "collision" in critical_text.lower()
            return Verdict(
                Action.ABORT,
                reason=f"vehicle disarmed in flight{why}",
                notices=notices,
                collision=collision,
            )
        if view.custom_mode != self.engaged_mode:
            return Verdict(
                Action.ABORT, reason=f"mode taken away ({view.mode_name})", notices=notices
            )
        return Verdict(Action.TRACK, notices=notices)

    def _link_down(self, now_s: float) -> Verdict:
        if self._down_since is None:
            self._down_since = now_s
            return Verdict(
                Action.WAIT_FOR_LINK,
                notices=(
                    f"autopilot link lost: holding, waiting up to {self.link_loss_timeout_s:g} s"
                    " for it",
                ),
            )
        if now_s - self._down_since > self.link_loss_timeout_s:
            return Verdict(Action.ABORT, reason="autopilot link lost")
        return Verdict(Action.WAIT_FOR_LINK)
