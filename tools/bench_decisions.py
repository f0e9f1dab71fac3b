"""Reaction time of a live companion, from its own decision log (``tools/bench_companion.py``).

A companion's run folder holds its input trail (``decision-inputs.jsonl``: every ADS-B sighting
its link delivered, stamped with the receive time on the flight's clock, in the order the flight
took them in), its decisions (``decisions.jsonl``: each names how far into the trail its
observation saw) and their times (``decision-timings.jsonl``, the same clock). So for every
sighting the first decision that saw it is known, and so is the wait: the receive time to that
decision. The setpoint of a decision goes out in the same call, before the loop yields
(``SetpointStreamer.set_waypoints``), so this is also the time to the wire, short of a send.

The tlog alone cannot tell it any more: the companion's setpoint is a carrot a little ahead of
the vehicle along its path, so every setpoint differs from the one before, decision or not.
The flight's clock is ``time.monotonic`` (the loop's clock), which on Linux is one clock for
every process, so the benchmark's window (read with ``time.monotonic`` too) applies as it is.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

INPUTS_FILE = "decision-inputs.jsonl"
DECISIONS_FILE = "decisions.jsonl"
TIMINGS_FILE = "decision-timings.jsonl"


@dataclass
class ReactionStats:
    """One companion's sightings in the window and how long each waited for a decision.

    Attributes:
        sightings: own ADS-B sightings sampled in the window.
        latencies_s: for each, receive time to the first decision that saw it.
        new_cell_latencies_s: the same for the sightings that put the target in a new cell.
        unresolved: sampled sightings no decision saw (the flight ended first).
        anticipated: new-cell sightings whose cell the decision before them already aimed at
            (the estimate, moved on by the target's velocity, was there first): their wait is 0.
        decisions: decisions made in the window (the steps' own and the re-decisions).
    """

    sightings: int = 0
    latencies_s: list[float] = field(default_factory=list)
    new_cell_latencies_s: list[float] = field(default_factory=list)
    unresolved: int = 0
    anticipated: int = 0
    decisions: int = 0


def _lines(path: Path) -> list[dict[str, Any]]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError:
        return []
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def _target_cell(decision: dict[str, Any]) -> list[int] | None:
    target = decision["observation"].get("target")
    return None if target is None else [math.floor(target[0]), math.floor(target[1])]


def reaction_stats(folder: Path, window: tuple[float, float], horizon_s: float) -> ReactionStats:
    """Sighting-to-decision waits of the companion whose run folder is ``folder``.

    Args:
        folder: the companion's run folder, written when it exited.
        window: (start, end) on the flight's clock (``time.monotonic``).
        horizon_s: sightings this close to the window's end are not sampled, so its end does
            not censor long waits.
    """
    t0, t1 = window
    entries = _lines(folder / INPUTS_FILE)
    seen_by = [  # (trail length the decision saw, its clock time, its target cell), in order
        (int(d["inputs"]["trail"]), float(t["clock_s"]), _target_cell(d))
        for d, t in zip(
            (d for d in _lines(folder / DECISIONS_FILE) if "tick" in d),
            _lines(folder / TIMINGS_FILE),
            strict=False,
        )
        if "trail" in d["inputs"]
    ]
    stats = ReactionStats(decisions=sum(1 for _, c, _ in seen_by if t0 <= c <= t1))
    last_cell: list[int] | None = None
    first = 0  # decisions before this one saw no later sighting either (trails only grow)
    for index, entry in enumerate(entries):
        if entry.get("k") != "adsb":
            continue
        cell = entry["cell"]
        new_cell = last_cell is not None and cell != last_cell
        last_cell = cell
        received_s = float(entry["time_s"])
        if not t0 <= received_s <= t1 - horizon_s:
            continue
        stats.sightings += 1
        while first < len(seen_by) and seen_by[first][0] <= index:
            first += 1
        if first == len(seen_by):
            stats.unresolved += 1
            continue
        wait_s = max(0.0, seen_by[first][1] - received_s)
        stats.latencies_s.append(wait_s)
        if new_cell:
            if first > 0 and seen_by[first - 1][2] == cell:
                stats.anticipated += 1
                wait_s = 0.0
            stats.new_cell_latencies_s.append(wait_s)
    return stats
