"""An append-only log file written off the event loop (used by the tlog and the MQTT log).

Writers call ``write`` from the loop; it only appends to an in-memory buffer. A background task
hands the buffer to a worker thread every ``flush_period_s``, so a slow disk never stalls the
20 Hz setpoint stream. Only that thread touches the file object. The flush task belongs to the
file's ``TaskSupervisor``: if writing fails (a full disk), the file's user is cancelled at once
and leaving the file raises ``OSError`` naming it.
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from types import TracebackType
from typing import BinaryIO, Self

from companion.adapters.supervisor import TaskSupervisor


class AppendOnlyFile:
    """Async context manager owning a file opened for append and its flush task.

    Args:
        path: the file; parent directories are created.
        flush_period_s: how often buffered bytes go to disk.
    """

    def __init__(self, path: str | Path, flush_period_s: float = 0.25) -> None:
        if not flush_period_s > 0:
            raise ValueError(f"flush_period_s must be > 0, got {flush_period_s}")
        self.path = Path(path)
        self.flush_period_s = flush_period_s
        self.bytes_written = 0
        self._buffer = bytearray()
        self._file: BinaryIO | None = None
        # the write a worker thread is doing now: cancelling the flush task cannot stop the
        # thread, so leaving waits for it before the last flush and the close
        self._in_flight: asyncio.Future[None] | None = None
        label = f"log {self.path}"
        self._tasks: TaskSupervisor[OSError] = TaskSupervisor(
            label,
            lambda name, exc: OSError(f"{label}: {name} crashed: {type(exc).__name__}: {exc}"),
            lambda _error: None,  # the TaskGroup cancels the file's user; leaving raises it
        )

    def write(self, data: bytes) -> None:
        """Queue bytes for the file (never blocks)."""
        if self._file is None:
            raise RuntimeError(f"{self.path} is not open")
        self._buffer += data

    async def flush(self) -> None:
        """Write everything queued so far (in a worker thread)."""
        if not self._buffer or self._file is None:
            return
        await self._settle()  # one write at a time, in order
        data = bytes(self._buffer)
        self._buffer.clear()
        write = asyncio.get_running_loop().run_in_executor(None, _write_all, self._file, data)
        self._in_flight = write
        await asyncio.shield(write)
        self._in_flight = None
        self.bytes_written += len(data)

    async def _settle(self) -> None:
        """Wait for a write a cancelled flush left running; raise what it failed with."""
        write = self._in_flight
        if write is None:
            return
        await asyncio.wait([write])
        self._in_flight = None
        write.result()

    async def _flush_forever(self) -> None:
        while True:
            await asyncio.sleep(self.flush_period_s)
            await self.flush()

    async def __aenter__(self) -> Self:
        if self._file is not None:
            raise RuntimeError(f"{self.path} is already open")
        self._file = await asyncio.to_thread(_open_append, self.path)
        await self._tasks.open()
        self._tasks.start(f"flush {self.path.name}", self._flush_forever())
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        file = self._file
        try:
            await self._tasks.aclose()
            await self.flush()
            await self._settle()
        finally:
            self._file = None
            if file is not None:
                await asyncio.to_thread(file.close)


def _open_append(path: Path) -> BinaryIO:
    path.parent.mkdir(parents=True, exist_ok=True)
    return path.open("ab")


def _write_all(file: BinaryIO, data: bytes) -> None:
    file.write(data)
    file.flush()
