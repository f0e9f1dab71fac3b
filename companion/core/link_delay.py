"""How late the vehicle's link makes the companion: the radio's round trip, smoothed, and the
carrot's lead that makes up for it.

A position from the vehicle is already old when a setpoint is computed from it (the time it
crossed the radio plus the time it waited here), and the setpoint crosses the radio again
before the autopilot acts on it. Over a perfect link ``pace.LOOKAHEAD_S`` covers the local part
(telemetry and stream periods); over a delayed radio the carrot must lead by the link's round
trip as well, or it lands at or behind the vehicle and the position controller's pull works
against the velocity feed-forward (docs/across-hosts.md).

The round trip is measured from TIMESYNC exchanges (the request's time comes back in the
reply), smoothed as TCP smooths its RTT (RFC 6298: gain 1/8) and bounded, so one late reply
cannot fling the carrot far ahead.

PURE: times in seconds as inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The smoothing gain for a new round-trip sample (RFC 6298's alpha).
ROUND_TRIP_GAIN = 0.125
#: A round trip longer than this is taken as this: a link that slow is broken, not delayed.
MAX_ROUND_TRIP_S = 1.0
#: The carrot never leads by more than this: further ahead the straight line to it cuts
#: corners of the planned path (see ``companion.core.pace``).
MAX_LEAD_S = 1.0


@dataclass(slots=True)
class RoundTrip:
    """The link's smoothed round trip.

    Attributes:
        smoothed_s: the smoothed round trip; 0 until the first sample.
        samples: how many samples went in.
    """

    smoothed_s: float = 0.0
    samples: int = 0

    def add(self, sample_s: float) -> None:
        """Fold in one measured round trip (negative or non-finite ones are ignored)."""
        if not (math.isfinite(sample_s) and sample_s >= 0.0):
            return
        sample_s = min(sample_s, MAX_ROUND_TRIP_S)
        if self.samples == 0:
            self.smoothed_s = sample_s
        else:
            self.smoothed_s += ROUND_TRIP_GAIN * (sample_s - self.smoothed_s)
        self.samples += 1


def carrot_lead_s(
    floor_s: float, position_age_s: float | None, round_trip_s: float, speed: float = 1.0
) -> float:
    """How far ahead, in seconds of travel, to put the carrot.

    Args:
        floor_s: the lead over a perfect link (``pace.LOOKAHEAD_S``), which covers a position
            up to that old; never led by less.
        position_age_s: wall time since the position the carrot starts from arrived here
            (None: unknown, taken as ``floor_s``'s worth).
        round_trip_s: the link's round trip in wall time: the position's way here plus the
            setpoint's way back.
        speed: the simulation speed factor (flight seconds per wall second).
    """
    age_s = 0.0 if position_age_s is None else max(0.0, position_age_s) * speed
    lead_s = max(floor_s, age_s) + max(0.0, round_trip_s) * speed
    return min(max(floor_s, lead_s), max(floor_s, MAX_LEAD_S))
