"""The live-companion benchmark: its missions are valid, and a --quick run measures every row."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from pymavlink import mavutil

from tests.tools.tool_loader import load_tool


@pytest.mark.parametrize("count", [1, 4, 8, 16])
@pytest.mark.parametrize("speed", [1.0, 10.0])
def test_generated_missions_are_valid_and_outlast_the_window(count: int, speed: float) -> None:
    tool = load_tool("bench_companion")
    _, mission = tool.build_mission(count, speed, 15.0)
    assert mission.pursuers.count == count
    assert len(set(mission.pursuers.starts)) == count
    assert mission.pursuers.vtbt
    route_cells = mission.map.width - 1 - mission.target.start[0]
    wall_s = route_cells / mission.target.speed_cells_per_step * mission.mission.tick_s / speed
    assert wall_s >= 15.0 + 20.0  # the target is still on the map when the window closes


@pytest.mark.integration
def test_quick_run_prints_a_row_per_configuration(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tool = load_tool("bench_companion")
    raw = tmp_path / "raw.json"
    code = tool.main(["--quick", "--window-s", "2", "--out", str(tmp_path), "--json", str(raw)])
    out = capsys.readouterr().out
    assert code == 0, out
    rows = {
        (int(m[1]), float(m[2]))
        for m in re.finditer(r"^\s*(\d+)\s+(\d+(?:\.\d+)?)\s+\d", out, re.MULTILINE)
    }
    assert rows == {(1, 10.0), (2, 10.0)}
    assert "new-cell ms" in out
    results = json.loads(raw.read_text())
    for r in results:
        assert r["error"] is None
        # every companion was still flying and left on our SIGTERM (130), nothing was killed
        assert {k: v for k, v in r["exit_codes"].items() if k.startswith("uav")} == {
            f"uav{s}": 130 for s in range(2, 2 + r["count"])
        }
        assert all(v is not None for v in r["exit_codes"].values())
        assert min(r["setpoint_hz_wall"]) > 100.0  # 15 Hz simulated at K=10
        assert r["latencies_ms"]
    # Our tlog splitter agrees with pymavlink's replay on which setpoints we sent.
    tlog = tmp_path / "n2_k10" / "uav3" / "uav3.tlog"
    ours = [
        r.time_s
        for r in tool.TlogReader(tlog).read_new()
        if r.msgid == tool.SET_POSITION_TARGET_LOCAL_NED_ID and r.compid == 191
    ]
    log = mavutil.mavlink_connection(str(tlog))
    theirs: list[float] = []
    try:
        while (msg := log.recv_match(type="SET_POSITION_TARGET_LOCAL_NED")) is not None:
            if msg.get_srcComponent() == 191:
                theirs.append(msg._timestamp)
    finally:
        log.close()
    assert len(ours) == len(theirs) > 0
    assert ours == pytest.approx(theirs, abs=1e-5)
