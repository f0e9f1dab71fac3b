"""The report of ``sitl-mock check``: one line per check, and the tolerances the checks share."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

Status = Literal["PASS", "FAIL", "SKIP"]

#: Positions in result.json keep 4 decimals: comparisons with the truth allow this much.
TRUTH_TOLERANCE_CELLS = 1e-3
#: How far a companion's step count may lie from the truth's: both count steps on the
#: autopilot's (simulated) clock, from starts that differ by the join's precision, and the
#: world counts a capture in the step it completes (docs/run-folders.md).
LIVE_STEP_TOLERANCE = 1
#: How many steps after the truth's a companion may record the capture: it declares one a
#: margin (0.3 cells) inside the radius, from a view up to a message old, so where the world
#: caught at the radius's edge it flies on until it is sure, and near the target the separation
#: guard can hold it for a second tracker closing on the same point (a loaded run: the world
#: caught at step 26 with the catcher 1.0 cells off, the catcher held 0.73 off, sure at 28).
LIVE_LATE_CAPTURE_STEPS = 3


@dataclass(frozen=True)
class Check:
    """One line of the report."""

    name: str
    status: Status
    reason: str

    def line(self) -> str:
        return f"{self.status} {self.name}: {self.reason}"


@dataclass
class Report:
    """The checks of one folder, in the order they ran."""

    checks: list[Check] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(c.status != "FAIL" for c in self.checks)

    def verdict(self, name: str, problems: Sequence[str], ok: str) -> bool:
        """PASS with ``ok`` when there are no problems, else FAIL with the first few."""
        if not problems:
            self.checks.append(Check(name, "PASS", ok))
            return True
        more = f" (and {len(problems) - 3} more)" if len(problems) > 3 else ""
        self.checks.append(Check(name, "FAIL", "; ".join(problems[:3]) + more))
        return False

    def skip(self, name: str, reason: str) -> None:
        self.checks.append(Check(name, "SKIP", reason))
