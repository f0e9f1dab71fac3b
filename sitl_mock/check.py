"""``sitl-mock check RUN_DIR``: does a run folder keep its promises?

Checks a folder against the ``uavtrack.result/1`` schema, against the manifest of its kind
(lockstep, harness or companion: docs/run-folders.md) and against its own truth where it holds
one: the lockstep's ``ticks.jsonl`` and the mission's route, the harness's ``mock/truth.jsonl``
and the companions' own ``result.json``. Prints one line per check, ``PASS``, ``FAIL`` or
``SKIP`` (not checkable from this folder) with the reason; exits 0 when nothing failed, 1
otherwise, 2 on a usage error.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import ValidationError

from companion.core.geometry import Point
from companion.core.mission import ConfigError, Mission
from companion.core.mission_loader import load_mission, shipped_missions_dir
from companion.core.result import SCHEMA, RunResult, RunTimings, track_length_cells
from sitl_mock.check_report import (
    LIVE_LATE_CAPTURE_STEPS,
    TRUTH_TOLERANCE_CELLS,
    Report,
)
from sitl_mock.evasion import is_evasive
from sitl_mock.evasion_check import evasive_end_problems
from sitl_mock.harness_result import TRUTH_SOURCE
from sitl_mock.proximity import CONTACT_M

Kind = Literal["lockstep", "harness", "companion"]
#: Whether tracker ``sysid`` was flying (active, not crashed) at a step, so it could catch.
Flying = Callable[[str, int], bool]
#: Keys that would make result.json differ between two runs of the same mission and seed.
TIMING_WORDS = ("wall", "elapsed", "timestamp")


def folder_kind(raw: dict[str, Any]) -> Kind:
    """Which writer made the folder, from its result.json."""
    if raw.get("mode") == "lockstep":
        return "lockstep"
    options = raw.get("options")
    if isinstance(options, dict) and options.get("source") == TRUTH_SOURCE:
        return "harness"
    return "companion"


def manifest(kind: Kind, result: RunResult, *, plot: bool = True) -> list[str]:
    """The files a folder of this kind promises (docs/run-folders.md), relative to it."""
    files = ["result.json", "world.npz"]
    if kind == "companion":
        # A companion on a drone does not plot: matplotlib is no drone dependency.
        return files + [f for s in sorted(result.uavs, key=int) for f in _companion_logs(s)]
    if plot:
        files.append("trajectories.png")
    if kind == "lockstep":
        return [*files, "timings.json"]
    files += ["timings.json", "mock/truth.jsonl", "mock/world.npz", "mock/autopilot.jsonl"]
    files.append("mock/serve_stats.json")
    for s in sorted(result.uavs, key=int):
        files += [f"uav{s}/result.json", f"companion-{s}.log"]
    return files


def _companion_logs(sysid: str) -> list[str]:
    return [f"uav{sysid}.tlog", f"mqtt-uav{sysid}.jsonl"]


def _timing_keys(value: object, prefix: str = "") -> Iterable[str]:
    if isinstance(value, dict):
        for key, item in value.items():
            if any(word in str(key).lower() for word in TIMING_WORDS):
                yield f"{prefix}{key}"
            yield from _timing_keys(item, f"{prefix}{key}.")


def _distance(a: Point, b: Point) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def check_run(run_dir: Path, *, mission: Mission | None = None, plot: bool = True) -> Report:
    """Check one run folder; ``mission`` overrides the bundled mission named in result.json."""
    report = Report()
    try:
        raw = json.loads((run_dir / "result.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        report.verdict("result.json", [f"unreadable ({exc})"], "")
        return report
    if not isinstance(raw, dict):
        report.verdict("result.json", ["not a JSON object"], "")
        return report
    kind = folder_kind(raw)
    timing = list(_timing_keys(raw))
    report.verdict(
        "deterministic",
        [f"wall-clock field {k} (belongs in timings.json)" for k in timing],
        "no wall-clock field in result.json",
    )
    try:
        result = RunResult.model_validate(raw)
    except ValidationError as exc:
        errors = [f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors()]
        report.verdict("schema", errors, "")
        return report
    problems = [] if result.schema_ == SCHEMA else [f"schema is {result.schema_!r}"]
    report.verdict("schema", problems, f"{SCHEMA}, a {kind} run folder")
    missing = [f for f in manifest(kind, result, plot=plot) if not (run_dir / f).is_file()]
    report.verdict("files", [f"missing {f}" for f in missing], f"every file a {kind} folder has")
    if (run_dir / "timings.json").is_file():
        try:
            RunTimings.model_validate_json((run_dir / "timings.json").read_text(encoding="utf-8"))
            report.verdict("timings", [], "timings.json follows uavtrack.timings/1")
        except ValidationError as exc:
            report.verdict("timings", [f"timings.json: {exc.errors()[0]['msg']}"], "")
    if not _check_tracks(report, result):
        report.skip("capture", "the tracks do not cover steps 0..steps")
        return report
    truth = None
    if kind == "harness":
        # Imported here: the harness checks build on this module's Report.
        from sitl_mock import check_harness

        truth = check_harness.load_truth(run_dir / "mock" / "truth.jsonl")
    flying: Flying = (
        truth.flying if truth is not None else (lambda s, _k: result.uavs[s].collisions == 0)
    )
    _check_capture(report, result, kind, flying)
    _check_figures(report, result, kind)
    _check_separation(report, result, kind)
    _check_map(report, result, run_dir / "world.npz")
    chosen = mission or _bundled_mission(result)
    if chosen is None:
        report.skip("end", f"no mission file for {result.mission!r} (pass --mission)")
    else:
        _check_end(report, result, chosen.with_overrides(mission={"seed": result.seed}), kind)
    if kind == "lockstep":
        _check_ticks(report, result, run_dir / "ticks.jsonl")
    if kind == "harness":
        check_harness.check_against_truth(report, result, truth, run_dir)
        check_harness.check_against_companions(report, result, run_dir)
    return report


def _bundled_mission(result: RunResult) -> Mission | None:
    path = shipped_missions_dir() / f"{result.mission}.toml"
    if not path.is_file():
        return None
    mission = load_mission(path)
    return mission if mission.mission.name == result.mission else None


def _check_tracks(report: Report, result: RunResult) -> bool:
    want = result.steps + 1
    problems = [] if result.steps >= 0 else [f"steps is {result.steps}"]
    if len(result.target_track) != want:
        problems.append(f"target_track has {len(result.target_track)} points, want steps + 1")
    for s, uav in result.uavs.items():
        if len(uav.track) != want:
            problems.append(f"UAV {s} track has {len(uav.track)} points, want steps + 1")
    return report.verdict("tracks", problems, f"every track has steps + 1 = {want} points")


def _capture_tolerance(result: RunResult, kind: Kind) -> float:
    if kind != "companion":
        return TRUTH_TOLERANCE_CELLS
    # A companion's target position is the last one it heard, up to a step old: allow one step
    # of closing motion.
    uav_speed = max(u.speed_cells_per_step for u in result.uavs.values())
    return result.target_speed_cells_per_step + uav_speed


def _check_capture(report: Report, result: RunResult, kind: Kind, flying: Flying) -> None:
    radius = result.capture_radius_cells
    tolerance = _capture_tolerance(result, kind)
    problems: list[str] = []
    step, by = result.caught_step, result.caught_by
    if result.outcome != "caught":
        if step is not None or by is not None:
            problems.append(f"outcome {result.outcome} with caught_step {step}, caught_by {by}")
    elif step is None or by is None:
        problems.append("outcome caught without caught_step and caught_by")
    elif not 0 <= step <= result.steps:
        problems.append(f"caught_step {step} outside 0..steps ({result.steps})")
    elif str(by) not in result.uavs:
        report.skip("capture", f"the catcher, UAV {by}, is not in this folder")
    else:
        d = _distance(result.uavs[str(by)].track[step], result.target_track[step])
        if d > radius + tolerance:
            problems.append(
                f"at caught_step {step} UAV {by} is {d:.3f} cells from the target "
                f"(capture radius {radius:g} + tolerance {tolerance:g})"
            )
    if not problems and result.outcome == "caught" and str(by) not in result.uavs:
        return
    report.verdict("capture", problems, f"consistent with the tracks (tolerance {tolerance:g})")
    if kind == "companion":
        report.skip("no earlier capture", "a companion's target track is its own view")
        return
    end = step if result.outcome == "caught" and step is not None else result.steps + 1
    early = [
        f"UAV {s} within {radius:g} of the target at step {k}"
        for k in range(min(end, result.steps + 1))
        for s, uav in result.uavs.items()
        if _distance(uav.track[k], result.target_track[k]) < radius - TRUTH_TOLERANCE_CELLS
        and flying(s, k)
    ]
    what = f"before step {end}" if result.outcome == "caught" else "at any step"
    report.verdict("no earlier capture", early, f"no tracker within the radius {what}")


def _check_figures(report: Report, result: RunResult, kind: Kind) -> None:
    # a harness's decision counts come from its companions, whose last step may lie a few after
    # the truth's (a capture declared a margin inside the radius)
    slack = LIVE_LATE_CAPTURE_STEPS if kind == "harness" else 0
    problems: list[str] = []
    if result.outcome == "caught":
        want = 0.0
    else:
        target = result.target_track[-1]
        want = min(_distance(u.track[-1], target) for u in result.uavs.values())
    if abs(result.final_distance_cells - want) > TRUTH_TOLERANCE_CELLS:
        problems.append(f"final_distance_cells {result.final_distance_cells} but tracks say {want}")
    rounding = TRUTH_TOLERANCE_CELLS * (result.steps + 1)
    for s, uav in result.uavs.items():
        length = track_length_cells(uav.track)
        if abs(length - uav.path_length_cells) > rounding:
            problems.append(
                f"UAV {s} path_length_cells {uav.path_length_cells}, track {length:.4f}"
            )
        decided = sum(uav.roles.values())
        if sum(uav.planner_ticks.values()) > decided or decided > result.steps + 1 + slack:
            problems.append(f"UAV {s}: {decided} roles, planner ticks {uav.planner_ticks}")
        if decided == 0 and result.steps > 0 and result.outcome != "aborted":
            problems.append(f"UAV {s} made no decision in {result.steps} steps (roles empty)")
    report.verdict("figures", problems, "final distance, path lengths and decision counts agree")


def _check_separation(report: Report, result: RunResult, kind: Kind) -> None:
    """No two trackers touched (``sitl_mock.proximity``): a folder with a UAV-UAV collision
    fails, whatever else it proves."""
    if kind == "companion":
        report.skip("separation", "a companion's folder holds no truth of the others")
        return
    figures = result.options.get("proximity")
    if not isinstance(figures, dict):
        report.skip("separation", "no options.proximity in result.json (an older writer)")
        return
    problems: list[str] = []
    collisions = figures.get("uav_collisions", 0)
    if collisions:
        problems.append(f"{collisions} UAV-UAV collision(s): trackers closer than {CONTACT_M:g} m")
    tracks = list(result.uavs.values())
    # a collision stops both where they touched: beyond that, every step must be in the clear
    if not collisions:
        for k in range(result.steps + 1):
            close = [
                (a, b)
                for (a, ua), (b, ub) in itertools.combinations(result.uavs.items(), 2)
                if _distance(ua.track[k], ub.track[k]) <= TRUTH_TOLERANCE_CELLS
            ]
            if close:
                problems.append(f"UAVs {close[0][0]} and {close[0][1]} on one spot at step {k}")
                break
    near = figures.get("near_misses", 0)
    least = figures.get("min_distance_m")
    shown = f", least distance {least} m" if least is not None else ""
    report.verdict(
        "separation",
        problems,
        f"no UAV-UAV collision among {len(tracks)} trackers ({near} near misses{shown})",
    )


def _check_map(report: Report, result: RunResult, path: Path) -> None:
    if not path.is_file():
        report.skip("map", "no world.npz")
        return
    with np.load(path, allow_pickle=False) as world:
        truth = np.asarray(world["truth"], dtype=bool)
        shapes = {k: world[k].shape for k in ("known", "sensed") if k in world.files}
        kinds = len(world["area_kinds"]) if "area_kinds" in world.files else None
    height, width = truth.shape
    problems = [
        f"{k} has shape {v}, truth {truth.shape}" for k, v in shapes.items() if v != truth.shape
    ]
    if kinds is not None and kinds != width:
        problems.append(f"{kinds} area kinds for {width} columns")
    margin = TRUTH_TOLERANCE_CELLS
    for s, uav in result.uavs.items():
        for k, (x, y) in enumerate(uav.track):
            if not (-margin <= x <= width + margin and -margin <= y <= height + margin):
                problems.append(f"UAV {s} off the map at step {k} ({x}, {y})")
                break
            cx, cy = math.floor(x), math.floor(y)
            inside = margin < x - cx < 1 - margin and margin < y - cy < 1 - margin
            if uav.collisions == 0 and inside and cx < width and cy < height and truth[cy, cx]:
                problems.append(f"UAV {s} inside obstacle ({cx}, {cy}) at step {k}, no collision")
                break
    report.verdict("map", problems, f"{width} x {height} map; tracks in bounds and out of walls")


def _check_end(report: Report, result: RunResult, mission: Mission, kind: Kind) -> None:
    from sitl_mock.lockstep import target_route_preview

    max_steps = mission.mission.max_steps
    problems: list[str] = []
    if result.steps > max_steps:
        problems.append(f"steps {result.steps} > max_steps {max_steps}")
    if result.outcome == "timeout" and result.steps != max_steps:
        problems.append(f"timeout at step {result.steps}, max_steps is {max_steps}")
    if is_evasive(mission):
        problems += evasive_end_problems(result, mission, kind)
        report.verdict("end", problems, f"{result.outcome} at step {result.steps} fits the mission")
        return
    route = target_route_preview(mission, max_steps)
    if kind == "lockstep":
        # The target's motion ignores the trackers; a capture stops it within its last step.
        last = result.steps if result.outcome == "caught" else result.steps + 1
        off = next(
            (
                k
                for k, p in enumerate(result.target_track[:last])
                if k >= len(route) or _distance(p, route[k]) > TRUTH_TOLERANCE_CELLS
            ),
            None,
        )
        if off is not None:
            name = mission.mission.name
            problems.append(f"the target leaves mission {name}'s route at step {off}")
    # A companion hears of the escape after the fact; the route's end is the truth's business.
    if result.outcome == "escaped" and kind != "companion" and len(route) - 1 != result.steps:
        problems.append(f"escaped at step {result.steps}, the route ends at step {len(route) - 1}")
    report.verdict("end", problems, f"{result.outcome} at step {result.steps} fits the mission")


def _check_ticks(report: Report, result: RunResult, path: Path) -> None:
    if not path.is_file():
        report.skip("ticks", "no ticks.jsonl (the writer did not record ticks)")
        return
    lines = [json.loads(x) for x in path.read_text(encoding="utf-8").splitlines() if x]
    problems: list[str] = []
    if len(lines) != result.steps:
        problems.append(f"{len(lines)} lines, want one per decided step ({result.steps})")
    for k, tick in enumerate(lines[: result.steps]):
        if tick.get("step") != k:
            problems.append(f"line {k + 1} is step {tick.get('step')}")
            break
        if _distance(tuple(tick["target"]), result.target_track[k]) > TRUTH_TOLERANCE_CELLS:
            problems.append(f"step {k}: target {tick['target']} vs {result.target_track[k]}")
            break
        for s, uav in tick["uavs"].items():
            if _distance(tuple(uav["pos"]), result.uavs[s].track[k]) > TRUTH_TOLERANCE_CELLS:
                problems.append(f"step {k}: UAV {s} at {uav['pos']} vs {result.uavs[s].track[k]}")
                break
    report.verdict("ticks", problems, f"ticks.jsonl: steps 0..{result.steps - 1} match the tracks")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``check`` subcommand."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "check",
        help="check a run folder against the result schema, its manifest and its truth",
        description=__doc__.split("\n\n")[1] if __doc__ else None,
    )
    parser.add_argument("run_dir", type=Path, help="the run folder (holding result.json)")
    parser.add_argument(
        "--mission", type=Path, help="the mission flown (default: the bundled one of that name)"
    )
    parser.add_argument(
        "--no-plot", action="store_true", help="the run was written without trajectories.png"
    )
    parser.set_defaults(handler=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run the ``check`` subcommand: 0 all passed, 1 a check failed, 2 usage error."""
    if not args.run_dir.is_dir():
        raise ConfigError("sitl-mock check", "RUN_DIR", f"{args.run_dir} is not a directory")
    mission = load_mission(args.mission) if args.mission is not None else None
    report = check_run(args.run_dir, mission=mission, plot=not args.no_plot)
    for check in report.checks:
        print(check.line())
    return 0 if report.passed else 1
