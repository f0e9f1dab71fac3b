"""Whole flights in one process, in virtual time: the companion as the command wires it, the
mock's vehicles over in-memory MAVLink pairs, the peers over a MemoryBus."""

from __future__ import annotations

from pathlib import Path

from companion.core.mission import shipped_missions_dir
from companion.core.outcome import Outcome
from tests.flight.kit import InProcessFleet, run

MISSIONS = shipped_missions_dir()


def test_the_demo_mission_is_caught(tmp_path: Path) -> None:
    fleet = InProcessFleet(MISSIONS / "open_field.toml", tmp_path)
    run(fleet.fly())
    assert not fleet.errors, fleet.errors
    flight = fleet.flights[2]
    assert flight.outcome is Outcome.CAUGHT, (flight.reason, fleet.lines[2][-5:])
