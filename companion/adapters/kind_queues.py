"""Flood control of the inbound peer path: bounded queues per kind, a check budget per sender.

The peer bus's receive path is a callback that must never block, and a flood of one kind (a
tracker, or a forger, spraying obstacle reports) must not push out or delay the others. Each kind
has its own bounded FIFO: when one is full its oldest item is dropped and counted, and the other
kinds keep their room. The reader takes items in arrival order across kinds, so a message is
never preceded by more than the other kinds' capacities' worth of older ones: however long a
flood lasts, a state or an assignment waits at most for the capacity of the flooded kind.
Arrival order (not a priority) is kept because a state followed by its sender's ``offline``
status must be read in that order. ``SenderRate`` caps what each sender's deliveries may cost
in signature checks.
"""

from __future__ import annotations

import asyncio
import itertools
from collections import Counter, deque
from collections.abc import Hashable, Mapping
from typing import Generic, Self, TypeVar

K = TypeVar("K", bound=Hashable)
T = TypeVar("T")


class KindQueues(Generic[K, T]):
    """One bounded drop-oldest FIFO per kind, read as one stream in arrival order.

    Args:
        capacities: the bound of each kind's queue (every kind that may be sent, each > 0).

    Attributes:
        overflowed: items dropped because their kind's queue was full, by kind.
    """

    def __init__(self, capacities: Mapping[K, int]) -> None:
        bad = {kind: n for kind, n in capacities.items() if n <= 0}
        if bad or not capacities:
            raise ValueError(f"every capacity must be > 0, got {dict(capacities)}")
        self.capacities = dict(capacities)
        self._queues: dict[K, deque[tuple[int, T]]] = {kind: deque() for kind in capacities}
        self._arrivals = itertools.count()
        self._readable = asyncio.Event()
        self._closed = False
        self.overflowed: Counter[K] = Counter()

    def send(self, kind: K, item: T) -> bool:
        """Queue an item; False if the oldest of its kind was dropped for it (or closed).

        Raises:
            KeyError: ``kind`` has no queue.
        """
        if self._closed:
            return False
        queue = self._queues[kind]
        dropped = len(queue) >= self.capacities[kind]
        if dropped:
            queue.popleft()
            self.overflowed[kind] += 1
        queue.append((next(self._arrivals), item))
        self._readable.set()
        return not dropped

    def sizes(self) -> dict[K, int]:
        """How many items each kind has queued."""
        return {kind: len(queue) for kind, queue in self._queues.items()}

    def __len__(self) -> int:
        return sum(len(queue) for queue in self._queues.values())

    def get_nowait(self) -> T:
        """Pop the oldest item of any kind.

        Raises:
            IndexError: every queue is empty.
        """
        heads = [queue for queue in self._queues.values() if queue]
        if not heads:
            raise IndexError("no item queued")
        _, item = min(heads, key=lambda queue: queue[0][0]).popleft()
        if not self._closed and not any(self._queues.values()):
            self._readable.clear()
        return item

    def close(self) -> None:
        """End the stream; the reader finishes after draining what is queued."""
        self._closed = True
        self._readable.set()

    def reopen(self) -> None:
        """Accept items again (a context manager entered a second time)."""
        self._closed = False

    @property
    def closed(self) -> bool:
        """Whether ``close`` was called."""
        return self._closed

    async def receive(self) -> T:
        """Wait for the next item in arrival order.

        Raises:
            EOFError: closed and drained.
        """
        while not len(self):
            if self._closed:
                raise EOFError("queues closed")
            self._readable.clear()
            await self._readable.wait()
        return self.get_nowait()

    def __aiter__(self) -> Self:
        return self

    async def __anext__(self) -> T:
        try:
            return await self.receive()
        except EOFError:
            raise StopAsyncIteration from None


class SenderRate:
    """A token bucket per sender: how many costly checks (a signature) each may cost us.

    A forger spraying a fleet member's subtree makes every delivery a signature check; beyond
    ``rate_hz`` per second (with a burst of one second's worth) further ones are refused
    before the check. Only the flooded sender's traffic suffers; the flight's CPU does not.
    State is one bucket per sender the caller lets through (the caller tracks fleet members
    only).

    Args:
        rate_hz: checks per second per sender (> 0).
    """

    def __init__(self, rate_hz: float) -> None:
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        self.rate_hz = rate_hz
        self._buckets: dict[int, tuple[float, float]] = {}

    def allow(self, sender: int, now_s: float) -> bool:
        """Spend one token of ``sender`` at ``now_s``; False if it has none left."""
        tokens, last_s = self._buckets.get(sender, (self.rate_hz, now_s))
        tokens = min(self.rate_hz, tokens + max(0.0, now_s - last_s) * self.rate_hz)
        allowed = tokens >= 1.0
        self._buckets[sender] = (tokens - 1.0 if allowed else tokens, now_s)
        return allowed

    def __len__(self) -> int:
        return len(self._buckets)
