"""`sitl-mock run` with the evasive target: the mock's target runs from the trackers' true
positions, three companions hunt it with Voronoi-partition pursuit, and the folder checks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sitl_mock.check import check_run

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.integration
def test_a_live_run_catches_the_evasive_target_and_its_folder_checks(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            # 4x, not the 8x of open_3uav: the policies cost two Dijkstras a step, and a loaded
            # box must still stream setpoints in time
            sys.executable, "-m", "sitl_mock", "run", "evasive_3uav", "--speed", "4",
            "--param=COM_OF_LOSS_T=4",  # 1 s of wall time, as tests/companion/live.py says
            "--no-plot", "--out", str(out),
        ],
        capture_output=True, text=True, timeout=180, check=False, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "evasive_3uav: caught" in proc.stdout
    result = json.loads((out / "result.json").read_text())
    assert result["outcome"] == "caught"
    track = result["target_track"]
    assert len({tuple(p) for p in track}) > 3  # the target ran
    assert result["clairvoyant_bound_steps"] <= result["caught_step"]
    report = check_run(out, plot=False)
    assert report.passed, [c.line() for c in report.checks]
    checked = subprocess.run(
        [sys.executable, "-m", "sitl_mock", "check", str(out), "--no-plot"],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert checked.returncode == 0, checked.stdout
