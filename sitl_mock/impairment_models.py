"""The impairment models: when each packet of an impaired link is delivered, if at all.

Pure: given the packet's arrival time and the link direction's seeded RNG, a
:class:`DatagramDelays` says when a datagram is delivered or that it is lost, and a
:class:`StreamDelays` when a stream chunk is (a loss there is a TCP retransmission wait). The
relays that hold the packets are ``sitl_mock.impairment``; the model is described in its
docstring and in docs/across-hosts.md.
"""

from __future__ import annotations

import math
import random
from dataclasses import asdict, dataclass
from typing import Any

#: Linux's floor of the TCP retransmission timeout (``TCP_RTO_MIN``).
TCP_RTO_MIN_S = 0.2
#: How far a lost segment's retransmissions may back off before the model stops doubling.
MAX_BACKOFFS = 6


@dataclass(frozen=True)
class LinkSpec:
    """How one link is impaired, in flight time; the same in both directions.

    Raises:
        ValueError: a negative delay or jitter, a jitter above the delay, or a loss outside
            [0, 1).
    """

    delay_s: float = 0.0
    jitter_s: float = 0.0
    loss: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0):
            raise ValueError(f"delay must be >= 0 s, got {self.delay_s}")
        if not (math.isfinite(self.jitter_s) and 0 <= self.jitter_s <= self.delay_s):
            raise ValueError(f"jitter must be in [0, delay], got {self.jitter_s}")
        if not 0 <= self.loss < 1:
            raise ValueError(f"loss must be in [0, 1), got {self.loss}")

    @property
    def perfect(self) -> bool:
        """No delay, no jitter, no loss."""
        return self.delay_s == 0 and self.jitter_s == 0 and self.loss == 0

    def label(self) -> str:
        """``100±30 ms, 5 % loss``."""
        return f"{self.delay_s * 1e3:g}±{self.jitter_s * 1e3:g} ms, {self.loss * 100:g} % loss"


def link_rng(seed: int, link: str, direction: str) -> random.Random:
    """The RNG of one direction of one link: independent of the other links and directions."""
    return random.Random(f"{seed}/{link}/{direction}")


@dataclass
class DirectionStats:
    """What one direction of a link did."""

    packets: int = 0
    dropped: int = 0
    retransmitted: int = 0
    bytes: int = 0
    held_s: float = 0.0

    def as_json(self) -> dict[str, Any]:
        """The counts and the mean hold in flight milliseconds."""
        data: dict[str, Any] = asdict(self)
        held = data.pop("held_s")
        delivered = self.packets - self.dropped
        data["mean_hold_ms"] = round(held / delivered * 1e3, 1) if delivered else None
        return data


class DatagramDelays:
    """When each datagram of one direction is delivered, or that it is lost (pure).

    Args:
        spec: the link's delay, jitter and loss.
        rng: this direction's RNG.
        time_scale: wall seconds per flight second (1 / the simulation speed).
    """

    def __init__(self, spec: LinkSpec, rng: random.Random, time_scale: float = 1.0) -> None:
        self.spec = spec
        self.rng = rng
        self.time_scale = time_scale
        self.stats = DirectionStats()
        self._last_due_s = -math.inf

    def due(self, now_s: float, size: int) -> float | None:
        """The wall time a datagram that arrived at ``now_s`` leaves, or None when it is lost."""
        self.stats.packets += 1
        self.stats.bytes += size
        if self.spec.loss and self.rng.random() < self.spec.loss:
            self.stats.dropped += 1
            return None
        hold_s = self.spec.delay_s + self.rng.uniform(-self.spec.jitter_s, self.spec.jitter_s)
        due_s = max(self._last_due_s, now_s + hold_s * self.time_scale)
        self._last_due_s = due_s
        self.stats.held_s += (due_s - now_s) / self.time_scale
        return due_s


class StreamDelays:
    """When each chunk of one direction of a byte stream is delivered (pure); never lost.

    A lost segment is sent again after the retransmission timeout, ``2 × delay + 200 ms`` (the
    round trip plus Linux's floor), doubling for each further loss of the same segment.
    """

    def __init__(self, spec: LinkSpec, rng: random.Random, time_scale: float = 1.0) -> None:
        self.spec = spec
        self.rng = rng
        self.time_scale = time_scale
        self.stats = DirectionStats()
        self._last_due_s = -math.inf

    @property
    def rto_s(self) -> float:
        """The first retransmission timeout, in flight seconds."""
        return 2 * self.spec.delay_s + TCP_RTO_MIN_S

    def due(self, now_s: float, size: int) -> float:
        """The wall time a chunk that arrived at ``now_s`` is written on."""
        self.stats.packets += 1
        self.stats.bytes += size
        hold_s = self.spec.delay_s + self.rng.uniform(-self.spec.jitter_s, self.spec.jitter_s)
        backoff = 0
        while self.spec.loss and self.rng.random() < self.spec.loss:
            hold_s += self.rto_s * 2 ** min(backoff, MAX_BACKOFFS)
            backoff += 1
        if backoff:
            self.stats.retransmitted += 1
        due_s = max(self._last_due_s, now_s + hold_s * self.time_scale)
        self._last_due_s = due_s
        self.stats.held_s += (due_s - now_s) / self.time_scale
        return due_s
