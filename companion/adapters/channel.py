"""A bounded, closable in-process channel feeding the adapters' async iterators.

Producers are callbacks on the event loop (datagram handlers, the MQTT reader), so ``send`` never
blocks: when the channel is full the oldest item is dropped and counted, because for sensing and
peer traffic the newest data is the valuable one. ``close`` lets consumers' ``async for`` end
once the remaining items are drained, instead of waiting forever on a dead link.
"""

from __future__ import annotations

import asyncio
from collections import deque
from typing import Generic, Self, TypeVar

T = TypeVar("T")


class Channel(Generic[T]):
    """Bounded FIFO with drop-oldest overflow and end-of-stream.

    Args:
        maxsize: capacity (> 0).

    Attributes:
        overflowed: items dropped because the channel was full.
    """

    def __init__(self, maxsize: int) -> None:
        if maxsize <= 0:
            raise ValueError(f"maxsize must be > 0, got {maxsize}")
        self._items: deque[T] = deque()
        self._maxsize = maxsize
        self._readable = asyncio.Event()
        self._closed = False
        self._error: BaseException | None = None
        self.overflowed = 0

    def send(self, item: T) -> bool:
        """Append an item; returns False if an older one had to be dropped (or closed)."""
        if self._closed:
            return False
        dropped = len(self._items) >= self._maxsize
        if dropped:
            self._items.popleft()
            self.overflowed += 1
        self._items.append(item)
        self._readable.set()
        return not dropped

    def close(self, error: BaseException | None = None) -> None:
        """End the stream; consumers finish after draining what is queued.

        Args:
            error: the producer failed: consumers get this at once instead of the rest.
        """
        self._closed = True
        if error is not None:
            self._error = error
        self._readable.set()

    def reopen(self) -> None:
        """Accept items again (a context manager entered a second time)."""
        self._closed = False
        self._error = None

    @property
    def closed(self) -> bool:
        """Whether ``close`` was called."""
        return self._closed

    def __len__(self) -> int:
        return len(self._items)

    def get_nowait(self) -> T:
        """Pop the oldest item.

        Raises:
            IndexError: the channel is empty.
        """
        item = self._items.popleft()
        if not self._items and not self._closed:
            self._readable.clear()
        return item

    async def receive(self) -> T:
        """Wait for the next item.

        Raises:
            EOFError: the channel is closed and drained.
            BaseException: the error the channel was closed with.
        """
        while self._error is None and not self._items:
            if self._closed:
                raise EOFError("channel closed")
            await self._readable.wait()
        if self._error is not None:
            raise self._error
        return self.get_nowait()

    def __aiter__(self) -> Self:
        return self

    async def __anext__(self) -> T:
        try:
            return await self.receive()
        except EOFError:
            raise StopAsyncIteration from None
