"""The ``sitl-mock serve`` subcommand: its flags, and the run with its start and end lines."""

from __future__ import annotations

import argparse
import asyncio
import math
import sys
from pathlib import Path
from typing import Any

from companion.core.signing import load_key_file
from companion.mavlink_facts import Flavour
from sitl_mock.mav_numbers import MOCK_FLAVOURS
from sitl_mock.serve import (
    CHASE_START_ALTITUDE_FRACTION,
    COMPANION_BASE_PORT,
    DEFAULT_GRACE_S,
    DEFAULT_RATE_HZ,
    GCS_PORT,
    ServeConfig,
    serve,
)


def _positive_float(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text}")
    return value


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text}")
    return (name.strip().upper(), float(value))


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``serve`` subcommand."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "serve",
        help="run the world and one mock autopilot per tracker over MAVLink/UDP",
        description=(
            "Run the mission's world and target, and one PX4- or ArduPilot-flavoured mock "
            "autopilot per tracker sysid S, sending MAVLink 2 to 127.0.0.1:(BASE_PORT+S-1). "
            "The target starts moving when the first tracker reaches the mission altitude "
            "(see --target-starts). The bundled mission 'single' is one vehicle, sysid 1, at "
            "PX4 SITL's default home, sending to 14540 like a single PX4 SITL: MAVSDK's "
            "examples and other tools fly it with their port as written "
            "(udpin://0.0.0.0:14540), e.g. 'sitl-mock serve single' (the local NED frame starts "
            "at home, as on PX4 SITL)."
        ),
    )
    parser.add_argument("mission", type=Path, help="mission TOML file, or a bundled name")
    parser.add_argument(
        "--speed", type=_positive_float, default=1.0, help="simulated time per wall second"
    )
    parser.add_argument(
        "--flavour",
        choices=[f.value for f in MOCK_FLAVOURS],
        default="px4",
        help="autopilot flavour",
    )
    parser.add_argument(
        "--gcs",
        action="store_true",
        help=(
            f"also send every vehicle to the one GCS port (default {GCS_PORT}, as PX4 SITL "
            "does: QGroundControl and MAVProxy tell the vehicles apart by sysid)"
        ),
    )
    parser.add_argument(
        "--base-port", type=int, default=COMPANION_BASE_PORT, help="companion port of sysid 1"
    )
    parser.add_argument(
        "--gcs-port", type=int, default=GCS_PORT, help="the GCS port all vehicles send to"
    )
    parser.add_argument("--out", type=Path, help="run folder (default runs/<mission>-serve-<ts>)")
    parser.add_argument("--seed", type=int, help="override mission.seed")
    parser.add_argument(
        "--rate-hz",
        type=_positive_float,
        default=DEFAULT_RATE_HZ,
        help="world updates per simulated second",
    )
    parser.add_argument(
        "--grace-s",
        type=float,
        default=DEFAULT_GRACE_S,
        help="wall seconds to keep serving after the mission ends",
    )
    parser.add_argument(
        "--target-starts",
        choices=["altitude", "airborne", "immediately"],
        default="altitude",
        help=(
            "start the chase when the first tracker reaches "
            f"{CHASE_START_ALTITUDE_FRACTION:.0%}% of the mission altitude "
            "(default; the companion starts tracking there too), takes off, or at once"
        ),
    )
    parser.add_argument(
        "--param",
        type=_param,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override an autopilot parameter, e.g. COM_OF_LOSS_T=2 (repeatable)",
    )
    parser.add_argument(
        "--local-origin",
        choices=["corner", "home"],
        default="home",
        help=(
            "origin of LOCAL_POSITION_NED and of local setpoints: each vehicle's home, as on "
            "PX4 SITL (default; MAVSDK's offboard examples: set_position_ned(0, 0, -5) is 5 m "
            "above home), or the map's south-west corner"
        ),
    )
    parser.add_argument(
        "--signing-key-file",
        type=Path,
        help="MAVLink 2 signing key file (64 hex digits, or a passphrase); unsigned input is dropped",
    )
    parser.set_defaults(handler=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """The ``serve`` subcommand: 0 on a normal end or a signal, 2 on a config error."""
    config = ServeConfig(
        mission_path=args.mission,
        speed=args.speed,
        flavour=Flavour(args.flavour),
        gcs=args.gcs,
        base_port=args.base_port,
        gcs_port=args.gcs_port,
        out_dir=args.out,
        seed=args.seed,
        rate_hz=args.rate_hz,
        grace_s=args.grace_s,
        target_starts=args.target_starts,
        local_origin=args.local_origin,
        autopilot_params=tuple(args.param),
        signing_key=load_key_file(args.signing_key_file) if args.signing_key_file else None,
    )
    try:
        report = asyncio.run(serve(config, on_ready=lambda line: print(line, flush=True)))
    except OSError as exc:
        print(f"error: cannot open the vehicle sockets: {exc}", file=sys.stderr)
        return 1
    how = "stopped" if report.stopped_by_signal else "ended"
    print(
        f"sitl-mock serve: {how}: outcome {report.outcome or 'none'} at step {report.steps}, "
        f"{report.iterations / max(1e-9, report.wall_s):.0f} loop/s, run folder {report.out_dir}",
        flush=True,
    )
    return 0
