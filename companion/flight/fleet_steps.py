"""Whose step it is: a tracker's step count against the fleet's.

Each tracker counts steps on its own autopilot's clock from when it reached altitude, so two
trackers' counts differ by how late each started and by a tick of each side's loop. Two rules
keep the records comparable without letting a peer move our clock where it likes: a tracker
that started late joins the fleet's chase clock in its first steps (only forward, only by a
bounded lead), and a capture a peer announces is recorded at the step the peer said (only a few steps
back from ours, never ahead of it; a capture announced a little ahead of our clock is flown on
to). Pure: numbers in, numbers out.
"""

from __future__ import annotations

from collections.abc import Iterable

from companion.core.outcome import Outcome

#: For its first steps a tracker that started late joins the fleet's chase clock (the upper
#: median of its fresh peers'), if the fleet is at most this many steps ahead: a liar cannot
#: fast-forward it to max_steps, and the mock's world starts its chase when the first tracker
#: reaches altitude.
JOIN_WINDOW_STEPS = 3
MAX_JOIN_LEAD_STEPS = 30

#: A capture a peer announces is recorded at the step it says, if that is at most this many
#: steps before ours (the announcement's flight time plus a tick of each side's loop); a step
#: claimed earlier than that, or later than ours, is not believed and ours is kept.
MAX_RELAY_STEPS = 3


def fleet_chase_s(peer_chase_s: Iterable[float]) -> float | None:
    """The fleet's chase clock (simulated seconds since step 0), from the fresh peers' clocks
    (moved on to now): the upper median, None without any.

    The world's step 0 is when the first tracker reached altitude, so the fleet's clock is its
    earliest starters', not its typical member's: with two peers both later than the first (a
    loaded machine starts processes seconds apart), the lower median would pick a late one and
    leave the late trackers steps behind the world. From three peers on, one peer alone cannot
    set it; with two, one could, by at most ``MAX_JOIN_LEAD_STEPS`` and only in a tracker's
    first ``JOIN_WINDOW_STEPS`` (peers are members of the fleet, whose messages are signed).

    Clocks, not step numbers: a step number is a floor, the message leaves some way into the
    step (after the decision), and joining at a whole step floors once more, so a joiner by
    steps ran up to two steps behind the world (a catcher's record two steps off the truth's).
    """
    ordered = sorted(peer_chase_s)
    return ordered[len(ordered) // 2] if ordered else None


def join_chase_s(
    own_step: int, own_chase_s: float, fleet_chase_s: float | None, tick_s: float
) -> float | None:
    """The fleet's chase clock to join when ours reads ``own_chase_s`` (in step ``own_step``),
    None to keep our own: only in our first steps, only forward, only by a bounded lead."""
    if own_step >= JOIN_WINDOW_STEPS or fleet_chase_s is None:
        return None
    lead_s = fleet_chase_s - own_chase_s
    return fleet_chase_s if 0 < lead_s <= MAX_JOIN_LEAD_STEPS * tick_s else None


def relayed_capture_step(outcome: str, said: int | None, own_step: int) -> int | None:
    """The capture step to record for a capture we heard of at ``own_step`` (None: ours)."""
    if outcome != Outcome.CAUGHT.value or said is None:
        return None
    return said if own_step - MAX_RELAY_STEPS <= said <= own_step else None


def behind_the_capture(outcome: str | None, said: int | None, own_step: int) -> bool:
    """Whether a capture announced at ``said`` lies ahead of our clock by at most
    ``MAX_RELAY_STEPS``: then we fly on to that step, so the capture is recorded where it
    happened, not before the truth saw it."""
    return (
        outcome == Outcome.CAUGHT.value
        and said is not None
        and own_step < said <= own_step + MAX_RELAY_STEPS
    )
