"""Cross-key rules of a mission that single-field bounds cannot state, and the bounds they use.

``mission_problems`` yields ``(dotted key, reason)`` for each broken rule of an already
field-validated mission, cheapest and most fundamental first: the map's size against the memory
budget, the areas tiling the map, the generators' work, every start and waypoint on the map, the
trackers' sysids and start cells, no start on an explicit obstacle, changing obstacles
only where an unknown area can hold them, and trackers that start apart and inside the fence.
``live_flight_problems`` adds what only a flight next to real traffic needs. Generated
obstacles never cover a start (the generator keeps clear of them), so no rule here needs the
built map, nor numpy.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Protocol

from companion.core.mission_sections import (
    AreaSpec,
    MapSection,
    MissionSection,
    PursuersSection,
    TargetSection,
)


class Mission(Protocol):
    """The sections the rules read (``companion.core.mission.Mission`` has them)."""

    @property
    def mission(self) -> MissionSection: ...

    @property
    def map(self) -> MapSection: ...

    @property
    def target(self) -> TargetSection: ...

    @property
    def pursuers(self) -> PursuersSection: ...


#: Memory one companion may spend on the structures that grow with the map, MiB.
MAP_MEMORY_BUDGET_MIB = 256
#: Worst case per cell, measured with tracemalloc on planners that expanded every free cell of a
#: map (the goal walled off): I-ARA* 171 B, MT-D* Lite 92 B, A* 92 B; BT-OPP holds I-ARA* and
#: MT-D* Lite (Straight keeps no per-cell state), plus the belief grid and the truth and known
#: masks at 1 B each; rounded up.
MAP_BYTES_PER_CELL = 300
#: Largest ``map.width * map.height`` (894 784 cells): the budget over the per-cell cost.
MAX_MAP_CELLS = MAP_MEMORY_BUDGET_MIB * 2**20 // MAP_BYTES_PER_CELL

#: Most rectangles the generators may place in all, estimated from density and mean side:
#: ``build_maps`` draws them one by one (about 60 µs each), and a companion builds its maps
#: before it connects. 1x1 rectangles at density 0.6 over 890 000 cells took 21 s.
MAX_GENERATED_RECTANGLES = 50_000

#: Most obstacle changes a schedule may draw (``companion.core.map_changes``): the world draws
#: its schedule when it is built, a few microseconds per change.
MAX_SCHEDULED_CHANGES = 100_000

Problem = tuple[str, str]


def mission_problems(m: Mission) -> Iterator[Problem]:
    """The broken cross-key rules of ``m``, in a fixed order; callers report the first."""
    width, height = m.map.width, m.map.height
    if width * height > MAX_MAP_CELLS:
        yield (
            "map",
            f"width x height = {width} x {height} = {width * height} cells; at most "
            f"{MAX_MAP_CELLS} ({MAP_MEMORY_BUDGET_MIB} MiB at {MAP_BYTES_PER_CELL} B per cell)",
        )
    yield from _area_problems(m)
    yield from _generator_problems(m)
    yield from _route_problems(m)
    yield from _pursuer_problems(m)
    yield from _obstacle_problems(m)
    yield from _change_problems(m)
    yield from _separation_problems(m)


def _in_map(cell: tuple[int, int], width: int, height: int) -> bool:
    return 0 <= cell[0] < width and 0 <= cell[1] < height


def _rows_origin(area: AreaSpec) -> tuple[int, int]:
    return area.rows_origin if area.rows_origin is not None else (area.x[0], 0)


def _area_problems(m: Mission) -> Iterator[Problem]:
    width, height = m.map.width, m.map.height
    expected_x0 = 0
    for i, area in enumerate(m.map.areas):
        key = f"map.areas[{i}]"
        x0, x1 = area.x
        if x1 > width:
            yield f"{key}.x", f"end {x1} > map.width {width}"
        if x0 >= x1:
            yield f"{key}.x", f"start {x0} must be < end {x1}"
        if x0 != expected_x0:
            yield f"{key}.x", f"start {x0} leaves a gap or overlap: expected {expected_x0}"
        expected_x0 = x1
        has_obstacles = bool(area.cells or area.rows or area.generator)
        if area.kind == "open" and has_obstacles:
            yield key, "an open area cannot have obstacles"
        for j, cell in enumerate(area.cells):
            if not (x0 <= cell[0] < x1 and 0 <= cell[1] < height):
                yield (
                    f"{key}.cells[{j}]",
                    f"cell {list(cell)} is outside the area's columns {x0}..{x1 - 1}",
                )
        if area.rows:
            ox, oy = _rows_origin(area)
            top_y = oy + len(area.rows) - 1
            if top_y >= height or oy < 0:
                yield f"{key}.rows", f"{len(area.rows)} rows from y={oy} exceed map.height {height}"
            for j, row in enumerate(area.rows):
                if set(row) - {".", "#"}:
                    yield f"{key}.rows[{j}]", "rows may only contain '.' (free) and '#' (blocked)"
                if ox < x0 or ox + len(row) > x1:
                    yield (
                        f"{key}.rows[{j}]",
                        f"row spans x={ox}..{ox + len(row) - 1}, outside the area's columns {x0}..{x1 - 1}",
                    )
        gen = area.generator
        if gen is not None and gen.min_size > gen.max_size:
            yield f"{key}.generator.min_size", f"{gen.min_size} must be <= max_size {gen.max_size}"
    if expected_x0 != width and all(a.x[1] <= width for a in m.map.areas):
        yield "map.areas", f"areas end at x={expected_x0} but map.width is {width}"


def _generator_problems(m: Mission) -> Iterator[Problem]:
    total = 0.0
    for i, area in enumerate(m.map.areas):
        gen = area.generator
        if gen is None:
            continue
        cells = (area.x[1] - area.x[0]) * m.map.height
        mean_side = (gen.min_size + gen.max_size) / 2
        rectangles = gen.density * cells / mean_side**2
        total += rectangles
        if total > MAX_GENERATED_RECTANGLES:
            so_far = f", {total:.0f} with the areas before" if total > rectangles else ""
            yield (
                f"map.areas[{i}].generator",
                f"density {gen.density} of {cells} cells in sides {gen.min_size}..{gen.max_size} "
                f"is about {rectangles:.0f} rectangles{so_far}; at most "
                f"{MAX_GENERATED_RECTANGLES} in all (use larger rectangles or a lower density)",
            )


def _route_problems(m: Mission) -> Iterator[Problem]:
    width, height = m.map.width, m.map.height
    if not _in_map(m.target.start, width, height):
        yield "target.start", f"cell {list(m.target.start)} is outside the {width}x{height} map"
    route = m.target.route
    for j, wp in enumerate(route.waypoints):
        if not _in_map(wp, width, height):
            yield f"target.route.waypoints[{j}]", f"cell {list(wp)} is outside the map"
    if route.kind == "waypoints" and not route.waypoints:
        yield "target.route.waypoints", "a waypoints route needs at least one waypoint"
    if route.exit_y is not None and not 0 <= route.exit_y < height:
        yield "target.route.exit_y", f"{route.exit_y} is outside 0..{height - 1}"


def _pursuer_problems(m: Mission) -> Iterator[Problem]:
    width, height = m.map.width, m.map.height
    p = m.pursuers
    if p.sysids is not None:
        if len(p.sysids) != p.count:
            yield "pursuers.sysids", f"{len(p.sysids)} sysids for count = {p.count}"
        first_use: dict[int, int] = {}
        for j, sysid in enumerate(p.sysids):
            if sysid == m.target.sysid:
                yield (
                    f"pursuers.sysids[{j}]",
                    f"sysid {sysid} is the target's (target.sysid); trackers need their own",
                )
            if sysid in first_use:
                yield (
                    f"pursuers.sysids[{j}]",
                    f"sysid {sysid} is also pursuers.sysids[{first_use[sysid]}]: sysids must be unique",
                )
            first_use.setdefault(sysid, j)
    if len(p.starts) != p.count:
        yield "pursuers.starts", f"{len(p.starts)} starts for count = {p.count}"
    first_start: dict[tuple[int, int], int] = {}
    for j, start in enumerate(p.starts):
        if not _in_map(start, width, height):
            yield f"pursuers.starts[{j}]", f"cell {list(start)} is outside the {width}x{height} map"
        if start in first_start:
            yield (
                f"pursuers.starts[{j}]",
                f"cell {list(start)} is also pursuers.starts[{first_start[start]}]: "
                "each tracker needs its own start cell",
            )
        first_start.setdefault(start, j)


def _explicit_obstacles(m: Mission) -> set[tuple[int, int]]:
    """The obstacle cells written in the file (``cells`` and ``rows``), not the generated ones."""
    blocked: set[tuple[int, int]] = set()
    for area in m.map.areas:
        blocked.update(area.cells)
        if area.rows:
            ox, oy = _rows_origin(area)
            # Rows are written as seen on a map: the first string is the northernmost row.
            for j, row in enumerate(reversed(area.rows)):
                blocked.update((ox + k, oy + j) for k, ch in enumerate(row) if ch == "#")
    return blocked


def _obstacle_problems(m: Mission) -> Iterator[Problem]:
    blocked = _explicit_obstacles(m)
    starts = [("target.start", m.target.start)]
    starts += [(f"pursuers.starts[{j}]", s) for j, s in enumerate(m.pursuers.starts)]
    for key, cell in starts:
        if cell in blocked:
            yield key, f"cell {list(cell)} is an obstacle"


def _change_problems(m: Mission) -> Iterator[Problem]:
    changes = m.map.changes
    if changes.min_duration_steps > changes.max_duration_steps:
        yield (
            "map.changes.min_duration_steps",
            f"{changes.min_duration_steps} must be <= max_duration_steps "
            f"{changes.max_duration_steps}",
        )
    if not changes.enabled:
        return
    if not any(area.kind == "unknown" for area in m.map.areas):
        yield "map.changes.enabled", "obstacles change only in unknown areas, and the map has none"
    rounds = max(0, m.mission.max_steps - changes.first_step) // changes.period_steps + 1
    drawn = rounds * changes.cells_per_change
    if drawn > MAX_SCHEDULED_CHANGES:
        yield (
            "map.changes",
            f"{rounds} rounds of cells_per_change {changes.cells_per_change} is {drawn} changes; "
            f"at most {MAX_SCHEDULED_CHANGES} (raise period_steps or lower cells_per_change)",
        )


def _separation_problems(m: Mission) -> Iterator[Problem]:
    cell_m = m.map.cell_m
    margin_cells = m.map.fence_margin_cells()
    width, height = m.map.width, m.map.height
    if m.map.fence_margin_m is not None:
        smaller_m = min(width, height) * cell_m
        if 2 * m.map.fence_margin_m > smaller_m:
            yield (
                "map.fence_margin_m",
                f"{m.map.fence_margin_m:g} m on both sides is more than the map's "
                f"{smaller_m:g} m: no room is left inside the fence",
            )
            return
    separation_cells = m.pursuers.separation_m / cell_m
    centres = [(x + 0.5, y + 0.5) for x, y in m.pursuers.starts]
    for j, (x, y) in enumerate(centres):
        edge_cells = min(x, y, width - x, height - y)
        if _in_map(m.pursuers.starts[j], width, height) and edge_cells < margin_cells - 1e-9:
            yield (
                f"pursuers.starts[{j}]",
                f"cell {list(m.pursuers.starts[j])} is {edge_cells * cell_m:g} m from the map's "
                f"edge, outside the fence (map.fence_margin_m = {margin_cells * cell_m:g} m)",
            )
        for i in range(j):
            apart_cells = math.hypot(x - centres[i][0], y - centres[i][1])
            if apart_cells < separation_cells - 1e-9:
                yield (
                    f"pursuers.starts[{j}]",
                    f"cell {list(m.pursuers.starts[j])} is {apart_cells * cell_m:g} m from "
                    f"pursuers.starts[{i}]; trackers start at least pursuers.separation_m = "
                    f"{m.pursuers.separation_m:g} m apart",
                )


def live_flight_problems(m: Mission) -> Iterator[Problem]:
    """What a companion about to fly a real vehicle needs beyond a valid mission.

    Without ``target.icao_address`` every ADS-B aircraft in range would be taken for the
    target, so a live flight is refused rather than left to chase passing traffic; there is
    no opt-out, because the mock transmits the mission's address like any transponder would.
    """
    if m.target.icao_address is None:
        yield (
            "target.icao_address",
            "required to fly: without the target's 24-bit ICAO address every ADS-B aircraft "
            "in range would be taken for the target (e.g. icao_address = 0xA1B2C3)",
        )
