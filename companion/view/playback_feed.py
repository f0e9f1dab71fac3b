"""A finished run folder's MQTT traffic as one feed for the page's playback (``/traffic.json``).

Each companion's folder holds its traffic log ``mqtt-uav<S>.jsonl`` (docs/run-folders.md):
every message it sent and received. The fleet's traffic is what the trackers *sent*, so the feed
takes every ``out`` line of every log, merged by wall time: what a viewer subscribed to the
broker would have received, in order. Lines that are not JSON objects with a topic, a time and
a payload that is valid JSON are skipped; the page validates the payloads themselves.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from companion.core.mission import Mission
from companion.core.mission_loader import load_mission


class PlaybackError(ValueError):
    """The folder is not a run folder the page can play back."""


def companion_dirs(run_dir: Path) -> list[Path]:
    """The companion folders of a run: ``uav<S>/`` of a harness run, or the folder itself."""
    if (run_dir / "mission.json").is_file() and list(run_dir.glob("mqtt-uav*.jsonl")):
        return [run_dir]
    found = sorted(
        (p for p in run_dir.glob("uav*") if p.is_dir() and list(p.glob("mqtt-uav*.jsonl"))),
        key=lambda p: p.name,
    )
    if not found:
        raise PlaybackError(f"{run_dir}: no companion folder with an MQTT traffic log (mqtt-uav*)")
    return found


def load_run_mission(run_dir: Path) -> Mission:
    """The mission a run flew: the first companion's ``mission.toml`` (the file it validated)."""
    folder = companion_dirs(run_dir)[0]
    return load_mission(folder / "mission.toml")


def fleet_traffic(run_dir: Path) -> list[dict[str, Any]]:
    """Every message the run's trackers published, ``{t, topic, payload}``, by wall time."""
    messages: list[dict[str, Any]] = []
    for folder in companion_dirs(run_dir):
        for log in sorted(folder.glob("mqtt-uav*.jsonl")):
            with log.open(encoding="utf-8", errors="replace") as lines:
                for line in lines:
                    entry = _entry(line)
                    if entry is not None:
                        messages.append(entry)
    messages.sort(key=lambda m: m["t"])
    return messages


def _entry(line: str) -> dict[str, Any] | None:
    try:
        record = json.loads(line)
    except ValueError:
        return None
    if not isinstance(record, dict) or record.get("dir") != "out":
        return None
    t, topic, payload = record.get("wall_t"), record.get("topic"), record.get("payload")
    if not isinstance(t, int | float) or not math.isfinite(t) or not isinstance(topic, str):
        return None
    try:  # NaN or Infinity (Python's json reads them) would make the whole feed invalid JSON
        json.dumps(payload, allow_nan=False)
    except ValueError:
        return None
    return {"t": float(t), "topic": topic, "payload": payload}
