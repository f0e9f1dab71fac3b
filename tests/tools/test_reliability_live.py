"""One trial of each short live test of the reliability matrix (tools/reliability.py), every
CI run: the fault injected into a whole fleet of processes, judged on what the fault must never
do (a failed exit, a traceback, a replay or a stale message taken for news, a collision, the
target lost). The latencies the matrix bounds (reconnect, detection, reassignment, the Hold's
timing) are percentiles over 20 trials; one trial of them on a loaded CI box says little and
would fail on a scheduler's hiccup, so they are the tool's table (docs/reliability.md), not
this test's. Short: a single flight of open_3uav (T1 flies a baseline beside each trial, T3-15s
lands by design, T5-30s flies the long mission, T16 is the soak)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.tools.tool_loader import load_tool

reliability = load_tool("reliability")
matrix = load_tool("reliability_matrix")

SHORT = ("T2-10s", "T3-0.5s", "T3-2s", "T4", "T5-1s", "T5-5s", "T6", "T12", "T13")
#: The figures that are latencies: judged over 20 trials by the tool, reported here.
LATENCIES = frozenset(
    {"reconnect_wall_s", "detect_sim_s", "hold_after_sim_s", "drift_in_hold_m", "reassign_s"}
)


@pytest.mark.integration
@pytest.mark.parametrize("test_id", SHORT)
def test_one_trial_of_a_short_fault_leaves_the_fleet_fine(test_id: str, tmp_path: Path) -> None:
    test = matrix.matrix()[test_id]
    (figures,) = reliability.run_test(test, 1, 4.0, tmp_path)
    judged = [c for c in test.criteria if c.figure not in LATENCIES]
    assert judged, f"{test_id} has no count to judge"
    broken = [
        f"{c.figure} = {figures.get(c.figure)} (bound {c.bound}: {c.text})"
        for c in judged
        if not figures.get(c.figure, float("inf")) <= c.bound
    ]
    assert not broken, (broken, figures, str(tmp_path))
