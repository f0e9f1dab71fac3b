"""Whose step it is: a tracker's step count against the fleet's.

Each tracker counts steps on its own autopilot's clock from when it reached altitude, so two
trackers' counts differ by how late each started and by a tick of each side's loop. Two rules
keep the records comparable without letting a peer move our clock where it likes: a tracker
that started late joins the fleet's step for its first steps (only forward, only by a bounded
lead), and a capture a peer announces is recorded at the step the peer said (only a few steps
back from ours, never ahead of it; a capture announced a little ahead of our clock is flown on
to). Pure: numbers in, numbers out.
"""

from __future__ import annotations

from collections.abc import Iterable

from companion.core.outcome import Outcome

#: For its first steps a tracker that started late joins the fleet's step (the median of its
#: fresh peers'), if the fleet is at most this far ahead: a liar cannot fast-forward it to
#: max_steps, and the mock's world starts its chase when the first tracker reaches altitude.
JOIN_WINDOW_STEPS = 3
MAX_JOIN_LEAD_STEPS = 30

#: A capture a peer announces is recorded at the step it says, if that is at most this many
#: steps before ours (the announcement's flight time plus a tick of each side's loop); a step
#: claimed earlier than that, or later than ours, is not believed and ours is kept.
MAX_RELAY_STEPS = 3


def fleet_step(peer_steps: Iterable[int]) -> int | None:
    """The chase step the fleet is at, from the fresh peers' steps (moved on to now): the upper
    median, None without any.

    The world's step 0 is when the first tracker reached altitude, so the fleet's step is its
    earliest starters', not its typical member's: with two peers both later than the first (a
    loaded machine starts processes seconds apart), the lower median would pick a late one and
    leave the late trackers steps behind the world. From three peers on, one peer alone cannot
    set it; with two, one could, by at most ``MAX_JOIN_LEAD_STEPS`` and only in a tracker's
    first ``JOIN_WINDOW_STEPS`` (peers are members of the fleet, whose messages are signed).
    """
    ordered = sorted(peer_steps)
    return ordered[len(ordered) // 2] if ordered else None


def join_step(own_step: int, fleet_step: int | None) -> int | None:
    """The fleet's step to join at ``own_step``, None to keep our own count."""
    if own_step >= JOIN_WINDOW_STEPS or fleet_step is None:
        return None
    return fleet_step if 0 < fleet_step - own_step <= MAX_JOIN_LEAD_STEPS else None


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
