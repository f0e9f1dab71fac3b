"""Smoke test of the planner benchmark tool on its smallest workload."""

from __future__ import annotations

import pytest

from tools.bench_planners import main, make_workloads, replay_astar, run_pursuit


def test_bench_runs_and_prints_the_table(capsys: pytest.CaptureFixture[str]) -> None:
    # CPU time: the wall clock's path differs only in the clock handed to the traces.
    assert main(["--sizes", "paper", "--ticks", "8", "--no-networkx", "--cpu-time"]) == 0
    out = capsys.readouterr().out
    assert "exp/A*" in out
    for name in ("paper-near-known", "paper-far-sensed", "mtdstar", "iara"):
        assert name in out


def test_replay_follows_the_recorded_trace() -> None:
    workload = next(w for w in make_workloads("paper", 12, 1) if w.name == "paper-far-sensed")
    run = run_pursuit("mtdstar", workload)
    replay = replay_astar(workload, run)
    assert len(replay.expansions) == len(run.expansions) == len(run.trace)
    # The far tracker starts in the unknown area: it senses hidden cells and reports them.
    assert any(changed for _, _, changed in run.trace)
    known = next(w for w in make_workloads("paper", 12, 1) if w.name == "paper-far-known")
    assert not any(changed for _, _, changed in run_pursuit("mtdstar", known).trace)


def test_unknown_size_is_a_usage_error() -> None:
    with pytest.raises(SystemExit):
        main(["--sizes", "512"])
