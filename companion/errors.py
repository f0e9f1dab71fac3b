"""The companion's exception tree, translated at the adapter edge.

::

    Exception
     ├── ValueError
     │    └── ConfigError            (source, key, reason)   bad mission/config/CLI value
     └── CompanionError                                     anything else the companion raises
          ├── LinkError                                     the MAVLink link failed
          │    ├── LinkTimeout      (operation, timeout_s)  no answer in time (e.g. COMMAND_ACK)
          │    │    └── WrongSysid  (sysid, heard, url)     only autopilots of other sysids heard
          │    └── LinkLost         (reason)                the autopilot went silent / socket died
          ├── CommandRejected      (command, result, reason) COMMAND_ACK with a non-ACCEPTED result
          ├── FrameRefused         (kind, detail)          origin unknown / not at the start
          ├── BusError                                      the MQTT bus or broker failed
          └── ProtocolError                                 a peer or autopilot broke the wire format

``ConfigError`` is the very class ``companion.core.mission`` raises, re-exported here: the pure
core cannot import this module, and one class (not a subclass) is the only way ``except
ConfigError`` catches both mission-file errors and the adapters' URL/argument errors. That is why
it hangs off ``ValueError`` rather than ``CompanionError``; catch ``COMPANION_ERRORS`` to get both.
Data lives in public attributes; adapters chain the third-party cause with ``raise ... from exc``.
"""

from __future__ import annotations

from companion.core.mission import ConfigError

__all__ = [
    "COMPANION_ERRORS",
    "BusError",
    "CommandRejected",
    "CompanionError",
    "ConfigError",
    "FrameRefused",
    "LinkError",
    "LinkLost",
    "LinkTaskFailed",
    "LinkTimeout",
    "ProtocolError",
    "WrongSysid",
]


class CompanionError(Exception):
    """Base class of every error the companion raises (except ``ConfigError``, see module)."""


class LinkError(CompanionError):
    """The MAVLink link to the autopilot failed."""


class LinkTimeout(LinkError):
    """An operation on the link got no answer in time.

    Attributes:
        operation: what timed out, e.g. ``"COMMAND_LONG 400"`` or ``"HEARTBEAT"``.
        timeout_s: the total time waited, seconds.
    """

    def __init__(self, operation: str, timeout_s: float) -> None:
        self.operation = operation
        self.timeout_s = timeout_s
        super().__init__(f"{operation}: no answer within {timeout_s:.3g} s")


class WrongSysid(LinkTimeout):
    """No HEARTBEAT from our autopilot in time, but autopilots of other sysids were heard.

    Attributes:
        sysid: the sysid we wait for.
        heard: the other autopilots' sysids, most heard first.
        url: where we listened.
    """

    def __init__(self, sysid: int, heard: list[int], url: str, timeout_s: float) -> None:
        super().__init__("HEARTBEAT", timeout_s)
        self.sysid = sysid
        self.heard = heard
        self.url = url
        names = ", ".join(str(s) for s in heard)
        self.args = (
            f"no autopilot with sysid {sysid} on {url}; heard sysid {names} — wrong --sysid?",
        )


class LinkLost(LinkError):
    """The autopilot stopped talking (heartbeat timeout) or the transport closed.

    Attributes:
        reason: what was seen, in words.
    """

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(reason)


class LinkTaskFailed(LinkError):
    """A background task of the link (heartbeat, watchdog, setpoint stream) crashed.

    The flight cannot go on without it: the link ends at once and everyone waiting on it gets
    this error.

    Attributes:
        task_name: which task, e.g. ``"heartbeat"`` or ``"setpoint streamer"``.
        cause: the exception it died of (also the ``__cause__``).
    """

    def __init__(self, task_name: str, cause: BaseException) -> None:
        self.task_name = task_name
        self.cause = cause
        super().__init__(f"link task {task_name!r} failed: {type(cause).__name__}: {cause}")


class CommandRejected(CompanionError):
    """The autopilot answered a command with a result other than MAV_RESULT_ACCEPTED.

    Attributes:
        command: the MAV_CMD id.
        result: the MAV_RESULT value from COMMAND_ACK.
        reason: the MAV_RESULT name (and any detail), in words.
    """

    def __init__(self, command: int, result: int, reason: str) -> None:
        self.command = command
        self.result = result
        self.reason = reason
        super().__init__(f"command {command} rejected: {reason} (MAV_RESULT {result})")


class FrameRefused(CompanionError):
    """The companion will not fly: the vehicle's local frame is unknown or contradictory, or
    the vehicle is not where the mission puts it (``companion.core.local_frame``).

    Attributes:
        kind: ``origin_unknown``, ``inconsistent`` or ``not_at_start``.
        detail: what was seen, in words.
    """

    def __init__(self, kind: str, detail: str) -> None:
        self.kind = kind
        self.detail = detail
        super().__init__(detail)


class BusError(CompanionError):
    """The MQTT bus (client or embedded broker) failed."""


class ProtocolError(CompanionError):
    """Bytes or a payload from a peer/autopilot did not follow the wire contract."""


#: Everything the companion raises on purpose, for a composition root's last-resort handler.
COMPANION_ERRORS: tuple[type[Exception], ...] = (CompanionError, ConfigError)
