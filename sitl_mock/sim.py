"""``sitl-mock sim MISSION.toml``: one deterministic lockstep run, written to a run folder."""

from __future__ import annotations

import argparse
import datetime as dt
import sys
from pathlib import Path
from typing import Any

from companion.core.mission import ConfigError, Mission
from companion.core.mission_loader import load_mission


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``sim`` subcommand."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "sim",
        help="run a mission in the deterministic lockstep simulator",
        description=(
            "Fly a mission in one process (world + one pursuer per tracker), deterministically, "
            "and write result.json, timings.json, world.npz, ticks.jsonl and trajectories.png "
            "to a run folder (docs/run-folders.md; check it with sitl-mock check)."
        ),
    )
    parser.add_argument("mission", type=Path, help="mission TOML file, or a bundled name")
    parser.add_argument("--method", choices=["bt-opp", "opp"], help="override pursuers.method")
    parser.add_argument(
        "--vtbt",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="override pursuers.vtbt",
    )
    parser.add_argument("--seed", type=int, help="override mission.seed")
    parser.add_argument("--speed-ratio", type=float, help="override pursuers.speed_ratio (a)")
    parser.add_argument(
        "--prediction",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="aim where the target will be (beyond the paper)",
    )
    parser.add_argument(
        "--assignment", choices=["paper", "hungarian"], help="virtual-target slot assignment"
    )
    parser.add_argument("--out", type=Path, help="run folder (default runs/<mission>-<method>-…)")
    parser.add_argument("--no-plot", action="store_true", help="skip trajectories.png")
    parser.add_argument("--show-tree", action="store_true", help="print the behaviour tree")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=run)
    return parser


def apply_overrides(mission: Mission, args: argparse.Namespace) -> Mission:
    """Apply the command-line overrides (re-validated like the file)."""
    pursuers: dict[str, Any] = {}
    if args.method is not None:
        pursuers["method"] = args.method
    if args.vtbt is not None:
        pursuers["vtbt"] = args.vtbt
    if args.speed_ratio is not None:
        pursuers["speed_ratio"] = args.speed_ratio
    if getattr(args, "prediction", None) is not None:
        pursuers["prediction"] = args.prediction
    if getattr(args, "assignment", None) is not None:
        pursuers["assignment"] = args.assignment
    overrides: dict[str, dict[str, Any]] = {}
    if pursuers:
        overrides["pursuers"] = pursuers
    if args.seed is not None:
        overrides["mission"] = {"seed": args.seed}
    return mission.with_overrides(**overrides) if overrides else mission


def run(args: argparse.Namespace) -> int:
    """Run the ``sim`` subcommand; returns the exit status."""
    # Imported here so `sitl-mock --help` stays fast and light.
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from companion.core.pursuer import Pursuer
    from sitl_mock.lockstep import run_lockstep, write_run

    try:
        mission = apply_overrides(load_mission(args.mission), args)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    console = Console(stderr=True)
    if args.show_tree:
        sysid = mission.pursuers.sysid_list()[0]
        shown = Pursuer(mission, sysid)
        print(shown.render_tree())
        shown.close()
    out = args.out
    if out is None:
        stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        out = Path("runs") / f"{mission.mission.name}-{mission.pursuers.method}-{stamp}"
    if args.quiet:
        result_run = run_lockstep(mission, record_ticks=True)
    else:
        with Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            console=console,
            transient=True,
        ) as bar:
            task = bar.add_task(f"{mission.mission.name} {mission.pursuers.method}", total=None)

            def progress(step: int, total: int) -> None:
                bar.update(task, completed=step, total=total)

            result_run = run_lockstep(mission, progress=progress, record_ticks=True)
    write_run(result_run, out, plot=not args.no_plot)
    r = result_run.result
    when = f" at step {r.caught_step} by UAV {r.caught_by}" if r.outcome == "caught" else ""
    bound = f", bound {r.clairvoyant_bound_steps:g}" if r.clairvoyant_bound_steps else ""
    eff = f", efficiency {r.efficiency:.2f}" if r.efficiency else ""
    print(
        f"{r.mission} {r.method}{' +vtbt' if r.vtbt else ''}: {r.outcome}{when}"
        f" (steps {r.steps}, final distance {r.final_distance_cells:.2f} cells{bound}{eff})"
    )
    print(f"run folder: {out}")
    return 0
