"""Every pursuit strategy on a generated benchmark set of scripted-target missions.

    python tools/eval_strategies.py [--quick] [--out docs/strategy-results] [--workers 2]
                                    [--families flanking,head_on,...]

The missions come from ``tools/strategy_missions.py`` (seeded families: flanking starts,
head-on, wide weaves, dense small blocks, big blocks with a short sensor, sparse with up to eight
trackers, scripted straight legs; ``--quick``: three tiny ones). Each is flown by each strategy
of ``STRATEGIES`` in the lockstep simulator (``sitl_mock.lockstep.run_lockstep``) on a process
pool. A run's score is its capture step over its exact clairvoyant bound (``result.json``'s
``clairvoyant_bound_steps``); a run that does not catch scores infinity.

Prints, per strategy: capture rate (95 % Wilson interval), median capture/bound (95 % bootstrap
interval, misses counted as infinite), worst capture/bound, the worst per-mission ratio against
the best other strategy and on how many missions it is more than 5 % worse, and how many
"should catch" missions it missed (bound under 80 % of the step the target escapes). Writes
``runs.csv``, ``summary.md`` and ``ratios.png`` to ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

TOOLS = Path(__file__).resolve().parent
ROOT = TOOLS.parent
for _path in (ROOT, TOOLS):  # run as a script from a checkout: the core and the sibling modules
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from paper_stats import bootstrap, wilson  # noqa: E402
from strategy_missions import BenchMission, benchmark_missions  # noqa: E402

#: Each strategy as the mission overrides it applies.
STRATEGIES: dict[str, dict[str, dict[str, Any]]] = {
    "paper": {"pursuers": {"strategy": "paper", "vtbt": True, "prediction": False}},
    "paper+prediction": {"pursuers": {"strategy": "paper", "vtbt": True, "prediction": True}},
    "opp": {"pursuers": {"strategy": "paper", "method": "opp", "vtbt": True}},
    "astar": {
        "pursuers": {"strategy": "paper", "vtbt": False, "prediction": False},
        "planners": {"open": "astar", "known": "astar", "unknown": "astar"},
    },
    "intercept": {"pursuers": {"strategy": "intercept"}},
}
#: The strategy the goals are about.
FOCUS = "intercept"
#: "More than 5 % worse than the best other strategy".
WORSE_FACTOR = 1.05
#: A mission "should be caught" when its bound is under this share of the escape step.
SHOULD_CATCH_SHARE = 0.8
DEFAULT_OUT = ROOT / "docs" / "strategy-results"
COLUMNS = (
    "mission",
    "family",
    "strategy",
    "trackers",
    "speed_ratio",
    "outcome",
    "caught_step",
    "bound_steps",
    "escape_step",
    "ratio",
    "collisions",
    "wall_time_s",
)


def run_one(mission: BenchMission, strategy: str) -> dict[str, Any]:
    """Fly one mission with one strategy (in a worker process) and return its CSV row."""
    from sitl_mock.lockstep import run_lockstep, target_route_preview

    base = mission.build()
    sections: dict[str, dict[str, Any]] = {}
    for section, values in STRATEGIES[strategy].items():
        sections[section] = values
    flown = base.with_overrides(**sections)
    run = run_lockstep(flown)
    r = run.result
    route = target_route_preview(flown, flown.mission.max_steps)
    escape_step = len(route) - 1
    bound = r.clairvoyant_bound_steps
    ratio = (
        r.caught_step / bound
        if r.caught_step is not None and bound is not None and bound > 0
        else math.inf
    )
    return {
        "mission": mission.name,
        "family": mission.family,
        "strategy": strategy,
        "trackers": flown.pursuers.count,
        "speed_ratio": flown.pursuers.speed_ratio,
        "outcome": str(r.outcome),
        "caught_step": r.caught_step,
        "bound_steps": bound,
        "escape_step": escape_step,
        "ratio": round(ratio, 4) if math.isfinite(ratio) else math.inf,
        "collisions": sum(u.collisions for u in r.uavs.values()),
        "wall_time_s": run.wall_time_s,
    }


def run_all(
    missions: Sequence[BenchMission], strategies: Sequence[str], workers: int
) -> list[dict[str, Any]]:
    """Every strategy on every mission, in mission then strategy order."""
    jobs = [(m, s) for m in missions for s in strategies]
    if workers <= 1:
        return [run_one(m, s) for m, s in jobs]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_one, m, s) for m, s in jobs]
        return [f.result() for f in futures]


def read_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``runs.csv`` with their numbers parsed (an empty bound is None)."""
    rows: list[dict[str, Any]] = []
    with path.open(encoding="utf-8") as fh:
        for raw in csv.DictReader(fh):
            row: dict[str, Any] = dict(raw)
            row["bound_steps"] = float(raw["bound_steps"]) if raw["bound_steps"] else None
            row["escape_step"] = int(raw["escape_step"])
            row["ratio"] = float(raw["ratio"])
            row["collisions"] = int(raw["collisions"])
            rows.append(row)
    return rows


def _ratio(row: dict[str, Any]) -> float:
    return float(row["ratio"])


def summarise(rows: Sequence[dict[str, Any]], strategies: Sequence[str]) -> list[dict[str, Any]]:
    """One summary line per strategy (see the module docstring)."""
    by_mission: dict[str, dict[str, dict[str, Any]]] = {}
    for row in rows:
        by_mission.setdefault(row["mission"], {})[row["strategy"]] = row
    out: list[dict[str, Any]] = []
    for strategy in strategies:
        mine = [r for r in rows if r["strategy"] == strategy]
        ratios = [_ratio(r) for r in mine]
        caught = sum(math.isfinite(x) for x in ratios)
        vs_best: list[float] = []
        for runs in by_mission.values():
            if strategy not in runs:
                continue
            others = [_ratio(r) for s, r in runs.items() if s != strategy]
            best = min(others, default=math.inf)
            own = _ratio(runs[strategy])
            if math.isinf(own):
                vs_best.append(1.0 if math.isinf(best) else math.inf)
            else:
                vs_best.append(own / best if math.isfinite(best) else 0.0)
        missed = [
            r["mission"]
            for r in mine
            if r["bound_steps"] is not None
            and r["bound_steps"] < SHOULD_CATCH_SHARE * r["escape_step"]
            and math.isinf(_ratio(r))
        ]
        out.append(
            {
                "strategy": strategy,
                "runs": len(mine),
                "capture": wilson(caught, len(mine)) if mine else None,
                "median": bootstrap(ratios, statistics.median, seed=1) if mine else None,
                "worst": max(ratios, default=math.nan),
                "worst_vs_best": max(vs_best, default=math.nan),
                "worse_5pct": sum(v > WORSE_FACTOR for v in vs_best),
                "missed_should_catch": missed,
                "collisions": sum(int(r["collisions"]) for r in mine),
            }
        )
    return out


def _fmt(value: float) -> str:
    return "∞" if math.isinf(value) else f"{value:.2f}"


def table(summary: Sequence[dict[str, Any]], missions: int) -> str:
    """The summary as a Markdown table."""
    lines = [
        f"{missions} missions, every strategy on each; capture/bound: capture step over the "
        "exact clairvoyant bound (a miss counts as ∞).",
        "",
        "| strategy | capture rate [95 %] | median capture/bound [95 %] | worst | "
        "worst vs best other | missions > 5 % worse | missed, bound < 80 % escape | collisions |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        cap, med = s["capture"], s["median"]
        med_text = f"{_fmt(med.estimate)} [{_fmt(med.low)}, {_fmt(med.high)}]"
        missed = s["missed_should_catch"]
        lines.append(
            f"| {s['strategy']} | {cap.text(0, percent=True)} | {med_text} | {_fmt(s['worst'])} "
            f"| {_fmt(s['worst_vs_best'])} | {s['worse_5pct']} | "
            f"{len(missed)}{' (' + ', '.join(missed) + ')' if missed else ''} | "
            f"{s['collisions']} |"
        )
    return "\n".join(lines)


def family_table(rows: Sequence[dict[str, Any]], strategies: Sequence[str]) -> str:
    """Median capture/bound per family and strategy."""
    families = sorted({r["family"] for r in rows})
    lines = [
        "| family | " + " | ".join(strategies) + " |",
        "|---|" + "---|" * len(strategies),
    ]
    for family in families:
        cells = []
        for strategy in strategies:
            ratios = [
                _ratio(r) for r in rows if r["family"] == family and r["strategy"] == strategy
            ]
            cells.append(_fmt(statistics.median(ratios)) if ratios else "-")
        lines.append(f"| {family} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(rows: Sequence[dict[str, Any]], strategies: Sequence[str], out: Path) -> Path:
    """Capture/bound per mission and strategy (a miss drawn above the top), one dot a run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    finite = [_ratio(r) for r in rows if math.isfinite(_ratio(r))]
    top = max(finite, default=2.0) * 1.08
    for i, strategy in enumerate(strategies):
        ratios = [_ratio(r) for r in rows if r["strategy"] == strategy]
        shown = [x if math.isfinite(x) else top for x in ratios]
        jitter = [i + 0.25 * ((j * 0.618) % 1.0 - 0.5) for j in range(len(shown))]
        ax.scatter(jitter, shown, s=12, alpha=0.7)
        fin = [x for x in ratios if math.isfinite(x)]
        if fin:
            ax.hlines(statistics.median(ratios), i - 0.3, i + 0.3, colors="k")
    ax.axhline(1.10, color="grey", linestyle=":", linewidth=1)
    ax.set_xticks(range(len(strategies)), list(strategies))
    ax.set_ylabel("capture step / clairvoyant bound (top row: not caught)")
    ax.set_title("Strategies on the generated scripted-target benchmark (bar: median)")
    fig.tight_layout()
    path = out / "ratios.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--quick", action="store_true", help="three tiny missions (CI size)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--families", default=None, help="comma-separated family names")
    parser.add_argument("--strategies", default=",".join(STRATEGIES))
    parser.add_argument("--no-plot", action="store_true")
    parser.add_argument(
        "--from-csv", type=Path, default=None, help="table and plot a runs.csv instead of flying"
    )
    args = parser.parse_args(argv)
    families = tuple(args.families.split(",")) if args.families else None
    strategies = tuple(args.strategies.split(","))
    unknown = [s for s in strategies if s not in STRATEGIES]
    if unknown:
        parser.error(f"unknown strategies {unknown}; choose from {list(STRATEGIES)}")
    started = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.from_csv is not None:
        rows = read_rows(args.from_csv)
        strategies = tuple(s for s in strategies if any(r["strategy"] == s for r in rows))
    else:
        missions = benchmark_missions(args.quick, families)
        rows = run_all(missions, strategies, args.workers)
        with (args.out / "runs.csv").open("w", newline="", encoding="utf-8") as fh:
            writer = csv.DictWriter(fh, fieldnames=COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
    # A mission nobody could catch (no clairvoyant bound: the target escapes first even with
    # its route known) says nothing about a strategy: it is listed, not scored.
    scored = [r for r in rows if r["bound_steps"] is not None]
    uncatchable = sorted({r["mission"] for r in rows if r["bound_steps"] is None})
    summary = summarise(scored, strategies)
    text = table(summary, len({r["mission"] for r in scored}))
    if uncatchable:
        text += f"\n\nNot scored (no bound: uncatchable): {', '.join(uncatchable)}."
    text += "\n\nMedian capture/bound by family:\n\n" + family_table(scored, strategies)
    print(text)
    (args.out / "summary.md").write_text(text + "\n", encoding="utf-8")
    if not args.no_plot:
        plot(scored, strategies, args.out)
    verb = "tabled" if args.from_csv is not None else "flown"
    print(f"\n{len(rows)} runs {verb} in {time.perf_counter() - started:.0f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
