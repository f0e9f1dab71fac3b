"""The one-vehicle demo, as a PX4 SITL user runs it: ``companion --sysid 1 --mock``.

Sysid 1 on 14540, the mock's local origin at home (PX4 SITL's, 300 m from the map's corner):
the companion learns the origin, flies in the vehicle's frame and catches the target.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from tests.companion.live import companion_cmd, truth_summary

pytestmark = pytest.mark.integration


def test_sysid_1_mock_flies_the_single_mission_in_the_vehicles_frame(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.run(
        companion_cmd("--sysid", "1", "--mock", "--speed", "8", "--insecure", "--out", str(out)),
        capture_output=True,
        text=True,
        timeout=150,
        check=False,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "single: caught" in proc.stdout
    assert "local origin from GPS_GLOBAL_ORIGIN: +152.5 m N, +302.5 m E" in proc.stderr
    assert truth_summary(out / "mock")["outcome"] == "caught"
    result = json.loads((out / "result.json").read_text())
    assert result["options"]["local_frame"]["source"] == "GPS_GLOBAL_ORIGIN"
