"""What one pursuer tick knows: its own state, the target estimate, the peers and the sensing.

The lockstep simulator and the live companion build an ``Observation`` once per step and hand it
to ``Pursuer.tick``; the behaviour trees read it from the blackboard. Positions are continuous
grid coordinates in cells (``x`` East, ``y`` North); velocities are in cells per step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from companion.core.grid import Cell
from companion.core.vtbt import VtAssignment

__all__ = ["Observation", "PeerObs", "ReportedCells", "TargetObs", "VehicleObs"]


def _require_finite(label: str, *values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{label} must be finite, got {values}")


@dataclass(frozen=True, slots=True)
class VehicleObs:
    """This tracker's own state.

    Attributes:
        sysid: MAVLink system id; must match the pursuer's.
        x: position East in cells (continuous; the cell is ``floor(x)``).
        y: position North in cells.
        vx: velocity East in cells per step, if known.
        vy: velocity North in cells per step, if known.
    """

    sysid: int
    x: float
    y: float
    vx: float | None = None
    vy: float | None = None

    def __post_init__(self) -> None:
        _require_finite(f"vehicle {self.sysid} position", self.x, self.y)


@dataclass(frozen=True, slots=True)
class TargetObs:
    """The fused target estimate (ADS-B sighting, own or a peer's).

    Attributes:
        x: position East in cells.
        y: position North in cells.
        vx: velocity East in cells per step, if estimated.
        vy: velocity North in cells per step, if estimated.
        age_steps: how many steps old the sighting is.
    """

    x: float
    y: float
    vx: float | None = None
    vy: float | None = None
    age_steps: int = 0

    def __post_init__(self) -> None:
        _require_finite("target position", self.x, self.y)


@dataclass(frozen=True, slots=True)
class PeerObs:
    """Another tracker as last heard over MQTT.

    Attributes:
        sysid: the peer's system id.
        x: position East in cells.
        y: position North in cells.
        role: the role the peer last announced, if any (informational; roles are recomputed).
        age_steps: how many steps old the report is (the caller drops lost peers).
    """

    sysid: int
    x: float
    y: float
    role: str | None = None
    age_steps: int = 0

    def __post_init__(self) -> None:
        _require_finite(f"peer {self.sysid} position", self.x, self.y)


@dataclass(frozen=True, slots=True)
class ReportedCells:
    """Obstacle cells one peer reported (hearsay: see ``companion.core.hearsay``).

    Attributes:
        reporter: the peer's sysid.
        cells: the cells, already judged plausible for that reporter
            (``companion.core.plausibility.obstacle_reports``).
    """

    reporter: int
    cells: tuple[Cell, ...]


@dataclass(frozen=True, slots=True)
class Observation:
    """Everything one tick knows.

    Attributes:
        step: the tick index (one step = one BT tick).
        time_s: mission time in seconds (informational; the core never reads a clock).
        own: this tracker's state.
        target: the target estimate, None when there is none.
        peers: the other trackers.
        sensed_cells: obstacle cells sensed since the last tick and taken as fact: this
            tracker's own (live), or every tracker's (lockstep, where sharing is exact); cells
            off the map are ignored.
        vt_assignment: the VTB-T assignment received from the main hunter (when this tracker
            is not the main hunter), None if none.
        reported_cells: obstacle cells peers reported since the last tick, per reporter: hearsay,
            which this tracker's own sensing overrules and which can never cut it off from
            the target.
        free_cells: cells this tracker's own sensor saw free since the last tick
            (``companion.core.sensing.free_cells_from_rays``).
    """

    step: int
    time_s: float
    own: VehicleObs
    target: TargetObs | None = None
    peers: tuple[PeerObs, ...] = ()
    sensed_cells: tuple[Cell, ...] = ()
    vt_assignment: VtAssignment | None = None
    reported_cells: tuple[ReportedCells, ...] = ()
    free_cells: tuple[Cell, ...] = ()
