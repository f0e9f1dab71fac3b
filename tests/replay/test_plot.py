"""The trajectory plot rebuilt from the tlogs alone matches the companions' own tracks."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from replay.cli import main
from replay.plot import plot_from_tlogs


def test_the_tracks_from_the_tlogs_end_where_the_companions_recorded(fleet_run: Path) -> None:
    png, tracks = plot_from_tlogs(fleet_run, fleet_run / "from-tlogs.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(tracks.uavs) == [2, 3, 4]
    assert tracks.target
    for sysid, track in tracks.uavs.items():
        result = json.loads((fleet_run / f"uav{sysid}" / "result.json").read_text())
        recorded = result["uavs"][str(sysid)]["track"]
        # the tlog holds every sample; the result one per step: the last step is among them
        assert min(math.dist(p, recorded[-1]) for p in track) < 0.01
        assert math.dist(track[0], recorded[0]) < 1.0


def test_a_folder_without_world_npz_plots_from_the_mission(
    fleet_run: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for sysid in (2, 3, 4):
        folder = tmp_path / f"uav{sysid}"
        folder.mkdir()
        for name in (f"uav{sysid}.tlog", "mission.json"):
            shutil.copy(fleet_run / f"uav{sysid}" / name, folder / name)
    assert main(["plot", str(tmp_path)]) == 0
    assert (tmp_path / "trajectories-from-tlogs.png").is_file()
    assert "UAV 2:" in capsys.readouterr().out
