"""Sensing messages as facts on the map: OBSTACLE_DISTANCE to obstacle cells, ADSB_VEHICLE to a
target sighting. Pure: the caller passes the vehicle state and the receive time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.core.grid import Cell
from companion.core.sensing import cells_from_rays, free_cells_from_rays
from companion.errors import ProtocolError
from companion.mavlink_facts import (
    ADSB_FLAGS_VALID_ALTITUDE,
    ADSB_FLAGS_VALID_COORDS,
    ADSB_FLAGS_VALID_HEADING,
    ADSB_FLAGS_VALID_VELOCITY,
    MAV_FRAME_BODY_FRD,
    MAV_FRAME_GLOBAL,
    MAV_FRAME_LOCAL_NED,
)
from companion.protocol.mavlink_codec import MAVLinkMessage
from companion.protocol.vehicle_state import UINT16_MAX, VehicleState, VelocityNED


class UnusableMessage(ProtocolError):
    """A well-formed message that cannot be turned into a fact (e.g. no position yet).

    Attributes:
        reason: short counter key, e.g. ``"no_position"``.
    """

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(reason)


@dataclass(frozen=True, slots=True)
class ObstacleScan:
    """Obstacle cells implied by one OBSTACLE_DISTANCE, from where the vehicle was.

    Attributes:
        cells: obstacle cells on the map.
        origin_cells: the vehicle's continuous cell position ``(x, y)`` the rays start from.
        free_rays: rays that reported "no obstacle" (max_distance + 1).
        unknown_rays: rays that reported nothing usable (UINT16_MAX or below min_distance).
        time_s: receive time on the adapter's monotonic clock.
        free_cells: cells the rays crossed before their hit, or within range with none: seen
            free (they clear obstacles that only peers reported).
    """

    cells: frozenset[Cell]
    origin_cells: tuple[float, float]
    free_rays: int
    unknown_rays: int
    time_s: float
    free_cells: frozenset[Cell] = frozenset()


#: A scan stamped further than this from the last position sample is not corrected.
MAX_SCAN_POSITION_GAP_S = 1.0


def scan_position(state: VehicleState, scan_time_usec: int) -> LocalNED:
    """Where the vehicle was when a scan was taken.

    Rays are measured from the vehicle; a position sample a message period older or newer than
    the scan shifts every hit by the distance flown meanwhile (0.1–0.2 cells at pursuit speed),
    which puts hits near a cell edge into the free neighbour. Both messages carry the
    autopilot's boot clock, so the last sample is moved along its velocity to the scan's time.
    """
    position = state.position_ned
    assert position is not None
    v = state.velocity_ned
    if scan_time_usec <= 0 or state.position_time_ms is None or v is None:
        return position
    gap_s = scan_time_usec / 1e6 - state.position_time_ms / 1e3
    if not abs(gap_s) <= MAX_SCAN_POSITION_GAP_S or not all(
        math.isfinite(c) for c in (v.north_m_s, v.east_m_s, v.down_m_s)
    ):
        return position
    return LocalNED(
        position.north_m + v.north_m_s * gap_s,
        position.east_m + v.east_m_s * gap_s,
        position.down_m + v.down_m_s * gap_s,
    )


def obstacle_scan(
    msg: MAVLinkMessage, state: VehicleState, frame: GridFrame, now_s: float
) -> ObstacleScan:
    """Convert OBSTACLE_DISTANCE into obstacle cells around the vehicle's current position.

    Bearings are ``angle_offset + i * increment`` clockwise from North for ``frame``
    MAV_FRAME_GLOBAL/LOCAL_NED, and from the vehicle's heading for MAV_FRAME_BODY_FRD.
    ``increment_f`` (float degrees) wins over ``increment`` when non-zero.

    Raises:
        UnusableMessage: no position (or no heading for a body frame), no increment, or an
            unsupported frame.
    """
    if state.position_ned is None:
        raise UnusableMessage("no_position")
    increment_deg = msg.increment_f if msg.increment_f > 0 else float(msg.increment)
    if increment_deg <= 0:
        raise UnusableMessage("no_increment")
    offset_deg = float(msg.angle_offset)
    if msg.frame == MAV_FRAME_BODY_FRD:
        if state.heading_deg is None:
            raise UnusableMessage("no_heading")
        offset_deg += state.heading_deg
    elif msg.frame not in (MAV_FRAME_GLOBAL, MAV_FRAME_LOCAL_NED):
        raise UnusableMessage("unsupported_frame")
    cm_per_cell = frame.cell_m * 100.0
    distances: list[float | None] = []
    # what each ray saw free: up to its hit, to the range with no hit, nothing when unknown
    seen_free: list[float | None] = []
    free = unknown = 0
    for d_cm in msg.distances:
        if d_cm == UINT16_MAX or d_cm < msg.min_distance:
            distances.append(None)
            seen_free.append(0.0)
            unknown += 1
        elif d_cm > msg.max_distance:
            distances.append(None)  # max_distance + 1 is the wire's "nothing there"
            seen_free.append(None)
            free += 1
        else:
            distances.append(d_cm / cm_per_cell)
            seen_free.append(d_cm / cm_per_cell)
    x, y = frame.ned_to_point(scan_position(state, msg.time_usec))
    cells = cells_from_rays(
        x,
        y,
        distances,
        increment_deg=increment_deg,
        angle_offset_deg=offset_deg,
        width=frame.width,
        height=frame.height,
    )
    free_cells = free_cells_from_rays(
        x,
        y,
        seen_free,
        msg.max_distance / cm_per_cell,
        increment_deg=increment_deg,
        angle_offset_deg=offset_deg,
        width=frame.width,
        height=frame.height,
    )
    return ObstacleScan(frozenset(cells), (x, y), free, unknown, now_s, frozenset(free_cells))


@dataclass(frozen=True, slots=True)
class TargetSighting:
    """The target as an ADS-B receiver reported it.

    Attributes:
        icao_address: the transponder id.
        callsign: as sent, NULs stripped.
        cell: the grid cell it is over (may be off the map: the target can escape).
        position_cells: continuous ``(x, y)`` grid position.
        position_ned: local NED position.
        velocity_ned: NED velocity, None if the message had no valid heading/velocity.
        time_s: when it was observed on the adapter's clock (receive time minus ``tslc``).
    """

    icao_address: int
    callsign: str
    cell: Cell
    position_cells: tuple[float, float]
    position_ned: LocalNED
    velocity_ned: VelocityNED | None
    time_s: float


@dataclass(frozen=True, slots=True)
class TargetIdentity:
    """Which ADS-B aircraft is the target: its ICAO address and, if given, its callsign.

    Attributes:
        icao_address: the 24-bit transponder address; None takes every aircraft (only a
            lockstep or a bench without traffic may: a live flight is refused without one).
        callsign: when set, a report must carry this callsign too.
    """

    icao_address: int | None
    callsign: str | None = None

    def matches(self, sighting: TargetSighting) -> bool:
        """Whether ``sighting`` is of the target rather than other traffic."""
        if self.icao_address is not None and sighting.icao_address != self.icao_address:
            return False
        return self.callsign is None or sighting.callsign.upper() == self.callsign.upper()


def target_sighting(msg: MAVLinkMessage, frame: GridFrame, now_s: float) -> TargetSighting:
    """Convert ADSB_VEHICLE into a sighting in grid/NED terms.

    Raises:
        UnusableMessage: the coordinates are flagged invalid.
    """
    flags = msg.flags
    if not flags & ADSB_FLAGS_VALID_COORDS:
        raise UnusableMessage("no_coords")
    alt_m = msg.altitude / 1000.0 if flags & ADSB_FLAGS_VALID_ALTITUDE else frame.origin.alt_m
    ned = frame.global_to_ned(GlobalPosition(msg.lat / 1e7, msg.lon / 1e7, alt_m))
    velocity: VelocityNED | None = None
    if flags & ADSB_FLAGS_VALID_HEADING and flags & ADSB_FLAGS_VALID_VELOCITY:
        speed_m_s = msg.hor_velocity / 100.0
        heading = math.radians(msg.heading / 100.0)
        velocity = VelocityNED(
            speed_m_s * math.cos(heading), speed_m_s * math.sin(heading), -msg.ver_velocity / 100.0
        )
    callsign = (
        msg.callsign
        if isinstance(msg.callsign, str)
        else bytes(msg.callsign).decode("ascii", "replace")
    )
    point = frame.ned_to_point(ned)
    return TargetSighting(
        icao_address=msg.ICAO_address,
        callsign=callsign.rstrip("\x00 "),
        cell=frame.ned_to_cell(ned),
        position_cells=point,
        position_ned=ned,
        velocity_ned=velocity,
        time_s=now_s - msg.tslc,
    )
