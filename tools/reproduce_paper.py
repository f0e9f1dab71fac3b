"""Reproduce the paper's experiments (Figs. 4, 5, 6, 7) with the lockstep simulator.

    python tools/reproduce_paper.py [--quick] [--out docs/paper-results] [--workers 2]

Fig. 4: trajectories, BT-OPP vs OPP, one tracker at equal speed, on ``three_areas.toml``.
Fig. 5: final distance vs initial distance ``d`` and speed ratio ``a``, BT-OPP vs OPP.
Figs. 6-7: one tracker vs N trackers with VTB-T; capture step vs ``a`` and N.
Beyond the paper: target-motion prediction and Hungarian slot assignment, on the Fig. 7 grid.

Every configuration also gets the clairvoyant bound (the earliest step any tracker could catch the
target, route known in advance, flying shortest any-angle paths; ``companion.core.distance``) and
the efficiency ratio capture step / bound. The summary's ``bound_check`` counts the captures
that beat the bound (``violations``, which must be 0). Writes ``runs.csv`` (one row per run), PNG
plots and ``summary.json`` to ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
BASE_MISSION = ROOT / "mission_configs" / "three_areas.toml"
#: The paper's trackers move a grid step per tick at full speed: no acceleration limit.
PAPER_ACCELERATION = "unlimited"
SPEED_RATIOS = (1.0, 1.25, 1.5, 1.75, 2.0)
#: Initial tracker–target distances d: the trackers start at x = 2 and the target at x = 2 + d,
#: always inside the open area (columns 0..39), as in the paper's set-up.
DISTANCES = (4, 12, 20, 28, 36)
#: Target routes: "weave" is the shipped mission's route (up and down through the three areas,
#: paper Fig. 4); "direct" is the shortest path straight across to the right edge.
ROUTES = ("weave", "direct")
TRACKER_COUNTS = (1, 2, 3, 4, 5)


@dataclass(frozen=True)
class Config:
    """One run of the sweep."""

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


def tracker_starts(n: int, target_y: int, x: int, height: int) -> list[list[int]]:
    """Trackers side by side in a column at ``x``, centred on the target's row, 4 cells apart."""
    offsets = [(i - (n - 1) / 2) * 4 for i in range(n)]
    return [[x, int(min(height - 1, max(0, round(target_y + o))))] for o in offsets]


def build_mission(config: Config) -> Any:
    """The mission of one configuration: the paper map with the starts and options set."""
    from companion.core.mission_loader import load_mission

    base = load_mission(BASE_MISSION)
    target_y = base.target.start[1]
    tracker_x = 2
    target_x = tracker_x + config.distance
    n = config.trackers
    waypoints: tuple[tuple[int, int], ...] = ()
    if config.route == "weave":
        # Only the waypoints ahead of the target: it never doubles back west.
        waypoints = tuple(
            (int(w[0]), int(w[1])) for w in base.target.route.waypoints if w[0] > target_x + 4
        )
    return base.with_overrides(
        mission={"seed": config.seed},
        target={
            "start": (target_x, target_y),
            "route": {"kind": "planned", "waypoints": waypoints, "exit_y": target_y},
        },
        pursuers={
            "count": n,
            "sysids": tuple(range(2, 2 + n)),
            "starts": tuple(
                tuple(s) for s in tracker_starts(n, target_y, tracker_x, base.map.height)
            ),
            "speed_ratio": config.speed_ratio,
            "method": config.method,
            "vtbt": config.vtbt,
            "prediction": config.prediction,
            "assignment": config.assignment,
            "acceleration_mps2": PAPER_ACCELERATION,
        },
    )


def run_one(config: Config, keep_dir: str | None = None) -> dict[str, Any]:
    """Run one configuration (in a worker process) and return its CSV row."""
    from sitl_mock.lockstep import run_lockstep, write_run

    run = run_lockstep(build_mission(config))
    r = run.result
    if keep_dir is not None:
        write_run(run, Path(keep_dir))
    return {
        **asdict(config),
        "outcome": r.outcome,
        "caught_step": r.caught_step,
        "steps": r.steps,
        "final_distance_cells": r.final_distance_cells,
        "bound_steps": r.clairvoyant_bound_steps,
        "efficiency": r.efficiency,
        "collisions": sum(u.collisions for u in r.uavs.values()),
        "wall_time_s": run.wall_time_s,
    }


def sweep_configs(quick: bool) -> list[Config]:
    """All configurations of Figs. 5-7 and the beyond-the-paper comparison."""
    seeds = (1,) if quick else tuple(range(1, 11))
    ratios = (1.0, 2.0) if quick else SPEED_RATIOS
    distances = (10, 20) if quick else DISTANCES
    counts = (1, 3) if quick else TRACKER_COUNTS
    configs: list[Config] = []
    routes = ("weave",) if quick else ROUTES
    for route in routes:
        for method in ("bt-opp", "opp"):
            for a in ratios:
                for d in distances:
                    for seed in seeds:
                        configs.append(
                            Config("fig5", method, a, d, 1, seed, vtbt=False, route=route)
                        )
    fig7_d = 20
    for n in counts:
        for a in ratios:
            for seed in seeds:
                configs.append(Config("fig7", "bt-opp", a, fig7_d, n, seed, vtbt=n > 1))
    extra_n = 3
    for a in ratios:
        for seed in seeds:
            configs.append(
                Config("beyond", "bt-opp", a, fig7_d, extra_n, seed, vtbt=True, prediction=True)
            )
            configs.append(
                Config(
                    "beyond", "bt-opp", a, fig7_d, extra_n, seed, vtbt=True, assignment="hungarian"
                )
            )
    return configs


def run_all(configs: list[Config], workers: int, quiet: bool) -> list[dict[str, Any]]:
    """Run configurations on a process pool with a progress bar."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    rows: list[dict[str, Any]] = []
    with (
        ProcessPoolExecutor(max_workers=workers) as pool,
        Progress(
            "[bold]sweep", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), disable=quiet
        ) as bar,
    ):
        task = bar.add_task("runs", total=len(configs))
        futures = [pool.submit(run_one, c) for c in configs]
        for future in as_completed(futures):
            rows.append(future.result())
            bar.advance(task)
    key = [f.name for f in Config.__dataclass_fields__.values()]
    rows.sort(key=lambda r: tuple(str(r[k]) for k in key))
    return rows


def _mean(values: Iterable[float]) -> float | None:
    vals = [v for v in values if v is not None]
    return statistics.fmean(vals) if vals else None


def _median(values: Iterable[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return statistics.median(vals) if vals else None


def _paired(rows: list[dict[str, Any]]) -> dict[str, int]:
    """Head-to-head BT-OPP vs OPP on identical (route, a, d, seed): who did better."""
    key = ("route", "speed_ratio", "distance", "seed")
    opp = {tuple(r[k] for k in key): r for r in rows if r["method"] == "opp"}
    tally = {"bt-opp better": 0, "equal": 0, "opp better": 0}
    for r in rows:
        if r["method"] != "bt-opp" or (other := opp.get(tuple(r[k] for k in key))) is None:
            continue

        # Caught beats not caught; then the earlier capture; then the smaller final distance.
        def score(x: dict[str, Any]) -> tuple[int, float]:
            if x["outcome"] == "caught":
                return (0, float(x["caught_step"]))
            return (1, float(x["final_distance_cells"]))

        mine, theirs = score(r), score(other)
        tally["bt-opp better" if mine < theirs else "opp better" if mine > theirs else "equal"] += 1
    return tally


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The numbers docs/paper-reproduction.md sets beside the paper's claims."""
    fig5 = [r for r in rows if r["experiment"] == "fig5"]
    summary: dict[str, Any] = {"fig5": {}, "fig5_paired": {}, "fig7": {}, "beyond": {}}
    for route in sorted({r["route"] for r in fig5}):
        per_route = [r for r in fig5 if r["route"] == route]
        summary["fig5_paired"][route] = _paired(per_route)
        summary["fig5"][route] = {}
        for method in ("bt-opp", "opp"):
            runs = [r for r in per_route if r["method"] == method]
            by_a = {}
            for a in sorted({r["speed_ratio"] for r in runs}):
                sel = [r for r in runs if r["speed_ratio"] == a]
                by_a[str(a)] = {
                    "catch_rate": round(sum(r["outcome"] == "caught" for r in sel) / len(sel), 3),
                    "mean_final_distance": _round(_mean(r["final_distance_cells"] for r in sel)),
                    "median_capture_step": _median(r["caught_step"] for r in sel),
                    "median_efficiency": _round(_median(r["efficiency"] for r in sel)),
                    "runs": len(sel),
                }
            summary["fig5"][route][method] = by_a
    fig7 = [r for r in rows if r["experiment"] == "fig7"]
    for n in sorted({r["trackers"] for r in fig7}):
        sel_n = [r for r in fig7 if r["trackers"] == n]
        summary["fig7"][str(n)] = {}
        for a in sorted({r["speed_ratio"] for r in sel_n}):
            sel = [r for r in sel_n if r["speed_ratio"] == a]
            summary["fig7"][str(n)][str(a)] = {
                "median_capture_step": _median(r["caught_step"] for r in sel),
                "catch_rate": round(sum(r["outcome"] == "caught" for r in sel) / len(sel), 3),
                "median_efficiency": _round(_median(r["efficiency"] for r in sel)),
            }
    summary["efficiency"] = {
        "bt-opp (fig5, 1 UAV)": _round(
            _median(r["efficiency"] for r in fig5 if r["method"] == "bt-opp")
        ),
        "opp (fig5, 1 UAV)": _round(_median(r["efficiency"] for r in fig5 if r["method"] == "opp")),
        "bt-opp + vtbt (fig7, N > 1)": _round(
            _median(r["efficiency"] for r in fig7 if r["trackers"] > 1)
        ),
    }
    base_n = 3 if any(r["trackers"] == 3 for r in fig7) else max(r["trackers"] for r in fig7)
    variants = {
        "vtbt (paper)": [r for r in fig7 if r["trackers"] == base_n],
        "vtbt + prediction": [r for r in rows if r["experiment"] == "beyond" and r["prediction"]],
        "vtbt + hungarian": [
            r for r in rows if r["experiment"] == "beyond" and r["assignment"] == "hungarian"
        ],
    }
    for name, sel in variants.items():
        summary["beyond"][name] = {
            "trackers": base_n,
            "catch_rate": round(sum(r["outcome"] == "caught" for r in sel) / max(1, len(sel)), 3),
            "median_capture_step": _median(r["caught_step"] for r in sel),
            "median_efficiency": _round(_median(r["efficiency"] for r in sel)),
            "runs": len(sel),
        }
    summary["bound_check"] = bound_check(rows)
    return summary


def bound_check(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Whether the clairvoyant bound held for every capture: it must, being a lower bound.

    ``violations`` counts captured runs whose bound exceeds their capture step (efficiency < 1);
    the first few are listed so a regression can be replayed.
    """
    caught = [r for r in rows if r["outcome"] == "caught"]
    bounded = [r for r in caught if r["bound_steps"] not in (None, "")]
    bad = [r for r in bounded if float(r["bound_steps"]) > float(r["caught_step"])]
    efficiencies = [float(r["efficiency"]) for r in bounded if r["efficiency"] not in (None, "")]
    config_keys = [f.name for f in Config.__dataclass_fields__.values()]
    return {
        "caught_runs": len(caught),
        "caught_runs_with_bound": len(bounded),
        "violations": len(bad),
        "min_efficiency": _round(min(efficiencies)) if efficiencies else None,
        "first_violations": [
            {
                **{k: r[k] for k in config_keys},
                "caught_step": r["caught_step"],
                "bound": r["bound_steps"],
            }
            for r in bad[:5]
        ],
    }


def _round(value: float | None) -> float | None:
    return None if value is None else round(value, 3)


def heatmap_title(method: str, route: str, grid: Any) -> str:
    """A Fig. 5 panel's title, saying why it is empty or all zero (an all-zero map looks broken:
    it means every run ended in a capture)."""
    import numpy as np

    title = f"{method.upper()} ({route} route)"
    if np.isnan(grid).all():
        return f"{title}: no runs"
    if np.nanmax(grid) == 0.0:
        return f"{title}: every run caught (all 0)"
    return title


def plot_all(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """Fig. 5 heat maps (one pair per route) and Fig. 7 lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    written = []
    fig5_all = [r for r in rows if r["experiment"] == "fig5"]
    for route in sorted({r["route"] for r in fig5_all}):
        fig5 = [r for r in fig5_all if r["route"] == route]
        ratios = sorted({r["speed_ratio"] for r in fig5})
        dists = sorted({r["distance"] for r in fig5})
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
        vmax = max([r["final_distance_cells"] for r in fig5] + [1.0])
        image = None
        for ax, method in zip(axes, ("bt-opp", "opp"), strict=True):
            grid = np.full((len(ratios), len(dists)), np.nan)
            for i, a in enumerate(ratios):
                for j, d in enumerate(dists):
                    sel = [
                        r["final_distance_cells"]
                        for r in fig5
                        if r["method"] == method and r["speed_ratio"] == a and r["distance"] == d
                    ]
                    if sel:
                        grid[i, j] = statistics.fmean(sel)
            image = ax.imshow(
                grid, origin="lower", cmap="viridis", vmin=0, vmax=vmax, aspect="auto"
            )
            for i in range(len(ratios)):
                for j in range(len(dists)):
                    value = grid[i, j]
                    label = "no runs" if np.isnan(value) else f"{value:.1f}"
                    ax.text(j, i, label, ha="center", va="center", color="w", fontsize=8)
            ax.set_xticks(range(len(dists)), [str(d) for d in dists])
            ax.set_yticks(range(len(ratios)), [f"{a:g}" for a in ratios])
            ax.set_xlabel("initial distance d (cells)")
            ax.set_title(heatmap_title(method, route, grid))
        axes[0].set_ylabel("speed ratio a")
        if image is not None:
            fig.colorbar(image, ax=axes, label="mean final distance (cells); 0 = caught")
        path = out / f"fig5_final_distance_{route}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    fig7 = [r for r in rows if r["experiment"] == "fig7"]
    fig, ax = plt.subplots(figsize=(6, 4))
    max_steps = max((r["steps"] for r in fig7), default=1)
    for n in sorted({r["trackers"] for r in fig7}):
        xs, ys = [], []
        for a in sorted({r["speed_ratio"] for r in fig7}):
            steps = [
                r["caught_step"] if r["caught_step"] is not None else max_steps
                for r in fig7
                if r["trackers"] == n and r["speed_ratio"] == a
            ]
            xs.append(a)
            ys.append(statistics.median(steps))
        ax.plot(xs, ys, "o-", label=f"N = {n}")
    ax.set_xlabel("speed ratio a")
    ax.set_ylabel("median capture step (uncaught = end of run)")
    ax.set_title("Fig. 7: capture step vs a and N (BT-OPP + VTB-T)")
    ax.legend()
    fig.tight_layout()
    path = out / "fig7_capture_step.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    return written


def figure4(out: Path) -> dict[str, Any]:
    """Fig. 4: the same mission flown by BT-OPP and by OPP, one tracker, equal speed."""
    from companion.core.mission_loader import load_mission
    from sitl_mock.lockstep import run_lockstep, write_run

    results = {}
    for method in ("bt-opp", "opp"):
        mission = load_mission(BASE_MISSION).with_overrides(
            pursuers={
                "method": method,
                "speed_ratio": 1.0,
                "acceleration_mps2": PAPER_ACCELERATION,
            }
        )
        run = run_lockstep(mission)
        folder = out / f"fig4_{method}"
        write_run(run, folder)
        results[method] = {
            "outcome": run.result.outcome,
            "caught_step": run.result.caught_step,
            "final_distance_cells": run.result.final_distance_cells,
            "path_length_cells": run.result.uavs["2"].path_length_cells,
            "plot": str(folder / "trajectories.png"),
        }
    return results


def main(argv: list[str] | None = None) -> int:
    """Run the sweep; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a small grid for CI (< 3 min)")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "paper-results")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    fig4 = figure4(out)
    rows = run_all(sweep_configs(args.quick), args.workers, args.quiet)
    with (out / "runs.csv").open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    plots = plot_all(rows, out)
    summary = {"fig4": fig4, **summarise(rows), "quick": args.quick, "runs": len(rows)}
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    print(json.dumps(summary, indent=1))
    check = summary["bound_check"]
    print(
        f"bound check: {check['violations']} of {check['caught_runs_with_bound']} captures "
        f"beat the clairvoyant bound (must be 0)",
        file=sys.stderr,
    )
    print(f"wrote {out / 'runs.csv'}, {', '.join(str(p) for p in plots)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
