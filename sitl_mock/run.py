"""``sitl-mock run MISSION.toml``: fly a whole multi-UAV mission as separate OS processes.

The SITL harness of DESIGN §2: an MQTT broker (embedded amqtt, or ``--broker``), ``sitl-mock
serve`` for the world and one mock autopilot per tracker, and one ``companion`` process per
tracker — all children, all on loopback, all stopped by the pids this command started. The run
folder gets the mock's truth, every companion's own folder (result, tlog, MQTT log), and a
``result.json`` + ``trajectories.png`` built from the truth alone, so the run can be judged
without trusting the trackers.

This module starts companions and the broker as commands (``python -m companion``); it does not
import them: the mock and the companion share nothing but MAVLink, MQTT and the mission file.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import subprocess
import sys
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import numpy as np

from companion.core.distance import clairvoyant_bound_steps
from companion.core.grid import Grid
from companion.core.mission import ConfigError, Mission, load_mission, resolve_mission_path
from companion.core.result import Outcome, RunResult, UavResult, track_length_cells
from companion.core.signing import load_key_file
from companion.processes import (
    SERVE_READY_PREFIX,
    BrokerChild,
    ChildFailed,
    free_udp_range,
    read_ready_line,
    stop,
)

#: How long companions may take beyond the mission's simulated duration (take-off, landing).
_SLACK_S = 60.0
#: How long each child has after SIGTERM before SIGKILL.
_STOP_GRACE_S = 3.0
#: How long ``sitl-mock serve`` may take to print its start line.
_START_TIMEOUT_S = 30.0


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``run`` subcommand."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "run",
        help="fly a mission with a broker, the mock and one companion process per tracker",
        description=__doc__.split("\n\n")[1] if __doc__ else None,
    )
    parser.add_argument("mission", type=Path, help="mission TOML file, or a bundled name")
    parser.add_argument("--speed", type=float, default=5.0, help="simulation speed factor K")
    parser.add_argument("--broker", help="use this broker (mqtt://host:port), else start amqtt")
    parser.add_argument("--flavour", choices=["px4", "ardupilot"], default="px4")
    parser.add_argument("--out", type=Path, help="run folder (default runs/<mission>-run-…)")
    parser.add_argument("--no-plot", action="store_true", help="skip trajectories.png")
    parser.add_argument(
        "--signing-key-file", type=Path, help="sign every MAVLink link with this key (see serve)"
    )
    parser.set_defaults(handler=run)
    return parser


def result_from_truth(mission: Mission, mock_dir: Path) -> RunResult:
    """The run's result.json, from the mock's truth log alone (mode ``live``)."""
    lines = [json.loads(x) for x in (mock_dir / "truth.jsonl").read_text().splitlines() if x]
    snapshots = [x for x in lines if x.get("type") == "snapshot"]
    summary: dict[str, Any] = next((x for x in reversed(lines) if x.get("type") == "summary"), {})
    if not snapshots:
        raise RuntimeError(f"{mock_dir / 'truth.jsonl'} holds no world snapshot: nobody took off")
    sysids = sorted(int(s) for s in snapshots[0]["vehicles"])
    target_track = [(s["target"]["x"], s["target"]["y"]) for s in snapshots]
    tracks = {
        s: [(v["vehicles"][str(s)]["x"], v["vehicles"][str(s)]["y"]) for v in snapshots]
        for s in sysids
    }
    events = summary.get("events", [])
    caught = next((e for e in events if e["kind"] == "caught"), None)
    outcomes: dict[str, Outcome] = {"caught": "caught", "escaped": "escaped", "timeout": "timeout"}
    outcome: Outcome = outcomes.get(str(summary.get("outcome")), "aborted")
    speed = mission.pursuers.speed_ratio * mission.target.speed_cells_per_step
    final = (
        0.0
        if caught
        else min(
            float(
                np.hypot(
                    tracks[s][-1][0] - target_track[-1][0], tracks[s][-1][1] - target_track[-1][1]
                )
            )
            for s in sysids
        )
    )
    with np.load(mock_dir / "world.npz") as world:
        grid = Grid.from_array(world["truth"])
    starts = {s: (int(tracks[s][0][0]), int(tracks[s][0][1])) for s in sysids}
    bound = clairvoyant_bound_steps(
        grid,
        starts,
        dict.fromkeys(sysids, speed),
        target_track,
        mission.mission.capture_radius_cells,
    )
    collisions = summary.get("vehicles", {})
    uavs = {
        str(s): UavResult(
            track=tracks[s],
            speed_cells_per_step=speed,
            path_length_cells=round(track_length_cells(tracks[s]), 4),
            collisions=int(collisions.get(str(s), {}).get("collisions", 0)),
        )
        for s in sysids
    }
    caught_step = int(caught["step"]) if caught else None
    return RunResult(
        mission=mission.mission.name,
        mode="live",
        method=mission.pursuers.method,
        vtbt=mission.pursuers.vtbt,
        seed=mission.mission.seed,
        outcome=outcome,
        steps=len(snapshots) - 1,
        caught_step=caught_step,
        caught_by=int(caught["sysid"]) if caught else None,
        final_distance_cells=round(final, 4),
        tick_s=mission.mission.tick_s,
        capture_radius_cells=mission.mission.capture_radius_cells,
        target_speed_cells_per_step=mission.target.speed_cells_per_step,
        target_track=target_track,
        uavs=uavs,
        clairvoyant_bound_steps=bound,
        efficiency=round(caught_step / bound, 4) if caught_step and bound else None,
        options={"source": "sitl-mock truth.jsonl"},
    )


def run(args: argparse.Namespace) -> int:
    """Run the ``run`` subcommand; returns 0 when the target was caught, 1 otherwise."""
    args.mission = resolve_mission_path(args.mission)  # the children get the same file
    mission = load_mission(args.mission)
    if args.signing_key_file is not None:
        load_key_file(args.signing_key_file)  # a bad key file stops us before any child starts
    if not 0 < args.speed <= 100:
        raise ConfigError("sitl-mock run", "--speed", f"must be in (0, 100], got {args.speed}")
    sysids = mission.pursuers.sysid_list()
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    out: Path = args.out or Path("runs") / f"{mission.mission.name}-run-{stamp}"
    out.mkdir(parents=True, exist_ok=True)
    py = sys.executable
    duration_s = mission.mission.max_steps * mission.mission.tick_s / args.speed + _SLACK_S
    with ExitStack() as stack:
        broker_url = args.broker
        if broker_url is None:
            broker = stack.enter_context(BrokerChild(stop_grace_s=_STOP_GRACE_S))
            broker_url = broker.url
            print(f"broker: embedded amqtt {broker_url} (pid {broker.pid})", file=sys.stderr)
        # vehicle S listens on base + S - 1: one range from the lowest sysid to the highest
        base = free_udp_range(max(sysids) - min(sysids) + 1) - min(sysids) + 1
        key_file = args.signing_key_file
        signing = ["--signing-key-file", str(key_file)] if key_file else []
        mock = subprocess.Popen(
            [
                py, "-m", "sitl_mock", "serve", str(args.mission), "--speed", f"{args.speed:g}",
                "--flavour", args.flavour, "--base-port", str(base), "--out", str(out / "mock"),
                "--grace-s", "60", *signing,
            ],
            stdout=subprocess.PIPE,
        )  # fmt: skip
        assert mock.stdout is not None
        # Exit stacks unwind last-in first-out: stop the mock before closing its pipe, or its
        # final report line would hit a closed pipe.
        stack.callback(mock.stdout.close)
        stack.callback(stop, mock, _STOP_GRACE_S)
        try:
            line = read_ready_line(
                mock, SERVE_READY_PREFIX, _START_TIMEOUT_S, name="sitl-mock serve"
            )
        except ChildFailed as exc:
            raise RuntimeError(f"{exc} (see its error above)") from None
        print(line, file=sys.stderr)
        companions: dict[int, subprocess.Popen[bytes]] = {}
        for s in sysids:
            cmd = [py, "-m", "companion", "--sysid", str(s), "--mission", str(args.mission)]
            cmd += ["--connect", f"udpin:127.0.0.1:{base + s - 1}", "--broker", broker_url]
            cmd += ["--speed", f"{args.speed:g}", "--out", str(out / f"uav{s}"), "--quiet"]
            cmd += signing
            log = stack.enter_context((out / f"companion-{s}.log").open("wb"))
            companions[s] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
            stack.callback(stop, companions[s], _STOP_GRACE_S)
        print(
            f"companions: {', '.join(f'{s} (pid {p.pid})' for s, p in companions.items())}",
            file=sys.stderr,
        )
        deadline = time.monotonic() + duration_s
        codes: dict[int, int | None] = {}
        for s, proc in companions.items():
            try:
                codes[s] = proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                codes[s] = None
    result = result_from_truth(mission, out / "mock")
    (out / "result.json").write_text(result.to_json() + "\n", encoding="utf-8")
    if not args.no_plot:
        import shutil

        from sitl_mock.plot import plot_run

        shutil.copy(out / "mock" / "world.npz", out / "world.npz")
        plot_run(out)
    when = f" at step {result.caught_step} by UAV {result.caught_by}" if result.caught_step else ""
    exits = ", ".join(f"{s}: {'timeout' if c is None else c}" for s, c in codes.items())
    print(f"{mission.mission.name}: {result.outcome}{when} (companion exits {exits})")
    print(f"run folder: {out}")
    return 0 if result.outcome == "caught" else 1
