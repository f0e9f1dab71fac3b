"""Trajectory plots of a run folder, in the style of the paper's Figs. 4 and 6.

Areas are shaded, known obstacles drawn solid, hidden ones faint (darker once a tracker sensed
them), one line per UAV, the target's line dashed, and the capture point starred. The map is
drawn as the method knew it: OPP flies with no prior map, so for an OPP run every obstacle is
drawn as hidden. The legend lists only what is drawn; with the cell size, a second pair of axes
gives metres.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # headless: runs in CI and over SSH

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Patch

AREA_COLOURS = {"open": "#ffffff", "known": "#e3eefa", "unknown": "#fdebd8"}
UAV_COLOURS = ["#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"]


def load_world(path: Path) -> dict[str, Any]:
    """Read a ``world.npz`` into plain arrays."""
    with np.load(path, allow_pickle=False) as data:
        return {key: data[key] for key in data.files}


KNOWN_RGBA = (0.25, 0.25, 0.3, 1.0)
SENSED_RGBA = (0.55, 0.35, 0.15, 0.9)
HIDDEN_RGBA = (0.55, 0.45, 0.35, 0.35)


def draw_world(ax: Axes, world: dict[str, Any], *, prior_map: bool = True) -> list[Patch]:
    """Shade the areas and draw known, hidden and sensed obstacles; return their legend entries.

    Args:
        prior_map: whether the method was told the known obstacles (False: OPP), else every
            obstacle is drawn as hidden until sensed.
    """
    truth = world["truth"].astype(bool)
    known = world["known"].astype(bool) if prior_map else np.zeros_like(truth)
    sensed = world.get("sensed", np.zeros_like(truth)).astype(bool)
    kinds = [str(k) for k in world["area_kinds"]]
    height, width = truth.shape
    x0 = 0
    for x in range(1, width + 1):
        if x == width or kinds[x] != kinds[x0]:
            ax.axvspan(x0, x, color=AREA_COLOURS.get(kinds[x0], "#ffffff"), zorder=0)
            ax.text((x0 + x) / 2, height + 0.5, kinds[x0], ha="center", va="bottom", fontsize=8)
            x0 = x
    hidden = truth & ~known
    extent = (0.0, float(width), 0.0, float(height))

    def layer(mask: np.ndarray, rgba: tuple[float, float, float, float]) -> None:
        image = np.zeros((height, width, 4))
        image[mask] = rgba
        ax.imshow(image, origin="lower", extent=extent, interpolation="nearest", zorder=1)

    layers = [
        (known, KNOWN_RGBA, "known obstacle"),
        (hidden & sensed, SENSED_RGBA, "sensed hidden obstacle"),
        (hidden & ~sensed, HIDDEN_RGBA, "hidden obstacle (never sensed)"),
    ]
    entries: list[Patch] = []
    for mask, rgba, label in layers:
        if mask.any():
            layer(mask, rgba)
            entries.append(Patch(color=rgba, label=label))
    ax.set_xlim(0, width)
    ax.set_ylim(0, height + 2)
    ax.set_aspect("equal")
    return entries


def add_metre_axes(ax: Axes, cell_m: float) -> None:
    """Secondary axes (top, right) in metres from the map's lower-left corner."""

    def to_m(cells: Any) -> Any:
        return np.asarray(cells) * cell_m

    def to_cells(metres: Any) -> Any:
        return np.asarray(metres) / cell_m

    ax.secondary_xaxis("top", functions=(to_m, to_cells)).set_xlabel("x (m, East)")
    ax.secondary_yaxis("right", functions=(to_m, to_cells)).set_ylabel("y (m, North)")


def draw_tracks(ax: Axes, result: dict[str, Any]) -> None:
    """Draw the target's and every tracker's track, and the capture point."""
    target = np.asarray(result["target_track"], dtype=float)
    ax.plot(target[:, 0], target[:, 1], "--", color="#d62728", lw=1.6, label="target", zorder=3)
    ax.plot(*target[0], "o", color="#d62728", ms=5, zorder=4)
    for i, (sysid, uav) in enumerate(sorted(result["uavs"].items(), key=lambda kv: int(kv[0]))):
        track = np.asarray(uav["track"], dtype=float)
        colour = UAV_COLOURS[i % len(UAV_COLOURS)]
        ax.plot(track[:, 0], track[:, 1], "-", color=colour, lw=1.4, label=f"UAV {sysid}", zorder=3)
        ax.plot(*track[0], "s", color=colour, ms=4, zorder=4)
    if result.get("outcome") == "caught" and result.get("caught_step") is not None:
        step = min(int(result["caught_step"]), len(target) - 1)
        ax.plot(*target[step], "*", color="gold", mec="black", ms=14, zorder=5, label="caught")


def plot_run(
    run_dir: Path, out: Path | None = None, title: str | None = None, cell_m: float | None = None
) -> Path:
    """Render ``trajectories.png`` for a run folder holding ``result.json`` and ``world.npz``.

    Args:
        cell_m: the mission's cell size; when given, the plot also has axes in metres.
    """
    result = json.loads((run_dir / "result.json").read_text(encoding="utf-8"))
    world = load_world(run_dir / "world.npz")
    height, width = world["truth"].shape
    fig, ax = plt.subplots(figsize=(min(16.0, 3 + width / 10), min(10.0, 1.5 + height / 10)))
    try:
        entries = draw_world(ax, world, prior_map=result["method"] != "opp")
        draw_tracks(ax, result)
        if cell_m is not None:
            add_metre_axes(ax, cell_m)
        outcome = result["outcome"]
        when = f" at step {result['caught_step']}" if outcome == "caught" else ""
        ax.set_title(
            title
            or f"{result['mission']} — {result['method'].upper()}"
            f"{' + VTB-T' if result['vtbt'] else ''}: {outcome}{when}"
        )
        ax.set_xlabel("x (cells, East)")
        ax.set_ylabel("y (cells, North)")
        handles, _labels = ax.get_legend_handles_labels()
        handles += entries
        # Right of the metre axis when there is one, so the two never overlap.
        anchor = (1.08, 1.0) if cell_m is not None else (1.01, 1.0)
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=anchor, fontsize=8)
        fig.tight_layout()
        target = out or run_dir / "trajectories.png"
        fig.savefig(target, dpi=110, bbox_inches="tight")
    finally:
        plt.close(fig)
    return target
