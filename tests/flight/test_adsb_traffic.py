"""ADS-B traffic that is not the target: whole flights in one process, in virtual time.

A real ADS-B receiver hears every equipped aircraft around, and the autopilot forwards them all
as ADSB_VEHICLE. Only the one with the mission's ``target.icao_address`` is the target; the
others must neither pull a tracker away nor reach its peers.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion.core.outcome import Outcome
from tests.flight.kit import InProcessFleet, in_virtual_time

MISSIONS = Path(__file__).resolve().parents[2] / "mission_configs"
#: How far North of the target the shadowing decoys fly, cells (the capture radius is 1).
DECOY_OFFSETS_CELLS = (6.0, -5.0)
ADSB_FLAGS = (
    mavlink.ADSB_FLAGS_VALID_COORDS
    | mavlink.ADSB_FLAGS_VALID_ALTITUDE
    | mavlink.ADSB_FLAGS_VALID_HEADING
    | mavlink.ADSB_FLAGS_VALID_VELOCITY
)


def _result(folder: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((folder / "result.json").read_text())
    return data


def _truth(mock: Path) -> dict[str, Any]:
    lines = [json.loads(x) for x in (mock / "truth.jsonl").read_text().splitlines() if x]
    summary: dict[str, Any] = next(x for x in reversed(lines) if x.get("type") == "summary")
    return summary


async def _shadowing_traffic(fleet: InProcessFleet) -> None:
    """Two aircraft with other addresses shadowing the target North and South of it, reported
    by vehicle 2's autopilot (S/1 on its own link) twice as often as the target."""
    assert fleet.server is not None
    world = fleet.server.world
    frame = fleet.mission.frame()
    altitude_m = fleet.mission.map.altitude_m
    mav = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
    while 2 not in fleet.flights:
        t = world.target
        speed_cms = round(t.vx_cells_per_step * frame.cell_m / world.tick_s * 100)
        for k, dy in enumerate(DECOY_OFFSETS_CELLS):
            pos = frame.ned_to_global(frame.point_to_ned(t.x, t.y + dy, altitude_m))
            msg = mav.adsb_vehicle_encode(
                0x400000 + k, round(pos.lat_deg * 1e7), round(pos.lon_deg * 1e7),
                mavlink.ADSB_ALTITUDE_TYPE_GEOMETRIC, round(pos.alt_m * 1000), 9000,
                max(0, speed_cms), 0, f"TFC{k}".encode(), mavlink.ADSB_EMITTER_TYPE_UAV, 0,
                ADSB_FLAGS, 0,
            )  # fmt: skip
            fleet.radios[2].vehicle_end.send(msg.pack(mav))
        await asyncio.sleep(0.1)


def test_traffic_beside_the_target_does_not_pull_the_tracker_away(tmp_path: Path) -> None:
    fleet = InProcessFleet(MISSIONS / "open_field.toml", tmp_path)
    in_virtual_time(fleet.fly(_shadowing_traffic))
    assert not fleet.errors, fleet.errors
    flight = fleet.flights[2]
    assert flight.outcome is Outcome.CAUGHT, (flight.reason, fleet.lines[2][-5:])
    truth = _truth(tmp_path / "mock")
    assert truth["outcome"] == "caught"
    drops = _result(tmp_path / "uav2")["options"]["peer_drops"]
    assert drops["adsb"]["other_traffic"] > 100  # 20 reports a second for the whole chase


def test_a_chase_among_the_mocks_decoys_catches_the_target(tmp_path: Path) -> None:
    text = (MISSIONS / "open_field.toml").read_text()
    mission = tmp_path / "decoys.toml"
    mission.write_text(
        text.replace("icao_address = 0xA1B2C3", "icao_address = 0xA1B2C3\ndecoys = 4")
    )
    fleet = InProcessFleet(mission, tmp_path / "run")
    assert fleet.mission.target.decoys == 4
    in_virtual_time(fleet.fly())
    assert not fleet.errors, fleet.errors
    assert fleet.flights[2].outcome is Outcome.CAUGHT, fleet.flights[2].reason
    assert _truth(tmp_path / "run" / "mock")["outcome"] == "caught"
    drops = _result(tmp_path / "run" / "uav2")["options"]["peer_drops"]
    assert drops["adsb"]["other_traffic"] > 0
