"""Fly many seeded 5-tracker missions whose trackers converge from opposite sides, with the
separation and fence guard and without it, and print how close they came.

    python tools/separation_sweep.py [--runs 100] [--seed 0] [--workers 1] [--json FILE]

Every run is a seeded mission (``sweep_mission``) built from one template: an open map, three
trackers on the West edge and two on the East edge (rows drawn at random, never closer than
the separation), the target starting in between, flying first to a random edge cell and then
back inside, so the trackers meet head-on around it and are drawn toward the map's edge.
Every other seed flies without VTB-T, so all five head for the target itself. Each mission is
flown in the lockstep simulator twice: with the guard (``companion.core.separation``, as a
companion flies) and without it, the baseline. The table gives, per variant: runs; the least
distance between two trackers in a run (the smallest over the runs and the median); the runs
with a near miss (closer than the separation) and the near misses in all; UAV collisions;
fence breaches; captures and the median capture step. Seeds where the guard was breached
follow, so a run can be replayed with ``sweep_mission(seed)``; the exit status is 1 if there
are any.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run as a script from anywhere
    sys.path.insert(0, str(ROOT))

from companion.core.mission import Mission, parse_mission_dict  # noqa: E402
from sitl_mock.lockstep import run_lockstep  # noqa: E402

WIDTH, HEIGHT, CELL_M = 48, 32, 5.0
#: The template's separation and fence margin: two cells apart, a cell and a half inside.
SEPARATION_M = 10.0
FENCE_MARGIN_M = 7.5
WEST, EAST = 3, 2


def sweep_mission(seed: int) -> Mission:
    """The sweep's mission for ``seed``: the template with its random starts and route."""
    rng = random.Random(seed)
    rows_apart = int(SEPARATION_M / CELL_M) + 1
    margin = int(FENCE_MARGIN_M / CELL_M) + 1

    def rows(count: int) -> list[int]:
        # rows_apart-spaced slots, so no two trackers on one side start too close
        slots = list(range(margin, HEIGHT - margin, rows_apart))
        return sorted(rng.sample(slots, count))

    starts = [[margin, y] for y in rows(WEST)] + [[WIDTH - 1 - margin, y] for y in rows(EAST)]
    edge = rng.choice(
        [[rng.randrange(WIDTH // 3, 2 * WIDTH // 3), y] for y in (0, HEIGHT - 1)]
        + [[x, rng.randrange(HEIGHT // 4, 3 * HEIGHT // 4)] for x in (0, WIDTH - 1)]
    )
    waypoints = [
        edge,
        [rng.randrange(WIDTH // 3, 2 * WIDTH // 3), rng.randrange(HEIGHT // 4, 3 * HEIGHT // 4)],
    ]
    data: dict[str, Any] = {
        "mission": {
            "name": f"separation-{seed}",
            "seed": seed,
            "max_steps": 150,
            "capture_radius_cells": 1.0,
        },
        "map": {
            "width": WIDTH,
            "height": HEIGHT,
            "cell_m": CELL_M,
            "fence_margin_m": FENCE_MARGIN_M,
            "areas": [{"kind": "open", "x": [0, WIDTH]}],
        },
        "target": {
            "start": [WIDTH // 2, rng.randrange(HEIGHT // 4, 3 * HEIGHT // 4)],
            "speed_cells_per_step": round(rng.uniform(0.6, 1.0), 3),
            "route": {"kind": "waypoints", "waypoints": waypoints},
            "icao_address": 0xA1B2C3,
        },
        "pursuers": {
            "count": WEST + EAST,
            "starts": starts,
            "speed_ratio": round(rng.uniform(1.2, 1.6), 3),
            "vtbt": seed % 2 == 0,
            "separation_m": SEPARATION_M,
        },
    }
    return parse_mission_dict(data, source=f"sweep seed {seed}")


@dataclass(frozen=True)
class SweepRow:
    """One lockstep run of the sweep."""

    seed: int
    guard: bool
    outcome: str
    caught_step: int | None
    min_distance_m: float | None
    near_misses: int
    uav_collisions: int
    fence_breaches: int
    min_fence_m: float | None


def fly(seed: int, guard: bool) -> SweepRow:
    """One run of the sweep."""
    result = run_lockstep(sweep_mission(seed), separation_guard=guard).result
    proximity: dict[str, Any] = result.options["proximity"]  # type: ignore[assignment]
    return SweepRow(
        seed=seed,
        guard=guard,
        outcome=result.outcome,
        caught_step=result.caught_step,
        min_distance_m=proximity["min_distance_m"],
        near_misses=proximity["near_misses"],
        uav_collisions=proximity["uav_collisions"],
        fence_breaches=proximity["fence_breaches"],
        min_fence_m=proximity["min_fence_m"],
    )


def _fly_args(args: tuple[int, bool]) -> SweepRow:
    return fly(*args)


def sweep(seeds: list[int], workers: int = 1) -> list[SweepRow]:
    """Every seed with and without the guard, in seed order."""
    jobs = [(s, g) for s in seeds for g in (True, False)]
    if workers <= 1:
        return [fly(*job) for job in jobs]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(_fly_args, jobs, chunksize=4))


def table(rows: list[SweepRow]) -> str:
    """The printed summary, one line per variant."""
    head = (
        f"{'guard':<6} {'runs':>5} {'min d (m)':>10} {'median d':>9} {'near-miss runs':>15} "
        f"{'near misses':>12} {'collisions':>11} {'fence breaches':>15} {'captures':>9} "
        f"{'median step':>12}"
    )
    lines = [head, "-" * len(head)]
    for guard in (True, False):
        mine = [r for r in rows if r.guard is guard]
        if not mine:
            continue
        dists = [r.min_distance_m for r in mine if r.min_distance_m is not None]
        caught = [r.caught_step for r in mine if r.caught_step is not None]
        lines.append(
            f"{'on' if guard else 'off':<6} {len(mine):>5} {min(dists):>10.2f} "
            f"{statistics.median(dists):>9.2f} {sum(r.near_misses > 0 for r in mine):>15} "
            f"{sum(r.near_misses for r in mine):>12} {sum(r.uav_collisions for r in mine):>11} "
            f"{sum(r.fence_breaches for r in mine):>15} {len(caught):>9} "
            f"{statistics.median(caught) if caught else '-':>12}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=100, help="missions (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    parser.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    parser.add_argument("--json", type=Path, help="also write every run here")
    args = parser.parse_args(argv)
    seeds = list(range(args.seed, args.seed + args.runs))
    rows = sweep(seeds, args.workers)
    print(
        f"{args.runs} missions, seeds {seeds[0]}..{seeds[-1]}: {WEST} + {EAST} trackers "
        f"converging from West and East on a {WIDTH}x{HEIGHT} map of {CELL_M:g} m cells, "
        f"separation {SEPARATION_M:g} m, fence margin {FENCE_MARGIN_M:g} m"
    )
    print(table(rows))
    bad = [
        r
        for r in rows
        if r.guard
        and (
            r.fence_breaches
            or r.uav_collisions
            or (r.min_distance_m is not None and r.min_distance_m < SEPARATION_M)
        )
    ]
    for r in bad[:10]:
        print(
            f"seed {r.seed}: min distance {r.min_distance_m} m, {r.near_misses} near misses, "
            f"{r.fence_breaches} fence breaches (replay: sweep_mission({r.seed}))"
        )
    if args.json is not None:
        args.json.write_text(json.dumps([asdict(r) for r in rows], indent=1) + "\n")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
