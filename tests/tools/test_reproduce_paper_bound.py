"""The reproduction's bound check: every capture at or after its clairvoyant bound."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


def _tool() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "reproduce_paper", ROOT / "tools" / "reproduce_paper.py"
    )
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["reproduce_paper"] = module
    spec.loader.exec_module(module)
    return module


def _row(
    tool: ModuleType, seed: int, outcome: str, caught: int | None, bound: float | None
) -> dict[str, Any]:
    config = tool.Config("fig5", "bt-opp", 1.0, 20, 1, seed, vtbt=False)
    efficiency = caught / bound if caught is not None and bound else None
    return {
        **vars(config),
        "outcome": outcome,
        "caught_step": caught,
        "bound_steps": bound,
        "efficiency": efficiency,
    }


def test_bound_check_counts_captures_that_beat_the_bound() -> None:
    tool = _tool()
    rows = [
        _row(tool, 1, "caught", 15, 16.0),  # the kind the old bound produced: impossible
        _row(tool, 2, "caught", 20, 20.0),
        _row(tool, 3, "caught", 30, 12.0),
        _row(tool, 4, "timeout", None, 40.0),
        _row(tool, 5, "caught", 9, None),
    ]
    check = tool.bound_check(rows)
    assert check["caught_runs"] == 4
    assert check["caught_runs_with_bound"] == 3
    assert check["violations"] == 1
    assert check["first_violations"][0]["seed"] == 1
    assert check["min_efficiency"] == round(15 / 16, 3)


def test_bound_check_reads_csv_strings() -> None:
    tool = _tool()
    row = {k: str(v) if v is not None else "" for k, v in _row(tool, 1, "caught", 12, 12.0).items()}
    check = tool.bound_check([row])
    assert check["violations"] == 0
    assert check["min_efficiency"] == 1.0
