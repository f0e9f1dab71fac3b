"""tools/sweep_runner.py: the same results in the jobs' order on a process pool and on Dask.

The quick sweep on a Dask local cluster against the process pool's CSV is in
``tests/tools/test_reproduce_paper.py`` (it reuses that test's pool run).
"""

from __future__ import annotations

import time
from functools import partial
from types import ModuleType

import pytest

from tests.tools.tool_loader import load_tool


def _slow_square(x: int) -> int:
    time.sleep(0.05 * (3 - x % 3))  # later jobs finish first
    return x * x


@pytest.fixture(scope="module")
def runner() -> ModuleType:
    return load_tool("sweep_runner")


def test_the_pool_returns_results_in_the_jobs_order(runner: ModuleType) -> None:
    jobs = [partial(_slow_square, x) for x in range(6)]
    assert runner.run_all(jobs, workers=2, quiet=True) == [x * x for x in range(6)]


@pytest.mark.parametrize("workers", [pytest.param(0, id="zero"), pytest.param(-1, id="negative")])
def test_a_sweep_needs_a_worker(runner: ModuleType, workers: int) -> None:
    with pytest.raises(ValueError, match="workers"):
        runner.run_all([partial(_slow_square, 1)], workers=workers)


def test_no_jobs_start_no_workers(runner: ModuleType) -> None:
    assert runner.run_all([], workers=2, scheduler="tcp://nowhere.invalid:8786") == []


def test_the_tools_a_cluster_needs_are_the_jobs_modules_under_tools(runner: ModuleType) -> None:
    sweep = load_tool("paper_sweep")
    config = sweep.sweep_configs(quick=True)[0]
    jobs = [partial(sweep.run_one, config), partial(partial(_slow_square), 2)]
    assert [p.name for p in runner.tool_modules(jobs)] == ["paper_sweep.py"]
