"""The reliability tool's plumbing on its one fast test (T17, in process): trials, the table, the
verdicts. The live tests of the matrix are not run here (a flight each; tools/reliability.py)."""

from __future__ import annotations

import json
import math
import sys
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


def test_the_matrix_has_every_test_docs_reliability_lists() -> None:
    names = set(reliability.matrix())
    assert {"T1-N3", "T1-N5", "T2-10s", "T4", "T6", "T12", "T13", "T17"} <= names
    assert {f"T3-{s}s" for s in ("0.5", "2", "5", "15")} <= names
    assert {f"T5-{s}s" for s in ("1", "5", "30")} <= names


def _traffic_log(folder: Path, sysid: int, lines: list[dict[str, object]]) -> None:
    run = folder / f"uav{sysid}"
    run.mkdir(parents=True)
    (run / f"mqtt-uav{sysid}.jsonl").write_text("".join(json.dumps(m) + "\n" for m in lines))


def _in(
    sender: int, seq: int, *, drop: str | None = None, retain: bool = False
) -> dict[str, object]:
    payload = {"sysid": sender, "epoch": 1, "seq": seq, "type": "state"}
    return {"dir": "in", "drop": drop, "retain": retain, "wall_t": float(seq), "payload": payload}


@pytest.mark.parametrize(
    ("lines", "accepted"),
    [
        pytest.param([_in(3, 1), _in(3, 2), _in(3, 3)], 0, id="in-order"),
        pytest.param([_in(3, 1), _in(3, 1, drop="duplicate"), _in(3, 2)], 0, id="dup-dropped"),
        pytest.param([_in(3, 1), _in(3, 2), _in(3, 1)], 1, id="replay-accepted"),
        pytest.param([_in(3, 2), _in(4, 1)], 0, id="two-senders"),
    ],
)
def test_a_replay_is_counted_only_when_it_was_accepted(
    tmp_path: Path, lines: list[dict[str, object]], accepted: int
) -> None:
    faults = sys.modules["reliability_link_faults"]
    _traffic_log(tmp_path, 2, lines)
    fleet = faults.Fleet(tmp_path / "m.toml", tmp_path, sysids=(2,))
    assert faults._replays_accepted(fleet, 2) == accepted


@pytest.mark.parametrize(
    ("receiver", "lines", "dropped"),
    [
        pytest.param(2, [_in(4, 1), _in(4, 2)], 0, id="all-taken"),
        pytest.param(2, [_in(4, 1), _in(4, 2, drop="implausible_stamp")], 1, id="its-stamp"),
        pytest.param(4, [_in(3, 1, drop="implausible_epoch")], 1, id="to-it"),
        pytest.param(2, [_in(3, 1, drop="implausible_stamp")], 0, id="not-involved"),
        pytest.param(2, [_in(4, 5), _in(4, 1, drop="duplicate")], 0, id="a-late-will"),
    ],
)
def test_only_drops_for_a_stamp_count_against_the_skewed_clock(
    tmp_path: Path, receiver: int, lines: list[dict[str, object]], dropped: int
) -> None:
    faults = sys.modules["reliability_link_faults"]
    _traffic_log(tmp_path, receiver, lines)
    fleet = faults.Fleet(tmp_path / "m.toml", tmp_path, sysids=(receiver,))
    assert faults._dropped_for_stamps(fleet, receiver, skewed=4) == dropped


@pytest.mark.parametrize(
    ("payload", "changes"),
    [
        pytest.param({"type": "status", "status": "online"}, False, id="online"),
        pytest.param({"type": "status", "status": "offline"}, True, id="offline"),
        pytest.param({"type": "vt_assignment"}, True, id="assignment"),
    ],
)
def test_only_a_retained_message_that_changes_the_view_counts_as_taken_for_news(
    payload: dict[str, object], changes: bool
) -> None:
    assert sys.modules["reliability_link_faults"]._changes_the_view(payload) is changes
