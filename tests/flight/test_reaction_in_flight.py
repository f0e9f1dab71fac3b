"""A sighting that moves the target to another cell reaches the wire at once, not at the next step.

Whole flights in virtual time (``tests/flight/kit.py``): the time from the companion receiving
an ADS-B sighting in a new cell to its next changed setpoint is measured on the loop's clock,
where planning takes no time, so what is left is the loop's own waiting: without re-deciding
between steps it is up to a tick (about half a tick on average).
"""

from __future__ import annotations

import asyncio
import json
import statistics
from pathlib import Path
from typing import Any

import pytest

from companion.adapters.mavlink_link import MavlinkLink
from companion.core.geometry import LocalNED
from companion.core.grid import Cell
from companion.core.mission_loader import shipped_missions_dir
from companion.core.outcome import Outcome
from companion.flight.peer_exchange import PeerExchange
from companion.protocol.sensing import TargetSighting
from tests.flight.kit import InProcessFleet, in_virtual_time

MISSIONS = shipped_missions_dir()


class WireWatch:
    """Loop times of tracker 2's own sightings in new cells and of its changed setpoints."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.new_cells: list[float] = []
        self.changes: list[float] = []
        self._cell: Cell | None = None
        self._setpoint: LocalNED | None = None
        own_sighting = PeerExchange.own_sighting
        send = MavlinkLink.send_position_target
        watch = self

        def seen(exchange: PeerExchange, sighting: TargetSighting) -> None:
            if exchange.table.own_sysid == 2:
                if watch._cell is not None and sighting.cell != watch._cell:
                    watch.new_cells.append(asyncio.get_running_loop().time())
                watch._cell = sighting.cell
            own_sighting(exchange, sighting)

        def sent(link: MavlinkLink, position: LocalNED) -> bool:
            if link.sysid == 2:
                if watch._setpoint is not None and position != watch._setpoint:
                    watch.changes.append(asyncio.get_running_loop().time())
                watch._setpoint = position
            return send(link, position)

        monkeypatch.setattr(PeerExchange, "own_sighting", seen)
        monkeypatch.setattr(MavlinkLink, "send_position_target", sent)

    def latencies_s(self) -> list[float]:
        """For each new-cell sighting (but the last), the wait until the next changed setpoint."""
        out = []
        for t in self.new_cells:
            later = [c for c in self.changes if c >= t]
            if later:
                out.append(later[0] - t)
        return out


@pytest.mark.parametrize(
    ("mission", "tick_s"),
    [
        pytest.param("open_field.toml", 1.0, id="open_field-solo"),
        pytest.param("open_3uav.toml", 1.0, id="open_3uav-vtbt"),
    ],
)
def test_a_new_target_cell_reaches_the_wire_within_a_tenth_of_a_tick(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, mission: str, tick_s: float
) -> None:
    watch = WireWatch(monkeypatch)
    fleet = InProcessFleet(MISSIONS / mission, tmp_path)
    in_virtual_time(fleet.fly())
    assert not fleet.errors, fleet.errors
    assert fleet.flights[2].outcome is Outcome.CAUGHT
    latencies = watch.latencies_s()
    assert len(latencies) >= 5, (watch.new_cells, watch.changes)
    # Waiting for the next step instead: a median near half a tick, most above a tenth.
    assert statistics.median(latencies) <= 0.1 * tick_s, latencies
    result: dict[str, Any] = json.loads((tmp_path / "uav2" / "result.json").read_text())
    assert result["options"]["redecisions"] >= len(latencies) // 2
