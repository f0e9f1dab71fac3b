"""The ``sitl-mock`` command: one subcommand per module.

Each module in ``SUBCOMMAND_MODULES`` exposes ``add_parser(subparsers) -> ArgumentParser``, which
registers its subcommand and sets ``handler`` (``Namespace -> int`` exit code) as a parser default.
Adding a subcommand (``sim``, ``run``, ``sweep``, ...) is one line in that tuple.

Exit codes: 0 success, 1 runtime failure, 2 usage or configuration error (a ``ConfigError`` is
printed as one ``error: <message>`` line, without a traceback).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from companion.core.mission import ConfigError

#: Modules that register a subcommand, in the order ``--help`` lists them. A module that does
#: not exist (yet) is skipped, so a subcommand can be listed before its module lands; an import
#: error *inside* a module is not hidden.
SUBCOMMAND_MODULES: tuple[str, ...] = (
    "sitl_mock.run",
    "sitl_mock.serve_cli",
    "sitl_mock.sim",
    "sitl_mock.check",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sitl-mock",
        description="The uavtrack simulated world: grid-based mock PX4/ArduPilot autopilots.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue
            raise
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code: int = args.handler(args)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return code
