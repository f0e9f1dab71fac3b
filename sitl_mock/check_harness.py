"""The harness part of ``sitl-mock check``: a ``sitl-mock run`` folder against its own truth.

The top-level result.json must say what ``mock/truth.jsonl`` saw (tracks, steps, outcome,
capture, collisions) and what each companion's ``uav<S>/result.json`` knew (planner ticks,
roles, virtual targets followed), and agree with every companion on the mission they share.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from companion.core.result import RunResult
from sitl_mock.check_report import (
    LIVE_LATE_CAPTURE_STEPS,
    LIVE_STEP_TOLERANCE,
    TRUTH_TOLERANCE_CELLS,
    Report,
)

#: The fields every companion shares with the top level: the same mission, flown once.
_SHARED = ("mission", "method", "vtbt", "seed", "tick_s", "capture_radius_cells")
#: What only a companion knows; the top level copies it.
_MERGED = ("planner_ticks", "roles", "vt_followed_ticks")


@dataclass(frozen=True)
class Truth:
    """``mock/truth.jsonl``: one snapshot per step and the summary."""

    snapshots: list[dict[str, Any]]
    summary: dict[str, Any]

    def flying(self, sysid: str, step: int) -> bool:
        """Whether the tracker was active and not crashed at ``step`` (so it could catch)."""
        if step >= len(self.snapshots):
            return False
        vehicle = self.snapshots[step]["vehicles"].get(sysid, {})
        return bool(vehicle.get("active", True)) and not vehicle.get("crashed", False)


def load_truth(path: Path) -> Truth | None:
    """The truth log, or None when it is missing or not JSON lines."""
    try:
        lines = [json.loads(x) for x in path.read_text(encoding="utf-8").splitlines() if x]
    except (OSError, ValueError):
        return None
    snapshots = [x for x in lines if x.get("type") == "snapshot"]
    summary: dict[str, Any] = next((x for x in reversed(lines) if x.get("type") == "summary"), {})
    return Truth(snapshots=snapshots, summary=summary)


def check_against_truth(
    report: Report, result: RunResult, truth: Truth | None, run_dir: Path
) -> None:
    """Tracks, steps, outcome, capture and collisions as the mock's truth saw them."""
    if truth is None or not truth.snapshots:
        report.verdict("truth", ["mock/truth.jsonl missing, unreadable or without snapshots"], "")
        return
    problems: list[str] = []
    steps = [int(x["step"]) for x in truth.snapshots]
    if steps != list(range(len(steps))):
        problems.append("truth snapshots are not steps 0, 1, 2, ...")
    if result.steps != steps[-1]:
        problems.append(f"steps {result.steps}, the truth's last step is {steps[-1]}")
    for k, snap in enumerate(truth.snapshots[: result.steps + 1]):
        target = (snap["target"]["x"], snap["target"]["y"])
        tx, ty = result.target_track[k]
        if abs(tx - target[0]) + abs(ty - target[1]) > TRUTH_TOLERANCE_CELLS:
            problems.append(f"target at step {k} is {result.target_track[k]}, truth {target}")
            break
        for s, uav in result.uavs.items():
            v = snap["vehicles"][s]
            x, y = uav.track[k]
            if abs(x - v["x"]) + abs(y - v["y"]) > TRUTH_TOLERANCE_CELLS:
                problems.append(f"UAV {s} at step {k} is {uav.track[k]}, truth {v['x'], v['y']}")
                break
    said = truth.summary.get("outcome")
    if said in ("caught", "escaped", "timeout") and result.outcome != said:
        problems.append(f"outcome {result.outcome}, the truth says {said}")
    caught = next((e for e in truth.summary.get("events", []) if e["kind"] == "caught"), None)
    if caught is not None and (result.caught_step, result.caught_by) != (
        caught["step"],
        caught["sysid"],
    ):
        problems.append(
            f"caught at step {result.caught_step} by {result.caught_by}, the truth says "
            f"step {caught['step']} by {caught['sysid']}"
        )
    for s, v in truth.summary.get("vehicles", {}).items():
        if s in result.uavs and result.uavs[s].collisions != v.get("collisions", 0):
            problems.append(f"UAV {s}: {result.uavs[s].collisions} collisions, truth {v}")
    problems += _same_world(run_dir / "world.npz", run_dir / "mock" / "world.npz")
    report.verdict("truth", problems, f"matches mock/truth.jsonl ({len(steps)} snapshots)")


def _same_world(top: Path, mock: Path) -> list[str]:
    if not (top.is_file() and mock.is_file()):
        return []  # the files check names what is missing
    with np.load(top) as a, np.load(mock) as b:
        differ = [k for k in ("truth", "known") if not np.array_equal(a[k], b[k])]
    return [f"world.npz {k} differs from mock/world.npz" for k in differ]


def check_against_companions(report: Report, result: RunResult, run_dir: Path) -> None:
    """Each companion's result.json: same mission, same outcome, its knowledge merged."""
    problems: list[str] = []
    for s, uav in result.uavs.items():
        path = run_dir / f"uav{s}" / "result.json"
        try:
            own = RunResult.model_validate_json(path.read_text(encoding="utf-8"))
        except OSError:
            problems.append(f"no uav{s}/result.json")
            continue
        except ValidationError as exc:
            problems.append(f"uav{s}/result.json breaks the schema ({exc.error_count()} errors)")
            continue
        for name in _SHARED:
            if getattr(own, name) != getattr(result, name):
                problems.append(
                    f"uav{s}: {name} {getattr(own, name)!r} vs {getattr(result, name)!r}"
                )
        mine = own.uavs.get(s)
        if mine is None:
            problems.append(f"uav{s}/result.json has no UAV {s}")
            continue
        if mine.speed_cells_per_step != uav.speed_cells_per_step:
            problems.append(
                f"uav{s}: speed {mine.speed_cells_per_step} vs {uav.speed_cells_per_step}"
            )
        for name in _MERGED:
            theirs, top = getattr(mine, name), getattr(uav, name)
            if theirs != top:
                problems.append(f"UAV {s} {name}: top level {top!r}, companion {theirs!r}")
        if own.outcome != result.outcome:
            problems.append(f"uav{s}: outcome {own.outcome}, the truth's {result.outcome}")
        elif own.caught_step is not None and result.caught_step is not None:
            late = own.caught_step - result.caught_step
            if not -LIVE_STEP_TOLERANCE <= late <= LIVE_LATE_CAPTURE_STEPS:
                # why it ended there: its own capture, or whose announcement, and any claim
                # it refused (a refused capture is flown on to a capture of its own)
                why = own.options.get("reason") or "its own capture"
                drops = own.options.get("peer_drops")
                refused = drops.get("claims") if isinstance(drops, dict) else None
                problems.append(
                    f"uav{s}: caught_step {own.caught_step} ({why}"
                    f"{f'; refused claims {refused}' if refused else ''}), the truth's "
                    f"{result.caught_step} (allowed: {LIVE_STEP_TOLERANCE} before to "
                    f"{LIVE_LATE_CAPTURE_STEPS} after)"
                )
    report.verdict(
        "companions",
        problems,
        f"{len(result.uavs)} companion result(s) agree with the top level",
    )
