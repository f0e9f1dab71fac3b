"""Markdown tables and number formats of the paper reproduction's generated report."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from paper_pairs import Row, catch_rate
from paper_stats import PairedTest


@dataclass
class Table:
    """A markdown table with a title and a note under it."""

    title: str
    header: tuple[str, ...]
    rows: list[tuple[str, ...]] = field(default_factory=list)
    note: str = ""

    def markdown(self) -> str:
        """The table as GitHub markdown, title first."""
        lines = [f"### {self.title}", ""]
        lines.append("| " + " | ".join(self.header) + " |")
        lines.append("|" + "---|" * len(self.header))
        lines += ["| " + " | ".join(row) + " |" for row in self.rows]
        if self.note:
            lines += ["", self.note]
        return "\n".join(lines) + "\n"

    def as_json(self) -> dict[str, Any]:
        """The table as summary.json stores it."""
        return {"title": self.title, "header": list(self.header), "rows": self.rows}


def tally(test: PairedTest, a: str, b: str) -> str:
    """``"A better 3, B better 1, equal 6; sign p = 0.625"``."""
    return (
        f"{a} better {test.a_better}, {b} better {test.b_better}, equal {test.ties}; "
        f"{test.test} p = {p_text(test.p_value)}"
    )


def short_tally(test: PairedTest) -> str:
    """``"3 / 1 / 6, p = 0.625"`` (better / worse / equal)."""
    return f"{test.a_better} / {test.b_better} / {test.ties}, p = {p_text(test.p_value)}"


def p_text(p: float) -> str:
    """A p-value to two significant digits below 0.001, else three decimals."""
    return f"{p:.2g}" if p < 0.001 else f"{p:.3f}"


def rate_text(rows: Sequence[Row]) -> str:
    """``"23/30 = 77 % [59, 88]"``."""
    caught = sum(r["outcome"] == "caught" for r in rows)
    return f"{caught}/{len(rows)} = {catch_rate(rows).text(0, percent=True)}"


def a_text(value: float) -> str:
    """``"a = 1.25"``."""
    return f"a = {value:g}"
