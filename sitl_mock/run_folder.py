"""A serve run's folder: the truth log, the autopilot log, the world's maps, the link stats.

``truth.jsonl``   one ``{"type": "snapshot", ...World.snapshot()}`` line per step (with that
                  step's events), then one ``{"type": "summary", ...}`` line.
``autopilot.jsonl`` one line per autopilot effect (mode change, arming, STATUSTEXT).
``world.npz``     ``truth`` and ``known`` ``(height, width)`` bool ``[y, x]`` (the static map),
                  ``area_kinds`` per column; with ``[map.changes]`` also ``changes_scheduled``
                  (``change_layers``). The played changes are the ``obstacle_*`` events
                  of the truth log.
``serve_stats.json`` loop rate, effective speed and per-vehicle link counters (rewritten
                  every second and at the end).
"""

from __future__ import annotations

import datetime as dt
import json
import math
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
        **change_layers(world),
    )


def change_layers(world: World) -> dict[str, Any]:
    """``[map.changes]``'s record for world.npz: ``changes_scheduled`` (rows of x, y, on_step,
    off_step: the pure schedule) and ``changes_played`` (rows of step, x, y, blocked 1/0: what
    the world applied so far). Nothing without changes, so a static world's file is as before."""
    if not world.changes:
        return {}
    scheduled = [(c.cell[0], c.cell[1], c.on_step, c.off_step) for c in world.changes]
    played = [
        (e.step, math.floor(e.x), math.floor(e.y), int(e.kind == "obstacle_appeared"))
        for e in world.events
        if e.kind in ("obstacle_appeared", "obstacle_cleared")
    ]
    return {
        "changes_scheduled": np.array(scheduled, dtype=np.int64).reshape(-1, 4),
        "changes_played": np.array(played, dtype=np.int64).reshape(-1, 4),
    }
