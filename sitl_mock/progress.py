"""``sitl-mock run``'s terminal progress: a live line per tracker while the companions fly.

A thread follows the run folder as the children write it: each companion's MQTT traffic log
(``uav<S>/mqtt-uav<S>.jsonl``, folded by ``companion.core.progress.TrackerProgress``) and the
mock's ``mock/truth.jsonl`` (the true distance of every tracker to the target). On a TTY the
lines are a rich live table, redrawn in place; otherwise plain lines are printed, one per
tracker every ``every_s`` wall seconds, only when something changed (a log reader wants lines,
not redraws). Reading files, not the broker, keeps the harness free of the companion's MQTT
code: it shares nothing with the trackers but their files.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Self, TextIO

from companion.core.progress import HEADERS, TrackerProgress

#: How often the rich table reads the files and redraws (wall seconds).
POLL_S = 0.25
#: Default period of the plain lines (wall seconds).
PLAIN_EVERY_S = 2.0


class LineTail:
    """The complete lines appended to a file since the last read (the file may not exist yet)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: IO[str] | None = None
        self._partial = ""

    def lines(self) -> list[dict[str, Any]]:
        """New JSON object lines; a line being written is kept until its newline arrives."""
        if self._file is None:
            try:
                self._file = self.path.open(encoding="utf-8", errors="replace")
            except OSError:
                return []
        chunk = self._partial + self._file.read()
        *complete, self._partial = chunk.split("\n")
        records = []
        for line in complete:
            try:
                record = json.loads(line)
            except ValueError:
                continue
            if isinstance(record, dict):
                records.append(record)
        return records

    def close(self) -> None:
        """Close the file."""
        if self._file is not None:
            self._file.close()


class FleetProgress:
    """A context manager showing the fleet's progress until it exits.

    Args:
        out: the run folder.
        sysids: the trackers.
        stream: where the lines go (the TTY check is on it).
        every_s: the plain lines' period.
        rich_live: force the rich table on or off (None: on a TTY, if rich is installed).
    """

    def __init__(
        self,
        out: Path,
        sysids: Sequence[int],
        stream: TextIO,
        *,
        every_s: float = PLAIN_EVERY_S,
        rich_live: bool | None = None,
    ) -> None:
        self.trackers = {s: TrackerProgress(s) for s in sysids}
        self._tails = {s: LineTail(out / f"uav{s}" / f"mqtt-uav{s}.jsonl") for s in sysids}
        self._truth = LineTail(out / "mock" / "truth.jsonl")
        self.stream = stream
        self.every_s = every_s
        self.rich_live = _has_rich() and stream.isatty() if rich_live is None else rich_live
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sitl-mock-progress", daemon=True)
        self._printed: dict[int, tuple[str, ...]] = {}

    def poll(self) -> None:
        """Read what the files gained since the last poll."""
        for s, tail in self._tails.items():
            for record in tail.lines():
                self.trackers[s].absorb(record)
        for record in self._truth.lines():
            if record.get("type") == "snapshot":
                self._truth_distances(record)

    def _truth_distances(self, snapshot: dict[str, Any]) -> None:
        target, vehicles = snapshot.get("target"), snapshot.get("vehicles")
        if not isinstance(target, dict) or not isinstance(vehicles, dict):
            return
        for s, tracker in self.trackers.items():
            vehicle: Any = vehicles.get(str(s))
            try:
                distance = math.hypot(vehicle["x"] - target["x"], vehicle["y"] - target["y"])
            except (TypeError, KeyError):
                continue
            tracker.truth_distance_cells = distance

    def plain_lines(self, now: float) -> list[str]:
        """The lines of the trackers whose row changed since they were last printed (from their
        first state message on)."""
        lines = []
        for s, tracker in self.trackers.items():
            if tracker.last_state_t is None:
                continue  # nothing said yet: a row of dashes would only be noise
            row = tracker.columns(now)
            if self._printed.get(s) != row:
                self._printed[s] = row
                lines.append(tracker.plain_line(now))
        return lines

    def _run(self) -> None:
        if self.rich_live:
            self._run_rich()
            return
        # plain lines come every ``every_s``: reading the files more often would buy nothing
        while not self._stop.wait(self.every_s):
            self.poll()
            self._emit(self.plain_lines(time.time()))
        self.poll()
        self._emit(self.plain_lines(time.time()))

    def _emit(self, lines: list[str]) -> None:
        if lines:
            self.stream.write("".join(f"progress: {line}\n" for line in lines))
            self.stream.flush()

    def _run_rich(self) -> None:
        from rich.console import Console
        from rich.live import Live
        from rich.table import Table

        def table() -> Table:
            grid = Table(*HEADERS, title="sitl-mock run", expand=False)
            now = time.time()
            for tracker in self.trackers.values():
                grid.add_row(*tracker.columns(now))
            return grid

        console = Console(file=self.stream)
        with Live(table(), console=console, refresh_per_second=4, transient=False) as live:
            while not self._stop.wait(POLL_S):
                self.poll()
                live.update(table())
            self.poll()
            live.update(table())

    def __enter__(self) -> Self:
        self._thread.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._stop.set()
        self._thread.join()
        self.close()

    def close(self) -> None:
        """Close the files (``__exit__`` does; a caller polling by hand calls it)."""
        for tail in (*self._tails.values(), self._truth):
            tail.close()


def _has_rich() -> bool:
    try:
        import rich  # noqa: F401
    except ModuleNotFoundError:
        return False
    return True
