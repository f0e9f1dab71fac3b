"""Cell ↔ local NED ↔ global lat/lon conversions, and the grid's point type, in one place.

Local NED: ``north_m = y * cell_m``, ``east_m = x * cell_m``, ``down_m = -altitude_m``; a cell's
centre is at ``(x + 0.5, y + 0.5)`` cells. The global frame is a flat-earth tangent plane at the
mission origin: good to centimetres over the few kilometres a mission spans.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.core.grid import Cell

#: A continuous grid position ``(x, y)`` in cells: East, North.
Point = tuple[float, float]

#: WGS-84 equatorial radius; the flat-earth approximation uses it for both axes.
EARTH_RADIUS_M = 6_378_137.0


def cell_centre(cell: Cell) -> Point:
    """The continuous grid point at a cell's centre."""
    return (cell[0] + 0.5, cell[1] + 0.5)


@dataclass(frozen=True, slots=True)
class LocalNED:
    """A position in the local NED frame, metres."""

    north_m: float
    east_m: float
    down_m: float


@dataclass(frozen=True, slots=True)
class GlobalPosition:
    """A WGS-84 position; ``alt_m`` is AMSL."""

    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass(frozen=True, slots=True)
class GridFrame:
    """How cells map to metres and to the globe for one mission.

    Attributes:
        cell_m: side of one cell in metres.
        width: map width in cells (for bounds checks).
        height: map height in cells.
        origin: global position of the NED origin (cell (0, 0)'s south-west corner).
    """

    cell_m: float
    width: int
    height: int
    origin: GlobalPosition

    def cell_centre_ned(self, cell: Cell, altitude_m: float) -> LocalNED:
        """NED position of a cell's centre at a flight altitude above the origin."""
        return LocalNED(
            north_m=(cell[1] + 0.5) * self.cell_m,
            east_m=(cell[0] + 0.5) * self.cell_m,
            down_m=-altitude_m,
        )

    def point_to_ned(self, x_cells: float, y_cells: float, altitude_m: float) -> LocalNED:
        """NED position of a continuous grid point given in cells."""
        return LocalNED(
            north_m=y_cells * self.cell_m, east_m=x_cells * self.cell_m, down_m=-altitude_m
        )

    def ned_to_point(self, ned: LocalNED) -> Point:
        """Continuous grid coordinates ``(x, y)`` in cells of a NED position."""
        return (ned.east_m / self.cell_m, ned.north_m / self.cell_m)

    def ned_to_cell(self, ned: LocalNED) -> Cell:
        """The cell containing a NED position (may lie off the map; see ``contains``)."""
        x, y = self.ned_to_point(ned)
        return (math.floor(x), math.floor(y))

    def contains_ned(self, ned: LocalNED) -> bool:
        """Whether a NED position is finite and lies over the map."""
        if not all(math.isfinite(v) for v in (ned.north_m, ned.east_m, ned.down_m)):
            return False
        x, y = self.ned_to_point(ned)
        return 0.0 <= x < self.width and 0.0 <= y < self.height

    def ned_to_global(self, ned: LocalNED) -> GlobalPosition:
        """Flat-earth conversion of a NED position to WGS-84 around the origin."""
        lat0 = math.radians(self.origin.lat_deg)
        dlat = ned.north_m / EARTH_RADIUS_M
        dlon = ned.east_m / (EARTH_RADIUS_M * math.cos(lat0))
        return GlobalPosition(
            lat_deg=self.origin.lat_deg + math.degrees(dlat),
            lon_deg=self.origin.lon_deg + math.degrees(dlon),
            alt_m=self.origin.alt_m - ned.down_m,
        )

    def global_to_ned(self, position: GlobalPosition) -> LocalNED:
        """Inverse of ``ned_to_global``."""
        lat0 = math.radians(self.origin.lat_deg)
        north = math.radians(position.lat_deg - self.origin.lat_deg) * EARTH_RADIUS_M
        east = (
            math.radians(position.lon_deg - self.origin.lon_deg) * EARTH_RADIUS_M * math.cos(lat0)
        )
        return LocalNED(north_m=north, east_m=east, down_m=self.origin.alt_m - position.alt_m)
