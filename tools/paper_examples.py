"""The example runs of the trajectory figures (Figs. 4 and 6), chosen by a stated rule.

Rule (``paper_stats.median_seed``): of all the maps a figure's setting was flown on, the map
whose capture step — for Fig. 4 BT-OPP's, for Fig. 6 the VTB-T team's — is the median; uncaught
runs rank last, ties go to the lower seed, an even count takes the lower median. Which method
won on a map plays no part. Both runs of the pair are flown again on that map and written as
run folders (docs/run-folders.md) with their trajectory plots.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from paper_pairs import Row, select
from paper_stats import median_seed
from paper_sweep import CONFIG_KEYS, Config, run_one

#: Fig. 6's setting: equal speed (where the tracker count matters), the Fig. 7 runs.
FIG6_SPEED_RATIO = 1.0
FIG6_TRACKERS = 3


def _config(row: Row) -> Config:
    return Config(**{k: row[k] for k in CONFIG_KEYS})


def _steps_by_seed(rows: Sequence[Row]) -> dict[int, int | None]:
    return {
        int(r["seed"]): int(r["caught_step"]) if r["outcome"] == "caught" else None for r in rows
    }


def _folder_summary(row: Row, folder: Path) -> dict[str, Any]:
    return {
        "outcome": row["outcome"],
        "caught_step": row["caught_step"],
        "steps": row["steps"],
        "final_distance_cells": row["final_distance_cells"],
        "path_length_cells": row["path_length_cells"],
        "folder": folder.name,
        # the configuration rebuilds the mission (paper_sweep.build_mission), e.g. for
        # sitl_mock.check.check_run(folder, mission=...)
        "config": {k: row[k] for k in CONFIG_KEYS},
    }


@dataclass(frozen=True)
class Example:
    """One figure's example pair: the rule, the map it picked, and the runs to fly there."""

    figure: str
    rule: str
    seed: int
    #: (name, configuration, run folder name) per run of the pair
    runs: tuple[tuple[str, Config, str], ...]


def figure4(rows: Sequence[Row]) -> Example:
    """Fig. 4: BT-OPP and OPP on the median map of the shipped mission at a = 1."""
    bt = select(rows, experiment="fig4", method="bt-opp")
    seed = median_seed(_steps_by_seed(bt))
    runs = []
    for method in ("bt-opp", "opp"):
        (row,) = select(rows, experiment="fig4", method=method, seed=seed)
        runs.append((method, _config(row), f"fig4_{method}"))
    return Example("Fig. 4", "median map by BT-OPP's capture step", seed, tuple(runs))


def figure6(rows: Sequence[Row]) -> Example | None:
    """Fig. 6: one tracker and a VTB-T team on the median map of the team's Fig. 7 runs."""
    fig7 = select(rows, experiment="fig7")
    ratio = (
        FIG6_SPEED_RATIO
        if select(fig7, speed_ratio=FIG6_SPEED_RATIO)
        else min(r["speed_ratio"] for r in fig7)
    )
    team = select(fig7, speed_ratio=ratio)
    n = FIG6_TRACKERS if select(team, trackers=FIG6_TRACKERS) else max(r["trackers"] for r in team)
    if n == 1:
        return None
    seed = median_seed(_steps_by_seed(select(team, trackers=n)))
    runs = []
    for trackers in (1, n):
        (row,) = select(team, trackers=trackers, seed=seed)
        runs.append((f"n{trackers}", _config(row), f"fig6_n{trackers}"))
    rule = f"median map by the {n}-tracker VTB-T team's capture step, a = {ratio:g}"
    return Example("Fig. 6", rule, seed, tuple(runs))


def fly_examples(examples: Sequence[Example], out: Path, workers: int) -> dict[str, Any]:
    """Fly every example run again into its run folder under ``out``, on a process pool; the
    summary of each figure's pair, by figure."""
    import sitl_mock.plot  # noqa: F401  (imported once here, not in every forked worker)

    jobs = [(ex, name, config, out / folder) for ex in examples for name, config, folder in ex.runs]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        done = list(pool.map(run_one, [j[2] for j in jobs], [str(j[3]) for j in jobs]))
    summary: dict[str, Any] = {}
    for (ex, name, _, folder), row in zip(jobs, done, strict=True):
        entry = summary.setdefault(ex.figure, {"rule": ex.rule, "seed": ex.seed})
        entry[name] = _folder_summary(row, folder)
    return summary
