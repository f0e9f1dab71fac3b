"""The peer bus's traffic log: one JSON object per line for every message in and out.

Each line holds ``wall_t`` (wall-clock seconds), ``dir`` (``in``/``out``), ``topic``, ``qos``,
``retain``, ``drop`` (why an inbound message was dropped, None if it was kept) and ``payload``
(the parsed JSON, or its text when it is not JSON; see ``peer_wire.payload_for_log``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Literal, Self

from companion.adapters.log_file import AppendOnlyFile
from companion.protocol.peer_wire import payload_for_log

Direction = Literal["in", "out"]


class TrafficLog:
    """An async context manager appending JSONL records to ``path`` off the event loop.

    Args:
        path: the log file (appended to; parent directories are created).
        clock: wall-clock source of ``wall_t``.
    """

    def __init__(self, path: str | Path, clock: Callable[[], float] = time.time) -> None:
        self.path = Path(path)
        self._clock = clock
        self._file = AppendOnlyFile(self.path)
        self._open = False

    def record(
        self,
        direction: Direction,
        topic: str,
        payload: bytes,
        qos: int | None,
        retain: bool,
        drop: str | None,
    ) -> None:
        """Append one line (a no-op while the log is closed)."""
        if not self._open:
            return
        entry = {
            "wall_t": self._clock(),
            "dir": direction,
            "topic": topic,
            "qos": qos,
            "retain": retain,
            "drop": drop,
            "payload": payload_for_log(payload),
        }
        try:
            line = json.dumps(entry, separators=(",", ":"))
        except RecursionError:  # nested just deep enough to pass alone, not inside the entry
            entry["payload"] = payload.decode("utf-8", "replace")
            line = json.dumps(entry, separators=(",", ":"))
        self._file.write((line + "\n").encode("utf-8"))

    async def __aenter__(self) -> Self:
        await self._file.__aenter__()
        self._open = True
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._open:
            self._open = False
            await self._file.__aexit__(exc_type, exc, tb)
