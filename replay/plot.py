"""The trajectory plot of a run rebuilt from its tlogs alone (no truth log, no result.json).

Each tracker's track is its LOCAL_POSITION_NED samples, the target's the ADS-B sightings, both
turned into cells by the companion's own session (``MavlinkSession``: the live conversions), so a
real flight's logs give the same picture as a mock run. The drawing is ``sitl_mock.plot``'s.
The map comes from the folder's ``world.npz`` when it has one (the harness: the true map; a
companion: its belief), else from ``mission.json``'s known obstacles, else a blank map as big as
the mission (or the tracks).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from companion.adapters.tlog import Direction, TlogCorrupt, read_tlog
from companion.core.geometry import GridFrame, LocalNED, Point
from companion.core.mission import Mission
from companion.core.mission_maps import build_maps
from companion.protocol.mavlink_session import MavlinkSession
from companion.protocol.sensing import TargetSighting
from replay.run_folder import companion_folders, recorded_mission


@dataclass
class Tracks:
    """Positions in cells, as the tlogs tell them."""

    uavs: dict[int, list[Point]] = field(default_factory=dict)
    target: list[tuple[float, Point]] = field(default_factory=list)
    errors: list[TlogCorrupt] = field(default_factory=list)


def tracks_from_tlog(path: Path, sysid: int, frame: GridFrame, into: Tracks) -> None:
    """Add one vehicle's track, and the target as it saw it, from its tlog.

    Positions are kept as the vehicle sent them, in its local frame, and put on the map with the
    frame the tlog establishes (``MavlinkSession(learn_frame=True)``): the samples from before
    the origin was heard are placed right too.
    """
    session = MavlinkSession(sysid, frame=frame, learn_frame=True)
    local: list[LocalNED] = []
    last_ms: int | None = None
    try:
        for record in read_tlog(path):
            if record.direction is not Direction.FROM_VEHICLE:
                continue
            for out in session.receive(record.packet, record.time_s, datagram=True):
                if isinstance(out, TargetSighting):
                    into.target.append((record.time_s, out.position_cells))
            state = session.state
            if state.position_local is not None and state.position_time_ms != last_ms:
                last_ms = state.position_time_ms
                local.append(state.position_local)
    except TlogCorrupt as exc:
        into.errors.append(exc)
    vehicle = session.local_frame
    into.uavs.setdefault(sysid, []).extend(frame.ned_to_point(vehicle.to_map(p)) for p in local)


def _world(run_dir: Path, mission: Mission) -> dict[str, Any]:
    for candidate in (
        run_dir / "world.npz",
        *(f.path / "world.npz" for f in companion_folders(run_dir)),
    ):
        if candidate.is_file():
            with np.load(candidate, allow_pickle=False) as data:
                return {key: data[key] for key in data.files}
    maps = build_maps(mission)
    return {"truth": maps.known, "known": maps.known, "area_kinds": np.array(maps.area_kinds)}


def plot_from_tlogs(run_dir: Path, out: Path | None = None) -> tuple[Path, Tracks]:
    """Render ``trajectories-from-tlogs.png`` (or ``out``) for a run folder from its tlogs."""
    import matplotlib.pyplot as plt

    from sitl_mock.plot import draw_tracks, draw_world  # selects the headless backend first

    folders = companion_folders(run_dir)
    mission = recorded_mission(folders[0])
    frame = mission.frame()
    tracks = Tracks()
    for folder in folders:
        tracks_from_tlog(folder.tlog, folder.sysid, frame, tracks)
    target = [p for _, p in sorted(tracks.target)]
    result = {
        "target_track": target or [(math.nan, math.nan)],
        "uavs": {str(s): {"track": t or [(math.nan, math.nan)]} for s, t in tracks.uavs.items()},
    }
    world = _world(run_dir, mission)
    height, width = world["truth"].shape
    fig, ax = plt.subplots(figsize=(min(16.0, 3 + width / 10), min(10.0, 1.5 + height / 10)))
    try:
        entries = draw_world(ax, world, prior_map=mission.pursuers.method != "opp")
        draw_tracks(ax, result)
        ax.set_title(f"{mission.mission.name} — from the tlogs ({len(folders)} UAVs)")
        ax.set_xlabel("x (cells, East)")
        ax.set_ylabel("y (cells, North)")
        handles, _labels = ax.get_legend_handles_labels()
        ax.legend(
            handles=handles + entries, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8
        )
        fig.tight_layout()
        target_path = out or run_dir / "trajectories-from-tlogs.png"
        fig.savefig(target_path, dpi=110, bbox_inches="tight")
    finally:
        plt.close(fig)
    return target_path, tracks


def tracks_json(tracks: Tracks) -> str:
    """The rebuilt tracks as JSON (for tools)."""
    return json.dumps(
        {
            "uavs": {str(s): t for s, t in tracks.uavs.items()},
            "target": [p for _, p in tracks.target],
        }
    )
