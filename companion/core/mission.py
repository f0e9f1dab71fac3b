"""Mission files: TOML → validated, frozen pydantic models → the map layers both packages use.

A mission holds ``[mission]``, ``[map]`` with ``[[map.areas]]``, ``[target]``, ``[pursuers]`` and
``[planners]``; every key is documented in ``mission_configs/README.md``. Validation errors are
raised as ``ConfigError`` naming the file and the dotted key, for example
``three_areas.toml: map.areas[1].x: end 130 > map.width 120``.

``build_maps`` turns the area specs into the true occupancy (what the world and the mock know) and
the known-obstacle mask (what a tracker is told before take-off). It is deterministic: obstacle
generators draw from their own seed, or from the mission seed and the area's index.
"""

from __future__ import annotations

import importlib.util
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from companion.core.geometry import GlobalPosition, GridFrame
from companion.core.grid import Cell, Grid

if TYPE_CHECKING:
    from numpy.typing import NDArray

AreaKind = Literal["open", "known", "unknown"]
PlannerName = Literal["astar", "mtdstar", "iara", "straight"]
Method = Literal["bt-opp", "opp"]


class ConfigError(ValueError):
    """A mission (or other config) file is invalid.

    Attributes:
        source: the file (or a label for in-memory text).
        key: dotted path of the offending key, e.g. ``map.areas[1].x``; empty for file-level errors.
        reason: what is wrong, in words.
    """

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source = source
        self.key = key
        self.reason = reason
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {reason}")


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", strict=False)


CellSpec = tuple[int, int]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]


class MissionSection(_Frozen):
    """``[mission]``: identity, clock and end conditions."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_-]{1,64}$")]
    seed: int = 0
    tick_s: PositiveFloat = 1.0
    max_steps: Annotated[int, Field(ge=1, le=100_000)] = 500
    capture_radius_cells: PositiveFloat = 1.0


class Origin(_Frozen):
    """``[map.origin]``: WGS-84 position of the NED origin (cell (0, 0)'s south-west corner)."""

    # PX4 SITL's default home (Zurich), so QGroundControl shows something familiar.
    lat_deg: Annotated[float, Field(ge=-89.0, le=89.0, allow_inf_nan=False)] = 47.397742
    lon_deg: Annotated[float, Field(ge=-180.0, le=180.0, allow_inf_nan=False)] = 8.545594
    alt_m: Annotated[float, Field(allow_inf_nan=False)] = 488.0


class RectangleGenerator(_Frozen):
    """Seeded random axis-aligned rectangles filling ``density`` of an area's cells."""

    kind: Literal["rectangles"] = "rectangles"
    density: Annotated[float, Field(ge=0.0, le=0.6, allow_inf_nan=False)]
    min_size: Annotated[int, Field(ge=1, le=64)] = 2
    max_size: Annotated[int, Field(ge=1, le=64)] = 6
    seed: int | None = None


class AreaSpec(_Frozen):
    """``[[map.areas]]``: a column range ``[x0, x1)`` of one kind with its obstacles."""

    kind: AreaKind
    x: CellSpec
    cells: tuple[CellSpec, ...] = ()
    rows: tuple[str, ...] = ()
    rows_origin: CellSpec | None = None
    generator: RectangleGenerator | None = None


class MapSection(_Frozen):
    """``[map]``: size, scale, geodetic origin, flight altitude and the areas left to right."""

    width: Annotated[int, Field(ge=2, le=4096)]
    height: Annotated[int, Field(ge=1, le=4096)]
    cell_m: PositiveFloat = 5.0
    altitude_m: PositiveFloat = 20.0
    origin: Origin = Origin()
    areas: Annotated[tuple[AreaSpec, ...], Field(min_length=1)]


class RouteSpec(_Frozen):
    """``[target.route]``: ``planned`` (shortest path on the true map to the right edge) or
    ``waypoints`` (straight legs through the listed cells)."""

    kind: Literal["planned", "waypoints"] = "planned"
    waypoints: tuple[CellSpec, ...] = ()
    exit_y: int | None = None


class TargetSection(_Frozen):
    """``[target]``: the target UAV's start, speed and route."""

    start: CellSpec
    speed_cells_per_step: Annotated[float, Field(gt=0, le=10, allow_inf_nan=False)] = 1.0
    route: RouteSpec = RouteSpec()
    #: Range within which trackers get ADS-B sightings of the target; None = unlimited.
    detection_range_cells: PositiveFloat | None = None


class PursuersSection(_Frozen):
    """``[pursuers]``: the tracking UAVs."""

    count: Annotated[int, Field(ge=1, le=64)] = 1
    sysids: tuple[Annotated[int, Field(ge=1, le=254)], ...] | None = None
    starts: tuple[CellSpec, ...]
    speed_ratio: Annotated[float, Field(gt=0, le=10, allow_inf_nan=False)] = 1.0
    method: Method = "bt-opp"
    vtbt: bool = True
    vt_spacing_cells: Annotated[int, Field(ge=1, le=64)] = 3
    sensor_range_cells: Annotated[float, Field(gt=0, le=64, allow_inf_nan=False)] = 6.0
    prediction: bool = False
    assignment: Literal["paper", "hungarian"] = "paper"

    def sysid_list(self) -> tuple[int, ...]:
        """The trackers' MAVLink system ids (default 2, 3, ...: sysid 1 is the target's)."""
        if self.sysids is not None:
            return self.sysids
        return tuple(range(2, 2 + self.count))


class PlannersSection(_Frozen):
    """``[planners]``: which planner BT-OPP runs per area, and the planning budgets."""

    open: PlannerName = "straight"
    known: PlannerName = "iara"
    unknown: PlannerName = "mtdstar"
    expansions_per_tick: Annotated[int, Field(ge=1)] = 50_000
    wall_budget_s: PositiveFloat = 0.2
    iara_epsilon_start: Annotated[float, Field(ge=1.0, le=10.0)] = 2.0
    iara_epsilon_step: Annotated[float, Field(gt=0.0, le=10.0)] = 0.5
    #: Beyond the paper: fly every planner's path with line-of-sight shortcuts. Off, a grid path
    #: is flown cell centre to cell centre, as the paper's planners do; Straight's line always
    #: is flown straight.
    shortcut_paths: bool = False


class Mission(_Frozen):
    """A whole mission file."""

    mission: MissionSection
    map: MapSection
    target: TargetSection
    pursuers: PursuersSection
    planners: PlannersSection = PlannersSection()

    def frame(self) -> GridFrame:
        """The cell ↔ NED ↔ lat/lon frame of this mission."""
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


# -- loading ----------------------------------------------------------------------------------


def _dotted(loc: Sequence[int | str]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def shipped_missions_dir() -> Path:
    """The folder of the bundled missions.

    A wheel carries ``mission_configs/`` as the data-only package ``companion.missions``; a
    source checkout (and an editable install of it) has them at the repository root.
    """
    try:
        spec = importlib.util.find_spec("companion.missions")
    except ImportError:
        spec = None
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    return Path(__file__).resolve().parents[2] / "mission_configs"


def shipped_mission_names() -> list[str]:
    """Names of the bundled missions (``open_field``, ``three_areas``, ...), sorted."""
    return sorted(p.stem for p in shipped_missions_dir().glob("*.toml"))


def resolve_mission_path(path: str | Path) -> Path:
    """A mission argument as a file: a path as given, or a bare bundled name.

    ``three_areas`` or ``three_areas.toml`` with no such file here means the bundled mission,
    so the demos work from any directory and from a non-editable install.
    """
    path = Path(path)
    if path.exists() or path.parent != Path():
        return path
    name = path.name if path.suffix == ".toml" else f"{path.name}.toml"
    shipped = shipped_missions_dir() / name
    return shipped if shipped.is_file() else path


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission TOML file (or a bundled mission by name).

    Raises:
        ConfigError: the file is missing, not TOML, or fails validation (names the dotted key).
    """
    path = resolve_mission_path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        reason = f"cannot read mission file ({exc.strerror or exc})"
        if path.parent == Path():
            reason += f"; bundled missions: {', '.join(shipped_mission_names())}"
        raise ConfigError(source, "", reason) from exc
    return parse_mission(text, source=source)


def parse_mission(text: str, source: str = "<mission>") -> Mission:
    """Validate mission TOML text; ``source`` names it in errors."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, "", f"not valid TOML: {exc}") from exc
    return parse_mission_dict(data, source=source)


def parse_mission_dict(data: dict[str, Any], source: str = "<mission>") -> Mission:
    """Validate an already-parsed mission mapping."""
    try:
        mission = Mission.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        key = _dotted(first["loc"])
        reason = first["msg"]
        if first["type"] == "extra_forbidden":
            reason = "unknown key"
        raise ConfigError(source, key, reason) from None
    problems = list(_semantic_problems(mission))
    if problems:
        key, reason = problems[0]
        raise ConfigError(source, key, reason)
    # Building the maps checks what only the generated map can tell (free starts, a route).
    try:
        build_maps(mission)
    except _MapProblem as exc:
        raise ConfigError(source, exc.key, exc.reason) from None
    return mission


def _in_map(cell: CellSpec, width: int, height: int) -> bool:
    return 0 <= cell[0] < width and 0 <= cell[1] < height


def _semantic_problems(m: Mission) -> Iterable[tuple[str, str]]:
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
            ox, oy = area.rows_origin if area.rows_origin is not None else (x0, 0)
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
        if area.generator is not None and area.generator.min_size > area.generator.max_size:
            yield f"{key}.generator.min_size", "min_size must be <= max_size"
    if expected_x0 != width and all(a.x[1] <= width for a in m.map.areas):
        yield "map.areas", f"areas end at x={expected_x0} but map.width is {width}"

    if not _in_map(m.target.start, width, height):
        yield "target.start", f"cell {list(m.target.start)} is outside the {width}x{height} map"
    for j, wp in enumerate(m.target.route.waypoints):
        if not _in_map(wp, width, height):
            yield f"target.route.waypoints[{j}]", f"cell {list(wp)} is outside the map"
    if m.target.route.kind == "waypoints" and not m.target.route.waypoints:
        yield "target.route.waypoints", "a waypoints route needs at least one waypoint"
    if m.target.route.exit_y is not None and not 0 <= m.target.route.exit_y < height:
        yield "target.route.exit_y", f"{m.target.route.exit_y} is outside 0..{height - 1}"

    p = m.pursuers
    if p.sysids is not None:
        if len(p.sysids) != p.count:
            yield "pursuers.sysids", f"{len(p.sysids)} sysids for count = {p.count}"
        if len(set(p.sysids)) != len(p.sysids):
            yield "pursuers.sysids", "sysids must be unique"
    if len(p.starts) != p.count:
        yield "pursuers.starts", f"{len(p.starts)} starts for count = {p.count}"
    for j, start in enumerate(p.starts):
        if not _in_map(start, width, height):
            yield f"pursuers.starts[{j}]", f"cell {list(start)} is outside the {width}x{height} map"


# -- map layers -------------------------------------------------------------------------------


class _MapProblem(Exception):
    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"{key}: {reason}")
        self.key = key
        self.reason = reason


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
    """Build the true occupancy and the known mask of a (validated) mission.

    Raises:
        _MapProblem: a start lies on an explicit obstacle (wrapped into ConfigError by parsing).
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
    for key, cell in [("target.start", mission.target.start)] + [
        (f"pursuers.starts[{j}]", s) for j, s in enumerate(mission.pursuers.starts)
    ]:
        if truth[cell[1], cell[0]]:
            raise _MapProblem(key, f"cell {list(cell)} is an obstacle")
    return MissionMaps(truth=truth, known=known, area_kinds=area_kinds(mission))
