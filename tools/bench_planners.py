"""Benchmark the incremental planners against repeated A* on pursuit traces.

Each workload is a seeded map with random rectangles (about 22 % of the cells); a third of the
rectangles are hidden in the ``sensed`` variants, so the tracker's grid starts without them and
senses them within a radius each tick, passing the changed cells to its planner. The target
crosses the map left to right at one cell per tick along a shortest route on the true map; the
tracker re-plans every tick and moves one cell along its plan. ``near`` starts the tracker on
the target's side, ``far`` at the opposite edge. After a planner's run, repeated A* (a fresh
search every tick) is replayed in the same process on exactly the same trace: same starts,
goals and grid changes; the ratios compare the two on that trace, and ``cost≠A*`` counts the
ticks whose path cost differs from A*'s (0: the same optimal costs). Every trace is timed
``--repeats`` times per planner and each tick keeps its fastest call, so load from other
processes on a shared machine disturbs the ratios less.

Usage: ``python tools/bench_planners.py [--quick] [--sizes paper,256,1024] [--ticks N]
[--repeats N]``
"""

from __future__ import annotations

import argparse
import gc
import importlib
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any

import numpy as np
from numpy.typing import NDArray

from companion.core.grid import Cell, Grid
from companion.core.planning import PlanStatus, make_planner
from companion.core.planning.astar import AStar

SIZES = ("paper", "256", "1024")
#: Ticks per episode by map; the 1024 traces are capped so the whole run takes minutes.
DEFAULT_TICKS = {"paper": 200, "256": 200, "1024": 150}
QUICK_TICKS = 60
SENSOR_RADIUS_CELLS = 7
OBSTACLE_DENSITY = 0.22
HIDDEN_FRACTION = 1 / 3


@dataclass(frozen=True)
class Workload:
    """One pursuit scenario: the truth, what the tracker knows at first, and the motions."""

    name: str
    truth: Grid
    known: Grid
    target_route: tuple[Cell, ...]
    tracker_start: Cell
    sensed: bool
    max_ticks: int


@dataclass
class Run:
    """Per-tick measurements of one planner on one workload, and the trace it produced."""

    planner: str
    workload: str
    seconds: list[float] = field(default_factory=list)
    expansions: list[int] = field(default_factory=list)
    trace: list[tuple[Cell, Cell, tuple[Cell, ...]]] = field(default_factory=list)
    costs: list[int | None] = field(default_factory=list)
    outcome: str = "timeout"


# -- maps -------------------------------------------------------------------------------------


def rectangle_map(
    width: int,
    height: int,
    seed: int,
    *,
    known_columns: tuple[int, int],
    hidden_columns: tuple[int, int] | None = None,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Random rectangles until ~22 % of the obstacle columns are blocked.

    Returns ``(blocked, hidden)`` as ``(height, width)`` arrays. Without ``hidden_columns`` a
    third of the rectangles (every third one) are hidden; with it, the rectangles placed in
    those columns are (the paper-like map: open, known and unknown areas left to right).
    """
    rng = np.random.default_rng(seed)
    blocked = np.zeros((height, width), dtype=bool)
    hidden = np.zeros((height, width), dtype=bool)
    x_lo = known_columns[0]
    x_hi = hidden_columns[1] if hidden_columns else known_columns[1]
    area = (x_hi - x_lo) * height
    largest = max(3, min(width, height) // 24)
    count = 0
    while blocked[:, x_lo:x_hi].sum() < OBSTACLE_DENSITY * area:
        w = int(rng.integers(2, largest + 1))
        h = int(rng.integers(2, largest + 1))
        x = int(rng.integers(x_lo, max(x_lo + 1, x_hi - w + 1)))
        y = int(rng.integers(0, height - h + 1))
        x_end = min(x + w, x_hi)
        blocked[y : y + h, x:x_end] = True
        if x >= hidden_columns[0] if hidden_columns is not None else count % 3 == 2:
            hidden[y : y + h, x:x_end] = True
        count += 1
    # A cell under a visible rectangle is visible even where a hidden one overlaps it.
    visible = blocked & ~hidden
    return blocked, hidden & ~visible


def _largest_component(blocked: NDArray[np.bool_]) -> NDArray[np.bool_]:
    from scipy import ndimage

    # 4-connected free cells are certainly mutually reachable under the corner rule.
    labels, count = ndimage.label(~blocked)
    if count == 0:
        raise ValueError("the map has no free cell")
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    mask: NDArray[np.bool_] = labels == int(sizes.argmax())
    return mask


def _nearest(mask: NDArray[np.bool_], x: int, y: int) -> Cell:
    ys, xs = np.nonzero(mask)
    best = int(np.argmin((xs - x) ** 2 + (ys - y) ** 2))
    return (int(xs[best]), int(ys[best]))


def make_workloads(size: str, max_ticks: int, seed: int) -> list[Workload]:
    """The near/far × known/sensed workloads of one map size."""
    if size == "paper":
        width, height = 120, 60
        blocked, hidden = rectangle_map(
            width, height, seed, known_columns=(40, 80), hidden_columns=(80, 120)
        )
    else:
        width = height = int(size)
        blocked, hidden = rectangle_map(width, height, seed, known_columns=(0, width))
    reachable = _largest_component(blocked)
    truth = Grid.from_array(blocked)
    target_start = _nearest(reachable, 0, height // 2)
    target_end = _nearest(reachable, width - 1, height // 2)
    route = AStar(truth).replan(target_start, target_end)
    if route.status is not PlanStatus.OK:
        raise RuntimeError(f"no target route on the {size} map")
    starts = {
        "near": _nearest(reachable, 0, height // 5),
        "far": _nearest(reachable, width - 1, height // 2),
    }
    workloads = []
    for variant, tracker in starts.items():
        for sensed in (False, True):
            known = Grid.from_array(blocked & ~hidden) if sensed else truth.copy()
            kind = "sensed" if sensed else "known"
            workloads.append(
                Workload(
                    name=f"{size}-{variant}-{kind}",
                    truth=truth,
                    known=known,
                    target_route=route.path,
                    tracker_start=tracker,
                    sensed=sensed,
                    max_ticks=max_ticks,
                )
            )
    return workloads


# -- pursuit ----------------------------------------------------------------------------------


def _disc(radius: int) -> list[tuple[int, int]]:
    return [
        (dx, dy)
        for dy in range(-radius, radius + 1)
        for dx in range(-radius, radius + 1)
        if dx * dx + dy * dy <= radius * radius
    ]


def _sense(truth: Grid, belief: Grid, cell: Cell, disc: Sequence[tuple[int, int]]) -> list[Cell]:
    x, y = cell
    found = [
        (x + dx, y + dy)
        for dx, dy in disc
        if truth.in_bounds((x + dx, y + dy))
        and truth.blocked[truth.index(x + dx, y + dy)]
        and not belief.blocked[belief.index(x + dx, y + dy)]
    ]
    return belief.apply_sensed(found)


def run_pursuit(
    planner_name: str,
    workload: Workload,
    clock: Callable[[], float] = time.perf_counter,
) -> Run:
    """Fly one pursuit with a planner, timing every ``replan`` call."""
    belief = workload.known.copy()
    planner = make_planner(planner_name, belief)
    disc = _disc(SENSOR_RADIUS_CELLS)
    run = Run(planner_name, workload.name)
    tracker = workload.tracker_start
    route = workload.target_route
    gc.collect()
    # The target advances one route cell per tick: at tick k it is on route[k].
    for tick in range(min(workload.max_ticks, len(route))):
        target = route[tick]
        changed = _sense(workload.truth, belief, tracker, disc) if workload.sensed else []
        begin = clock()
        plan = planner.replan(tracker, target, changed)
        run.seconds.append(clock() - begin)
        run.expansions.append(plan.expansions)
        run.costs.append(plan.cost)
        run.trace.append((tracker, target, tuple(changed)))
        if plan.ok and len(plan.path) > 1:
            tracker = plan.path[1]
        if _caught(tracker, target):
            run.outcome = "caught"
            break
        if tick + 1 >= len(route):
            run.outcome = "escaped"
            break
        if _caught(tracker, route[tick + 1]):
            run.outcome = "caught"
            break
    return run


def _caught(tracker: Cell, target: Cell) -> bool:
    # the capture rule: Euclidean distance within the default capture radius of one cell
    return (tracker[0] - target[0]) ** 2 + (tracker[1] - target[1]) ** 2 <= 1


def replay_astar(
    workload: Workload,
    run: Run,
    clock: Callable[[], float] = time.perf_counter,
) -> Run:
    """Repeated A* on exactly the trace ``run`` produced (same starts, goals, grid changes)."""
    # A fresh search every tick: the changes only tell it not to resume anything.
    return replay("astar", workload, run, clock)


def replay(
    planner_name: str,
    workload: Workload,
    run: Run,
    clock: Callable[[], float] = time.perf_counter,
) -> Run:
    """A planner on exactly the trace ``run`` produced (same starts, goals, grid changes)."""
    belief = workload.known.copy()
    planner = make_planner(planner_name, belief)
    result = Run(planner_name, workload.name, outcome=run.outcome)
    gc.collect()
    for tracker, target, changed in run.trace:
        belief.apply_sensed(changed)
        begin = clock()
        plan = planner.replan(tracker, target, changed)
        result.seconds.append(clock() - begin)
        result.expansions.append(plan.expansions)
        result.costs.append(plan.cost)
    return result


def fastest(runs: Sequence[Run]) -> Run:
    """Per tick, the shortest of several timings of the same calls (the least disturbed one)."""
    best = runs[0]
    for other in runs[1:]:
        if other.expansions != best.expansions:
            raise RuntimeError(f"{best.planner} is not deterministic on {best.workload}")
        best.seconds = [min(a, b) for a, b in zip(best.seconds, other.seconds, strict=True)]
    return best


# -- report -----------------------------------------------------------------------------------


def _p95(values: Sequence[float]) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(0.95 * len(ordered)))]


@dataclass(frozen=True)
class Row:
    """One line of the results table."""

    planner: str
    workload: str
    ticks: int
    outcome: str
    median_ms: float
    p95_ms: float
    mean_expansions: float
    expansion_ratio: float
    time_ratio: float
    cost_mismatches: int


def summarise(run: Run, baseline: Run) -> Row:
    """Compare a run with repeated A* on the same trace."""
    base_expansions = sum(baseline.expansions)
    base_seconds = sum(baseline.seconds)
    return Row(
        cost_mismatches=sum(a != b for a, b in zip(run.costs, baseline.costs, strict=True)),
        planner=run.planner,
        workload=run.workload,
        ticks=len(run.seconds),
        outcome=run.outcome,
        median_ms=1000 * statistics.median(run.seconds),
        p95_ms=1000 * _p95(run.seconds),
        mean_expansions=statistics.fmean(run.expansions),
        expansion_ratio=sum(run.expansions) / base_expansions if base_expansions else 1.0,
        time_ratio=sum(run.seconds) / base_seconds if base_seconds else 1.0,
    )


HEADER = (
    f"{'planner':<8} {'workload':<18} {'ticks':>5} {'outcome':<8} {'med ms':>8} {'p95 ms':>8} "
    f"{'exp/tick':>9} {'exp/A*':>7} {'time/A*':>7} {'cost≠A*':>7}"
)


def format_row(row: Row) -> str:
    """One aligned table line."""
    return (
        f"{row.planner:<8} {row.workload:<18} {row.ticks:>5} {row.outcome:<8} "
        f"{row.median_ms:>8.2f} {row.p95_ms:>8.2f} {row.mean_expansions:>9.0f} "
        f"{row.expansion_ratio:>7.3f} {row.time_ratio:>7.3f} {row.cost_mismatches:>7}"
    )


def raw_speed(size: str, seed: int, with_networkx: bool) -> list[str]:
    """A*'s expansions per second on one long search, and networkx ``astar_path`` if present."""
    width = height = 1024 if size == "1024" else 256
    blocked, _ = rectangle_map(width, height, seed, known_columns=(0, width))
    reachable = _largest_component(blocked)
    grid = Grid.from_array(blocked)
    a = _nearest(reachable, 0, 0)
    b = _nearest(reachable, width - 1, height - 1)
    gc.collect()
    begin = time.perf_counter()
    plan = AStar(grid).replan(a, b)
    seconds = time.perf_counter() - begin
    lines = [
        f"A* {width}x{height} {a}->{b}: {plan.expansions} expansions in {seconds:.3f} s = "
        f"{plan.expansions / seconds:,.0f} expansions/s (cost {plan.cost})"
    ]
    if not with_networkx:
        return lines
    try:
        # Not a project dependency (and untyped): compared only when installed.
        nx: Any = importlib.import_module("networkx")
    except ImportError:
        return [*lines, "networkx not installed: skipped"]
    begin = time.perf_counter()
    graph = nx.Graph()
    for i in range(len(grid.blocked)):
        for j, cost in grid.neighbours(i):
            if i < j:
                graph.add_edge(i, j, weight=cost)
    build_s = time.perf_counter() - begin

    def h(u: int, v: int) -> int:
        return grid.heuristic(u, v)

    begin = time.perf_counter()
    nodes = nx.astar_path(graph, grid.index(*a), grid.index(*b), heuristic=h, weight="weight")
    nx_s = time.perf_counter() - begin
    nx_cost = sum(graph[u][v]["weight"] for u, v in pairwise(nodes))
    lines.append(
        f"networkx {nx.__version__} astar_path: {nx_s:.3f} s (graph build {build_s:.1f} s "
        f"excluded), cost {nx_cost}; our A* is {nx_s / seconds:.1f}x faster"
    )
    return lines


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table; returns the process exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small maps and few ticks only")
    parser.add_argument(
        "--sizes", default=None, help=f"comma-separated map sizes from {','.join(SIZES)}"
    )
    parser.add_argument("--ticks", type=int, default=None, help="ticks per episode (cap)")
    parser.add_argument("--seed", type=int, default=1, help="map generator seed")
    parser.add_argument(
        "--repeats",
        type=int,
        default=1,
        help="time every trace this often per planner and keep each tick's fastest call "
        "(3 or more on a loaded machine; each repeat adds a replay of every trace)",
    )
    parser.add_argument("--no-networkx", action="store_true", help="skip the networkx comparison")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    if args.sizes is not None:
        sizes = [s.strip() for s in args.sizes.split(",") if s.strip()]
    else:
        sizes = ["paper", "256"] if args.quick else list(SIZES)
    unknown = [s for s in sizes if s not in SIZES]
    if unknown:
        parser.error(f"unknown sizes {unknown}; choose from {', '.join(SIZES)}")
    print(HEADER)
    print("-" * len(HEADER))
    rows: list[Row] = []
    for size in sizes:
        ticks = args.ticks or (QUICK_TICKS if args.quick else DEFAULT_TICKS[size])
        for workload in make_workloads(size, ticks, args.seed):
            for name in ("astar", "mtdstar", "iara"):
                first = run_pursuit(name, workload)
                extra = [replay(name, workload, first) for _ in range(args.repeats - 1)]
                run = fastest([first, *extra])
                if name == "astar":
                    baseline = run
                else:
                    baseline = fastest([replay_astar(workload, first) for _ in range(args.repeats)])
                row = summarise(run, baseline)
                rows.append(row)
                print(format_row(row), flush=True)
        print()
    raw_size = "256" if args.quick or "1024" not in sizes else "1024"
    for line in raw_speed(raw_size, args.seed, not args.no_networkx and not args.quick):
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
