"""One tracker's progress line, folded from its MQTT traffic-log records (pure: no I/O, no clock).

A progress display (``sitl_mock/progress.py`` for the harness) reads each companion's traffic
log (``companion/adapters/traffic_log.py``: ``wall_t``, ``dir``, ``topic``, ``payload``) as it
grows and hands every record to ``TrackerProgress.absorb``; the line shows what the tracker last
said about itself on the bus:

- **step, role, planner** from its newest ``state``;
- **distance to target** in cells: from the truth when the display knows it (``truth_distance``),
  else from its own position to the newest target sighting it sent or heard;
- **link**: whether it still publishes state (a tracker that lost its autopilot link holds and
  stops publishing), ``ok`` or ``silent Ns``;
- **broker**: ``offline`` once it said so, else whether the broker still delivers the fleet's
  messages to it, ``ok`` or ``quiet Ns`` (a tracker alone on the bus hears nothing: ``-``).

The caller passes the wall time ``now`` (the same clock as the log's ``wall_t``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

#: Older than this (wall seconds), a tracker's last state or inbound message counts as stale.
STALE_S = 3.0
#: The columns of ``columns``, in order.
HEADERS = ("UAV", "step", "role", "planner", "dist", "link", "broker")


def _leaf(topic: object) -> str:
    return topic.rsplit("/", 1)[-1] if isinstance(topic, str) else ""


def _pair(value: object) -> tuple[float, float] | None:
    if not isinstance(value, list | tuple) or len(value) != 2:
        return None
    x, y = value
    if not all(isinstance(v, int | float) and math.isfinite(v) for v in (x, y)):
        return None
    return (float(x), float(y))


@dataclass
class TrackerProgress:
    """What tracker ``sysid`` last said about itself; fed with ``absorb``.

    Attributes:
        sysid: the tracker.
        step, role, planner: from its newest state message (None/"" before one).
        position_cells: its newest position, cells.
        target_cell: the newest target sighting it sent or heard.
        truth_distance_cells: set by a display that knows the truth; preferred over the estimate.
        last_state_t: wall time of its newest state message.
        last_inbound_t: wall time of the newest message the broker delivered to it.
        online: False once it published ``offline``.
    """

    sysid: int
    step: int | None = None
    role: str = ""
    planner: str = ""
    position_cells: tuple[float, float] | None = None
    target_cell: tuple[float, float] | None = None
    truth_distance_cells: float | None = None
    last_state_t: float | None = None
    last_inbound_t: float | None = None
    online: bool = True

    def absorb(self, record: Mapping[str, Any]) -> None:
        """One traffic-log record; anything not shaped like one is ignored."""
        t = record.get("wall_t")
        payload = record.get("payload")
        if not isinstance(t, int | float) or not isinstance(payload, dict):
            return
        leaf = _leaf(record.get("topic"))
        if record.get("dir") == "in" and record.get("drop") is None:
            self.last_inbound_t = float(t)
            if leaf == "target" and (cell := _pair(payload.get("cell"))) is not None:
                self.target_cell = cell
            return
        if record.get("dir") != "out":
            return
        if leaf == "state":
            self._state(payload, float(t))
        elif leaf == "target" and (cell := _pair(payload.get("cell"))) is not None:
            self.target_cell = cell
        elif leaf == "status" and payload.get("status") in ("online", "offline"):
            self.online = payload["status"] == "online"

    def _state(self, payload: Mapping[str, Any], t: float) -> None:
        self.last_state_t = t
        step = payload.get("step")
        if isinstance(step, int) and not isinstance(step, bool):
            self.step = step
        for name in ("role", "planner"):
            value = payload.get(name)
            if isinstance(value, str):
                setattr(self, name, value[:32])
        position = _pair(payload.get("position_cells"))
        if position is not None:
            self.position_cells = position

    @property
    def distance_cells(self) -> float | None:
        """To the target: the truth's if known, else own position to the newest sighting."""
        if self.truth_distance_cells is not None:
            return self.truth_distance_cells
        if self.position_cells is None or self.target_cell is None:
            return None
        # a sighting is a cell: measure to its centre
        tx, ty = self.target_cell[0] + 0.5, self.target_cell[1] + 0.5
        return math.hypot(self.position_cells[0] - tx, self.position_cells[1] - ty)

    def link(self, now: float) -> str:
        """``ok`` while it publishes state, ``silent Ns`` after ``STALE_S``, ``-`` before any."""
        return _freshness(self.last_state_t, now, "silent")

    def broker(self, now: float) -> str:
        """``offline``, ``ok``, ``quiet Ns``, or ``-`` (nothing delivered to it yet)."""
        if not self.online:
            return "offline"
        return _freshness(self.last_inbound_t, now, "quiet")

    def columns(self, now: float) -> tuple[str, ...]:
        """The cells of its row, in ``HEADERS`` order."""
        distance = self.distance_cells
        return (
            str(self.sysid),
            "-" if self.step is None else str(self.step),
            self.role or "-",
            self.planner or "-",
            "-" if distance is None else f"{distance:.1f}",
            self.link(now),
            self.broker(now),
        )

    def plain_line(self, now: float) -> str:
        """``uav 2 step 14 role main planner iara dist 6.3 link ok broker ok``."""
        values = self.columns(now)
        fields = zip(HEADERS[1:], values[1:], strict=True)
        return f"uav {values[0]} " + " ".join(f"{name} {value}" for name, value in fields)


def _freshness(t: float | None, now: float, stale_word: str) -> str:
    if t is None:
        return "-"
    age_s = now - t
    return "ok" if age_s <= STALE_S else f"{stale_word} {age_s:.0f}s"
