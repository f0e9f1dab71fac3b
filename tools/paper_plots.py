"""The plots of the paper reproduction: Fig. 5's heat maps, Fig. 7's capture steps with their
intervals, and the budget axis."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from paper_pairs import Row, catch_rate, median_step, select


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


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_fig5(rows: Sequence[Row], out: Path) -> list[Path]:
    """One pair of heat maps per route: mean final distance per (a, d), BT-OPP and OPP."""
    import numpy as np

    plt = _pyplot()
    written = []
    fig5_all = select(rows, experiment="fig5")
    for route in sorted({r["route"] for r in fig5_all}):
        fig5 = select(fig5_all, route=route)
        ratios = sorted({r["speed_ratio"] for r in fig5})
        dists = sorted({r["distance"] for r in fig5})
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
        vmax = max([r["final_distance_cells"] for r in fig5] + [1.0])
        image = None
        for ax, method in zip(axes, ("bt-opp", "opp"), strict=True):
            grid = np.full((len(ratios), len(dists)), np.nan)
            for i, a in enumerate(ratios):
                for j, d in enumerate(dists):
                    sel = select(fig5, method=method, speed_ratio=a, distance=d)
                    if sel:
                        grid[i, j] = statistics.fmean(r["final_distance_cells"] for r in sel)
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
    return written


def plot_fig7(rows: Sequence[Row], out: Path) -> Path:
    """Median capture step vs a per N, with bootstrap intervals; uncaught runs count as the end
    of the run."""
    plt = _pyplot()
    fig7 = select(rows, experiment="fig7")
    fig, ax = plt.subplots(figsize=(6.5, 4))
    end = max((r["steps"] for r in fig7), default=1)
    counts = sorted({r["trackers"] for r in fig7})
    for k, n in enumerate(counts):
        xs, ys, lo, hi = [], [], [], []
        for a in sorted({r["speed_ratio"] for r in fig7}):
            med = median_step(select(fig7, trackers=n, speed_ratio=a))
            xs.append(a + (k - (len(counts) - 1) / 2) * 0.012)
            ys.append(min(med.estimate, end))
            lo.append(min(med.estimate, end) - min(med.low, end))
            hi.append(min(med.high, end) - min(med.estimate, end))
        ax.errorbar(xs, ys, yerr=[lo, hi], fmt="o-", capsize=3, label=f"N = {n}")
    ax.set_xlabel("speed ratio a")
    ax.set_ylabel("median capture step, 95 % bootstrap interval")
    ax.set_title("Fig. 7: capture step vs a and N (BT-OPP + VTB-T)")
    ax.legend()
    fig.tight_layout()
    path = out / "fig7_capture_step.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_budget(rows: Sequence[Row], out: Path) -> Path | None:
    """Catch rate (Wilson interval) vs expansions per tick, per variant and map."""
    budget = select(rows, experiment="budget")
    if not budget:
        return None
    plt = _pyplot()
    maps = [m for m in ("paper", "large") if select(budget, map=m)]
    fig, axes = plt.subplots(1, len(maps), figsize=(5.5 * len(maps), 4), squeeze=False)
    for ax, map_name in zip(axes[0], maps, strict=True):
        here = select(budget, map=map_name)
        for method, planners, label in (
            ("bt-opp", "paper", "BT-OPP"),
            ("opp", "paper", "OPP"),
            ("bt-opp", "astar", "A* everywhere"),
        ):
            xs, ys, lo, hi = [], [], [], []
            for b in sorted({r["expansions"] for r in here}):
                sel = select(here, method=method, planners=planners, expansions=b)
                if not sel:
                    continue
                rate = catch_rate(sel)
                xs.append(b)
                ys.append(rate.estimate)
                lo.append(rate.estimate - rate.low)
                hi.append(rate.high - rate.estimate)
            ax.errorbar(xs, ys, yerr=[lo, hi], fmt="o-", capsize=3, label=label)
        ax.set_xscale("log")
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("expansions per tick")
        ax.set_ylabel("catch rate, 95 % Wilson interval")
        ax.set_title("120 × 60 map" if map_name == "paper" else "240 × 120 map")
        ax.legend()
    fig.tight_layout()
    path = out / "budget_catch_rate.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
