"""The exit codes of the ``companion`` command, as the README's "Exit codes" table lists them."""

from __future__ import annotations

from enum import IntEnum


class ExitCode(IntEnum):
    """What the ``companion`` process's exit status means."""

    CAUGHT = 0
    NOT_CAUGHT = 1  # the target escaped, or max_steps passed
    CONFIG = 2  # usage or configuration error
    NO_AUTOPILOT = 3  # no HEARTBEAT in time, or the link failed
    NO_BROKER = 4  # no MQTT session in time, or the broker refused the credentials
    ABORTED = 5  # mode taken away, disarmed in flight, link lost, a command refused
    INTERRUPTED = 130  # SIGINT/SIGTERM (128 + SIGINT, the shell's convention)


EXIT_CAUGHT = ExitCode.CAUGHT
EXIT_NOT_CAUGHT = ExitCode.NOT_CAUGHT
EXIT_CONFIG = ExitCode.CONFIG
EXIT_NO_AUTOPILOT = ExitCode.NO_AUTOPILOT
EXIT_NO_BROKER = ExitCode.NO_BROKER
EXIT_ABORTED = ExitCode.ABORTED
EXIT_INTERRUPTED = ExitCode.INTERRUPTED

#: A few words per code, for ``--help``.
SHORT_MEANING: dict[ExitCode, str] = {
    ExitCode.CAUGHT: "caught",
    ExitCode.NOT_CAUGHT: "escaped/timeout",
    ExitCode.CONFIG: "config error",
    ExitCode.NO_AUTOPILOT: "autopilot unreachable",
    ExitCode.NO_BROKER: "broker unreachable",
    ExitCode.ABORTED: "aborted",
    ExitCode.INTERRUPTED: "interrupted",
}


def help_text() -> str:
    """``exit codes: 0 caught, 1 escaped/timeout, …`` for an argument parser's epilog."""
    return "exit codes: " + ", ".join(f"{code.value} {SHORT_MEANING[code]}" for code in ExitCode)
