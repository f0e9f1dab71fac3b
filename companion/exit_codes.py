"""The exit codes of the ``companion`` command, as the README's "Exit codes" table lists them."""

from __future__ import annotations

from enum import IntEnum

from companion.core.outcome import Outcome


class ExitCode(IntEnum):
    """What the ``companion`` process's exit status means."""

    CAUGHT = 0
    NOT_CAUGHT = 1  # the target escaped, or max_steps passed
    CONFIG = 2  # usage or configuration error
    NO_AUTOPILOT = 3  # no HEARTBEAT in time, or the link failed
    NO_BROKER = 4  # no MQTT session in time, or the broker refused the credentials
    ABORTED = 5  # mode taken away, disarmed in flight, link lost, a command refused
    FRAME = 6  # the vehicle's local origin unknown or contradictory, or not at its start
    INTERRUPTED = 130  # SIGINT/SIGTERM (128 + SIGINT, the shell's convention)


#: The exit code of a flight that ran to its end, by outcome.
EXIT_CODE_OF: dict[Outcome, ExitCode] = {
    Outcome.CAUGHT: ExitCode.CAUGHT,
    Outcome.ESCAPED: ExitCode.NOT_CAUGHT,
    Outcome.TIMEOUT: ExitCode.NOT_CAUGHT,
    Outcome.ABORTED: ExitCode.ABORTED,
}

#: A few words per code, for ``--help``.
SHORT_MEANING: dict[ExitCode, str] = {
    ExitCode.CAUGHT: "caught",
    ExitCode.NOT_CAUGHT: "escaped/timeout",
    ExitCode.CONFIG: "config error",
    ExitCode.NO_AUTOPILOT: "autopilot unreachable",
    ExitCode.NO_BROKER: "broker unreachable",
    ExitCode.ABORTED: "aborted",
    ExitCode.FRAME: "frame unknown/not at start",
    ExitCode.INTERRUPTED: "interrupted",
}


def help_text() -> str:
    """``exit codes: 0 caught, 1 escaped/timeout, …`` for an argument parser's epilog."""
    return "exit codes: " + ", ".join(f"{code.value} {SHORT_MEANING[code]}" for code in ExitCode)
