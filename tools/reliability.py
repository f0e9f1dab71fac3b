"""Run the reliability matrix (docs/architecture.md) as trials and print its figures.

``python tools/reliability.py [--tests T1-N3,T3-5s,...] [--trials 20] [--speed 4]
[--soak-min 30] [--out DIR]``: each test runs ``--trials`` seeded trials (a whole live flight
each: broker, ``sitl-mock serve`` and companions as processes, ``tools/reliability_fleet.py``;
T17 in process), then one table row per figure: p50, p95 and max over the trials, the criterion
and PASS/FAIL (the max is judged). T16 is a soak of ``--soak-min`` minutes, a random T1/T3/T5
fault every ``--fault-every-s``. Not a CI test: a run of the whole matrix takes hours;
``docs/reliability.md`` has a table from this machine and says what every FAIL means.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path

TOOLS = Path(__file__).resolve().parent
ROOT = TOOLS.parent
for _path in (ROOT, TOOLS):  # run as a script from a checkout: the core and the sibling modules
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from reliability_matrix import describe, matrix  # noqa: E402
from reliability_tests import Criterion, Figures, Test, soak  # noqa: E402

SOAK = "T16"


def percentile(values: Sequence[float], fraction: float) -> float:
    """Nearest-rank percentile (NaN, a figure that did not apply, is left out)."""
    ordered = sorted(v for v in values if not math.isnan(v))
    if not ordered:
        return math.nan
    return ordered[min(len(ordered) - 1, math.ceil(fraction * len(ordered)) - 1)]


def judge(criterion: Criterion, values: Sequence[float]) -> tuple[float, float, float, str]:
    """(p50, p95, max, PASS/FAIL/n/a) of one figure over the trials."""
    known = [v for v in values if not math.isnan(v)]
    if not known:
        return math.nan, math.nan, math.nan, "n/a"
    p50 = statistics.median(known)
    top = max(known)
    return p50, percentile(known, 0.95), top, "PASS" if top <= criterion.bound else "FAIL"


def table(rows: Sequence[tuple[str, Criterion, Sequence[float]]]) -> str:
    """The markdown table of every figure."""
    out = [
        "| test | figure | trials | p50 | p95 | max | criterion | verdict |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, criterion, values in rows:
        p50, p95, top, verdict = judge(criterion, values)
        out.append(
            f"| {name} | {criterion.figure} | {len(values)} | {p50:.3g} | {p95:.3g} | {top:.3g}"
            f" | {criterion.text} (<= {criterion.bound:g}) | {verdict} |"
        )
    return "\n".join(out)


def run_test(test: Test, trials: int, speed: float, out: Path) -> list[Figures]:
    results = []
    for seed in range(trials):
        started = time.time()
        try:
            figures = test.run(out / test.name / f"trial{seed:02d}", seed, speed)
        except Exception as exc:  # a trial that could not even run is a failure, not a crash
            figures = {c.figure: math.inf for c in test.criteria}
            print(f"{test.name} trial {seed}: {type(exc).__name__}: {exc}", file=sys.stderr)
        print(
            f"{test.name} trial {seed} ({time.time() - started:.0f} s): {describe(figures)}",
            file=sys.stderr,
            flush=True,
        )
        results.append(figures)
    return results


SOAK_CRITERIA = (
    Criterion("crashes", 0, "0 crashes"),
    Criterion("lost_capture_rate", 0.2, "capture rate >= 80 % of fault-free (1 - rate <= 0.2)"),
)


def main(argv: Sequence[str] | None = None) -> int:
    tests = matrix()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tests", default=",".join([*tests, SOAK]), help="comma-separated ids")
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--speed", type=float, default=4.0)
    parser.add_argument("--soak-min", type=float, default=30.0)
    parser.add_argument("--fault-every-s", type=float, default=60.0)
    parser.add_argument("--out", type=Path, default=Path("runs/reliability"))
    args = parser.parse_args(argv)
    wanted = [t.strip() for t in args.tests.split(",") if t.strip()]
    unknown = [t for t in wanted if t not in tests and t != SOAK]
    if unknown:
        parser.error(f"unknown tests {unknown}; known: {[*tests, SOAK]}")
    rows: list[tuple[str, Criterion, Sequence[float]]] = []
    for name in wanted:
        if name == SOAK:
            figures = soak(args.out / SOAK, 0, args.speed, args.soak_min, args.fault_every_s)
            print(f"{SOAK}: {describe(figures)}", file=sys.stderr)
            figures["lost_capture_rate"] = 1.0 - figures["capture_rate"]
            rows += [(SOAK, c, [figures[c.figure]]) for c in SOAK_CRITERIA]
            continue
        test = tests[name]
        results = run_test(test, args.trials, args.speed, args.out)
        rows += [(name, c, [r[c.figure] for r in results]) for c in test.criteria]
    print(table(rows))
    return 0 if all(judge(c, v)[3] != "FAIL" for _, c, v in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
