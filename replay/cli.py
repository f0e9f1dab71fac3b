"""``uavtrack``: MAVLink log replay of run folders.

    uavtrack play RUN_DIR|FILE.tlog [--connect udpout:127.0.0.1:14550] [--speed K]
                  [--from S] [--to S] [--sysid S ...] [--pause-at-events S]
    uavtrack replay RUN_DIR [--mission M.toml] [--set planners.open=astar ...] [--json]
    uavtrack plot RUN_DIR [--out PNG]
    uavtrack view RUN_DIR [--port N]

Exit codes: 0 done (replay: identical decisions), 1 a damaged tlog (played up to the damage) or
a replay that diverged, 2 a usage error.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from companion.core.mission import ConfigError
from companion.core.mission_loader import load_mission
from replay.decisions import replay_companion
from replay.playback import DEFAULT_URL, PlaybackError, Sink, play
from replay.report import ReplayReport
from replay.run_folder import RunFolderError, companion_folders, tlog_paths


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="uavtrack", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("play", help="play a run's (or any) tlogs to a ground station's port")
    p.add_argument("source", type=Path, help="a run folder, a companion's folder, or a .tlog")
    p.add_argument("--connect", default=DEFAULT_URL, help=f"udpout:H:P or tcp:H:P ({DEFAULT_URL})")
    p.add_argument("--speed", type=float, default=1.0, help="times the logged pace (1)")
    p.add_argument("--from", dest="from_s", type=float, default=0.0, help="start, s into the log")
    p.add_argument("--to", dest="to_s", type=float, default=None, help="end, s into the log")
    p.add_argument("--sysid", type=int, action="append", help="only this vehicle (repeatable)")
    p.add_argument(
        "--pause-at-events",
        dest="pause_s",
        type=float,
        default=0.0,
        metavar="S",
        help="hold S wall seconds at every mode change and STATUSTEXT (0)",
    )
    r = sub.add_parser("replay", help="re-run the recorded decisions; report the first divergence")
    r.add_argument("run_dir", type=Path)
    r.add_argument("--mission", type=Path, help="fly this mission file instead of mission.json")
    r.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help='change one mission key (a TOML value), e.g. planners.open="astar" or planners.open=astar',
    )
    r.add_argument("--sysid", type=int, action="append", help="only this tracker (repeatable)")
    r.add_argument("--json", action="store_true", help="one JSON document on stdout")
    g = sub.add_parser("plot", help="the trajectory plot rebuilt from the tlogs alone")
    g.add_argument("run_dir", type=Path)
    g.add_argument("--out", type=Path, help="the PNG (RUN_DIR/trajectories-from-tlogs.png)")
    v = sub.add_parser("view", help="play a finished run back on the live map, in a browser")
    v.add_argument("run_dir", type=Path)
    v.add_argument("--port", type=int, default=0, help="HTTP port on 127.0.0.1 (default: free)")
    return parser


def parse_override(text: str) -> tuple[str, str, Any]:
    """``section.key=value`` with a TOML value; a bare word is taken as a string."""
    dotted, sep, value = text.partition("=")
    section, dot, key = dotted.strip().partition(".")
    if not sep or not dot or not section or not key:
        raise ValueError(f"--set {text!r}: want SECTION.KEY=VALUE")
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return section, key, parsed


def _play(args: argparse.Namespace) -> int:
    sink = Sink(args.connect)
    try:
        paths = tlog_paths(args.source)
    except RunFolderError:
        sink.close()
        raise
    try:
        stats = play(
            paths,
            sink.send,
            speed=args.speed,
            from_s=args.from_s,
            to_s=args.to_s,
            sysids=frozenset(args.sysid) if args.sysid else None,
            pause_s=args.pause_s,
            on_event=print,
        )
    finally:
        sink.close()
    print(stats.text())
    return 1 if stats.errors else 0


def _replay(args: argparse.Namespace) -> int:
    overrides: dict[str, dict[str, Any]] = {}
    for text in args.overrides:
        section, key, value = parse_override(text)
        overrides.setdefault(section, {})[key] = value
    mission = load_mission(args.mission) if args.mission is not None else None
    reports: list[ReplayReport] = []
    for folder in companion_folders(args.run_dir):
        if args.sysid and folder.sysid not in args.sysid:
            continue
        reports.append(replay_companion(folder, mission=mission, overrides=overrides))
    if args.json:
        print(
            json.dumps(
                {"run": str(args.run_dir), "companions": [r.to_json() for r in reports]}, indent=1
            )
        )
    else:
        print("\n".join(r.text() for r in reports))
    return 0 if all(r.identical and r.tlog_error is None for r in reports) else 1


def _plot(args: argparse.Namespace) -> int:
    from replay.plot import plot_from_tlogs

    path, tracks = plot_from_tlogs(args.run_dir, args.out)
    counts = ", ".join(f"UAV {s}: {len(t)}" for s, t in sorted(tracks.uavs.items()))
    print(f"{path} ({counts} samples; target {len(tracks.target)})")
    for error in tracks.errors:
        print(f"error: {error}")
    return 1 if tracks.errors else 0


def _view(args: argparse.Namespace) -> int:
    """The live map's server in playback mode, in this process's place (replay flies nothing and
    imports no adapter): it prints the page's URL and serves until Ctrl-C or SIGTERM.

    Exec, not a child: a supervisor's SIGTERM goes to this pid, and a parent that died of it
    left its server child serving on (one per CI run, from the playback test)."""
    command = [sys.executable, "-m", "companion.adapters.view_server"]
    command += ["--run-dir", str(args.run_dir), "--port", str(args.port)]
    sys.stdout.flush()
    sys.stderr.flush()
    os.execv(sys.executable, command)


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    commands = {"play": _play, "replay": _replay, "plot": _plot, "view": _view}
    try:
        return commands[args.command](args)
    except (RunFolderError, PlaybackError, ConfigError, ValueError, OSError) as exc:
        print(f"uavtrack {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
