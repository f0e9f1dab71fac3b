"""How long the clairvoyant bound takes, per map size, against the old grid-distance bound.

    python tools/bench_bound.py [--repeat 3]

Each map is the paper's layout scaled up (an open third, then known and unknown obstacle areas
of rectangles at density 0.22), one tracker at the West edge and the target weaving East through
the obstacles; the tracker flies at the target's speed, so the bound lies deep in the run and the
whole search is exercised. The old bound (max of the straight line and the 8-connected grid
distance / 1.0824, which is not a lower bound) runs in the same process for comparison.
Prints one row per map: best-of-``repeat`` seconds for each bound and their ratio.
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from companion.core.any_angle import FlyableMap  # noqa: E402
from companion.core.distance import clairvoyant_bound_steps, distance_field  # noqa: E402
from companion.core.grid import INFINITE_COST, STRAIGHT_COST, Cell, Grid  # noqa: E402
from companion.core.mission import Mission  # noqa: E402
from companion.core.mission_loader import parse_mission  # noqa: E402
from companion.core.mission_maps import build_maps  # noqa: E402
from sitl_mock.lockstep import target_route_preview  # noqa: E402

SIZES = ((60, 30), (120, 60), (180, 80), (240, 120))
_OLD_STRETCH = 1.0824


def bench_mission(width: int, height: int, seed: int = 7) -> Mission:
    """The paper's three areas on a ``width x height`` map, the target weaving through them."""
    third = width // 3
    mid = height // 2
    waypoints = [
        [third + third // 4, height - 6],
        [third + third // 2, 5],
        [2 * third + third // 4, height - 6],
        [2 * third + third // 2, 5],
    ]
    gen = '{ kind = "rectangles", density = 0.22, min_size = 2, max_size = 6 }'
    return parse_mission(f"""
[mission]
name = "bench_{width}x{height}"
seed = {seed}
max_steps = {4 * width}
[map]
width = {width}
height = {height}
[[map.areas]]
kind = "open"
x = [0, {third}]
[[map.areas]]
kind = "known"
x = [{third}, {2 * third}]
generator = {gen}
[[map.areas]]
kind = "unknown"
x = [{2 * third}, {width}]
generator = {gen}
[target]
start = [{third // 2}, {mid}]
route = {{ kind = "planned", waypoints = {waypoints}, exit_y = {mid} }}
[pursuers]
count = 1
starts = [[1, {mid}]]
speed_ratio = 1.0
vtbt = false
""")


def old_bound(
    grid: Grid,
    starts: Mapping[int, Cell],
    speeds: Mapping[int, float],
    track: Sequence[tuple[float, float]],
    radius: float,
) -> float | None:
    """The bound as it was: max(straight line, grid distance / 1.0824) to the target's point."""
    fields = {s: distance_field(grid, c) for s, c in starts.items()}
    for k, (tx, ty) in enumerate(track):
        cell = (math.floor(tx), math.floor(ty))
        if not grid.in_bounds(cell):
            continue
        for s, field in fields.items():
            d = field[grid.index(*cell)]
            if d >= INFINITE_COST:
                continue
            sx, sy = starts[s]
            straight = math.hypot(tx - (sx + 0.5), ty - (sy + 0.5))
            need = max(0.0, max(straight, d / STRAIGHT_COST / _OLD_STRETCH) - radius)
            if need / speeds[s] <= k:
                return float(k)
    return None


def best_time(fn: Callable[[], float | None], repeat: int) -> tuple[float, float | None]:
    best, value = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        value = fn()
        best = min(best, time.perf_counter() - t0)
    return best, value


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    args = parser.parse_args(argv)
    print(
        f"{'map':>9} {'corners':>7} {'steps':>5} {'new s':>7} {'old s':>7} "
        f"{'new/old':>7} {'new bound':>9} {'old bound':>9}"
    )
    for width, height in SIZES:
        mission = bench_mission(width, height)
        grid = build_maps(mission).truth_grid()
        track = target_route_preview(mission, mission.mission.max_steps)
        starts = {2: (int(mission.pursuers.starts[0][0]), int(mission.pursuers.starts[0][1]))}
        speeds = {2: mission.pursuers.speed_ratio * mission.target.speed_cells_per_step}
        radius = mission.mission.capture_radius_cells
        new_s, new_b = best_time(
            functools.partial(
                clairvoyant_bound_steps,
                grid,
                starts,
                speeds,
                track,
                radius,
                target_speed_cells_per_step=mission.target.speed_cells_per_step,
            ),
            args.repeat,
        )
        old_s, old_b = best_time(
            functools.partial(old_bound, grid, starts, speeds, track, radius), args.repeat
        )
        corners = len(FlyableMap(grid).corners)
        print(
            f"{width:>4}x{height:<4} {corners:>7} {len(track) - 1:>5} {new_s:>7.3f} {old_s:>7.3f} "
            f"{new_s / old_s:>7.2f} {new_b!s:>9} {old_b!s:>9}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
