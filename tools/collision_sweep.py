"""Fly many small random maps with hidden obstacles and count collisions per path-following mode.

    python tools/collision_sweep.py [--runs 1000] [--seed 0] [--workers 1] [--modes any_angle,...]

Every run is a seeded random mission (``random_mission``): a narrow open strip on the West, an
optional known area, and an unknown area full of small obstacles the trackers must discover
with a short-range sensor, while the target weaves through it to the East edge. The same
missions are flown once per ``planners.path_following`` mode, in the lockstep simulator. The
table gives, per mode, the runs, the runs with a collision and the collisions in all, the
captures and the median capture step; the first collisions follow with their seeds, so a crash
can be replayed with ``random_mission(seed)``.
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run as a script from anywhere
    sys.path.insert(0, str(ROOT))

from companion.core.mission import ConfigError, Mission, parse_mission_dict  # noqa: E402
from companion.core.path_following import PATH_FOLLOWING_MODES  # noqa: E402
from sitl_mock.lockstep import run_lockstep  # noqa: E402
from sitl_mock.world import World  # noqa: E402

#: How many sub-seeds a seed may try before giving up on a map whose route is impossible.
_MAX_MAP_TRIES = 50


@dataclass(frozen=True)
class RunRow:
    """One lockstep run of the sweep."""

    seed: int
    mode: str
    method: str
    outcome: str
    caught_step: int | None
    steps: int
    collisions: int
    #: where the first crashed tracker stopped, for the report
    crash: tuple[int, float, float] | None


def _mission_dict(rng: random.Random, name: str) -> dict[str, Any]:
    width = rng.randint(24, 48)
    height = rng.randint(10, 22)
    open_end = rng.randint(3, 8)
    areas: list[dict[str, Any]] = [{"kind": "open", "x": [0, open_end]}]
    unknown_start = open_end
    obstacles = {
        "kind": "rectangles",
        "density": round(rng.uniform(0.15, 0.35), 3),
        "min_size": 1,
        "max_size": rng.randint(2, 5),
    }
    if rng.random() < 0.4:
        unknown_start = rng.randint(open_end + 3, open_end + 8)
        areas.append({"kind": "known", "x": [open_end, unknown_start], "generator": obstacles})
    areas.append({"kind": "unknown", "x": [unknown_start, width], "generator": obstacles})
    trackers = rng.choice((1, 1, 2, 3))
    ys = rng.sample(range(height), trackers)
    target_start = [rng.randint(unknown_start, (unknown_start + width) // 2), rng.randrange(height)]
    waypoints = sorted(
        [rng.randint(unknown_start + 2, width - 2), rng.randrange(height)]
        for _ in range(rng.randint(1, 3))
    )
    return {
        "mission": {"name": name, "max_steps": 4 * width, "capture_radius_cells": 1.0},
        "map": {"width": width, "height": height, "areas": areas},
        "target": {
            "start": target_start,
            "route": {"kind": "planned", "waypoints": waypoints},
        },
        "pursuers": {
            "count": trackers,
            "starts": [[rng.randint(0, open_end - 1), y] for y in ys],
            "speed_ratio": rng.choice((1.0, 1.25, 1.5, 2.0)),
            "method": rng.choice(("bt-opp", "opp")),
            "vtbt": trackers > 1,
            "sensor_range_cells": rng.choice((1.5, 2.0, 3.0, 4.0, 6.0)),
        },
        "planners": {"expansions_per_tick": 20_000},
    }


def random_mission(seed: int) -> Mission:
    """The sweep's mission for a seed: deterministic, and always flyable (a map whose target
    route is blocked is drawn again from the next sub-seed)."""
    for attempt in range(_MAX_MAP_TRIES):
        rng = random.Random(seed * _MAX_MAP_TRIES + attempt)
        data = _mission_dict(rng, f"sweep-{seed}")
        data["mission"]["seed"] = seed
        try:
            mission = parse_mission_dict(data)
            World(mission)  # plans the target's route on the true map
        except ConfigError:
            continue
        return mission
    raise RuntimeError(f"no flyable map for seed {seed} in {_MAX_MAP_TRIES} tries")


def run_one(seed: int, mode: str) -> RunRow:
    """Fly the seed's mission with one path-following mode."""
    mission = random_mission(seed).with_overrides(planners={"path_following": mode})
    run = run_lockstep(mission)
    result = run.result
    collisions = sum(u.collisions for u in result.uavs.values())
    crash = None
    for sysid, vehicle in sorted(run.world.vehicles.items()):
        if vehicle.collisions:
            crash = (sysid, round(vehicle.x, 2), round(vehicle.y, 2))
            break
    return RunRow(
        seed=seed,
        mode=mode,
        method=mission.pursuers.method,
        outcome=result.outcome,
        caught_step=result.caught_step,
        steps=result.steps,
        collisions=collisions,
        crash=crash,
    )


def _run_pair(job: tuple[int, str]) -> RunRow:
    return run_one(*job)


def sweep(seeds: range, modes: tuple[str, ...], workers: int) -> list[RunRow]:
    """Every seed with every mode; rows sorted by (mode, seed)."""
    jobs = [(seed, mode) for mode in modes for seed in seeds]
    if workers <= 1:
        rows = [_run_pair(job) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            rows = list(pool.map(_run_pair, jobs, chunksize=8))
    return sorted(rows, key=lambda r: (r.mode, r.seed))


def table(rows: list[RunRow]) -> str:
    """The summary table, one line per mode (and per mode and method)."""
    header = (
        f"{'mode':<14} {'method':<7} {'runs':>5} {'crashed runs':>12} {'collisions':>10} "
        f"{'caught':>6} {'median capture step':>19}"
    )
    lines = [header, "-" * len(header)]
    groups: dict[tuple[str, str], list[RunRow]] = {}
    for row in rows:
        groups.setdefault((row.mode, "all"), []).append(row)
        groups.setdefault((row.mode, row.method), []).append(row)
    for (mode, method), sel in sorted(
        groups.items(), key=lambda kv: (kv[0][0], kv[0][1] != "all", kv[0][1])
    ):
        steps = [r.caught_step for r in sel if r.caught_step is not None]
        median = f"{statistics.median(steps):.1f}" if steps else "-"
        lines.append(
            f"{mode:<14} {method:<7} {len(sel):>5} {sum(r.collisions > 0 for r in sel):>12} "
            f"{sum(r.collisions for r in sel):>10} {len(steps):>6} {median:>19}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the sweep and print the table; exit status 1 when any run of ``any_angle`` (the
    default follower) collided."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="random maps (per mode)")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    parser.add_argument("--workers", type=int, default=1, help="worker processes")
    parser.add_argument(
        "--modes",
        default=",".join(PATH_FOLLOWING_MODES),
        help=f"comma-separated, from {', '.join(PATH_FOLLOWING_MODES)}",
    )
    args = parser.parse_args(argv)
    modes = tuple(m for m in args.modes.split(",") if m)
    unknown = [m for m in modes if m not in PATH_FOLLOWING_MODES]
    if unknown:
        parser.error(f"unknown mode(s) {unknown}")
    rows = sweep(range(args.seed, args.seed + args.runs), modes, args.workers)
    print(table(rows))
    crashes = [r for r in rows if r.crash is not None]
    for row in crashes[:20]:
        assert row.crash is not None
        sysid, x, y = row.crash
        print(f"collision: seed {row.seed} mode {row.mode} uav {sysid} at ({x}, {y})")
    return 1 if any(r.mode == "any_angle" for r in crashes) else 0


if __name__ == "__main__":
    sys.exit(main())
