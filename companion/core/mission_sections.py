"""The sections of a mission file as pydantic models: ``[mission]``, ``[map]`` with its areas and
its changing obstacles, ``[target]``, ``[pursuers]``, ``[planners]``.

Standard library and pydantic only (validation stays fast and light); every number and boolean
is strict, so ``altitude_m = "12"`` is an error, not a coercion. The cross-field checks are in
``companion.core.mission_checks``, the whole-file model in ``companion.core.mission``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from companion.core.lease import DEFAULT_LEADER_LEASE_S

#: Seeds are 32-bit: every RNG the simulator seeds takes them as they are.
MAX_SEED = 2**32 - 1
#: Trackers without explicit sysids are 2, 3, ...: sysid 1 stays free for a single vehicle (the
#: PX4 SITL convention) or a cooperative target (``target.sysid``).
FIRST_DEFAULT_SYSID = 2

#: ICAO addresses are 24 bits.
MAX_ICAO_ADDRESS = 2**24 - 1
#: Most decoy aircraft the mock may fly.
MAX_DECOYS = 16
#: Trackers keep at least this far apart by default: one default cell, so trackers may still
#: start on neighbouring cells of a 5 m grid.
DEFAULT_SEPARATION_M = 5.0

AreaKind = Literal["open", "known", "unknown"]
PlannerName = Literal["astar", "mtdstar", "iara", "straight"]
Method = Literal["bt-opp", "opp"]
#: How a planned path is flown (``companion.core.path_following``).
PathFollowing = Literal["any_angle", "cell_centres"]


class FrozenModel(BaseModel):
    # Containers stay lax (TOML arrays become tuples); every number and bool is strict.
    model_config = ConfigDict(frozen=True, extra="forbid", strict=False)


def _float(lo: float | None = None, hi: float | None = None, *, gt: float | None = None) -> Any:
    return Field(strict=True, ge=lo, le=hi, gt=gt, allow_inf_nan=False)


def _int(lo: int | None = None, hi: int | None = None) -> Any:
    return Field(strict=True, ge=lo, le=hi)


StrictBool = Annotated[bool, Field(strict=True)]
Coordinate = Annotated[int, _int(-(2**31), 2**31 - 1)]
CellSpec = tuple[Coordinate, Coordinate]
Seed = Annotated[int, _int(0, MAX_SEED)]


class MissionSection(FrozenModel):
    """``[mission]``: identity, clock and end conditions."""

    name: Annotated[str, Field(strict=True, pattern=r"^[A-Za-z0-9_-]{1,64}$")]
    seed: Seed = 0
    tick_s: Annotated[float, _float(0.01, 60.0)] = 1.0
    max_steps: Annotated[int, _int(1, 100_000)] = 500
    capture_radius_cells: Annotated[float, _float(hi=32.0, gt=0.0)] = 1.0


class Origin(FrozenModel):
    """``[map.origin]``: WGS-84 position of the NED origin (cell (0, 0)'s south-west corner)."""

    # PX4 SITL's default home (Zurich), so QGroundControl shows something familiar.
    lat_deg: Annotated[float, _float(-89.0, 89.0)] = 47.397742
    lon_deg: Annotated[float, _float(-180.0, 180.0)] = 8.545594
    alt_m: Annotated[float, _float(-500.0, 9000.0)] = 488.0


class RectangleGenerator(FrozenModel):
    """Seeded random axis-aligned rectangles filling ``density`` of an area's cells."""

    kind: Literal["rectangles"] = "rectangles"
    density: Annotated[float, _float(0.0, 0.6)]
    min_size: Annotated[int, _int(1, 64)] = 2
    max_size: Annotated[int, _int(1, 64)] = 6
    seed: Seed | None = None


class AreaSpec(FrozenModel):
    """``[[map.areas]]``: a column range ``[x0, x1)`` of one kind with its obstacles."""

    kind: AreaKind
    x: CellSpec
    cells: tuple[CellSpec, ...] = ()
    rows: tuple[Annotated[str, Field(strict=True)], ...] = ()
    rows_origin: CellSpec | None = None
    generator: RectangleGenerator | None = None


class MapChanges(FrozenModel):
    """``[map.changes]``: obstacles that appear in the unknown areas and disappear again.

    A seeded schedule (``companion.core.map_changes``): every ``period_steps`` steps from
    ``first_step`` on, up to ``cells_per_change`` free cells of the unknown areas become blocked
    for ``min_duration_steps`` to ``max_duration_steps`` steps, at most ``max_active`` at once.
    """

    enabled: StrictBool = False
    first_step: Annotated[int, _int(1, 100_000)] = 10
    period_steps: Annotated[int, _int(1, 100_000)] = 10
    cells_per_change: Annotated[int, _int(1, 256)] = 4
    min_duration_steps: Annotated[int, _int(1, 100_000)] = 10
    max_duration_steps: Annotated[int, _int(1, 100_000)] = 40
    max_active: Annotated[int, _int(1, 4096)] = 32
    seed: Seed | None = None


class MapSection(FrozenModel):
    """``[map]``: size, scale, geodetic origin, flight altitude, the areas left to right, and
    the obstacles that change during the run."""

    width: Annotated[int, _int(2, 4096)]
    height: Annotated[int, _int(1, 4096)]
    cell_m: Annotated[float, _float(0.5, 100.0)] = 5.0
    altitude_m: Annotated[float, _float(1.0, 500.0)] = 20.0
    origin: Origin = Origin()
    areas: Annotated[tuple[AreaSpec, ...], Field(min_length=1, max_length=4096)]
    changes: MapChanges = MapChanges()
    #: How far inside the map's edge every tracker setpoint stays (``companion.core.separation``);
    #: None: half a cell, so every cell centre is still a legal setpoint.
    fence_margin_m: Annotated[float, _float(0.0, 1000.0)] | None = None

    def fence_margin_cells(self) -> float:
        """The fence margin in cells (``fence_margin_m``, or half a cell by default)."""
        return 0.5 if self.fence_margin_m is None else self.fence_margin_m / self.cell_m


class RouteSpec(FrozenModel):
    """``[target.route]``: ``planned`` (shortest path on the true map to the right edge),
    ``waypoints`` (straight legs through the listed cells) or ``evasive`` (runs from the
    trackers step by step, never exits: ``sitl_mock.evasion``; waypoints and exit_y unused)."""

    kind: Literal["planned", "waypoints", "evasive"] = "planned"
    waypoints: Annotated[tuple[CellSpec, ...], Field(max_length=256)] = ()
    exit_y: Coordinate | None = None


class TargetSection(FrozenModel):
    """``[target]``: the target UAV's start, speed and route."""

    start: CellSpec
    speed_cells_per_step: Annotated[float, _float(hi=10.0, gt=0.0)] = 1.0
    route: RouteSpec = RouteSpec()
    #: Range within which trackers get ADS-B sightings of the target; None = unlimited.
    detection_range_cells: Annotated[float, _float(hi=10_000.0, gt=0.0)] | None = None
    #: The target's own MAVLink system id when it is on the fleet's network (a cooperative
    #: target drone); no tracker may use it. None: the target is only seen, never heard.
    sysid: Annotated[int, _int(1, 255)] | None = None
    #: The 24-bit ICAO address of the target's ADS-B transponder: only ADSB_VEHICLE with this
    #: address is the target, all other traffic is ignored and counted. A live companion refuses
    #: to fly without it (``companion.core.mission_checks.live_flight_problems``).
    icao_address: Annotated[int, _int(1, MAX_ICAO_ADDRESS)] | None = None
    #: The target's ADS-B callsign; when given, a report must carry it too.
    callsign: Annotated[str, Field(strict=True, pattern=r"^[A-Z0-9]{1,8}$")] | None = None
    #: The mock only: this many other ADS-B aircraft in the air (``sitl_mock.decoys``), some
    #: shadowing the target a few cells away, the others crossing the map.
    decoys: Annotated[int, _int(0, MAX_DECOYS)] = 0


class PursuersSection(FrozenModel):
    """``[pursuers]``: the tracking UAVs."""

    count: Annotated[int, _int(1, 64)] = 1
    sysids: tuple[Annotated[int, _int(1, 255)], ...] | None = None
    starts: Annotated[tuple[CellSpec, ...], Field(max_length=64)]
    #: A live companion refuses to fly a vehicle farther than this from its start cell's centre.
    start_tolerance_m: Annotated[float, _float(hi=1000.0, gt=0.0)] = 10.0
    speed_ratio: Annotated[float, _float(hi=10.0, gt=0.0)] = 1.0
    method: Method = "bt-opp"
    vtbt: StrictBool = True
    vt_spacing_cells: Annotated[int, _int(1, 64)] = 3
    sensor_range_cells: Annotated[float, _float(hi=64.0, gt=0.0)] = 6.0
    prediction: StrictBool = False
    assignment: Literal["paper", "hungarian"] = "paper"
    #: How each tracker picks its goal (``companion.core.strategies``): ``paper`` is the
    #: paper's chase (main hunter at the target, VTB-T virtual targets for the others);
    #: ``intercept`` meets the target on its predicted track with the others cutting it off
    #: ahead (docs/strategies.md); ``voronoi`` shrinks the target's geodesic Voronoi cell (for
    #: an evasive target, docs/evasive-target.md).
    strategy: Literal["paper", "intercept", "voronoi"] = "paper"
    #: The least distance between two trackers (``companion.core.separation``); starts closer
    #: than this are refused.
    separation_m: Annotated[float, _float(0.0, 1000.0)] = DEFAULT_SEPARATION_M
    #: The trackers' horizontal acceleration limit (m/s²); None = the autopilot's default
    #: (PX4's MPC_ACC_HOR, 3 m/s²); "unlimited" = full speed at once, the paper's grid move.
    acceleration_mps2: Annotated[float, _float(hi=50.0, gt=0.0)] | Literal["unlimited"] | None = (
        None
    )
    #: The main hunter's lease in simulated seconds (``companion.core.lease``): it keeps the role
    #: only while it has heard a peer within this long.
    leader_lease_s: Annotated[float, _float(hi=600.0, gt=0.0)] = DEFAULT_LEADER_LEASE_S

    def sysid_list(self) -> tuple[int, ...]:
        """The trackers' MAVLink system ids (default 2, 3, ...)."""
        if self.sysids is not None:
            return self.sysids
        return tuple(range(FIRST_DEFAULT_SYSID, FIRST_DEFAULT_SYSID + self.count))


class PlannersSection(FrozenModel):
    """``[planners]``: which planner BT-OPP runs per area, and the planning budgets."""

    open: PlannerName = "straight"
    known: PlannerName = "iara"
    unknown: PlannerName = "mtdstar"
    expansions_per_tick: Annotated[int, _int(1, 10_000_000)] = 50_000
    wall_budget_s: Annotated[float, _float(hi=10.0, gt=0.0)] = 0.2
    iara_epsilon_start: Annotated[float, _float(1.0, 10.0)] = 2.0
    iara_epsilon_step: Annotated[float, _float(hi=10.0, gt=0.0)] = 0.5
    #: ``any_angle``: every planner's path is flown with line-of-sight shortcuts through cells
    #: the tracker knows to be free; ``cell_centres``: a grid planner's path is flown cell centre
    #: to cell centre, as the paper's planners move (Straight's line is flown straight in both).
    path_following: PathFollowing = "any_angle"
