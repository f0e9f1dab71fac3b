"""Mission files → validated ``Mission``: bundled-name resolution, reading, TOML, validation.

Every bad file raises ``ConfigError`` naming the file and, when the problem lies in one key, the
dotted key, the value and what is allowed; the commands print it as one line and exit 2. The
file is read at most ``MAX_FILE_BYTES``, must be UTF-8, and its structure is bounded
(``companion.core.mission_toml``) before ``tomllib`` parses it.

This module imports only the standard library, pydantic and the mission schema, so
``validate_mission_file`` can run before a command imports numpy, the planners or the network
stack: a bad file fails in well under a second (``tests/core/test_mission_loader.py`` measures it).
"""

from __future__ import annotations

import importlib.util
import re
import tomllib
from pathlib import Path

from companion.core.mission import ConfigError, Mission, parse_mission_dict
from companion.core.mission_checks import live_flight_problems
from companion.core.mission_toml import key_at, structure_problem

#: Largest mission file read. The shipped ones are under 2 KiB; this leaves room for an ASCII map
#: (``rows``) of about 130 000 cells or 10 000 explicit obstacle cells (larger maps use
#: generators), and keeps a bad file's rejection under a second: 128 KiB of dense arrays takes
#: about 0.3 s to scan and parse, 1 MiB took 3 to 4 s.
MAX_FILE_BYTES = 128 * 1024

_POSITION = re.compile(r"at line (\d+), column (\d+)")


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


def validate_mission_file(path: str | Path, sysid: int | None = None) -> Mission:
    """Everything a command checks about its mission before it imports anything heavy.

    Args:
        path: a mission file, or the name of a bundled mission.
        sysid: when given, the vehicle this process flies: it must be one of the trackers, and
            the mission must be fit to fly (``mission_checks.live_flight_problems``).

    Raises:
        ConfigError: the file is missing, too large, not UTF-8, not TOML, fails validation, or
            has no tracker ``sysid``.
    """
    mission = load_mission(path)
    trackers = mission.pursuers.sysid_list()
    if sysid is not None and sysid not in trackers:
        raise ConfigError(
            str(resolve_mission_path(path)),
            "pursuers.sysids",
            f"--sysid {sysid} is not a tracker of this mission {list(trackers)}",
        )
    live = next(iter(live_flight_problems(mission)), None) if sysid is not None else None
    if live is not None:
        raise ConfigError(str(resolve_mission_path(path)), *live)
    return mission


def load_mission(path: str | Path) -> Mission:
    """Read and validate a mission TOML file (or a bundled mission by name).

    Raises:
        ConfigError: the file is missing, too large, not UTF-8, not TOML, or fails validation.
    """
    path = resolve_mission_path(path)
    return parse_mission(_read_text(path), source=str(path))


def parse_mission(text: str, source: str = "<mission>") -> Mission:
    """Validate mission TOML text; ``source`` names it in errors."""
    if len(text) > MAX_FILE_BYTES:
        raise ConfigError(source, "", f"{len(text)} characters; at most {MAX_FILE_BYTES}")
    problem = structure_problem(text)
    if problem is not None:
        raise ConfigError(source, *problem)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(source, _key_at_error(text, str(exc)), f"not valid TOML: {exc}") from None
    except RecursionError:
        # structure_problem bounds the nesting; this keeps a gap in it a config error.
        raise ConfigError(source, "", "not valid TOML: nested too deep to parse") from None
    return parse_mission_dict(data, source=source)


def _read_text(path: Path) -> str:
    source = str(path)
    try:
        with path.open("rb") as file:
            data = file.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        reason = f"cannot read mission file ({exc.strerror or exc})"
        if path.parent == Path():
            reason += f"; bundled missions: {', '.join(shipped_mission_names())}"
        raise ConfigError(source, "", reason) from exc
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(source, "", f"larger than {MAX_FILE_BYTES} bytes, the most allowed")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[: exc.start].decode("utf-8")
        line = before.count("\n") + 1
        column = len(before) - (before.rfind("\n") + 1) + 1
        raise ConfigError(
            source,
            key_at(before),
            f"not UTF-8: byte 0x{data[exc.start]:02x} at line {line}, column {column}",
        ) from None


def _key_at_error(text: str, message: str) -> str:
    match = _POSITION.search(message)
    if match is None:
        return ""
    line, column = int(match[1]), int(match[2])
    lines = text.split("\n")
    offset = sum(len(s) + 1 for s in lines[: line - 1]) + column - 1
    return key_at(text[:offset])
