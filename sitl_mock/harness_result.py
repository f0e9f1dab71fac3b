"""The harness run's own ``result.json``, from the mock's truth alone.

``sitl-mock run`` judges a run without trusting the trackers: tracks, outcome and capture come
from the world's ``truth.jsonl``; only what a companion alone knew (its planner ticks, roles and
virtual targets followed) is taken from its own ``result.json``.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from companion.core.grid import Grid
from companion.core.mission import Mission
from companion.core.outcome import Outcome
from companion.core.recorder import RunRecorder
from companion.core.result import RunResult, UavResult
from sitl_mock.proximity import proximity_counts

#: ``options.source`` of a harness's top-level result.json (how ``sitl-mock check`` tells it)
TRUTH_SOURCE = "sitl-mock truth.jsonl"


def result_from_truth(
    mission: Mission, mock_dir: Path, companions: Mapping[int, RunResult] | None = None
) -> RunResult:
    """The run's result.json (mode ``live``): the truth's tracks, outcome and capture, merged
    with what each companion alone knew (``companions``, by sysid: planner ticks, roles and
    virtual targets followed, from its own result.json)."""
    lines = [json.loads(x) for x in (mock_dir / "truth.jsonl").read_text().splitlines() if x]
    snapshots = [x for x in lines if x.get("type") == "snapshot"]
    summary: dict[str, Any] = next((x for x in reversed(lines) if x.get("type") == "summary"), {})
    if not snapshots:
        raise RuntimeError(f"{mock_dir / 'truth.jsonl'} holds no world snapshot: nobody took off")
    sysids = sorted(int(s) for s in snapshots[0]["vehicles"])
    recorder = RunRecorder(mission, sysids, mode="live")
    for snap in snapshots:
        vehicles = snap["vehicles"]
        recorder.record_step(
            int(snap["step"]),
            (snap["target"]["x"], snap["target"]["y"]),
            {s: (vehicles[str(s)]["x"], vehicles[str(s)]["y"]) for s in sysids},
        )
    for s, truth in summary.get("vehicles", {}).items():
        for _ in range(int(truth.get("collisions", 0))):
            recorder.record_collision(int(s))
    caught = next((e for e in summary.get("events", []) if e["kind"] == "caught"), None)
    flown = (Outcome.CAUGHT, Outcome.ESCAPED, Outcome.TIMEOUT)
    outcome = next((o for o in flown if o == summary.get("outcome")), Outcome.ABORTED)
    catcher = int(caught["sysid"]) if caught is not None and outcome is Outcome.CAUGHT else None
    if outcome is Outcome.CAUGHT and catcher is None:
        outcome = Outcome.ABORTED  # a summary claiming a capture without its event is not believed
    recorder.finish(outcome, caught_by=catcher)
    with np.load(mock_dir / "world.npz") as world:
        grid = Grid.from_array(world["truth"])
    result = recorder.build(
        grid=grid,
        route=recorder.target_track,
        options={"source": TRUTH_SOURCE, "proximity": proximity_counts(summary.get("events", []))},
    )
    for s, uav in result.uavs.items():
        known = (companions or {}).get(int(s))
        if known is not None and (own := known.uavs.get(s)) is not None:
            result.uavs[s] = _merge(uav, own)
    return result


def _merge(truth: UavResult, companion: UavResult) -> UavResult:
    """A tracker's truth (track, path, collisions) with what its companion knew."""
    return truth.model_copy(
        update={
            "planner_ticks": companion.planner_ticks,
            "roles": companion.roles,
            "vt_followed_ticks": companion.vt_followed_ticks,
        }
    )


def load_companion_results(out: Path, sysids: Sequence[int]) -> dict[int, RunResult]:
    """Every companion's own result.json that exists and follows the schema, by sysid."""
    found: dict[int, RunResult] = {}
    for s in sysids:
        path = out / f"uav{s}" / "result.json"
        try:
            found[s] = RunResult.model_validate_json(path.read_text(encoding="utf-8"))
        except (OSError, ValidationError) as exc:
            print(f"companion {s}: no usable {path} ({type(exc).__name__})", file=sys.stderr)
    return found
