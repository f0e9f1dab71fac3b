"""The ``companion`` command: fly one tracking UAV.

    companion --sysid 2 --mission mission_configs/three_areas.toml \\
        [--connect udpin:127.0.0.1:14541] [--broker mqtt://127.0.0.1:1883] [--speed 1]

    companion --sysid 2 --mock      # the demo: starts a broker and the mock autopilot itself

The demo's MAVLink link is signed with a fresh key per run (``<run folder>/mavlink.key``, mode
0600, handed to the mock); ``--insecure`` turns that off. Without ``--mock`` the link is signed
when ``--signing-key-file`` names the vehicle's key. Signed or not, the companion obeys only the
autopilot it heard first (its ids and, on UDP, its address).

Exit codes (``companion.exit_codes.ExitCode``): 0 caught, 1 escaped or timeout, 2 usage or
configuration error, 3 autopilot unreachable or link failure, 4 broker unreachable, 5 aborted
(mode taken away, link lost), 6 the vehicle's local origin unknown or the vehicle not at its
start, 130 interrupted (SIGINT/SIGTERM). Errors are one line on stderr,
never a traceback.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import datetime as dt
import importlib.util
import logging
import os
import signal
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from companion import exit_codes, view_options
from companion.adapters.broker import SIM_EXTRA_HINT
from companion.adapters.mavlink_link_silence import LINK_TIMEOUT_S
from companion.core.mission import ConfigError, Mission
from companion.core.mission_loader import (
    resolve_mission_path,
    validate_mission_file,
)
from companion.core.signing import load_key_file, write_new_key_file
from companion.exit_codes import EXIT_CODE_OF, ExitCode
from companion.mock_autopilot import MOCK_KEY_FILE, default_mock_mission, mock_autopilot
from companion.processes import (
    kill_pids,
)
from companion.terminal_progress import show_progress

if TYPE_CHECKING:
    from companion.adapters.fleet_keys import BusAuth


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (public so the README and tests can show its help)."""
    parser = argparse.ArgumentParser(
        prog="companion",
        description="Fly one tracking UAV of a uavtrack mission over MAVLink, with peers on MQTT.",
        epilog=exit_codes.help_text(),
    )
    parser.add_argument("--sysid", type=int, required=True, help="the vehicle's MAVLink sysid")
    parser.add_argument(
        "--mission", type=Path, help="mission TOML (default with --mock: open_field)"
    )
    parser.add_argument(
        "--connect",
        help="autopilot URL as pymavlink/MAVProxy (udp:H:P, udpin:, udpout:, tcp:, tcpin:,"
        " serial:DEV:BAUD, DEV,BAUD) or MAVSDK (udp://:P, udpin://, udpout://, tcp://, tcpin://,"
        " tcpout://, serial://DEV:BAUD) spell it (default udpin:127.0.0.1:<14540+S-1>)",
    )
    parser.add_argument("--broker", help="MQTT broker mqtt://host:port (default 127.0.0.1:1883)")
    parser.add_argument("--username", default=os.environ.get("UAVTRACK_MQTT_USERNAME"))
    parser.add_argument(
        "--password",
        default=os.environ.get("UAVTRACK_MQTT_PASSWORD"),
        help="broker password (prefer the UAVTRACK_MQTT_PASSWORD environment variable)",
    )
    parser.add_argument("--speed", type=float, default=1.0, help="simulation speed factor K")
    parser.add_argument(
        "--signing-key-file",
        type=Path,
        help="MAVLink 2 signing: a file holding the 32-byte key as 64 hex digits, or a passphrase"
        " (key = its SHA-256, as MAVProxy's 'signing setup'); unsigned packets are then dropped."
        " With --mock a fresh key is made per run unless --insecure is given",
    )
    parser.add_argument(
        "--fleet-roster",
        type=Path,
        help="peer messages: the fleet's roster (every tracker's Ed25519 public key, by sysid)",
    )
    parser.add_argument(
        "--key-file",
        type=Path,
        help="peer messages: this tracker's Ed25519 private key (PKCS#8 PEM, mode 0600)",
    )
    parser.add_argument(
        "--insecure",
        action="store_true",
        help="no authentication (a closed bench only): peer messages unsigned and unchecked, and"
        " with --mock no MAVLink signing key is made (the link is still locked onto the first"
        " autopilot heard). By default --mock makes the run's keys",
    )
    parser.add_argument("--out", type=Path, help="run folder (default runs/<mission>-live-…)")
    parser.add_argument(
        "--log-level", default="WARNING", choices=["DEBUG", "INFO", "WARNING", "ERROR"]
    )
    parser.add_argument(
        "--mock",
        action="store_true",
        help="start an embedded broker and `sitl-mock serve` as child processes (the demo)",
    )
    parser.add_argument(
        "--flavour", choices=["px4", "ardupilot"], default="px4", help="mock flavour (--mock)"
    )
    parser.add_argument("--autopilot-timeout", type=float, default=15.0, metavar="S")
    parser.add_argument("--broker-timeout", type=float, default=10.0, metavar="S")
    parser.add_argument(
        "--link-loss-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="mid-chase, how long to hold and wait for a lost autopilot link to come back",
    )
    parser.add_argument(
        "--link-timeout-s",
        type=float,
        default=LINK_TIMEOUT_S,
        metavar="S",
        help="autopilot silence that flags its link as lost (the vehicle's, i.e. simulated, s)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    view_options.add_arguments(parser)
    return parser


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ImportError:  # a finder may refuse the name outright
        return False


def _check_optional_dependencies(
    args: argparse.Namespace, mission_path: Path, mission: Mission
) -> None:
    """Fail before any child starts when this run needs what the ``sim`` extra installs."""
    if args.mock and args.broker is None and not _installed("amqtt"):
        raise ConfigError(
            "companion", "--mock", f"the embedded MQTT broker needs amqtt: {SIM_EXTRA_HINT}"
        )
    if mission.pursuers.assignment == "hungarian" and not _installed("scipy"):
        raise ConfigError(
            str(mission_path),
            "pursuers.assignment",
            f"'hungarian' needs scipy: {SIM_EXTRA_HINT}",
        )


async def _run(args: argparse.Namespace, stop: asyncio.Event | None = None) -> int:
    mission_path: Path | None = args.mission
    if mission_path is None:
        if not args.mock:
            raise ConfigError("companion", "--mission", "required (or use --mock for the demo)")
        mission_path = default_mock_mission(args.sysid)
    mission_path = resolve_mission_path(mission_path)
    # Validation first, before the heavy imports: a bad file fails in well under a second.
    sysid: int = args.sysid
    mission = validate_mission_file(mission_path, sysid=sysid)
    if not (args.speed > 0 and args.speed <= 100):
        raise ConfigError("companion", "--speed", f"must be in (0, 100], got {args.speed}")
    if not (0 < args.link_timeout_s < 60):
        raise ConfigError(
            "companion", "--link-timeout-s", f"must be in (0, 60), got {args.link_timeout_s}"
        )
    _check_optional_dependencies(args, mission_path, mission)
    view_options.check(args)
    if args.insecure and args.signing_key_file is not None:
        raise ConfigError("companion", "--insecure", "contradicts --signing-key-file")
    signing_key = load_key_file(args.signing_key_file) if args.signing_key_file else None
    from companion.adapters.broker import EmbeddedBroker
    from companion.app import Companion, CompanionSettings

    out: Path = args.out or (
        Path("runs")
        / f"{mission.mission.name}-live-{dt.datetime.now().strftime('%Y%m%d-%H%M%S')}-uav{sysid}"
    )

    def progress(text: str) -> None:
        if not args.quiet:
            print(f"[uav {sysid}] {text}", file=sys.stderr, flush=True)

    async with contextlib.AsyncExitStack() as stack:
        # the demo's keys, made for this run, live as long as it (a run folder holds no key)
        keys: Path | None = None
        if args.mock and not args.insecure:
            made = tempfile.TemporaryDirectory(prefix="uavtrack-keys-")
            keys = Path(stack.enter_context(made))
        key_file: Path | None = args.signing_key_file
        if keys is not None and args.connect is None and key_file is None:
            key_file = keys / MOCK_KEY_FILE
            signing_key = write_new_key_file(key_file)
            progress("MAVLink link signed with a key made for this run")
        bus_auth = _bus_auth(args, sysid, keys, progress)
        broker_url = args.broker
        username, password = args.username, args.password
        if broker_url is None and args.mock:
            broker_auth = None
            if keys is not None:  # our own broker admits only us, with a password for this run
                from companion.adapters.broker_auth import fleet_username, make_broker_auth

                broker_auth = make_broker_auth(keys, [sysid])
                username, password = fleet_username(sysid), broker_auth.passwords[sysid]
            broker = await stack.enter_async_context(
                EmbeddedBroker(auth=broker_auth, websocket=args.view)
            )
            broker_url = broker.url
            if broker.pid is not None:
                _CHILD_PIDS.add(broker.pid)
            who = "password protected" if broker_auth else "anonymous"
            progress(f"embedded MQTT broker at {broker_url} ({who}, pid {broker.pid})")
            if broker.ws_url is not None:
                view = view_options.view_server_child(
                    mission_path, broker.ws_url, keys, args.view_port
                )
                url, view_pid = await stack.enter_async_context(view)
                _CHILD_PIDS.add(view_pid)
                print(f"[uav {sysid}] live map: {url}", file=sys.stderr, flush=True)
        connect = args.connect
        if connect is None and args.mock:
            connect, pid = await stack.enter_async_context(
                mock_autopilot(
                    mission_path,
                    sysid,
                    args.speed,
                    args.flavour,
                    out / "mock",
                    key_file,
                    view_options.serve_arguments(args),
                    child_pids=_CHILD_PIDS,
                )
            )
            progress(f"sitl-mock serve for {mission_path.name} ({args.flavour}, pid {pid})")
        settings = CompanionSettings(
            mission=mission,
            mission_text=mission_path.read_text(encoding="utf-8"),
            sysid=sysid,
            connect=connect or f"udpin:127.0.0.1:{14540 + sysid - 1}",
            broker_url=broker_url or "mqtt://127.0.0.1:1883",
            out_dir=out,
            speed=args.speed,
            username=username,
            password=password,
            autopilot_timeout_s=args.autopilot_timeout,
            broker_timeout_s=args.broker_timeout,
            link_loss_timeout_s=args.link_loss_timeout,
            link_timeout_s=args.link_timeout_s,
            progress=progress,
            stop=stop,
            signing_key=signing_key,
            bus_auth=bus_auth,
        )
        async with asyncio.TaskGroup() as tasks:
            companion, shown = Companion(settings), None
            if not args.quiet:
                traffic_log = companion.run_files()[1]
                shown = tasks.create_task(show_progress(traffic_log, sysid, sys.stderr))
            flight = await companion.run()
            if shown is not None:
                shown.cancel()
    when = f" at step {flight.caught_step} by UAV {flight.caught_by}" if flight.caught_step else ""
    print(f"{mission.mission.name}: {flight.outcome.value}{when} (steps {flight.steps})")
    print(f"run folder: {out}")
    return EXIT_CODE_OF[flight.outcome]


def _bus_auth(
    args: argparse.Namespace,
    sysid: int,
    keys: Path | None,
    progress: Callable[[str], None],
) -> BusAuth:
    """The peer bus's keys: the given files, or with --mock a fleet of one made for this run
    (in a temporary folder: a run folder never holds a private key)."""
    from companion.adapters.fleet_keys import generate_fleet_keys, load_bus_auth

    roster, key = args.fleet_roster, args.key_file
    if keys is not None and roster is None and key is None:
        made = generate_fleet_keys(keys, [sysid])
        roster, key = made.roster, made.keys[sysid]
        progress("peer messages signed with keys made for this run")
    return load_bus_auth(sysid, roster, key, args.insecure)


#: After SIGINT/SIGTERM the companion has this long to hold, say offline and stop its
#: children; past it the children are killed and the process exits regardless.
SHUTDOWN_DEADLINE_S = 2.5

#: Child processes this command started (the last-resort exit kills them first).
_CHILD_PIDS: set[int] = set()


async def _main_async(args: argparse.Namespace) -> int:
    task = asyncio.current_task()
    assert task is not None
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()

    def on_signal() -> None:
        if stop.is_set():
            return
        # One cancel unwinds everything; the event covers the case where Python 3.11's
        # asyncio.wait_for (inside aiomqtt's publish) swallows that cancel: the tick loop sees
        # it on its next tick. The deadline is the last resort.
        stop.set()
        task.cancel()
        loop.call_later(SHUTDOWN_DEADLINE_S, _give_up)

    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, on_signal)
    try:
        return await _run(args, stop)
    except asyncio.CancelledError:
        print("interrupted", file=sys.stderr)
        return ExitCode.INTERRUPTED


def _give_up() -> None:
    kill_pids(_CHILD_PIDS)
    print("interrupted (shutdown deadline passed)", file=sys.stderr, flush=True)
    os._exit(ExitCode.INTERRUPTED)


def _leaf(exc: BaseException) -> BaseException:
    # TaskGroups wrap failures in exception groups; the user wants the first real cause.
    while isinstance(exc, BaseExceptionGroup) and exc.exceptions:
        exc = exc.exceptions[0]
    return exc


def explain(exc: BaseException) -> tuple[ExitCode, str]:
    """The exit code and the one-line message for an error that ended the run."""
    from companion.errors import (
        BusError,
        CommandRejected,
        FrameRefused,
        LinkError,
        LinkTimeout,
        WrongSysid,
    )

    exc = _leaf(exc)
    if isinstance(exc, ConfigError):
        return ExitCode.CONFIG, f"error: {exc}"
    if isinstance(exc, WrongSysid):
        return ExitCode.NO_AUTOPILOT, f"error: {exc}"
    if isinstance(exc, FrameRefused):
        return ExitCode.FRAME, f"error: refusing to fly: {exc}"
    if isinstance(exc, LinkTimeout):
        return ExitCode.NO_AUTOPILOT, f"error: autopilot unreachable: {exc}"
    if isinstance(exc, LinkError):
        return ExitCode.NO_AUTOPILOT, f"error: autopilot link: {exc}"
    if isinstance(exc, BusError):
        return ExitCode.NO_BROKER, f"error: broker unreachable: {exc}"
    if isinstance(exc, CommandRejected):
        return ExitCode.ABORTED, f"error: the autopilot refused a command: {exc}"
    if isinstance(exc, TimeoutError):
        return ExitCode.ABORTED, "error: the vehicle did not do what was asked in time (timeout)"
    return ExitCode.ABORTED, f"error: {type(exc).__name__}: {exc}"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``companion`` console script."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=getattr(logging, args.log_level), format="%(levelname)s %(name)s: %(message)s"
    )
    try:
        return asyncio.run(_main_async(args))
    except Exception as exc:
        code, message = explain(exc)
        if args.log_level == "DEBUG":
            logging.getLogger("companion").exception("run failed")
        print(message, file=sys.stderr)
        return code
