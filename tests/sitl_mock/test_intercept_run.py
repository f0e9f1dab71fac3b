"""`sitl-mock run` with the interception strategy: three companions over MQTT catch the target,
the run folder agrees with the truth log, and every companion's decisions replay exactly."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sitl_mock.check import check_run
from tests.companion.live import assert_replays_identically

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.integration
def test_a_live_interception_run_is_caught_and_agrees_with_the_truth(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "sitl_mock",
            "run",
            str(ROOT / "mission_configs" / "intercept_3uav.toml"),
            "--speed",
            "5",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=150,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout[-1500:] + proc.stderr[-1500:]
    assert "intercept_3uav: caught" in proc.stdout
    result = json.loads((out / "result.json").read_text())
    assert result["mode"] == "live"
    assert result["outcome"] == "caught"
    assert result["clairvoyant_bound_steps"] <= result["caught_step"]
    # the fleet flew the strategy's plan: some tracker was sent to a cut-off point (who was main
    # when depends on the live timing, and before the peers are heard each tracker is solo)
    roles = {role for uav in result["uavs"].values() for role in uav["roles"]}
    assert "support" in roles
    report = check_run(out)
    assert report.passed, [c.line() for c in report.checks if c.status != "PASS"]
    # the strategy is deterministic on what each companion recorded: its history of sightings
    # and its election replay to the same goals
    assert_replays_identically(out)
