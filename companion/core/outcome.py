"""How a chase ended: the one outcome type of live runs, the lockstep world and ``result.json``."""

from __future__ import annotations

from enum import StrEnum


class Outcome(StrEnum):
    """The end of a run; the values are the strings ``result.json`` carries.

    ``CAUGHT``, ``ESCAPED`` and ``TIMEOUT`` end a chase that was flown; ``ABORTED`` ends one that
    could not be (a vehicle or link lost, the operator interrupting). The simulated world only
    ever reports the first three.
    """

    CAUGHT = "caught"
    ESCAPED = "escaped"
    TIMEOUT = "timeout"
    ABORTED = "aborted"
