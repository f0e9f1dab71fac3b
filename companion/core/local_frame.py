"""The vehicle's local NED frame against the mission's map frame: one offset, both directions.

An autopilot's LOCAL_POSITION_NED (and the SET_POSITION_TARGET_LOCAL_NED it obeys) is relative
to *its* local origin: on PX4 where the EKF initialised (usually home), on ArduPilot the EKF
origin. The mission's map frame has its origin at the map's south-west corner
(``GridFrame.origin``, docs/architecture.md §4.1). ``LocalFrame`` is where the vehicle's origin
lies in the map frame; the MAVLink session applies it, and only it, to every position crossing
the link.

The offset is horizontal only: altitudes stay relative to the vehicle's own origin (the ground
it started from), so a mission origin whose AMSL altitude is off by tens of metres cannot fly a
vehicle into the ground. Both tangent planes share their axes; over the few kilometres a mission
spans they differ by millimetres.

``resolve_frame`` turns what the vehicle reported (``FrameEvidence``) into a ``LocalFrame`` or a
``FrameProblem`` saying why the companion must not fly: the origin is unknown, the reports
contradict each other, or the vehicle is not where the mission puts it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.core.grid import Cell

#: Reports of one vehicle (origin, home, local vs. global position) that disagree by more than
#: this, horizontally, describe two frames: the companion refuses to guess which is right.
FRAME_CONSISTENCY_M = 5.0

#: How the offset was learned: from GPS_GLOBAL_ORIGIN, from HOME_POSITION (its global position
#: minus its local one), or assumed (the map frame itself, before anything was learned).
FrameSource = Literal["GPS_GLOBAL_ORIGIN", "HOME_POSITION", "map"]
ProblemKind = Literal["origin_unknown", "inconsistent", "not_at_start"]


@dataclass(frozen=True, slots=True)
class LocalFrame:
    """Where the vehicle's local NED origin lies in the mission's map frame, metres.

    Attributes:
        north_m, east_m: the vehicle origin's map-frame position.
        source: how it was learned.
    """

    north_m: float
    east_m: float
    source: FrameSource = "map"

    def to_map(self, local: LocalNED) -> LocalNED:
        """A position in the vehicle's local frame, in the map frame."""
        return LocalNED(local.north_m + self.north_m, local.east_m + self.east_m, local.down_m)

    def to_vehicle(self, ned: LocalNED) -> LocalNED:
        """A map-frame position in the vehicle's local frame."""
        return LocalNED(ned.north_m - self.north_m, ned.east_m - self.east_m, ned.down_m)


#: The identity: the vehicle's local origin is the map's corner (nothing learned yet).
MAP_FRAME = LocalFrame(0.0, 0.0, "map")


@dataclass(frozen=True, slots=True)
class FrameEvidence:
    """What the vehicle said about its frame; None = not heard.

    Attributes:
        origin: GPS_GLOBAL_ORIGIN.
        home: HOME_POSITION's latitude/longitude/altitude.
        home_local: HOME_POSITION's x/y/z (local frame).
        position_local: LOCAL_POSITION_NED.
        position_global: GLOBAL_POSITION_INT.
    """

    origin: GlobalPosition | None = None
    home: GlobalPosition | None = None
    home_local: LocalNED | None = None
    position_local: LocalNED | None = None
    position_global: GlobalPosition | None = None

    def missing(self) -> list[str]:
        """The messages still needed before ``resolve_frame`` can decide (empty: none)."""
        needed = []
        if self.origin is None and (self.home is None or self.home_local is None):
            needed.append("GPS_GLOBAL_ORIGIN or HOME_POSITION")
        if self.position_local is None:
            needed.append("LOCAL_POSITION_NED")
        if self.position_global is None:
            needed.append("GLOBAL_POSITION_INT")
        return needed


@dataclass(frozen=True, slots=True)
class FrameProblem:
    """Why the companion must not fly in this frame.

    Attributes:
        kind: ``origin_unknown``, ``inconsistent`` or ``not_at_start``.
        detail: one line for the user.
    """

    kind: ProblemKind
    detail: str


def _horizontal_m(a: LocalNED, b: LocalNED) -> float:
    return math.hypot(a.north_m - b.north_m, a.east_m - b.east_m)


def frame_from_origin(frame: GridFrame, origin: GlobalPosition) -> LocalFrame:
    """The offset given the global position of the vehicle's local origin."""
    at = frame.global_to_ned(origin)
    return LocalFrame(at.north_m, at.east_m, "GPS_GLOBAL_ORIGIN")


def frame_from_home(frame: GridFrame, home: GlobalPosition, home_local: LocalNED) -> LocalFrame:
    """The offset given home's global position and its position in the local frame."""
    at = frame.global_to_ned(home)
    return LocalFrame(
        at.north_m - home_local.north_m, at.east_m - home_local.east_m, "HOME_POSITION"
    )


def resolve_frame(
    frame: GridFrame,
    evidence: FrameEvidence,
    start_cell: Cell,
    start_tolerance_m: float,
    consistency_m: float = FRAME_CONSISTENCY_M,
) -> LocalFrame | FrameProblem:
    """The vehicle's frame, cross-checked, and the vehicle at its start; or why not.

    GPS_GLOBAL_ORIGIN is taken when reported, else HOME_POSITION; every other report present
    (home, the global position) must agree with it within ``consistency_m``. The vehicle must
    then be within ``start_tolerance_m`` of its start cell's centre, horizontally.
    """
    missing = evidence.missing()
    local, fix = evidence.position_local, evidence.position_global
    if missing or local is None or fix is None:
        return FrameProblem("origin_unknown", "no " + ", no ".join(missing) + " from the vehicle")
    candidates: list[LocalFrame] = []
    if evidence.origin is not None:
        candidates.append(frame_from_origin(frame, evidence.origin))
    if evidence.home is not None and evidence.home_local is not None:
        candidates.append(frame_from_home(frame, evidence.home, evidence.home_local))
    chosen = candidates[0]
    for other in candidates[1:]:
        gap_m = math.hypot(other.north_m - chosen.north_m, other.east_m - chosen.east_m)
        if not gap_m <= consistency_m:
            return FrameProblem(
                "inconsistent",
                f"GPS_GLOBAL_ORIGIN and HOME_POSITION place the local origin {gap_m:.1f} m apart",
            )
    here = chosen.to_map(local)
    gps = frame.global_to_ned(fix)
    gap_m = _horizontal_m(here, gps)
    if not gap_m <= consistency_m:
        return FrameProblem(
            "inconsistent",
            f"LOCAL_POSITION_NED and GLOBAL_POSITION_INT disagree by {gap_m:.1f} m"
            f" with the origin from {chosen.source}",
        )
    start = frame.cell_centre_ned(start_cell, 0.0)
    off_m = _horizontal_m(here, start)
    if not off_m <= start_tolerance_m:
        x, y = frame.ned_to_point(here)
        return FrameProblem(
            "not_at_start",
            f"the vehicle is {off_m:.1f} m from its start cell {list(start_cell)}"
            f" (at cell [{x:.1f}, {y:.1f}]; tolerance {start_tolerance_m:g} m)",
        )
    return chosen
