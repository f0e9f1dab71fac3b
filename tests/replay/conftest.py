"""A recorded flight for the replay tests: three companions in one process, in virtual time."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.core.mission_loader import shipped_missions_dir
from tests.flight.kit import InProcessFleet, in_virtual_time


@pytest.fixture(scope="session")
def fleet_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The run folder of an ``open_3uav`` flight (about 5 s of wall time, flown once)."""
    out = tmp_path_factory.mktemp("open_3uav")
    fleet = InProcessFleet(shipped_missions_dir() / "open_3uav.toml", out)
    in_virtual_time(fleet.fly())
    assert not fleet.errors, fleet.errors
    return out
