"""The lockstep with ``[map.changes]``: reproducible, ends without exceptions, and its folder
records the changes and passes ``sitl-mock check``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from companion.core.mission import Mission
from companion.core.mission_loader import parse_mission
from sitl_mock.check import check_run
from sitl_mock.lockstep import LockstepRun, run_lockstep, write_run

CHANGING = """
[mission]
name = "changing"
seed = {seed}
max_steps = 120
[map]
width = 40
height = 14
[[map.areas]]
kind = "open"
x = [0, 12]
[[map.areas]]
kind = "unknown"
x = [12, 40]
generator = {{ density = 0.15, min_size = 1, max_size = 3 }}
[map.changes]
enabled = true
first_step = 3
period_steps = 2
cells_per_change = 5
min_duration_steps = 6
max_duration_steps = 20
max_active = 40
[target]
start = [8, 7]
route = {{ kind = "planned", waypoints = [[26, 2], [32, 12]], exit_y = 7 }}
[pursuers]
count = 2
sysids = [2, 3]
starts = [[1, 4], [1, 10]]
speed_ratio = 1.1
"""


def _mission(seed: int) -> Mission:
    return parse_mission(CHANGING.format(seed=seed), source="changing.toml")


@pytest.fixture(scope="module")
def runs() -> dict[int, LockstepRun]:
    return {seed: run_lockstep(_mission(seed), record_ticks=True) for seed in (1, 2)}


@pytest.mark.parametrize("seed", [1, 2])
def test_a_changing_map_run_is_reproducible(runs: dict[int, LockstepRun], seed: int) -> None:
    again = run_lockstep(_mission(seed), record_ticks=True)
    assert again.result.to_json() == runs[seed].result.to_json()
    assert again.ticks == runs[seed].ticks


@pytest.mark.parametrize("seed", [1, 2])
def test_the_run_ends_and_counts_its_changes(runs: dict[int, LockstepRun], seed: int) -> None:
    result = runs[seed].result
    assert result.outcome in ("caught", "escaped", "timeout")
    counts = result.options["obstacle_changes"]
    assert isinstance(counts, dict)
    assert counts["appeared"] > 0
    assert counts["cleared"] > 0
    assert counts["appeared"] >= counts["cleared"]


@pytest.mark.parametrize("seed", [1, 2])
def test_the_folder_records_the_changes_and_passes_the_check(
    runs: dict[int, LockstepRun], seed: int, tmp_path: Path
) -> None:
    run = runs[seed]
    write_run(run, tmp_path, plot=False)
    report = check_run(tmp_path, mission=_mission(seed), plot=False)
    assert report.passed, [c.line() for c in report.checks]
    with np.load(tmp_path / "world.npz") as npz:
        scheduled = npz["changes_scheduled"]
        played = npz["changes_played"]
    assert len(scheduled) == len(run.world.changes)
    events = [e for e in run.world.events if e.kind.startswith("obstacle_")]
    assert len(played) == len(events)
    assert int(played[:, 3].sum()) == sum(e.kind == "obstacle_appeared" for e in events)


def test_the_clairvoyant_bound_is_the_static_maps(runs: dict[int, LockstepRun]) -> None:
    # The changes only ever add obstacles to the static map, so its bound stays a lower bound;
    # the map as the run left it (some changes in force) would give a larger one.
    static = _mission(1).with_overrides(map={"changes": {"enabled": False}})
    bound = run_lockstep(static).result.clairvoyant_bound_steps
    assert bound is not None
    assert runs[1].result.clairvoyant_bound_steps == bound
