"""A mission's map layers: the true occupancy, the known-obstacle mask, the area of each column.

``build_maps`` turns the area specs of a validated mission into the true occupancy (what the world
and the mock know) and the known-obstacle mask (what a tracker is told before take-off). It is
deterministic: obstacle generators draw from their own seed, or from the mission seed and the
area's index. Validation never builds the maps (``companion.core.mission_checks`` checks the
starts without numpy), so a bad file is rejected before this module is imported.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from companion.core.grid import Cell, Grid
from companion.core.mission import AreaKind, Mission, RectangleGenerator

if TYPE_CHECKING:
    from numpy.typing import NDArray


@dataclass(frozen=True)
class MissionMaps:
    """The map layers of a mission.

    Attributes:
        truth: every obstacle, ``(height, width)`` bool indexed ``[y, x]``.
        known: the obstacles a tracker is told before take-off (those of ``known`` areas).
        area_kinds: the area kind of each column.
    """

    truth: NDArray[np.bool_]
    known: NDArray[np.bool_]
    area_kinds: tuple[AreaKind, ...]

    @property
    def hidden(self) -> NDArray[np.bool_]:
        """Obstacles the trackers must discover with their range sensors."""
        return self.truth & ~self.known

    def area_at(self, x: int) -> AreaKind | None:
        """Area kind of column x, or None off the map."""
        if 0 <= x < len(self.area_kinds):
            return self.area_kinds[x]
        return None

    def truth_grid(self) -> Grid:
        """A planning grid of the true map (world, oracles)."""
        return Grid.from_array(self.truth)

    def belief_grid(self) -> Grid:
        """A tracker's initial belief: known obstacles only, unsensed cells free."""
        return Grid.from_array(self.known)


def area_kinds(mission: Mission) -> tuple[AreaKind, ...]:
    """The area kind of each column, West to East."""
    kinds: list[AreaKind] = []
    for area in mission.map.areas:
        kinds.extend([area.kind] * (area.x[1] - area.x[0]))
    return tuple(kinds)


def _protected_cells(m: Mission) -> set[Cell]:
    cells = {tuple(m.target.start)} | {tuple(s) for s in m.pursuers.starts}
    cells |= {tuple(w) for w in m.target.route.waypoints}
    out: set[Cell] = set()
    for cx, cy in cells:  # keep a one-cell margin so no start is boxed in
        out |= {(cx + dx, cy + dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)}
    return out


def _generate_rectangles(
    gen: RectangleGenerator,
    x0: int,
    x1: int,
    height: int,
    seed: int,
    protected: set[Cell],
    out: NDArray[np.bool_],
) -> None:
    rng = np.random.default_rng(seed)
    area_cells = (x1 - x0) * height
    target = round(gen.density * area_cells)
    filled = 0
    attempts = 0
    while filled < target and attempts < 50 * max(1, target):
        attempts += 1
        w = int(rng.integers(gen.min_size, gen.max_size + 1))
        h = int(rng.integers(gen.min_size, gen.max_size + 1))
        rx = int(rng.integers(x0, max(x0 + 1, x1 - w + 1)))
        ry = int(rng.integers(0, max(1, height - h + 1)))
        rx1, ry1 = min(rx + w, x1), min(ry + h, height)
        if any((cx, cy) in protected for cx in range(rx, rx1) for cy in range(ry, ry1)):
            continue
        block = out[ry:ry1, rx:rx1]
        filled += int((~block).sum())
        block[:] = True


def build_maps(mission: Mission) -> MissionMaps:
    """Build the true occupancy and the known mask of a validated mission.

    Starts stay free: validation rejects a start on an explicit obstacle, and the generators keep
    clear of the starts, the waypoints and the cells around them.
    """
    width, height = mission.map.width, mission.map.height
    truth = np.zeros((height, width), dtype=bool)
    known = np.zeros((height, width), dtype=bool)
    protected = _protected_cells(mission)
    for i, area in enumerate(mission.map.areas):
        x0, x1 = area.x
        layer = np.zeros((height, width), dtype=bool)
        for cx, cy in area.cells:
            layer[cy, cx] = True
        if area.rows:
            ox, oy = area.rows_origin if area.rows_origin is not None else (x0, 0)
            # Rows are written as seen on a map: the first string is the northernmost row.
            for j, row in enumerate(reversed(area.rows)):
                for k, ch in enumerate(row):
                    if ch == "#":
                        layer[oy + j, ox + k] = True
        if area.generator is not None:
            seed = area.generator.seed
            if seed is None:
                seed = mission.mission.seed * 1009 + i
            _generate_rectangles(area.generator, x0, x1, height, seed, protected, layer)
        truth |= layer
        if area.kind == "known":
            known |= layer
    return MissionMaps(truth=truth, known=known, area_kinds=area_kinds(mission))
