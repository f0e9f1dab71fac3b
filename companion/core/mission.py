"""The mission schema: frozen pydantic models of a mission file, and their validation.

A mission holds ``[mission]``, ``[map]`` with ``[[map.areas]]``, ``[target]``, ``[pursuers]`` and
``[planners]``; every key and its bounds are documented in ``mission_configs/README.md``. Errors
are raised as ``ConfigError`` naming the source and the dotted key, for example
``three_areas.toml: map.areas[1].x: end 130 > map.width 120``.

Numbers are strict (``altitude_m = "12"`` is an error, not 12.0) and bounded, so that a file that
validates can be flown (``companion.core.mission_checks.MAX_MAP_CELLS`` is the map budget).
This module, ``companion.core.mission_sections`` (the section models) and
``companion.core.mission_checks`` import only the standard library and pydantic,
so a command can reject a bad file before it pays for numpy and the rest
(``companion.core.mission_loader`` reads files; ``companion.core.mission_maps`` builds the map
layers).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from pydantic import ValidationError

from companion.core.mission_checks import mission_problems
from companion.core.mission_sections import AreaKind as AreaKind
from companion.core.mission_sections import (
    FrozenModel,
    MapSection,
    MissionSection,
    PlannersSection,
    PursuersSection,
    TargetSection,
)

if TYPE_CHECKING:
    from companion.core.geometry import GridFrame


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


class Mission(FrozenModel):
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
