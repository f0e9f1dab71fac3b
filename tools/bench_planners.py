"""Benchmark the incremental planners against repeated A* on pursuit traces.

The traces (``tools/planner_traces.py``): seeded maps with random rectangles, a third of them
hidden in the ``sensed`` variants and revealed as the tracker flies; the target crosses the map
at one cell per tick and the tracker re-plans every tick. After a planner's run, repeated A* (a
fresh search every tick) is replayed in the same process on exactly the same trace: same
starts, goals and grid changes; the ratios compare the two on that trace, and ``cost≠A*`` counts
the ticks whose path cost differs from A*'s (0: the same optimal costs). Every trace is timed
``--repeats`` times per planner and each tick keeps its fastest call, so load from other
processes on a shared machine disturbs the ratios less.

Usage: ``python tools/bench_planners.py [--quick] [--sizes paper,256,1024] [--ticks N]
[--repeats N] [--cpu-time] [--gc]``
"""

from __future__ import annotations

import argparse
import gc
import importlib
import statistics
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path
from typing import Any

TOOLS = Path(__file__).resolve().parent
if str(TOOLS) not in sys.path:  # the traces module, beside this script
    sys.path.insert(0, str(TOOLS))

import planner_traces  # noqa: E402
from planner_traces import (  # noqa: E402
    Run,
    fastest,
    largest_component,
    make_workloads,
    nearest,
    rectangle_map,
    replay,
    replay_astar,
    run_pursuit,
)

from companion.core.grid import Grid  # noqa: E402
from companion.core.planning.astar import AStar  # noqa: E402

SIZES = ("paper", "256", "1024")
#: Ticks per episode by map; the 1024 traces are capped so the whole run takes minutes.
DEFAULT_TICKS = {"paper": 200, "256": 200, "1024": 150}
QUICK_TICKS = 60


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
    reachable = largest_component(blocked)
    grid = Grid.from_array(blocked)
    a = nearest(reachable, 0, 0)
    b = nearest(reachable, width - 1, height - 1)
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
    parser.add_argument(
        "--cpu-time",
        action="store_true",
        help="time calls in this thread's CPU time (time.thread_time), not wall time: on a "
        "shared machine the time other processes hold the core is then not counted",
    )
    parser.add_argument(
        "--gc",
        action="store_true",
        help="leave the cyclic garbage collector on while timing (by default it is paused, as "
        "timeit does: a collection lands on the same tick of every repeat)",
    )
    args = parser.parse_args(argv)
    planner_traces.PAUSE_GC = not args.gc
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    if args.sizes is not None:
        sizes = [s.strip() for s in args.sizes.split(",") if s.strip()]
    else:
        sizes = ["paper", "256"] if args.quick else list(SIZES)
    unknown = [s for s in sizes if s not in SIZES]
    if unknown:
        parser.error(f"unknown sizes {unknown}; choose from {', '.join(SIZES)}")
    clock = time.thread_time if args.cpu_time else time.perf_counter
    print(HEADER)
    print("-" * len(HEADER))
    rows: list[Row] = []
    for size in sizes:
        ticks = args.ticks or (QUICK_TICKS if args.quick else DEFAULT_TICKS[size])
        for workload in make_workloads(size, ticks, args.seed):
            for name in ("astar", "mtdstar", "iara"):
                first = run_pursuit(name, workload, clock)
                extra = [replay(name, workload, first, clock) for _ in range(args.repeats - 1)]
                run = fastest([first, *extra])
                if name == "astar":
                    baseline = run
                else:
                    baseline = fastest(
                        [replay_astar(workload, first, clock) for _ in range(args.repeats)]
                    )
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
