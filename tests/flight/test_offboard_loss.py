"""The vehicle's own offboard-loss failsafe, with nothing wrong on the companion's side.

The uplink alone goes silent (the companion's setpoints and heartbeats are lost; the vehicle's
telemetry still arrives), as when the autopilot's input is starved: no outage, no stall is seen,
only PX4's Hold after ``COM_OF_LOSS_T`` and its STATUSTEXT "Failsafe: offboard signal lost".
The companion takes OFFBOARD back on the autopilot's word, in the climb and in the chase; a
ground station's Hold, which comes with no such text, is still left alone
(``test_flight_in_process.py::test_the_companion_does_not_fight_the_pilot``).
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from companion.core.mission_loader import shipped_missions_dir
from companion.core.outcome import Outcome
from tests.companion.live import mode_changes
from tests.flight.kit import InProcessFleet, in_virtual_time

MISSIONS = shipped_missions_dir()
#: Longer than PX4's COM_OF_LOSS_T (1 s), shorter than the companion's heartbeat-outage limit
#: on the downlink (which stays up anyway).
UPLINK_SILENCE_S = 1.5


@pytest.mark.parametrize(
    "when",
    [
        pytest.param("armed in", id="in-the-climb"),
        pytest.param("step 0:", id="in-the-chase"),
    ],
)
def test_an_announced_offboard_loss_is_reengaged(tmp_path: Path, when: str) -> None:
    fleet = InProcessFleet(MISSIONS / "open_field.toml", tmp_path)

    async def starve_the_uplink(f: InProcessFleet) -> None:
        await f.wait_line(2, when)
        await asyncio.sleep(0.5)
        f.radios[2].companion_end.dropping = True
        await asyncio.sleep(UPLINK_SILENCE_S)
        f.radios[2].companion_end.dropping = False

    in_virtual_time(fleet.fly(starve_the_uplink))
    assert not fleet.errors, fleet.errors
    flight = fleet.flights[2]
    assert flight.outcome is Outcome.CAUGHT, (flight.reason, fleet.lines[2][-6:])
    assert (flight.link_outages, flight.reengagements) == (0, 1)
    assert mode_changes(tmp_path / "mock")[:3] == ["OFFBOARD", "AUTO.LOITER", "OFFBOARD"]
    lines = fleet.lines[2]
    assert any("autopilot: Failsafe: offboard signal lost" in line for line in lines), lines
    assert any("taking OFFBOARD back" in line for line in lines), lines
