"""Pairing and scoring sweep rows (tools/paper_sweep.py) for the paper reproduction's tests.

Two runs are a pair when they share every configuration field except the ones compared; a run
is scored caught before uncaught, then the earlier capture, then the smaller final distance.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from paper_stats import Interval, PairedTest, bootstrap, sign_test, wilcoxon, wilson
from paper_sweep import CONFIG_KEYS

Row = dict[str, Any]
Pair = tuple[Row, Row]


def select(rows: Iterable[Row], **where: Any) -> list[Row]:
    """The rows whose fields equal every ``where`` value (a tuple value: any of them)."""
    out = []
    for r in rows:
        ok = True
        for k, v in where.items():
            if isinstance(v, (tuple, frozenset)):
                if r[k] not in v:
                    ok = False
                    break
            elif r[k] != v:
                ok = False
                break
        if ok:
            out.append(r)
    return out


def pairs(a_rows: Iterable[Row], b_rows: Iterable[Row], differ: Sequence[str]) -> list[Pair]:
    """Match A and B runs that agree on every configuration field not in ``differ``."""
    same = [k for k in CONFIG_KEYS if k not in differ]
    index = {tuple(r[k] for k in same): r for r in b_rows}
    out = []
    for a in a_rows:
        b = index.get(tuple(a[k] for k in same))
        if b is not None:
            out.append((a, b))
    return out


def score(row: Row) -> tuple[int, float]:
    """Smaller is better: caught first, then the earlier capture, then the smaller distance."""
    if row["outcome"] == "caught":
        return (0, float(row["caught_step"]))
    return (1, float(row["final_distance_cells"]))


def head_to_head(matched: Sequence[Pair]) -> PairedTest:
    """The sign test on who scored better in each pair."""
    a_better = sum(score(a) < score(b) for a, b in matched)
    b_better = sum(score(a) > score(b) for a, b in matched)
    return sign_test(a_better, b_better, len(matched) - a_better - b_better)


def discordant_captures(matched: Sequence[Pair]) -> PairedTest:
    """The exact McNemar test (a sign test on discordant pairs): A caught and B not, and the
    reverse."""
    a_only = sum(a["outcome"] == "caught" and b["outcome"] != "caught" for a, b in matched)
    b_only = sum(b["outcome"] == "caught" and a["outcome"] != "caught" for a, b in matched)
    return sign_test(a_only, b_only, len(matched) - a_only - b_only)


def paired_values(
    matched: Sequence[Pair], value: Callable[[Row, Row], tuple[float, float] | None]
) -> PairedTest:
    """Wilcoxon on ``b - a`` of a value where smaller is better (positive: A did better);
    ``value`` returns the pair's two numbers, or None to leave the pair out."""
    diffs = []
    for a, b in matched:
        got = value(a, b)
        if got is not None:
            diffs.append(got[1] - got[0])
    return wilcoxon(diffs)


def capture_steps(a: Row, b: Row) -> tuple[float, float] | None:
    """The two capture steps when both runs caught the target."""
    if a["outcome"] == "caught" and b["outcome"] == "caught":
        return float(a["caught_step"]), float(b["caught_step"])
    return None


def catch_rate(rows: Sequence[Row]) -> Interval:
    """Share of runs that caught the target, with its Wilson interval."""
    return wilson(sum(r["outcome"] == "caught" for r in rows), len(rows))


def step_or_inf(row: Row) -> float:
    """The capture step; infinity for a run that did not catch (it ranks after every capture,
    so a median over all runs is the median time to capture)."""
    return float(row["caught_step"]) if row["outcome"] == "caught" else math.inf


def median_step(rows: Sequence[Row]) -> Interval:
    """Median capture step over all runs (uncaught = infinity), bootstrap interval."""
    return bootstrap([step_or_inf(r) for r in rows])


def mean_of(rows: Sequence[Row], key: str) -> Interval:
    """Mean of a numeric column, bootstrap interval."""
    return bootstrap([float(r[key]) for r in rows], statistics.fmean)


def median_of(rows: Sequence[Row], key: str) -> Interval | None:
    """Median of a numeric column over the rows that have it, bootstrap interval."""
    values = [float(r[key]) for r in rows if r[key] not in (None, "")]
    return bootstrap(values) if values else None


def step_text(interval: Interval) -> str:
    """A median capture step with its interval; infinity reads "not caught"."""

    def one(v: float) -> str:
        return "not caught" if math.isinf(v) else f"{v:g}"

    return f"{one(interval.estimate)} [{one(interval.low)}, {one(interval.high)}]"
