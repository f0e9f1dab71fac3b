"""Where a replay finds things in a run folder (docs/run-folders.md).

A companion's own folder holds ``uav<S>.tlog``, ``mqtt-uav<S>.jsonl``, ``decisions.jsonl`` and
``mission.json``; a harness folder holds one such folder per tracker (``uav<S>/``). Any other
``.tlog`` file is played as a foreign log.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from companion.adapters.run_manifest import DECISIONS_FILE, MISSION_FILE
from companion.core.mission import Mission, parse_mission_dict

_UAV_TLOG = re.compile(r"uav(\d+)\.tlog")


class RunFolderError(ValueError):
    """A path that is not a run folder a replay can use (the message says what is missing)."""


@dataclass(frozen=True, slots=True)
class CompanionFolder:
    """One companion's files."""

    path: Path
    sysid: int

    @property
    def tlog(self) -> Path:
        return self.path / f"uav{self.sysid}.tlog"

    @property
    def traffic(self) -> Path:
        return self.path / f"mqtt-uav{self.sysid}.jsonl"

    @property
    def decisions(self) -> Path:
        return self.path / DECISIONS_FILE

    @property
    def mission(self) -> Path:
        return self.path / MISSION_FILE


def _own_tlog(folder: Path) -> CompanionFolder | None:
    for path in sorted(folder.glob("uav*.tlog")):
        match = _UAV_TLOG.fullmatch(path.name)
        if match:
            return CompanionFolder(folder, int(match.group(1)))
    return None


def companion_folders(run_dir: Path) -> list[CompanionFolder]:
    """The companion folders of ``run_dir``: itself, or its ``uav<S>/`` subfolders.

    Raises:
        RunFolderError: no companion tlog there.
    """
    own = _own_tlog(run_dir)
    if own is not None:
        return [own]
    found = [f for sub in sorted(run_dir.glob("uav*/")) if (f := _own_tlog(sub)) is not None]
    if not found:
        raise RunFolderError(f"{run_dir}: no uav<S>.tlog here or in a uav<S>/ folder")
    return sorted(found, key=lambda f: f.sysid)


def tlog_paths(source: Path) -> list[Path]:
    """The tlogs to play from ``source``: the file itself, or every companion's tlog.

    Raises:
        RunFolderError: neither a file nor a run folder with tlogs.
    """
    if source.is_file():
        return [source]
    if not source.is_dir():
        raise RunFolderError(f"{source}: no such file or folder")
    return [f.tlog for f in companion_folders(source)]


def recorded_mission(folder: CompanionFolder) -> Mission:
    """The mission the companion flew, from its ``mission.json``.

    Raises:
        RunFolderError: the folder has no ``mission.json`` (written before decision logs were).
    """
    if not folder.mission.is_file():
        raise RunFolderError(f"{folder.path}: no {MISSION_FILE}; give the mission with --mission")
    data = json.loads(folder.mission.read_text(encoding="utf-8"))
    return parse_mission_dict(data, source=str(folder.mission))
