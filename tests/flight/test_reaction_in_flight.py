"""A sighting that moves the target to another cell is decided on at once, not at the next step.

Whole flights in virtual time (``tests/flight/kit.py``): the time from the companion receiving
an ADS-B sighting in a new cell to the first decision made with it is measured on the loop's
clock, where planning takes no time, so what is left is the loop's own waiting: without
re-deciding between steps it is up to a tick (about half a tick on average). The decision's
setpoint goes out in the same call (``SetpointStreamer.set_waypoints``; its own test is in
``tests/adapters``).
"""

from __future__ import annotations

import asyncio
import json
import math
import statistics
from pathlib import Path
from typing import Any

import pytest

from companion.core.decision import Decision
from companion.core.grid import Cell
from companion.core.mission_loader import shipped_missions_dir
from companion.core.observation import Observation
from companion.core.outcome import Outcome
from companion.core.pursuer import Pursuer
from companion.flight.peer_exchange import PeerExchange
from companion.protocol.sensing import TargetSighting
from tests.flight.kit import InProcessFleet, in_virtual_time

MISSIONS = shipped_missions_dir()


class DecisionWatch:
    """Loop times of tracker 2's own sightings in new cells and of its decisions."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.new_cells: list[tuple[float, Cell]] = []
        self.decisions: list[tuple[float, Cell | None]] = []
        self._cell: Cell | None = None
        own_sighting = PeerExchange.own_sighting
        tick = Pursuer.tick
        watch = self

        def seen(exchange: PeerExchange, sighting: TargetSighting) -> None:
            if exchange.table.own_sysid == 2:
                if watch._cell is not None and sighting.cell != watch._cell:
                    watch.new_cells.append((asyncio.get_running_loop().time(), sighting.cell))
                watch._cell = sighting.cell
            own_sighting(exchange, sighting)

        def decide(pursuer: Pursuer, observation: Observation) -> Decision:
            if pursuer.sysid == 2:
                target = observation.target
                cell = None if target is None else (math.floor(target.x), math.floor(target.y))
                watch.decisions.append((asyncio.get_running_loop().time(), cell))
            return tick(pursuer, observation)

        monkeypatch.setattr(PeerExchange, "own_sighting", seen)
        monkeypatch.setattr(Pursuer, "tick", decide)

    def latencies_s(self) -> list[float]:
        """For each new-cell sighting, the wait until a decision saw it (0 when the decision
        before it already aimed at that cell: the estimate, moved on by the target's velocity,
        got there first); sightings no decision followed are left out."""
        out = []
        for t, cell in self.new_cells:
            before = [c for s, c in self.decisions if s < t]
            if before and before[-1] == cell:
                out.append(0.0)
                continue
            later = [s for s, _ in self.decisions if s >= t]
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
def test_a_new_target_cell_is_decided_on_within_a_tenth_of_a_tick(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, mission: str, tick_s: float
) -> None:
    watch = DecisionWatch(monkeypatch)
    fleet = InProcessFleet(MISSIONS / mission, tmp_path)
    in_virtual_time(fleet.fly())
    assert not fleet.errors, fleet.errors
    assert fleet.flights[2].outcome is Outcome.CAUGHT
    latencies = watch.latencies_s()
    assert len(latencies) >= 5, (watch.new_cells, watch.decisions)
    # Waiting for the next step instead: a median near half a tick, most above a tenth.
    assert statistics.median(latencies) <= 0.1 * tick_s, latencies
    result: dict[str, Any] = json.loads((tmp_path / "uav2" / "result.json").read_text())
    assert result["options"]["redecisions"] >= len(latencies) // 2
