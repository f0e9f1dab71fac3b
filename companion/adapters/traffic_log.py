"""The peer bus's traffic log: one JSON object per line for every message in and out.

Each line holds ``wall_t`` (wall-clock seconds), ``dir`` (``in``/``out``), ``topic``, ``qos``,
``retain``, ``drop`` (why an inbound message was dropped, None if it was kept) and ``payload``
(the parsed JSON, or its text when it is not JSON; see ``peer_wire.payload_for_log``).

The log has a byte budget per run (``max_bytes``, 64 MiB by default): a flood must not fill the
disk or keep a writer thread busy. Once the next line would exceed it, one last line
``{"dir": "log", "budget_exceeded": max_bytes, ...}`` is written and every later line is only
counted in ``dropped_lines``.

``read_traffic`` reads a log back, line by line, for the replay.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Literal, Self

from companion.adapters.log_file import AppendOnlyFile
from companion.protocol.peer_wire import payload_for_log

Direction = Literal["in", "out"]
#: Default byte budget of one run's traffic log.
DEFAULT_MAX_BYTES = 64 * 1024 * 1024


class TrafficLog:
    """An async context manager appending JSONL records to ``path`` off the event loop.

    Args:
        path: the log file (appended to; parent directories are created).
        clock: wall-clock source of ``wall_t``.
        max_bytes: the byte budget of this run's lines (> 0).

    Attributes:
        bytes_logged: bytes of the lines written so far (the budget marker excluded).
        dropped_lines: lines not written because the budget was spent.
    """

    def __init__(
        self,
        path: str | Path,
        clock: Callable[[], float] = time.time,
        max_bytes: int = DEFAULT_MAX_BYTES,
    ) -> None:
        if max_bytes <= 0:
            raise ValueError(f"max_bytes must be > 0, got {max_bytes}")
        self.path = Path(path)
        self._clock = clock
        self.max_bytes = max_bytes
        self.bytes_logged = 0
        self.dropped_lines = 0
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
        if self.dropped_lines:
            self.dropped_lines += 1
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
        data = (line + "\n").encode("utf-8")
        if self.bytes_logged + len(data) > self.max_bytes:
            self.dropped_lines = 1
            marker = {"wall_t": self._clock(), "dir": "log", "budget_exceeded": self.max_bytes}
            self._file.write((json.dumps(marker, separators=(",", ":")) + "\n").encode("utf-8"))
            return
        self.bytes_logged += len(data)
        self._file.write(data)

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


@dataclass(frozen=True, slots=True)
class TrafficEntry:
    """One line of a traffic log (``line`` counts from 1)."""

    line: int
    wall_t: float
    direction: str
    topic: str
    drop: str | None
    payload: Any


def read_traffic(path: str | Path) -> Iterator[TrafficEntry]:
    """Every message line of the traffic log at ``path`` (the budget marker is skipped).

    Raises:
        ValueError: a line that is not a JSON object of this log, naming the line.
    """
    path = Path(path)
    with path.open(encoding="utf-8") as f:
        for number, text in enumerate(f, start=1):
            try:
                entry = json.loads(text)
                if entry["dir"] == "log":
                    continue
                yield TrafficEntry(
                    number,
                    float(entry["wall_t"]),
                    str(entry["dir"]),
                    str(entry["topic"]),
                    entry.get("drop"),
                    entry.get("payload"),
                )
            except (ValueError, KeyError, TypeError) as exc:
                raise ValueError(f"{path}:{number}: not a traffic-log line ({exc})") from exc
