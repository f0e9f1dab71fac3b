"""What a decision replay found: the first divergence, the input checks, one report per tracker.

``replay.decisions`` fills a ``ReplayReport`` per companion; ``uavtrack replay`` prints its
``text()`` and writes its ``to_json()``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["Divergence", "InputCheck", "ReplayReport"]


@dataclass(frozen=True)
class Divergence:
    """The first replayed decision that differs from the recorded one."""

    tick: int
    step: int
    field: str
    recorded: Any
    replayed: Any
    inputs: Mapping[str, Any]

    def text(self) -> str:
        return (
            f"first divergence at tick {self.tick} (step {self.step}), field {self.field}: "
            f"recorded {json.dumps(self.recorded)}, replayed {json.dumps(self.replayed)}\n"
            f"  inputs at that tick: {json.dumps(self.inputs)}"
        )


@dataclass
class InputCheck:
    """One check of the decision log against the raw logs."""

    name: str
    checked: int = 0
    mismatches: int = 0
    first: str | None = None

    def miss(self, what: str) -> None:
        self.mismatches += 1
        if self.first is None:
            self.first = what

    def text(self) -> str:
        verdict = (
            "ok" if self.mismatches == 0 else f"{self.mismatches} MISMATCHES, first: {self.first}"
        )
        return f"  {self.name}: {self.checked} checked, {verdict}"


@dataclass
class ReplayReport:
    """The replay of one companion's decisions."""

    sysid: int
    ticks: int = 0
    divergence: Divergence | None = None
    diverged_ticks: int = 0
    checks: list[InputCheck] = field(default_factory=list)
    messages: int = 0
    seconds: float = 0.0
    tlog_error: str | None = None

    @property
    def identical(self) -> bool:
        return self.divergence is None and all(c.mismatches == 0 for c in self.checks)

    def to_json(self) -> dict[str, Any]:
        d = self.divergence
        return {
            "sysid": self.sysid,
            "ticks": self.ticks,
            "identical": self.identical,
            "first_divergence": None
            if d is None
            else {
                "tick": d.tick,
                "step": d.step,
                "field": d.field,
                "recorded": d.recorded,
                "replayed": d.replayed,
                "inputs": d.inputs,
            },
            "diverged_ticks": self.diverged_ticks,
            "input_checks": [
                {"name": c.name, "checked": c.checked, "mismatches": c.mismatches, "first": c.first}
                for c in self.checks
            ],
            "messages": self.messages,
            "seconds": self.seconds,
            "tlog_error": self.tlog_error,
        }

    def text(self) -> str:
        head = f"uav {self.sysid}: {self.ticks} ticks replayed"
        if self.divergence is None:
            lines = [f"{head}: identical decisions"]
        else:
            lines = [f"{head}: {self.diverged_ticks} differ", self.divergence.text()]
        lines += [c.text() for c in self.checks]
        if self.tlog_error is not None:
            lines.append(f"  tlog: {self.tlog_error}")
        rate = self.messages / self.seconds if self.seconds > 0 else 0.0
        lines.append(f"  {self.messages} log messages in {self.seconds:.2f} s ({rate:.0f}/s)")
        return "\n".join(lines)
