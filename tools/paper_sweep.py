"""The configurations of the paper reproduction and one run of each (tools/reproduce_paper.py).

A ``Config`` is one lockstep run: experiment, method and planner set, speed ratio ``a``,
initial distance ``d``, tracker count, map seed, VTB-T and its extensions, the path follower,
the planning budget and the map. ``sweep_configs`` lists the whole sweep; ``run_one`` flies one
configuration (in a worker process) and returns its CSV row; ``run_all`` runs a list on a
process pool.

Every head-to-head comparison is paired: the two sides of a pair share route, ``a``, ``d``,
tracker starts and map seed, and differ only in what is compared.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass, fields, replace
from functools import partial
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
BASE_MISSION = ROOT / "mission_configs" / "three_areas.toml"
SPEED_RATIOS = (1.0, 1.25, 1.5, 1.75, 2.0)
#: Initial tracker–target distances d: the trackers start at x = 2 and the target at x = 2 + d,
#: always inside the open area, as in the paper's set-up.
DISTANCES = (4, 12, 20, 28, 36)
#: Target routes: "weave" is the shipped mission's route (up and down through the three areas,
#: paper Fig. 4); "direct" is the shortest path straight across to the right edge.
ROUTES = ("weave", "direct")
TRACKER_COUNTS = (1, 2, 3, 4, 5)
SEEDS = tuple(range(1, 11))
#: The Fig. 4 setting (the shipped mission, a = 1) is flown on more maps: its verdict is a
#: paired test on this one configuration.
FIG4_SEEDS = tuple(range(1, 31))
#: The budget axis: expansions per tick per map, from where compute binds to the default. A
#: decision here needs at most a few hundred expansions (the planners are told only what
#: changed, and the target is never far), so the axis reaches down to where it binds. All ten
#: maps on the paper's map, five on the larger one (its runs are several times longer).
BUDGETS = {"paper": (10, 30, 100, 300, 50_000), "large": (10, 30, 300, 50_000)}
BUDGET_SEEDS = {"paper": SEEDS, "large": SEEDS[:5]}
#: The budget axis's chase: equal speed from the farthest start, so that it crosses the known
#: and unknown areas where the planners have work to do.
BUDGET_SPEED_RATIO = 1.0
BUDGET_DISTANCE = 36
#: Planner sets. "paper": BT-OPP's Straight / I-ARA* / MT-D* Lite by area; "astar": plain A* in
#: every area; "mtdstar": MT-D* Lite in every area. With method bt-opp the tracker is told the
#: known-area obstacles; OPP always flies MT-D* Lite with no prior map.
PLANNER_SETS = {
    "paper": ("straight", "iara", "mtdstar"),
    "astar": ("astar", "astar", "astar"),
    "mtdstar": ("mtdstar", "mtdstar", "mtdstar"),
}
#: The larger map of the budget axis: three_areas.toml at twice the size in each direction.
LARGE_SCALE = 2


@dataclass(frozen=True)
class Config:
    """One run of the sweep (its fields are the first columns of runs.csv)."""

    experiment: str
    method: str
    speed_ratio: float
    distance: int
    trackers: int
    seed: int
    vtbt: bool
    route: str = "weave"
    prediction: bool = False
    assignment: str = "paper"
    planners: str = "paper"
    following: str = "any_angle"
    expansions: int = 50_000
    map: str = "paper"

    @property
    def variant(self) -> str:
        """The method as a table names it: ``bt-opp``, ``opp``, ``bt-opp/astar``, ..."""
        name = self.method if self.planners == "paper" else f"{self.method}/{self.planners}"
        return name if self.following == "any_angle" else f"{name} ({self.following})"


CONFIG_KEYS = tuple(f.name for f in fields(Config))


def tracker_starts(n: int, target_y: int, x: int, height: int) -> list[list[int]]:
    """Trackers side by side in a column at ``x``, centred on the target's row, 4 cells apart."""
    offsets = [(i - (n - 1) / 2) * 4 for i in range(n)]
    return [[x, int(min(height - 1, max(0, round(target_y + o))))] for o in offsets]


def _scaled_map(base: Any, scale: int) -> dict[str, Any]:
    data: dict[str, Any] = base.map.model_dump(mode="python")
    data["width"] = base.map.width * scale
    data["height"] = base.map.height * scale
    data["areas"] = [
        {**area, "x": (area["x"][0] * scale, area["x"][1] * scale)} for area in data["areas"]
    ]
    return data


#: The paper's trackers move a grid step per tick at full speed from the first instant: no
#: acceleration limit (the live default is the autopilot's, docs/architecture.md §4.4).
PAPER_ACCELERATION = "unlimited"


def build_mission(config: Config) -> Any:
    """The mission of one configuration: the paper map (or its larger copy) with the starts and
    options set."""
    from companion.core.mission_loader import load_mission, shipped_missions_dir

    # A Dask worker runs this file from its own folder, away from the checkout: there the
    # package's own copy of the mission is the one to read.
    path = BASE_MISSION if BASE_MISSION.is_file() else shipped_missions_dir() / BASE_MISSION.name
    base = load_mission(path)
    scale = LARGE_SCALE if config.map == "large" else 1
    target_y = base.target.start[1] * scale
    tracker_x = 2
    target_x = tracker_x + config.distance
    n = config.trackers
    waypoints: tuple[tuple[int, int], ...] = ()
    if config.route == "weave":
        # Only the waypoints ahead of the target: it never doubles back west.
        waypoints = tuple(
            (int(w[0]) * scale, int(w[1]) * scale)
            for w in base.target.route.waypoints
            if w[0] * scale > target_x + 4
        )
    open_, known, unknown = PLANNER_SETS[config.planners]
    sections: dict[str, dict[str, Any]] = {
        "mission": {"seed": config.seed, "max_steps": base.mission.max_steps * scale},
        "target": {
            "start": (target_x, target_y),
            "route": {"kind": "planned", "waypoints": waypoints, "exit_y": target_y},
        },
        "pursuers": {
            "count": n,
            "sysids": tuple(range(2, 2 + n)),
            "starts": tuple(
                tuple(s) for s in tracker_starts(n, target_y, tracker_x, base.map.height * scale)
            ),
            "speed_ratio": config.speed_ratio,
            "method": config.method,
            "vtbt": config.vtbt,
            "prediction": config.prediction,
            "assignment": config.assignment,
            "acceleration_mps2": PAPER_ACCELERATION,
        },
        "planners": {
            "open": open_,
            "known": known,
            "unknown": unknown,
            "expansions_per_tick": config.expansions,
            "path_following": config.following,
        },
    }
    if scale != 1:
        sections["map"] = _scaled_map(base, scale)
    return base.with_overrides(**sections)


def area_at(mission: Any, x: float) -> str:
    """The kind of the map area holding column ``x``."""
    column = min(max(math.floor(x), 0), mission.map.width - 1)
    for area in mission.map.areas:
        if area.x[0] <= column < area.x[1]:
            return str(area.kind)
    return "open"


def run_one(config: Config, keep_dir: str | None = None) -> dict[str, Any]:
    """Run one configuration (in a worker process) and return its CSV row.

    Beyond the result's numbers the row holds where the capture happened (the target's area at
    the capture step), the planning work per decision and the share of decisions whose planner
    ran out of budget, and, under ``cumulative_path``, the catcher's (or the first tracker's)
    flown length at every step, for comparisons of path length at a common step; runs.csv
    leaves that list out.
    """
    from companion.core.result import track_length_cells
    from sitl_mock.lockstep import run_lockstep, write_run

    mission = build_mission(config)
    run = run_lockstep(mission, record_ticks=True)
    r = run.result
    if keep_dir is not None:
        write_run(run, Path(keep_dir))
    decisions = [u for tick in run.ticks for u in tick["uavs"].values()]
    expansions = [int(u["expansions"] or 0) for u in decisions]
    exhausted = sum(u["status"] == "budget_exhausted" for u in decisions)
    who = str(r.caught_by) if r.caught_by is not None else min(r.uavs, key=int)
    track = r.uavs[who].track
    cumulative = [0.0, *itertools.accumulate(math.dist(a, b) for a, b in itertools.pairwise(track))]
    capture_area = None
    if r.caught_step is not None:
        capture_area = area_at(mission, r.target_track[r.caught_step][0])
    return {
        **asdict(config),
        "outcome": r.outcome,
        "caught_step": r.caught_step,
        "steps": r.steps,
        "final_distance_cells": r.final_distance_cells,
        "bound_steps": r.clairvoyant_bound_steps,
        "efficiency": r.efficiency,
        "collisions": sum(u.collisions for u in r.uavs.values()),
        "path_length_cells": round(track_length_cells(track), 3),
        "capture_area": capture_area,
        "mean_expansions": round(sum(expansions) / max(1, len(expansions)), 1),
        "max_expansions": max(expansions, default=0),
        "budget_exhausted_share": round(exhausted / max(1, len(decisions)), 4),
        "wall_time_s": run.wall_time_s,
        "cumulative_path": [round(c, 3) for c in cumulative],
    }


def _grid(*axes: tuple[Any, ...]) -> Iterator[tuple[Any, ...]]:
    return itertools.product(*axes)


def sweep_configs(quick: bool) -> list[Config]:
    """Every configuration: Figs. 4, 5 and 7, the controls and ablations, and the budget axis.

    ``quick`` keeps one or two values per axis, for the CI smoke test.
    """
    seeds = (1,) if quick else SEEDS
    ratios = (1.5, 2.0) if quick else SPEED_RATIOS
    distances = (12, 20) if quick else DISTANCES
    counts = (1, 3) if quick else TRACKER_COUNTS
    routes = ("weave",) if quick else ROUTES
    configs: list[Config] = []
    # Fig. 4: the shipped mission (d = 12, weave, a = 1) on many maps, both methods.
    for method, seed in _grid(("bt-opp", "opp"), (1,) if quick else FIG4_SEEDS):
        configs.append(Config("fig4", method, 1.0, 12, 1, seed, vtbt=False))
    for route, method, a, d, seed in _grid(routes, ("bt-opp", "opp"), ratios, distances, seeds):
        configs.append(Config("fig5", method, a, d, 1, seed, vtbt=False, route=route))
    # What makes the difference (weave route, the speeds where anything differs): the paper's
    # cell-by-cell flight for both methods, and OPP's planner given BT-OPP's prior map.
    ablation_ratios = ratios[:1] if quick else (1.0, 1.25)
    for a, d, seed in _grid(ablation_ratios, distances[:1] if quick else distances, seeds):
        for method in ("bt-opp", "opp"):
            configs.append(
                Config("ablation", method, a, d, 1, seed, False, following="cell_centres")
            )
        configs.append(Config("ablation", "bt-opp", a, d, 1, seed, False, planners="mtdstar"))
    fig7_d = 20
    for n, a, seed in _grid(counts, ratios, seeds):
        configs.append(Config("fig7", "bt-opp", a, fig7_d, n, seed, vtbt=n > 1))
        if n > 1:
            # The control: as many trackers from the same starts, each chasing the target alone.
            configs.append(Config("fig7_independent", "bt-opp", a, fig7_d, n, seed, vtbt=False))
    extra_n = 3
    for a, seed in _grid(ratios, seeds):
        configs.append(Config("beyond", "bt-opp", a, fig7_d, extra_n, seed, True, prediction=True))
        configs.append(
            Config("beyond", "bt-opp", a, fig7_d, extra_n, seed, True, assignment="hungarian")
        )
    variants = (("bt-opp", "paper"), ("opp", "paper"), ("bt-opp", "astar"))
    # --quick: one budget that binds, at a speed that catches soon
    budget_axis = (
        {"paper": ((10,), (1,))} if quick else {m: (BUDGETS[m], BUDGET_SEEDS[m]) for m in BUDGETS}
    )
    budget_a = 2.0 if quick else BUDGET_SPEED_RATIO
    for map_name, (budgets, map_seeds) in budget_axis.items():
        for budget, (method, planners), seed in _grid(budgets, variants, map_seeds):
            configs.append(
                Config(
                    "budget",
                    method,
                    budget_a,
                    BUDGET_DISTANCE,
                    1,
                    seed,
                    False,
                    planners=planners,
                    expansions=budget,
                    map=map_name,
                )
            )
    return configs


def _flight(config: Config) -> Config:
    """The configuration without its experiment's name: two experiments that fly the same
    mission (Fig. 7's single tracker is a Fig. 5 run) share one run."""
    return replace(config, experiment="")


def run_all(
    configs: list[Config], workers: int, quiet: bool, scheduler: str | None = None
) -> list[dict[str, Any]]:
    """Run configurations with a progress bar, on a process pool or on Dask (``scheduler``,
    tools/sweep_runner.py); one row per configuration, sorted by configuration.
    Configurations that fly the same mission are run once."""
    from sweep_runner import run_all as run_jobs

    flights: dict[Config, list[Config]] = {}
    for config in configs:
        flights.setdefault(_flight(config), []).append(config)
    # The slowest runs first, so that the pool does not end on one long run.
    order = sorted(flights, key=lambda c: (c.map != "large", c.expansions > 100))
    jobs = [partial(run_one, c) for c in order]
    flown = run_jobs(jobs, workers=workers, scheduler=scheduler, quiet=quiet)
    rows = [
        {**row, "experiment": config.experiment}
        for row in flown
        for config in flights[Config(**{k: row[k] for k in CONFIG_KEYS})]
    ]
    rows.sort(key=lambda r: tuple(str(r[k]) for k in CONFIG_KEYS))
    return rows
