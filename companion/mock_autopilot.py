"""The mock autopilot of ``companion --mock``: ``sitl-mock serve`` as a child process.

``--mock`` flies a bundled mission unless given one (open_field, or single for sysid 1) against
a mock started on a free port, its MAVLink link signed with a key made for the run unless
``--insecure``; the companion stops the mock after landing, by the pid it started.
"""

from __future__ import annotations

import asyncio
import contextlib
import sys
from collections.abc import AsyncIterator, Sequence
from pathlib import Path

from companion.core.mission import ConfigError
from companion.core.mission_loader import shipped_missions_dir
from companion.processes import (
    SERVE_READY_PREFIX,
    ChildFailed,
    free_udp_port,
    read_ready_line_async,
    stop_async,
)

DEFAULT_MOCK_MISSION = shipped_missions_dir() / "open_field.toml"
#: Without --mission, --mock flies the first of these bundled missions that has the sysid:
#: open_field for sysid 2, single (one vehicle, as one PX4 SITL) for sysid 1.
MOCK_MISSIONS = (DEFAULT_MOCK_MISSION, shipped_missions_dir() / "single.toml")
MOCK_START_TIMEOUT_S = 20.0
#: The mock flushes its logs on SIGTERM; past this it is killed.
MOCK_STOP_GRACE_S = 1.5
#: With --mock, the run's fresh MAVLink signing key, in the run folder.
MOCK_KEY_FILE = "mavlink.key"


@contextlib.asynccontextmanager
async def mock_autopilot(
    mission: Path,
    sysid: int,
    speed: float,
    flavour: str,
    out: Path,
    signing_key_file: Path | None,
    gcs: Sequence[str] = (),
    *,
    child_pids: set[int],
) -> AsyncIterator[tuple[str, int]]:
    """Run ``sitl-mock serve`` as a child process; yields (the companion's URL, its pid).

    Its pid goes into ``child_pids`` at once, so a companion giving up can kill it.
    """
    port = free_udp_port()
    base_port = port - (sysid - 1)
    if base_port < 1:
        raise ConfigError("--sysid", "sysid", f"{sysid} is too large for a free port")
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "sitl_mock",
        "serve",
        str(mission),
        "--speed",
        f"{speed:g}",
        "--flavour",
        flavour,
        "--base-port",
        str(base_port),
        "--out",
        str(out),
        *(["--signing-key-file", str(signing_key_file)] if signing_key_file else []),
        # The companion lands after the chase: keep the mock up until it stops it.
        "--grace-s",
        "120",
        *gcs,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    child_pids.add(proc.pid)
    try:
        try:
            await read_ready_line_async(
                proc, SERVE_READY_PREFIX, MOCK_START_TIMEOUT_S, name="sitl-mock serve"
            )
        except ChildFailed as exc:
            raise RuntimeError(str(exc)) from None
        yield f"udpin:127.0.0.1:{port}", proc.pid
    finally:
        await stop_async(proc, MOCK_STOP_GRACE_S)


def default_mock_mission(sysid: int) -> Path:
    """The bundled mission ``--mock`` flies for ``sysid`` when none is given."""
    from companion.core.mission_loader import load_mission

    for path in MOCK_MISSIONS:
        if sysid in load_mission(path).pursuers.sysid_list():
            return path
    return DEFAULT_MOCK_MISSION
