"""``companion``'s terminal progress: its own live line (step, role, planner, distance to the
target, link and broker health), folded from its MQTT traffic log as the flight writes it.

The line is ``companion.core.progress.TrackerProgress``'s, the one ``sitl-mock run`` shows per
tracker. On a TTY, with rich installed (the ``sim`` extra), it is a rich live line redrawn in
place; otherwise a plain line every ``every_s`` seconds when it changed. Reading the log the
flight already writes keeps the flight loop untouched: the progress costs it nothing.
"""

from __future__ import annotations

import asyncio
import json
import os
import time
from pathlib import Path
from typing import IO, Any, TextIO

from companion.core.progress import HEADERS, TrackerProgress

#: How often the log is read (s).
POLL_S = 0.5
#: Default period of the plain lines (s).
PLAIN_EVERY_S = 2.0


class _Tail:
    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: IO[str] | None = None
        self._partial = ""

    def records(self) -> list[dict[str, Any]]:
        if self._file is not None and _replaced(self.path, self._file):
            self.close()  # the flight cleared an earlier run's log and began a new one
            self._file, self._partial = None, ""
        if self._file is None:
            try:
                self._file = self.path.open(encoding="utf-8", errors="replace")
            except OSError:
                return []
        *complete, self._partial = (self._partial + self._file.read()).split("\n")
        found = []
        for line in complete:
            try:
                record = json.loads(line)
            except ValueError:
                continue
            if isinstance(record, dict):
                found.append(record)
        return found

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


async def show_progress(
    traffic_log: Path,
    sysid: int,
    stream: TextIO,
    *,
    every_s: float = PLAIN_EVERY_S,
    rich_live: bool | None = None,
) -> None:
    """Show tracker ``sysid``'s line until cancelled (run it in the flight's task group).

    Args:
        traffic_log: the companion's ``mqtt-uav<S>.jsonl`` (it may not exist yet).
        stream: where the line goes; the TTY check is on it.
        every_s: the plain lines' period.
        rich_live: force rich on or off (None: on a TTY when rich is installed).
    """
    tail = _Tail(traffic_log)
    tracker = TrackerProgress(sysid)
    live = None
    if rich_live is None:
        rich_live = stream.isatty() and _has_rich()
    try:
        if rich_live:
            from rich.console import Console
            from rich.live import Live

            live = Live(console=Console(file=stream), refresh_per_second=2)
            live.start()
        last = ""
        next_print = 0.0
        while True:
            for record in await asyncio.to_thread(tail.records):
                tracker.absorb(record)
            now = time.time()
            if live is not None:
                live.update(_rich_line(tracker, now))
            elif tracker.last_state_t is None:
                pass  # nothing published yet: no line of dashes
            elif now >= next_print and (line := tracker.plain_line(now)) != last:
                last, next_print = line, now + every_s
                stream.write(f"[uav {sysid}] progress: {line}\n")
                stream.flush()
            await asyncio.sleep(POLL_S)
    finally:
        if live is not None:
            live.stop()
        tail.close()


def _replaced(path: Path, file: IO[str]) -> bool:
    try:
        return os.stat(path).st_ino != os.fstat(file.fileno()).st_ino
    except OSError:
        return True


def _rich_line(tracker: TrackerProgress, now: float) -> Any:
    from rich.text import Text

    cells = tracker.columns(now)
    return Text("  ".join(f"{name} {value}" for name, value in zip(HEADERS, cells, strict=True)))


def _has_rich() -> bool:
    try:
        import rich  # noqa: F401
    except ModuleNotFoundError:
        return False
    return True
