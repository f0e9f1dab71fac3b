"""The replay benchmark prints one row per companion and the merged fleet."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from companion.core.mission_loader import shipped_missions_dir
from tests.flight.kit import InProcessFleet, in_virtual_time

ROOT = Path(__file__).resolve().parents[2]


def test_a_recorded_flight_gets_a_row_and_an_identical_verdict(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    fleet = InProcessFleet(shipped_missions_dir() / "open_field.toml", tmp_path)
    in_virtual_time(fleet.fly())
    spec = importlib.util.spec_from_file_location("bench_replay", ROOT / "tools/bench_replay.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(sys, "argv", ["bench_replay.py", str(tmp_path)])
    module.main()
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split()[:3] == ["2", lines[1].split()[1], "identical"]
    assert lines[-1].startswith("fleet merged: ")
