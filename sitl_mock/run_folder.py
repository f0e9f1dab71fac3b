"""A serve run's folder: the truth log, the autopilot log, the world's maps, the link stats.

``truth.jsonl``   one ``{"type": "snapshot", ...World.snapshot()}`` line per step (with that
                  step's events), then one ``{"type": "summary", ...}`` line.
``autopilot.jsonl`` one line per autopilot effect (mode change, arming, STATUSTEXT).
``world.npz``     ``truth`` and ``known`` ``(height, width)`` bool ``[y, x]``,
                  ``area_kinds`` per column.
``serve_stats.json`` loop rate, effective speed and per-vehicle link counters (rewritten
                  every second and at the end).
"""

from __future__ import annotations

import datetime as dt
import json
from dataclasses import asdict
from pathlib import Path
from typing import IO, Any

import numpy as np

from sitl_mock.effects import Effect
from sitl_mock.world import World


def default_out_dir(mission_name: str) -> Path:
    stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    base = Path("runs") / f"{mission_name}-serve-{stamp}"
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out


class RunLog:
    """The run folder's line files (small buffered writes: fine on the loop)."""

    def __init__(self, out_dir: Path) -> None:
        out_dir.mkdir(parents=True, exist_ok=True)
        self.out_dir = out_dir
        self._truth: IO[str] = (out_dir / "truth.jsonl").open("w", encoding="utf-8")
        self._autopilot: IO[str] = (out_dir / "autopilot.jsonl").open("w", encoding="utf-8")

    def snapshot(self, world: World) -> None:
        self._truth.write(json.dumps({"type": "snapshot", **world.snapshot()}) + "\n")
        self._truth.flush()  # at most a few steps per wall second: let readers follow live

    def summary(self, record: dict[str, Any]) -> None:
        self._truth.write(json.dumps({"type": "summary", **record}) + "\n")

    def effect(self, sim_s: float, sysid: int, effect: Effect) -> None:
        record = {"time_s": round(sim_s, 6), "sysid": sysid, "kind": type(effect).__name__}
        self._autopilot.write(json.dumps({**record, **asdict(effect)}) + "\n")

    def stats(self, record: dict[str, Any]) -> None:
        path = self.out_dir / "serve_stats.json"
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
        tmp.replace(path)  # readers (the bench) never see a half-written file

    def close(self) -> None:
        self._truth.close()
        self._autopilot.close()


def write_world_npz(world: World, out_dir: Path) -> None:
    maps = world.maps
    np.savez_compressed(
        out_dir / "world.npz",
        truth=maps.truth,
        known=maps.known,
        area_kinds=np.array(maps.area_kinds),
    )
