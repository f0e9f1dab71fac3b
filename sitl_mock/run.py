"""``sitl-mock run MISSION.toml``: fly a whole multi-UAV mission as separate OS processes.

The SITL harness: an MQTT broker (embedded amqtt, or ``--broker``), ``sitl-mock
serve`` for the world and one mock autopilot per tracker, and one ``companion`` process per
tracker — all children, all on loopback, all stopped by the pids this command started. The run
folder gets the mock's truth, every companion's own folder (result, tlog, MQTT log), and a
``result.json`` + ``trajectories.png`` whose tracks, outcome and capture come from the truth
alone, so the run can be judged without trusting the trackers; what only a companion knows (its
planner ticks, roles and virtual targets followed) is taken from its own ``result.json``. The
folder's files: docs/run-folders.md; ``sitl-mock check`` validates it.

Every MAVLink link of the run is signed: with ``--signing-key-file``'s key, else with a fresh
random key made for this run that the mock and every companion get; every peer message is
signed with the fleet's Ed25519 keys made for this run. The keys live in a temporary folder for
as long as the run (a run folder never holds a key); ``--insecure`` runs unsigned and
unauthenticated (and is passed on to the companions).

This module starts companions and the broker as commands (``python -m companion``); it does not
import them: the mock and the companion share nothing but MAVLink, MQTT and the mission file.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from companion.core.mission import ConfigError
from companion.core.mission_loader import load_mission, resolve_mission_path
from companion.core.result import RunTimings
from companion.core.signing import load_key_file, write_new_key_file
from companion.processes import (
    SERVE_READY_PREFIX,
    BrokerChild,
    ChildFailed,
    free_udp_range,
    read_ready_line,
    stop,
)
from sitl_mock import netns
from sitl_mock.harness_result import load_companion_results, result_from_truth
from sitl_mock.live_view import add_arguments as add_view_arguments
from sitl_mock.live_view import serve_arguments, view_child
from sitl_mock.progress import FleetProgress

#: How long companions may take beyond the mission's simulated duration (take-off, landing).
_SLACK_S = 60.0
#: How long each child has after SIGTERM before SIGKILL.
_STOP_GRACE_S = 3.0
#: How long ``sitl-mock serve`` may take to print its start line.
_START_TIMEOUT_S = 30.0
#: The run's fresh MAVLink signing key, beside the peer keys in a temporary folder that lives
#: as long as the run (unless --signing-key-file/--insecure): a run folder never holds a key.
RUN_KEY_FILE = "mavlink.key"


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
    parser.add_argument(
        "--broker-passwords",
        type=Path,
        help='with --broker: JSON {"<sysid>": "<password>"}; tracker S logs in as user uav<S>'
        " (the users of docs/mosquitto/)",
    )
    parser.add_argument("--flavour", choices=["px4", "ardupilot"], default="px4")
    parser.add_argument("--out", type=Path, help="run folder (default runs/<mission>-run-…)")
    parser.add_argument("--no-plot", action="store_true", help="skip trajectories.png")
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="passed on to sitl-mock serve: override an autopilot parameter (repeatable)",
    )
    parser.add_argument(
        "--signing-key-file",
        type=Path,
        help="sign every MAVLink link with this key (see serve); default: a fresh key per run",
    )
    parser.add_argument(
        "--insecure",
        action="store_true",
        help="no authentication: unsigned MAVLink links and peer messages (the companions get"
        " --insecure too); by default the harness makes the run's keys",
    )
    add_view_arguments(parser)
    parser.add_argument(
        "--tracker-broker",
        action="append",
        default=[],
        metavar="S=URL",
        help="tracker S connects to this broker instead (e.g. the other site of a bridge)",
    )
    netns.add_arguments(parser)
    parser.set_defaults(handler=run)
    return parser


def _peer_keys(folder: Path | None, sysids: Sequence[int]) -> dict[int, list[str]]:
    """Each companion's peer-message key arguments: a fleet's keys made for this run in
    ``folder``, or ``--insecure`` without one."""
    if folder is None:
        return {s: ["--insecure"] for s in sysids}
    made = subprocess.run(
        [sys.executable, "-m", "companion.adapters.fleet_keys", str(folder), *map(str, sysids)],
        capture_output=True,
        text=True,
        check=False,
    )
    if made.returncode != 0:
        raise RuntimeError(f"could not make the fleet's keys: {made.stderr.strip()}")
    roster = str(folder / "roster.toml")
    return {
        s: ["--fleet-roster", roster, "--key-file", str(folder / f"uav{s}.key")] for s in sysids
    }


def _given_broker_users(
    path: Path | None, broker: str | None, sysids: Sequence[int]
) -> dict[int, str] | None:
    """``--broker-passwords``: every tracker's password on the given broker."""
    if path is None:
        return None
    if broker is None:
        raise ConfigError("sitl-mock run", "--broker-passwords", "needs --broker")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        users = {int(s): p for s, p in data.items() if isinstance(p, str)}
    except (OSError, ValueError, AttributeError) as exc:
        raise ConfigError(str(path), "", f"not a JSON table of sysid -> password: {exc}") from None
    missing = [s for s in sysids if s not in users]
    if missing:
        raise ConfigError(str(path), str(missing[0]), "no password for this tracker")
    return users


def _broker_users(folder: Path, sysids: Sequence[int]) -> dict[int, str]:
    """Make the embedded broker's users for this run in ``folder``: each tracker's password.

    ``companion.adapters.broker_auth`` writes the password file, the ACL and the plain
    passwords (``broker-passwords.json``) there; a child, as for the keys: sitl_mock uses
    nothing of the companion's adapters.
    """
    made = subprocess.run(
        [sys.executable, "-m", "companion.adapters.broker_auth", str(folder), *map(str, sysids)],
        capture_output=True,
        text=True,
        check=False,
    )
    if made.returncode != 0:
        raise RuntimeError(f"could not make the broker's users: {made.stderr.strip()}")
    data = json.loads((folder / "broker-passwords.json").read_text(encoding="utf-8"))
    return {int(s): str(p) for s, p in data.items()}


def _tracker_brokers(given: Sequence[str]) -> list[tuple[int, str]]:
    """``--tracker-broker S=URL`` pairs."""
    pairs = []
    for text in given:
        sysid, sep, url = text.partition("=")
        if not sep or not sysid.strip().isdigit() or not url:
            raise ConfigError("sitl-mock run", "--tracker-broker", f"expected S=URL, got {text}")
        pairs.append((int(sysid), url))
    return pairs


def run(args: argparse.Namespace) -> int:
    """Run the ``run`` subcommand; returns 0 when the target was caught, 1 otherwise."""
    args.mission = resolve_mission_path(args.mission)  # the children get the same file
    mission = load_mission(args.mission)
    if args.insecure and args.signing_key_file is not None:
        raise ConfigError("sitl-mock run", "--insecure", "contradicts --signing-key-file")
    if args.signing_key_file is not None:
        load_key_file(args.signing_key_file)  # a bad key file stops us before any child starts
    if not 0 < args.speed <= 100:
        raise ConfigError("sitl-mock run", "--speed", f"must be in (0, 100], got {args.speed}")
    sysids = mission.pursuers.sysid_list()
    given_users = _given_broker_users(args.broker_passwords, args.broker, sysids)
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    out: Path = args.out or Path("runs") / f"{mission.mission.name}-run-{stamp}"
    out.mkdir(parents=True, exist_ok=True)
    py = sys.executable
    wall_start = time.perf_counter()
    duration_s = mission.mission.max_steps * mission.mission.tick_s / args.speed + _SLACK_S
    fleet = netns.fleet_from_args(args, sysids, out)
    own_broker = dict(_tracker_brokers(args.tracker_broker))
    with ExitStack() as stack:
        if fleet is not None:
            stack.enter_context(fleet)
        keys: Path | None = None
        if not args.insecure:
            keys = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="uavtrack-keys-")))
        broker_url = args.broker
        broker_users = given_users
        if fleet is not None:
            if broker_url is None and keys is not None:
                broker_users = _broker_users(keys, sysids)
            where = fleet.start_broker(
                broker_url,
                None if keys is None or broker_url else keys / "broker-passwd",
                None if keys is None or broker_url else keys / "broker-acl.json",
            )
            print(f"broker: {where}", file=sys.stderr)
        elif broker_url is None:
            if keys is not None:
                broker_users = _broker_users(keys, sysids)
            broker = stack.enter_context(
                BrokerChild(
                    stop_grace_s=_STOP_GRACE_S,
                    password_file=None if keys is None else keys / "broker-passwd",
                    acl_file=None if keys is None else keys / "broker-acl.json",
                    websocket=not args.no_view,
                )
            )
            broker_url = broker.url
            who = "fleet users only" if broker_users else "anonymous"
            print(f"broker: embedded amqtt {broker_url} ({who}, pid {broker.pid})", file=sys.stderr)
            if broker.ws_url is not None:
                url = stack.enter_context(
                    view_child(args.mission, broker.ws_url, keys, args.view_port)
                )
                print(f"live map: {url}", file=sys.stderr, flush=True)
        elif not args.no_view:
            print("live map: off (it reaches the embedded broker only)", file=sys.stderr)
        # vehicle S listens on base + S - 1: one range from the lowest sysid to the highest
        base = free_udp_range(max(sysids) - min(sysids) + 1) - min(sysids) + 1
        key_file: Path | None = args.signing_key_file
        if key_file is None and keys is not None:
            key_file = keys / RUN_KEY_FILE
            write_new_key_file(key_file)
        signing = ["--signing-key-file", str(key_file)] if key_file else []
        print(f"mavlink: {f'signed ({key_file})' if key_file else 'unsigned'}", file=sys.stderr)
        if fleet is not None:
            print(fleet.start_links(base), file=sys.stderr)
        mock = subprocess.Popen(
            [
                py, "-m", "sitl_mock", "serve", str(args.mission), "--speed", f"{args.speed:g}",
                "--flavour", args.flavour, "--base-port", str(base), "--out", str(out / "mock"),
                "--grace-s", "60", *signing, *(f"--param={p}" for p in args.param),
                *serve_arguments(args),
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
        peer_auth = _peer_keys(keys, sysids)
        companions: dict[int, subprocess.Popen[bytes]] = {}
        for s in sysids:
            cmd = [py, "-m", "companion", "--sysid", str(s), "--mission", str(args.mission)]
            connect, url = f"udpin:127.0.0.1:{base + s - 1}", own_broker.get(s, broker_url)
            if fleet is not None:
                connect, url = fleet.connect_url(s, base + s - 1), fleet.broker_url(s)
            cmd += ["--connect", connect, "--broker", str(url)]
            cmd += ["--speed", f"{args.speed:g}", "--out", str(out / f"uav{s}"), "--quiet"]
            cmd += signing + peer_auth[s]
            env = None
            if broker_users is not None:  # the password in the environment: ps shows argv
                cmd += ["--username", f"uav{s}"]
                env = {**os.environ, "UAVTRACK_MQTT_PASSWORD": broker_users[s]}
            log = stack.enter_context((out / f"companion-{s}.log").open("wb"))
            if fleet is not None:
                cmd = fleet.command(s, cmd)
            companions[s] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
            stack.callback(stop, companions[s], _STOP_GRACE_S)
        print(
            f"companions: {', '.join(f'{s} (pid {p.pid})' for s, p in companions.items())}",
            file=sys.stderr,
        )
        deadline = time.monotonic() + duration_s
        codes: dict[int, int | None] = {}
        with FleetProgress(out, sysids, sys.stderr):
            for s, proc in companions.items():
                try:
                    codes[s] = proc.wait(max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    codes[s] = None
    result = result_from_truth(mission, out / "mock", load_companion_results(out, sysids))
    (out / "result.json").write_text(result.to_json() + "\n", encoding="utf-8")
    timings = RunTimings(wall_time_s=round(time.perf_counter() - wall_start, 3))
    (out / "timings.json").write_text(timings.to_json() + "\n", encoding="utf-8")
    shutil.copy(out / "mock" / "world.npz", out / "world.npz")
    if not args.no_plot:
        from sitl_mock.plot import plot_run

        plot_run(out, cell_m=mission.map.cell_m)
    when = f" at step {result.caught_step} by UAV {result.caught_by}" if result.caught_step else ""
    exits = ", ".join(f"{s}: {'timeout' if c is None else c}" for s, c in codes.items())
    print(f"{mission.mission.name}: {result.outcome}{when} (companion exits {exits})")
    print(f"run folder: {out}")
    return 0 if result.outcome == "caught" else 1
