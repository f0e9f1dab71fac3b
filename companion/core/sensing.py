"""The range sensor model: 72 rays over 360°, as MAVLink's OBSTACLE_DISTANCE reports them.

Both sides use this module so live flight and the lockstep simulator see the same thing: the
world casts rays against the true map (``cast_rays``) and the tracker turns the distances back
into obstacle cells (``cells_from_rays``). Bearings are clockwise from North in degrees, as in
OBSTACLE_DISTANCE with ``frame = MAV_FRAME_LOCAL_NED``: sector ``i`` looks along
``i * increment_deg``. Distances are in cells here; the MAVLink codecs convert to centimetres.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from companion.core.grid import Cell, Grid

SECTORS = 72
INCREMENT_DEG = 360.0 / SECTORS
#: How far past the hit point the obstacle cell is sampled, in cells. It must exceed the
#: wire's rounding (1 cm in OBSTACLE_DISTANCE) or a hit rounded short lands in the free cell.
HIT_EPSILON_CELLS = 0.02
#: A hit this close to a grid line is on a cell face (grid obstacles are whole cells; the wire's
#: centimetres and float32 positions leave errors far below this).
GRID_LINE_TOLERANCE_CELLS = 0.01


def cast_ray(
    grid: Grid, x: float, y: float, bearing_deg: float, max_range_cells: float
) -> float | None:
    """Distance in cells from ``(x, y)`` to the first blocked cell along a bearing.

    Uses an exact grid traversal (Amanatides & Woo). The map edge is not an obstacle: a ray that
    leaves the map without a hit returns None, as does one with no hit within range.
    """
    theta = math.radians(bearing_deg)
    return _traverse(grid, x, y, math.sin(theta), math.cos(theta), max_range_cells)


def _traverse(
    grid: Grid, x: float, y: float, dx: float, dy: float, max_range_cells: float
) -> float | None:
    # The grid's bounds and padded ids are inlined: this loop is the lockstep's hottest.
    width, height, stride, blocked = grid.width, grid.height, grid.stride, grid.blocked
    cx, cy = math.floor(x), math.floor(y)
    if not (0 <= cx < width and 0 <= cy < height):
        return None
    if blocked[(cy + 1) * stride + cx + 1]:
        return 0.0
    step_x = 1 if dx > 0 else -1
    step_y = 1 if dy > 0 else -1
    inf = math.inf
    t_max_x = ((cx + (step_x > 0)) - x) / dx if abs(dx) > 1e-12 else inf
    t_max_y = ((cy + (step_y > 0)) - y) / dy if abs(dy) > 1e-12 else inf
    t_delta_x = abs(1.0 / dx) if abs(dx) > 1e-12 else inf
    t_delta_y = abs(1.0 / dy) if abs(dy) > 1e-12 else inf
    while True:
        if t_max_x < t_max_y:
            t = t_max_x
            cx += step_x
            t_max_x += t_delta_x
        else:
            t = t_max_y
            cy += step_y
            t_max_y += t_delta_y
        if t > max_range_cells:
            return None
        if not (0 <= cx < width and 0 <= cy < height):
            return None
        if blocked[(cy + 1) * stride + cx + 1]:
            return t


def cast_rays(
    grid: Grid,
    x: float,
    y: float,
    max_range_cells: float,
    sectors: int = SECTORS,
) -> list[float | None]:
    """One ray per sector, sector ``i`` at bearing ``i * 360 / sectors``; None = nothing seen."""
    directions = _SECTOR_DIRECTIONS if sectors == SECTORS else _directions(sectors)
    return [_traverse(grid, x, y, dx, dy, max_range_cells) for dx, dy in directions]


def _directions(sectors: int) -> list[tuple[float, float]]:
    """``(sin, cos)`` of each sector's bearing, computed as ``cast_ray`` computes them."""
    increment = 360.0 / sectors
    return [
        (math.sin(math.radians(i * increment)), math.cos(math.radians(i * increment)))
        for i in range(sectors)
    ]


#: The default sensor's directions, computed once instead of for every ray of every cast.
_SECTOR_DIRECTIONS = _directions(SECTORS)


def cells_from_rays(
    x: float,
    y: float,
    distances: Sequence[float | None],
    increment_deg: float = INCREMENT_DEG,
    angle_offset_deg: float = 0.0,
    width: int | None = None,
    height: int | None = None,
    hit_epsilon_cells: float = HIT_EPSILON_CELLS,
    grid_line_tolerance_cells: float = GRID_LINE_TOLERANCE_CELLS,
) -> set[Cell]:
    """Obstacle cells implied by ray distances measured from ``(x, y)``.

    Each finite distance marks the cell just past the hit point. A hit on a cell face (within
    ``grid_line_tolerance_cells`` of one grid line) marks the cell behind that face, whatever
    rounding did to the distance; a hit on a corner (near two grid lines) marks nothing, since
    any of the cells meeting there may be the blocked one. Other hits mark the cell
    ``hit_epsilon_cells`` further along the ray. Cells off the map (when the map size is given)
    are dropped; non-finite or negative distances are ignored.
    """
    cells: set[Cell] = set()
    tol = grid_line_tolerance_cells
    for i, distance in enumerate(distances):
        if distance is None or not math.isfinite(distance) or distance < 0:
            continue
        theta = math.radians(angle_offset_deg + i * increment_deg)
        sx, sy = math.sin(theta), math.cos(theta)
        px, py = x + distance * sx, y + distance * sy
        line_x, line_y = round(px), round(py)
        near_x, near_y = abs(px - line_x) <= tol, abs(py - line_y) <= tol
        if near_x and near_y:
            continue  # a corner, or a ray running along a grid line
        if near_x and abs(sx) > 1e-9:
            cell = (line_x if sx > 0 else line_x - 1, math.floor(py))
        elif near_y and abs(sy) > 1e-9:
            cell = (math.floor(px), line_y if sy > 0 else line_y - 1)
        else:
            d = distance + hit_epsilon_cells
            cell = (math.floor(x + d * sx), math.floor(y + d * sy))
        off_map = (
            width is not None
            and height is not None
            and not (0 <= cell[0] < width and 0 <= cell[1] < height)
        )
        if off_map:
            continue
        cells.add(cell)
    return cells


def free_cells_from_rays(
    x: float,
    y: float,
    distances: Sequence[float | None],
    max_range_cells: float,
    increment_deg: float = INCREMENT_DEG,
    angle_offset_deg: float = 0.0,
    width: int | None = None,
    height: int | None = None,
    grid_line_tolerance_cells: float = GRID_LINE_TOLERANCE_CELLS,
) -> set[Cell]:
    """Cells the rays crossed before their hit (or, with no hit, within range): seen free.

    The inverse of ``cells_from_rays`` for free space, with the same traversal as
    ``cast_ray``. A cell counts only when the ray enters it more than
    ``grid_line_tolerance_cells`` before the hit, and the cell holding the hit never does; a ray
    stops marking at the first crossing within that tolerance of a cell corner, where it
    cannot tell which of the cells meeting there it went through. The own cell counts
    (the vehicle is in it). Cells off the map (when the map size is given) are dropped;
    negative or non-finite distances mark nothing but the own cell.
    """
    tol = grid_line_tolerance_cells
    cells: set[Cell] = {(math.floor(x), math.floor(y))}
    bounded = width is not None and height is not None
    map_width, map_height = width or 0, height or 0
    # The default sensor's directions are the cached ones (0.0 + a == a: the same floats).
    default = increment_deg == INCREMENT_DEG and angle_offset_deg == 0.0
    for i, distance in enumerate(distances):
        if distance is None:
            reach = max_range_cells
        elif math.isfinite(distance) and distance >= 0:
            reach = min(distance, max_range_cells) - tol
        else:
            continue
        if default and i < SECTORS:
            dx, dy = _SECTOR_DIRECTIONS[i]
        else:
            theta = math.radians(angle_offset_deg + i * increment_deg)
            dx, dy = math.sin(theta), math.cos(theta)
        cx, cy = math.floor(x), math.floor(y)
        step_x = 1 if dx > 0 else -1
        step_y = 1 if dy > 0 else -1
        inf = math.inf
        t_max_x = ((cx + (step_x > 0)) - x) / dx if abs(dx) > 1e-12 else inf
        t_max_y = ((cy + (step_y > 0)) - y) / dy if abs(dy) > 1e-12 else inf
        t_delta_x = abs(1.0 / dx) if abs(dx) > 1e-12 else inf
        t_delta_y = abs(1.0 / dy) if abs(dy) > 1e-12 else inf
        # the cell holding a hit is never free, wherever in it the hit lies (a real sensor's
        # hits are not on cell faces)
        hit_cell = (
            (math.floor(x + dx * distance), math.floor(y + dy * distance))
            if distance is not None
            else None
        )
        while True:
            # (t_max_x < t_max_y exactly when gap < 0: the subtraction of two floats is 0
            # only when they are equal, and at most one of them is infinite)
            gap = t_max_x - t_max_y
            if -tol <= gap <= tol:
                break  # through a corner: either neighbour may be the cell crossed
            if gap < 0:
                t = t_max_x
                cx += step_x
                t_max_x += t_delta_x
            else:
                t = t_max_y
                cy += step_y
                t_max_y += t_delta_y
            if t >= reach:
                break
            if bounded and not (0 <= cx < map_width and 0 <= cy < map_height):
                break  # a ray that left the map never comes back onto it
            cell = (cx, cy)
            if cell == hit_cell:
                break
            cells.add(cell)
    own = (math.floor(x), math.floor(y))
    if bounded and not (0 <= own[0] < map_width and 0 <= own[1] < map_height):
        cells.discard(own)  # the rays only add cells on the map
    return cells
