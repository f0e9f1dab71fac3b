"""The radio's round trip from MAVLink TIMESYNC, sans I/O.

A request carries our time in ``ts1`` (with ``tc1 = 0``); the autopilot's reply echoes it in
``ts1`` with its own time in ``tc1``. Only echoes of requests we sent and still remember count,
so an autopilot's own requests and replies to somebody else's never skew the figure.
"""

from __future__ import annotations

from collections import deque
from typing import Protocol

from companion.core.link_delay import RoundTrip

NS_PER_S = 1_000_000_000
#: TIMESYNC requests remembered for their replies (a few periods of a lossy radio)
PENDING_REQUESTS = 8


class TimesyncFields(Protocol):
    """The two fields of a TIMESYNC message this module reads."""

    tc1: int
    ts1: int


class TimesyncProbe:
    """Stamps our TIMESYNC requests and measures the round trip from their replies."""

    def __init__(self) -> None:
        #: the smoothed round trip, from the replies so far
        self.round_trip = RoundTrip()
        self._sent_ns: deque[int] = deque(maxlen=PENDING_REQUESTS)

    def stamp(self, now_s: float) -> int:
        """The ``ts1`` of a request sent at ``now_s`` (the caller's clock), remembered."""
        stamp_ns = int(now_s * NS_PER_S)
        self._sent_ns.append(stamp_ns)
        return stamp_ns

    def on_timesync(self, msg: TimesyncFields, now_s: float) -> None:
        """A TIMESYNC received at ``now_s``: a reply to one of ours adds a round trip."""
        # tc1 == 0 is the autopilot's own request, not a reply
        if msg.tc1 != 0 and msg.ts1 in self._sent_ns:
            self._sent_ns.remove(msg.ts1)
            self.round_trip.add(now_s - msg.ts1 / NS_PER_S)
