"""The mission schema: frozen pydantic models of a mission file, and their validation.

A mission holds ``[mission]``, ``[map]`` with ``[[map.areas]]``, ``[target]``, ``[pursuers]`` and
``[planners]``; every key and its bounds are documented in ``mission_configs/README.md``. Errors
are raised as ``ConfigError`` naming the source and the dotted key, for example
``three_areas.toml: map.areas[1].x: end 130 > map.width 120``.

Numbers are strict (``altitude_m = "12"`` is an error, not 12.0) and bounded, so that a file that
validates can be flown (``companion.core.mission_checks.MAX_MAP_CELLS`` is the map budget).
This module and ``companion.core.mission_checks`` import only the standard library and pydantic,
so a command can reject a bad file before it pays for numpy and the rest
(``companion.core.mission_loader`` reads files; ``companion.core.mission_maps`` builds the map
layers).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from companion.core.mission_checks import FIRST_DEFAULT_SYSID, MAX_SEED, mission_problems

if TYPE_CHECKING:
    from companion.core.geometry import GridFrame

AreaKind = Literal["open", "known", "unknown"]
PlannerName = Literal["astar", "mtdstar", "iara", "straight"]
Method = Literal["bt-opp", "opp"]


class ConfigError(ValueError):
    """A mission (or other config) file is invalid.

    The message is always one line: a key or reason taken from the file (a quoted TOML key may
    hold a newline) is shown with escapes, and a key longer than ``KEY_LIMIT`` is cut.

    Attributes:
        source: the file (or a label for in-memory text).
        key: dotted path of the offending key, e.g. ``map.areas[1].x``; empty for file-level errors.
        reason: what is wrong, in words.
    """

    KEY_LIMIT = 100

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source = source
        key = _escaped(key)
        self.key = key if len(key) <= self.KEY_LIMIT else key[: self.KEY_LIMIT - 3] + "..."
        self.reason = _escaped(reason)
        where = f"{source}: {self.key}" if self.key else source
        super().__init__(f"{where}: {self.reason}")


def _escaped(text: str) -> str:
    return text if text.isprintable() else text.encode("unicode_escape").decode("ascii")


class _Frozen(BaseModel):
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


class MissionSection(_Frozen):
    """``[mission]``: identity, clock and end conditions."""

    name: Annotated[str, Field(strict=True, pattern=r"^[A-Za-z0-9_-]{1,64}$")]
    seed: Seed = 0
    tick_s: Annotated[float, _float(0.01, 60.0)] = 1.0
    max_steps: Annotated[int, _int(1, 100_000)] = 500
    capture_radius_cells: Annotated[float, _float(hi=32.0, gt=0.0)] = 1.0


class Origin(_Frozen):
    """``[map.origin]``: WGS-84 position of the NED origin (cell (0, 0)'s south-west corner)."""

    # PX4 SITL's default home (Zurich), so QGroundControl shows something familiar.
    lat_deg: Annotated[float, _float(-89.0, 89.0)] = 47.397742
    lon_deg: Annotated[float, _float(-180.0, 180.0)] = 8.545594
    alt_m: Annotated[float, _float(-500.0, 9000.0)] = 488.0


class RectangleGenerator(_Frozen):
    """Seeded random axis-aligned rectangles filling ``density`` of an area's cells."""

    kind: Literal["rectangles"] = "rectangles"
    density: Annotated[float, _float(0.0, 0.6)]
    min_size: Annotated[int, _int(1, 64)] = 2
    max_size: Annotated[int, _int(1, 64)] = 6
    seed: Seed | None = None


class AreaSpec(_Frozen):
    """``[[map.areas]]``: a column range ``[x0, x1)`` of one kind with its obstacles."""

    kind: AreaKind
    x: CellSpec
    cells: tuple[CellSpec, ...] = ()
    rows: tuple[Annotated[str, Field(strict=True)], ...] = ()
    rows_origin: CellSpec | None = None
    generator: RectangleGenerator | None = None


class MapSection(_Frozen):
    """``[map]``: size, scale, geodetic origin, flight altitude and the areas left to right."""

    width: Annotated[int, _int(2, 4096)]
    height: Annotated[int, _int(1, 4096)]
    cell_m: Annotated[float, _float(0.5, 100.0)] = 5.0
    altitude_m: Annotated[float, _float(1.0, 500.0)] = 20.0
    origin: Origin = Origin()
    areas: Annotated[tuple[AreaSpec, ...], Field(min_length=1, max_length=4096)]


class RouteSpec(_Frozen):
    """``[target.route]``: ``planned`` (shortest path on the true map to the right edge) or
    ``waypoints`` (straight legs through the listed cells)."""

    kind: Literal["planned", "waypoints"] = "planned"
    waypoints: Annotated[tuple[CellSpec, ...], Field(max_length=256)] = ()
    exit_y: Coordinate | None = None


class TargetSection(_Frozen):
    """``[target]``: the target UAV's start, speed and route."""

    start: CellSpec
    speed_cells_per_step: Annotated[float, _float(hi=10.0, gt=0.0)] = 1.0
    route: RouteSpec = RouteSpec()
    #: Range within which trackers get ADS-B sightings of the target; None = unlimited.
    detection_range_cells: Annotated[float, _float(hi=10_000.0, gt=0.0)] | None = None
    #: The target's own MAVLink system id when it is on the fleet's network (a cooperative
    #: target drone); no tracker may use it. None: the target is only seen, never heard.
    sysid: Annotated[int, _int(1, 255)] | None = None


class PursuersSection(_Frozen):
    """``[pursuers]``: the tracking UAVs."""

    count: Annotated[int, _int(1, 64)] = 1
    sysids: tuple[Annotated[int, _int(1, 255)], ...] | None = None
    starts: Annotated[tuple[CellSpec, ...], Field(max_length=64)]
    speed_ratio: Annotated[float, _float(hi=10.0, gt=0.0)] = 1.0
    method: Method = "bt-opp"
    vtbt: StrictBool = True
    vt_spacing_cells: Annotated[int, _int(1, 64)] = 3
    sensor_range_cells: Annotated[float, _float(hi=64.0, gt=0.0)] = 6.0
    prediction: StrictBool = False
    assignment: Literal["paper", "hungarian"] = "paper"

    def sysid_list(self) -> tuple[int, ...]:
        """The trackers' MAVLink system ids (default 2, 3, ...)."""
        if self.sysids is not None:
            return self.sysids
        return tuple(range(FIRST_DEFAULT_SYSID, FIRST_DEFAULT_SYSID + self.count))


class PlannersSection(_Frozen):
    """``[planners]``: which planner BT-OPP runs per area, and the planning budgets."""

    open: PlannerName = "straight"
    known: PlannerName = "iara"
    unknown: PlannerName = "mtdstar"
    expansions_per_tick: Annotated[int, _int(1, 10_000_000)] = 50_000
    wall_budget_s: Annotated[float, _float(hi=10.0, gt=0.0)] = 0.2
    iara_epsilon_start: Annotated[float, _float(1.0, 10.0)] = 2.0
    iara_epsilon_step: Annotated[float, _float(hi=10.0, gt=0.0)] = 0.5
    #: Beyond the paper: fly every planner's path with line-of-sight shortcuts. Off, a grid path
    #: is flown cell centre to cell centre, as the paper's planners do; Straight's line always
    #: is flown straight.
    shortcut_paths: StrictBool = False


class Mission(_Frozen):
    """A whole mission file."""

    mission: MissionSection
    map: MapSection
    target: TargetSection
    pursuers: PursuersSection
    planners: PlannersSection = PlannersSection()

    def frame(self) -> GridFrame:
        """The cell ↔ NED ↔ lat/lon frame of this mission."""
        # geometry pulls in numpy (through the grid); validating a file must not.
        from companion.core.geometry import GlobalPosition, GridFrame

        o = self.map.origin
        return GridFrame(
            cell_m=self.map.cell_m,
            width=self.map.width,
            height=self.map.height,
            origin=GlobalPosition(o.lat_deg, o.lon_deg, o.alt_m),
        )

    def with_overrides(self, **sections: dict[str, Any]) -> Mission:
        """A copy with some keys replaced, e.g. ``with_overrides(pursuers={"speed_ratio": 1.5})``.

        The result is re-validated, so overrides get the same checks as the file.
        """
        data = self.model_dump(mode="python")
        for section, values in sections.items():
            data[section] = {**data[section], **values}
        return parse_mission_dict(data, source="<overrides>")


def parse_mission_dict(data: dict[str, Any], source: str = "<mission>") -> Mission:
    """Validate an already-parsed mission mapping; ``source`` names it in errors.

    Raises:
        ConfigError: the first problem, with the dotted key, the value and what is allowed.
    """
    try:
        mission = Mission.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        raise ConfigError(source, _dotted(first["loc"]), _reason(first)) from None
    problem = next(iter(mission_problems(mission)), None)
    if problem is not None:
        raise ConfigError(source, *problem)
    return mission


def _dotted(loc: Sequence[int | str]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def _reason(error: Any) -> str:
    kind: str = error["type"]
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "required"
    shown = _shown(error["input"])
    return f"{error['msg']}, got {shown}" if shown else str(error["msg"])


def _shown(value: object) -> str:
    """A short rendering of a bad scalar with its TOML type; containers by type only (a value
    nested thousands deep must not be rendered)."""
    if isinstance(value, bool):
        return f"{str(value).lower()} (a boolean)"
    if isinstance(value, int | float):
        text = repr(value)
        kind = "an integer" if isinstance(value, int) else "a float"
        return f"{text if len(text) <= 40 else text[:37] + '...'} ({kind})"
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:37] + "..."
        return f"{text!r} (a string)"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list | tuple):
        return f"an array of {len(value)}"
    return ""
