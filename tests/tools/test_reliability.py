"""The reliability tool's plumbing on its one fast test (T17, in process): trials, the table, the
verdicts. The live tests of the matrix are not run here (a flight each; tools/reliability.py)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tests.tools.tool_loader import load_tool

reliability = load_tool("reliability")


def test_the_fast_test_runs_and_prints_its_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = reliability.main(["--tests", "T17", "--trials", "2", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    rows = [line for line in out.splitlines() if line.startswith("| T17 |")]
    assert [row.split("|")[2].strip() for row in rows] == [
        "non_finite_sent",
        "off_map_sent",
        "uncounted_drops",
    ]
    assert all(row.rstrip(" |").endswith("PASS") for row in rows)
    assert all(row.split("|")[3].strip() == "2" for row in rows)


def test_an_unknown_test_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        reliability.main(["--tests", "T99", "--out", str(tmp_path)])


@pytest.mark.parametrize(
    ("values", "verdict", "top"),
    [
        pytest.param([0.1, 0.2, 0.3], "PASS", 0.3, id="all-within"),
        pytest.param([0.1, 2.0], "FAIL", 2.0, id="one-trial-over"),
        pytest.param([0.1, math.inf], "FAIL", math.inf, id="never-happened"),
        pytest.param([math.nan, math.nan], "n/a", math.nan, id="did-not-apply"),
        pytest.param([math.nan, 0.4], "PASS", 0.4, id="nan-left-out"),
    ],
)
def test_the_max_over_the_trials_is_judged(values: list[float], verdict: str, top: float) -> None:
    criterion = reliability.Criterion("x", 1.0, "x <= 1")
    _, _, got_top, got_verdict = reliability.judge(criterion, values)
    assert got_verdict == verdict
    assert got_top == top or (math.isnan(top) and math.isnan(got_top))


@pytest.mark.parametrize(
    ("fraction", "expected"),
    [pytest.param(0.5, 10.0, id="p50"), pytest.param(0.95, 19.0, id="p95")],
)
def test_percentiles_are_nearest_rank(fraction: float, expected: float) -> None:
    values = [float(v) for v in range(1, 21)]
    assert reliability.percentile(values, fraction) == expected
