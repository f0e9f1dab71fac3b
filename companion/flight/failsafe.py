"""The flight's failsafe state machine: pure, fed with what the link says and when.

Once per tick the tracking loop hands the machine a ``VehicleView`` (link alive, armed, mode, the
end of the last heartbeat silence), the setpoint stream's recent stalls and the autopilot's last
offboard-loss failsafe STATUSTEXT, with the time; it answers with one ``Verdict``: track on, hold
(wait for the link, or a moment for the autopilot to say why it left OFFBOARD), take OFFBOARD
back, or end the flight and why. No clock, no I/O: every rule below is tested with plain numbers.

What happened since OFFBOARD was engaged counts, even before tracking began: a stall in the
last metres of the climb starves the vehicle just the same, and its Hold shows up a tick later.

The rules, in the order they are applied:

1. **Link lost** (no heartbeat for the link's timeout): hold and wait up to
   ``link_loss_timeout_s``; radio links come back more often than not. Past it, abort.
2. **Outage over** (a heartbeat after a silence, whether the radio or this process was stalled):
   open the re-engage window of ``reengage_window_s`` from now.
3. **Our own stall** (the setpoint stream paused for ``stall_sim_s`` simulated seconds or more):
   the vehicle was starved just as by an outage, so open the same window from the stall's end.
4. **Offboard-loss Hold inside the window**: the autopilot's own failsafe, caused by the
   silence, not by a pilot: ask for OFFBOARD back (the sequencer proves the stream first).
5. **Offboard-loss Hold the autopilot announced**: the vehicle fell into Hold right after a
   STATUSTEXT naming an offboard-loss failsafe (PX4: "Failsafe enabled: no offboard"; the mock:
   "Failsafe: offboard signal lost, switching to Hold"), received since OFFBOARD was last
   engaged: the stream did not reach it in time, whoever was starved (this process, the radio,
   the autopilot's own input). Re-engaged at most ``max_failsafe_reengagements`` times, then the
   flight ends. A pilot's or ground station's mode change comes with no such text: rule 8
   (what PX4 sends, and why: docs/architecture.md 6.5a).
6. **Hold with no word yet**: the text may trail the heartbeat that shows the mode; hold for up
   to ``text_grace_sim_s`` (simulated) before rule 8 decides.
7. **Disarmed in flight**: a crash, a kill switch, a failure; abort, quoting the autopilot.
8. **Any other mode**: a pilot or another failsafe has the vehicle: stop commanding, abort.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable
from dataclasses import dataclass

#: After an outage ends, a switch to Hold seen this soon (wall seconds) is taken for the
#: autopilot's offboard-loss failsafe, not a pilot, and OFFBOARD is asked for again.
REENGAGE_WINDOW_S = 3.0
#: A setpoint-stream stall this long (simulated seconds) may have tripped the vehicle's
#: offboard-loss timeout (PX4's COM_OF_LOSS_T, 1 s by default) and opens the same window.
STREAM_STALL_SIM_S = 0.5
#: Times per flight OFFBOARD is taken back on the autopilot's word alone (rule 5): a process that
#: keeps starving its vehicle should not keep flying it.
MAX_FAILSAFE_REENGAGEMENTS = 3
#: How long (simulated seconds) a Hold may wait for the autopilot's failsafe text (rule 6):
#: PX4 sends its heartbeat at 1 Hz and its STATUSTEXTs from a queue, in either order.
TEXT_GRACE_SIM_S = 1.0


def is_offboard_loss_text(text: str) -> bool:
    """Whether a STATUSTEXT reports the autopilot's offboard-loss failsafe.

    PX4 before 1.14 says "Failsafe enabled: no offboard"; the mock says "Failsafe: offboard
    signal lost, switching to Hold". PX4 1.14's plain "Failsafe activated" names no cause (the
    cause is in its EVENT message) and may be a geofence or a battery: it does not count.
    """
    lowered = text.lower()
    return "offboard" in lowered and (
        "failsafe" in lowered or "no offboard" in lowered or "signal lost" in lowered
    )


class Action(enum.Enum):
    """What the tracking loop does with this tick."""

    TRACK = "track"  # decide and fly
    WAIT_FOR_LINK = "wait_for_link"  # hold; the link is down
    SETTLE = "settle"  # hold a tick: out of OFFBOARD, the autopilot has not said why yet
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


#: A setpoint-stream stall: (end time, length in wall seconds), as the streamer records it.
Stall = tuple[float, float]
#: An autopilot STATUSTEXT that reported an offboard-loss failsafe: (receive time, text).
FailsafeText = tuple[float, str]


@dataclass(frozen=True)
class Verdict:
    """The machine's answer for one tick.

    Attributes:
        action: what to do.
        reason: why the flight ends (``ABORT`` only).
        notices: progress lines worth telling the operator, in order.
        collision: the abort is a crash the autopilot reported as a collision.
        announced: a ``REENGAGE`` on the autopilot's failsafe text alone (rule 5).
    """

    action: Action
    reason: str = ""
    notices: tuple[str, ...] = ()
    collision: bool = False
    announced: bool = False


class FailsafeMonitor:
    """The outage / stall / re-engage rules for one flight.

    Args:
        engaged_mode: the custom mode the companion engaged (OFFBOARD or GUIDED).
        link_loss_timeout_s: how long a lost link may stay lost before the flight is given up.
        speed: simulation speed factor (a wall stall lasts ``speed`` times longer for the
            autopilot's simulated clock).
        reengage_window_s: see ``REENGAGE_WINDOW_S``.
        stall_sim_s: see ``STREAM_STALL_SIM_S``.
        max_failsafe_reengagements: see ``MAX_FAILSAFE_REENGAGEMENTS``.
        text_grace_sim_s: see ``TEXT_GRACE_SIM_S``.

    Attributes:
        link_outages: outages survived (heartbeat silences that ended).
        reengagements: times OFFBOARD was taken back.
        failsafe_reengagements: of those, the ones on the autopilot's failsafe text alone.
    """

    def __init__(
        self,
        engaged_mode: int,
        *,
        link_loss_timeout_s: float,
        speed: float = 1.0,
        reengage_window_s: float = REENGAGE_WINDOW_S,
        stall_sim_s: float = STREAM_STALL_SIM_S,
        max_failsafe_reengagements: int = MAX_FAILSAFE_REENGAGEMENTS,
        text_grace_sim_s: float = TEXT_GRACE_SIM_S,
    ) -> None:
        self.engaged_mode = engaged_mode
        self.link_loss_timeout_s = link_loss_timeout_s
        self.speed = speed
        self.reengage_window_s = reengage_window_s
        self.stall_sim_s = stall_sim_s
        self.max_failsafe_reengagements = max_failsafe_reengagements
        self.text_grace_s = text_grace_sim_s / speed
        self.link_outages = 0
        self.reengagements = 0
        self.failsafe_reengagements = 0
        self._down_since: float | None = None
        self._seen_outage_end: float | None = None
        self._seen_stall_end = -math.inf
        self._engaged_since = -math.inf
        self._window_until = -math.inf
        self._unexplained_since: float | None = None

    def begin(
        self,
        view: VehicleView,
        stalls: Iterable[Stall],
        engaged_since_s: float | None = None,
        *,
        climb_reengagements: int = 0,
    ) -> None:
        """Start watching. Outages and stalls that ended before ``engaged_since_s`` (when
        OFFBOARD was engaged; None: now, the latest of them) are not this flight's; OFFBOARD
        taken back during the climb (on the autopilot's word) counts against the bound."""
        self.reengagements += climb_reengagements
        self.failsafe_reengagements += climb_reengagements
        ends = [end for end, _ in stalls]
        if engaged_since_s is None:
            self._seen_outage_end = view.last_outage_end_s
            self._seen_stall_end = max(ends, default=-math.inf)
            return
        self._engaged_since = engaged_since_s
        outage_end = view.last_outage_end_s
        if outage_end is not None and outage_end < engaged_since_s:
            self._seen_outage_end = outage_end
        self._seen_stall_end = max(
            (end for end in ends if end < engaged_since_s), default=-math.inf
        )

    def window_open(self, now_s: float) -> bool:
        """Whether a Hold seen now would be taken for the offboard-loss failsafe."""
        return now_s <= self._window_until

    def assess(
        self,
        now_s: float,
        view: VehicleView,
        stalls: Iterable[Stall] = (),
        critical_text: str | None = None,
        failsafe_text: FailsafeText | None = None,
    ) -> Verdict:
        """Apply the rules to this tick's view (see the module docstring).

        ``stalls``: the stream's recent stalls (those already seen are skipped);
        ``failsafe_text``: the last offboard-loss STATUSTEXT (``is_offboard_loss_text``).
        """
        if not view.link_alive:
            return self._link_down(now_s)
        self._down_since = None
        notices: list[str] = []
        if view.last_outage_end_s is not None and view.last_outage_end_s != self._seen_outage_end:
            self._seen_outage_end = view.last_outage_end_s
            self._window_until = now_s + self.reengage_window_s
            self.link_outages += 1
            notices.append(f"autopilot link back after {view.last_outage_s:.1f} s")
        for end_s, length_s in sorted(stalls):
            if end_s <= self._seen_stall_end:
                continue
            self._seen_stall_end = end_s
            if length_s * self.speed >= self.stall_sim_s:
                self._window_until = max(self._window_until, end_s + self.reengage_window_s)
                notices.append(f"setpoint stream stalled for {length_s:.2f} s")
        if view.custom_mode == self.engaged_mode or not view.armed:
            self._unexplained_since = None
        elif view.in_failsafe_hold:
            if self.window_open(now_s):
                return Verdict(Action.REENGAGE, notices=tuple(notices))
            if self._announced(now_s, failsafe_text):
                self._unexplained_since = None
                if self.failsafe_reengagements >= self.max_failsafe_reengagements:
                    return Verdict(
                        Action.ABORT,
                        reason=(
                            f"offboard lost {self.failsafe_reengagements + 1} times"
                            f" ({view.mode_name})"
                        ),
                        notices=tuple(notices),
                    )
                return Verdict(Action.REENGAGE, notices=tuple(notices), announced=True)
            if self._unexplained_since is None:
                self._unexplained_since = now_s
            if now_s - self._unexplained_since < self.text_grace_s:
                return Verdict(Action.SETTLE, notices=tuple(notices))
        return self._after_reengage(view, critical_text, tuple(notices))

    def reengaged(self, now_s: float, *, announced: bool = False) -> None:
        """OFFBOARD is back (at ``now_s``): count it, close the window, and from now on only a
        newer failsafe text counts."""
        self.reengagements += 1
        if announced:
            self.failsafe_reengagements += 1
        self._window_until = -math.inf
        self._engaged_since = now_s
        self._unexplained_since = None

    def after_failed_reengage(self, view: VehicleView, critical_text: str | None = None) -> Verdict:
        """The verdict when taking OFFBOARD back did not work: rules 7 and 8 decide."""
        return self._after_reengage(view, critical_text, ())

    def _announced(self, now_s: float, failsafe_text: FailsafeText | None) -> bool:
        if failsafe_text is None:
            return False
        said_s = failsafe_text[0]
        return said_s >= self._engaged_since and now_s - said_s <= self.reengage_window_s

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
