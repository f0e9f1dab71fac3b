"""The pursuit traces of ``tools/bench_planners.py``: maps, workloads, one pursuit per planner
and its replay by another planner on exactly the same trace.

Each workload is a seeded map with random rectangles (about 22 % of the cells); a third of the
rectangles are hidden in the ``sensed`` variants, so the tracker's grid starts without them and
senses them within a radius each tick, passing the changed cells to its planner. The target
crosses the map left to right at one cell per tick along a shortest route on the true map; the
tracker re-plans every tick and moves one cell along its plan. ``near`` starts the tracker on
the target's side, ``far`` at the opposite edge.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from companion.core.grid import Cell, Grid
from companion.core.planning import PlanStatus, make_planner
from companion.core.planning.astar import AStar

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


def largest_component(blocked: NDArray[np.bool_]) -> NDArray[np.bool_]:
    from scipy import ndimage

    # 4-connected free cells are certainly mutually reachable under the corner rule.
    labels, count = ndimage.label(~blocked)
    if count == 0:
        raise ValueError("the map has no free cell")
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    mask: NDArray[np.bool_] = labels == int(sizes.argmax())
    return mask


def nearest(mask: NDArray[np.bool_], x: int, y: int) -> Cell:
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
    reachable = largest_component(blocked)
    truth = Grid.from_array(blocked)
    target_start = nearest(reachable, 0, height // 2)
    target_end = nearest(reachable, width - 1, height // 2)
    route = AStar(truth).replan(target_start, target_end)
    if route.status is not PlanStatus.OK:
        raise RuntimeError(f"no target route on the {size} map")
    starts = {
        "near": nearest(reachable, 0, height // 5),
        "far": nearest(reachable, width - 1, height // 2),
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

#: Whether the timed loops run with the cyclic garbage collector off (``--gc`` turns it on).
#: As ``timeit`` does: a collection falls on the same tick of every repeat (it follows the
#: allocations), so the fastest of N timings keeps it, and what it costs depends on every live
#: object of the process, not on the planner being timed; the planners' objects are acyclic,
#: so reference counting frees them with the collector off.
PAUSE_GC = True


@contextmanager
def _timed_section() -> Iterator[None]:
    gc.collect()
    paused = PAUSE_GC and gc.isenabled()
    if paused:
        gc.disable()
    try:
        yield
    finally:
        if paused:
            gc.enable()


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
    with _timed_section():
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
    with _timed_section():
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
