"""What the live map draws of a mission before any message arrives: ``/mission.json``.

The page gets the map's size, its areas (one kind per column), the known obstacles (as runs of
cells per row, so a 4096-cell-wide map stays small), the target's start and the fleet's sysids
and starts. Hidden obstacles are not sent: the page shows those only once a tracker reports
them on its ``obstacles`` topic, as the trackers themselves learn them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from companion.core.mission import Mission
from companion.core.mission_maps import build_maps

#: ``mission.json``'s schema name, which the page checks.
SCHEMA = "uavtrack.view-mission/1"


def obstacle_runs(mask: np.ndarray[Any, np.dtype[np.bool_]]) -> list[tuple[int, int, int]]:
    """``(y, x_first, x_last)`` for every horizontal run of set cells of a ``[y, x]`` mask."""
    runs: list[tuple[int, int, int]] = []
    for y in range(mask.shape[0]):
        row = np.concatenate(([False], mask[y], [False])).astype(np.int8)
        edges = np.flatnonzero(np.diff(row))
        runs.extend((y, int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True))
    return runs


def mission_view(mission: Mission) -> dict[str, Any]:
    """The JSON the page draws the static map from."""
    maps = build_maps(mission)
    pursuers = mission.pursuers
    return {
        "schema": SCHEMA,
        "name": mission.mission.name,
        "width": mission.map.width,
        "height": mission.map.height,
        "cell_m": mission.map.cell_m,
        "tick_s": mission.mission.tick_s,
        "max_steps": mission.mission.max_steps,
        "capture_radius_cells": mission.mission.capture_radius_cells,
        "area_kinds": [str(kind) for kind in maps.area_kinds],
        "known_obstacles": obstacle_runs(maps.known),
        "target_start": list(mission.target.start),
        "sysids": list(pursuers.sysid_list()),
        "starts": [list(start) for start in pursuers.starts],
    }
