"""A second setpoint source on the companion's own link, in a whole in-process flight.

A ground station on a shared radio steers our vehicle: the companion hears its packets on its
link. They must not disturb the flight, and each one is counted (``foreign_setpoint``).
"""

from __future__ import annotations

import json
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from companion.core.mission_loader import shipped_missions_dir
from companion.core.outcome import Outcome
from tests.flight.kit import InProcessFleet, in_virtual_time

MISSIONS = shipped_missions_dir()
FOREIGN_SETPOINTS = 7


def test_a_ground_stations_setpoints_on_the_link_are_counted_and_the_chase_goes_on(
    tmp_path: Path,
) -> None:
    fleet = InProcessFleet(MISSIONS / "open_field.toml", tmp_path)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)

    async def second_pilot(f: InProcessFleet) -> None:
        await f.wait_line(2, "tracking with")
        for _ in range(FOREIGN_SETPOINTS):
            setpoint = gcs.set_position_target_local_ned_encode(
                0, 2, 1, 1, 0b110111111000, 0.0, 0.0, -20.0, 0, 0, 0, 0, 0, 0, 0, 0
            )
            # as the shared radio would: it reaches the companion's end of the link
            assert f.radios[2].vehicle_end.send(setpoint.pack(gcs)) is None

    in_virtual_time(fleet.fly(second_pilot))
    assert not fleet.errors, fleet.errors
    assert fleet.flights[2].outcome is Outcome.CAUGHT
    result = json.loads((tmp_path / "uav2" / "result.json").read_text())
    assert result["options"]["link_drops"]["foreign_setpoint"] == FOREIGN_SETPOINTS
