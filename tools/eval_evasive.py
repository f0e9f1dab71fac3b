"""Evaluate pursuit strategies against the evasive target (sitl_mock/evasion.py) on seeded
bounded maps, and write the table, a CSV and a plot.

    python tools/eval_evasive.py [--quick] [--seeds 20] [--workers 2] [--family NAME]
                                 [--out docs/evasive-results] [--no-plot]

Every run is a lockstep run of a seeded mission (``family_mission``): a bounded map of one
family's geometry (obstacle density and block sizes, known or unknown area), the target at a
random free cell, 2 to 5 trackers at random free cells at least ``MIN_START_CELLS`` away from
it (anywhere, or all in one corner with the target in the far half), a speed ratio a >= 1.2
(the goal's setting; two more families fly at a = 1.0, outside it). Each mission is flown by every strategy: ``paper`` (BT-OPP with
VTB-T), ``chase`` (the paper's chase without VTB-T: every tracker heads for the target),
``voronoi`` (``companion.core.strategies.voronoi``) and any other strategy registered in
``companion.core.strategies.STRATEGIES`` at run time (``intercept`` once merged). An evasive
target never exits, so a run that is not caught ends at ``MAX_STEPS`` as a timeout.

The table gives per family and strategy (and over the goal's families, ``GOAL_ROW``): runs, capture rate with its 95 % Wilson interval,
median and 95th-percentile capture step (over the captures), and the median of capture step /
clairvoyant bound (the bound is over the track the target flew, so it is a lower bound of that
run's capture, not a figure comparable across strategies), and the runs in which a tracker hit an
obstacle. A second table pairs ``voronoi``
with every other strategy mission by mission: which caught sooner (a capture beats none), the
exact sign test, and the median capture-step difference over the missions both caught.
``--quick``: 2 seeds per family.
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, fields
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
for _path in (ROOT, ROOT / "tools"):  # run as a script from anywhere; siblings by name
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from evasive_missions import FAMILIES, Family, family_mission  # noqa: E402
from paper_stats import PairedTest, sign_test, wilson  # noqa: E402

from companion.core.mission import Mission  # noqa: E402
from companion.core.strategies import STRATEGIES  # noqa: E402
from sitl_mock.lockstep import run_lockstep  # noqa: E402

DEFAULT_OUT = ROOT / "docs" / "evasive-results"


GOAL_SPEED_RATIO = 1.2
#: The table's line over every family of the goal's setting.
GOAL_ROW = "all a>=1.2"

#: Strategies that are not ``pursuers.strategy`` names: the paper's chase without VTB-T.
CHASE = "chase"


def strategies() -> list[str]:
    """Every strategy the benchmark flies: the registry's, and the plain chase after paper."""
    names = list(STRATEGIES)
    return [names[0], CHASE, *names[1:]]


def with_strategy(mission: Mission, strategy: str) -> Mission:
    """The mission flown by ``strategy`` (``chase``: the paper's strategy without VTB-T)."""
    if strategy == CHASE:
        return mission.with_overrides(pursuers={"strategy": "paper", "vtbt": False})
    return mission.with_overrides(pursuers={"strategy": strategy, "vtbt": True})


@dataclass(frozen=True)
class Row:
    """One lockstep run of the benchmark (a line of runs.csv)."""

    family: str
    seed: int
    strategy: str
    trackers: int
    speed_ratio: float
    outcome: str
    caught_step: int | None
    bound_steps: float | None
    collisions: int


def fly(family: Family, seed: int, strategy: str) -> Row:
    """One run."""
    result = run_lockstep(with_strategy(family_mission(family, seed), strategy)).result
    return Row(
        family=family.name,
        seed=seed,
        strategy=strategy,
        trackers=family.trackers,
        speed_ratio=family.speed_ratio,
        outcome=result.outcome,
        caught_step=result.caught_step,
        bound_steps=result.clairvoyant_bound_steps,
        collisions=sum(u.collisions for u in result.uavs.values()),
    )


def _fly_job(job: tuple[Family, int, str]) -> Row:
    return fly(*job)


def evaluate(
    families: Sequence[Family], seeds: Sequence[int], names: Sequence[str], workers: int = 2
) -> list[Row]:
    """Every family x seed x strategy, in that order (a process pool of ``workers``)."""
    jobs = [(f, s, n) for f in families for s in seeds for n in names]
    if workers <= 1:
        return [_fly_job(job) for job in jobs]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(_fly_job, jobs, chunksize=2))


def percentile(values: Sequence[float], q: float) -> float:
    """The ``q``-th percentile (0..100), linear between order statistics."""
    ordered = sorted(values)
    pos = (len(ordered) - 1) * q / 100.0
    lo = math.floor(pos)
    hi = min(lo + 1, len(ordered) - 1)
    return ordered[lo] + (ordered[hi] - ordered[lo]) * (pos - lo)


@dataclass(frozen=True)
class Summary:
    """One line of the table."""

    family: str
    strategy: str
    runs: int
    caught: int
    low: float
    high: float
    median_step: float | None
    p95_step: float | None
    median_per_bound: float | None
    #: runs in which a tracker hit an obstacle
    collided: int


def summarise(rows: Sequence[Row]) -> list[Summary]:
    """Per family (and ``GOAL_ROW``, last) and strategy, in first-seen order."""
    groups: dict[tuple[str, str], list[Row]] = {}
    for r in rows:
        groups.setdefault((r.family, r.strategy), []).append(r)
        if r.speed_ratio >= GOAL_SPEED_RATIO:
            groups.setdefault((GOAL_ROW, r.strategy), []).append(r)
    out: list[Summary] = []
    for (family, strategy), group in groups.items():
        steps = [float(r.caught_step) for r in group if r.caught_step is not None]
        ratios = [
            r.caught_step / r.bound_steps
            for r in group
            if r.caught_step is not None and r.bound_steps
        ]
        rate = wilson(len(steps), len(group))
        out.append(
            Summary(
                family=family,
                strategy=strategy,
                runs=len(group),
                caught=len(steps),
                low=rate.low,
                high=rate.high,
                median_step=statistics.median(steps) if steps else None,
                p95_step=percentile(steps, 95) if steps else None,
                median_per_bound=statistics.median(ratios) if ratios else None,
                collided=sum(r.collisions > 0 for r in group),
            )
        )
    return sorted(out, key=lambda s: s.family == GOAL_ROW)


#: The strategy the paired table compares the others with.
REFERENCE = "voronoi"


@dataclass(frozen=True)
class Paired:
    """``REFERENCE`` against one other strategy on the same missions.

    Attributes:
        test: the sign test; "A better" is the reference catching sooner (or catching at all).
        median_difference: the median of (reference's capture step - the other's) over the
            missions both caught; negative: the reference is sooner.
    """

    family: str
    other: str
    test: PairedTest
    median_difference: float | None


def paired(rows: Sequence[Row], reference: str = REFERENCE) -> list[Paired]:
    """Per family (and ``GOAL_ROW``), the reference against every other strategy."""
    by_run = {(r.family, r.seed, r.strategy): r for r in rows}
    others = [n for n in dict.fromkeys(r.strategy for r in rows) if n != reference]
    families = list(dict.fromkeys(r.family for r in rows))
    goal = {r.family for r in rows if r.speed_ratio >= GOAL_SPEED_RATIO}
    out: list[Paired] = []
    for group in [*families, GOAL_ROW]:
        members = goal if group == GOAL_ROW else {group}
        for other in others:
            better = worse = ties = 0
            differences: list[float] = []
            for (family, seed, name), mine in by_run.items():
                theirs = by_run.get((family, seed, other))
                if name != reference or family not in members or theirs is None:
                    continue
                a, b = mine.caught_step, theirs.caught_step
                if a is not None and b is not None:
                    differences.append(float(a - b))
                a_key = math.inf if a is None else a
                b_key = math.inf if b is None else b
                better += a_key < b_key
                worse += a_key > b_key
                ties += a_key == b_key
            median = statistics.median(differences) if differences else None
            out.append(Paired(group, other, sign_test(better, worse, ties), median))
    return out


def paired_table(pairs: Sequence[Paired], reference: str = REFERENCE) -> str:
    """The Markdown table of ``paired``."""
    lines = [
        f"| family | {reference} against | {reference} sooner | other sooner | equal"
        " | sign test p | median step difference |",
        "|---|---|---|---|---|---|---|",
    ]
    for p in pairs:
        t = p.test
        lines.append(
            f"| {p.family} | {p.other} | {t.a_better} | {t.b_better} | {t.ties}"
            f" | {t.p_value:.2g} | {_num(p.median_difference)} |"
        )
    return "\n".join(lines)


def _num(value: float | None, digits: int = 1) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def table(summaries: Sequence[Summary]) -> str:
    """The Markdown table."""
    lines = [
        "| family | strategy | runs | capture rate [95 % Wilson] | median step | p95 step"
        " | median step / bound | runs with a collision |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in summaries:
        rate = f"{100 * s.caught / s.runs:.0f} % [{100 * s.low:.0f}, {100 * s.high:.0f}]"
        lines.append(
            f"| {s.family} | {s.strategy} | {s.runs} | {rate} | {_num(s.median_step)}"
            f" | {_num(s.p95_step)} | {_num(s.median_per_bound, 2)} | {s.collided} |"
        )
    return "\n".join(lines)


def write_csv(rows: Sequence[Row], path: Path) -> None:
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=[f.name for f in fields(Row)])
        writer.writeheader()
        for r in rows:
            writer.writerow(asdict(r))


def plot(summaries: Sequence[Summary], rows: Sequence[Row], path: Path) -> None:
    """Capture rate with its interval, and the capture steps, per family and strategy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(s.strategy for s in summaries))
    families = [f for f in dict.fromkeys(s.family for s in summaries) if f != GOAL_ROW]
    by_key = {(s.family, s.strategy): s for s in summaries}
    fig, (ax_rate, ax_steps) = plt.subplots(1, 2, figsize=(11, 4.2))
    width = 0.8 / len(names)
    for i, name in enumerate(names):
        xs = [j + (i - (len(names) - 1) / 2) * width for j in range(len(families))]
        got = [by_key[(f, name)] for f in families]
        rates = [100 * s.caught / s.runs for s in got]
        errs = [
            [r - 100 * s.low for r, s in zip(rates, got, strict=True)],
            [100 * s.high - r for r, s in zip(rates, got, strict=True)],
        ]
        ax_rate.bar(xs, rates, width, yerr=errs, capsize=2, label=name)
        steps = [
            [
                float(r.caught_step)
                for r in rows
                if r.family == f and r.strategy == name and r.caught_step is not None
            ]
            for f in families
        ]
        ax_steps.boxplot(
            [s if s else [math.nan] for s in steps],
            positions=xs,
            widths=width * 0.9,
            patch_artist=True,
            boxprops={"facecolor": f"C{i}"},
            medianprops={"color": "black"},
        )
    for ax in (ax_rate, ax_steps):
        ax.set_xticks(range(len(families)), families, rotation=30, ha="right")
    ax_rate.set_ylabel("capture rate (%), 95 % Wilson interval")
    ax_rate.set_ylim(0, 105)
    ax_rate.legend(loc="lower left", fontsize=8)
    ax_steps.set_ylabel("capture step (captured runs)")
    fig.suptitle("Evasive target: capture rate and capture time per strategy")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    parser.add_argument("--quick", action="store_true", help="2 seeds per family")
    parser.add_argument("--seeds", type=int, default=20, help="seeds per family (default 20)")
    parser.add_argument("--workers", type=int, default=2, help="lockstep processes (default 2)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder for CSV and plot")
    parser.add_argument("--no-plot", action="store_true", help="skip the plot")
    parser.add_argument(
        "--family",
        action="append",
        choices=[f.name for f in FAMILIES],
        help="only this family (repeatable; default: all)",
    )
    args = parser.parse_args(argv)
    seeds = list(range(2 if args.quick else args.seeds))
    families = [f for f in FAMILIES if args.family is None or f.name in args.family]
    rows = evaluate(families, seeds, strategies(), workers=args.workers)
    summaries = summarise(rows)
    text = table(summaries)
    if REFERENCE in strategies():
        text += "\n\n" + paired_table(paired(rows))
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, args.out / "runs.csv")
    (args.out / "table.md").write_text(text + "\n", encoding="utf-8")
    if not args.no_plot:
        plot(summaries, rows, args.out / "capture.png")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
