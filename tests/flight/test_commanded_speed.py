"""The companion commands its speed: DO_CHANGE_SPEED once in the air, and a carrot with the
tracker's speed as velocity feed-forward on every setpoint; the mock flies at it."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import pytest

from companion.core.mission_loader import shipped_missions_dir
from companion.core.outcome import Outcome
from companion.core.pace import Pace
from companion.mavlink_facts import Flavour
from tests.flight.kit import InProcessFleet, in_virtual_time

MISSIONS = shipped_missions_dir()
SYSID = 2


@pytest.mark.parametrize(
    "flavour", [pytest.param(f, id=f.value) for f in (Flavour.PX4, Flavour.ARDUPILOT)]
)
def test_the_companion_commands_the_missions_tracker_speed(
    tmp_path: Path, flavour: Flavour
) -> None:
    fleet = InProcessFleet(MISSIONS / "open_field.toml", tmp_path, flavour=flavour)
    pace = Pace.of_mission(fleet.mission)
    seen: dict[str, float] = {}

    async def watch(f: InProcessFleet) -> None:
        await f.wait_line(SYSID, "step 0:")
        await asyncio.sleep(5.0)  # into the chase, at speed, still far from the target
        endpoint = f.endpoint_of(SYSID)
        nav = endpoint.navigator
        assert nav.commanded_speed_mps is not None
        seen["commanded"] = nav.commanded_speed_mps
        assert nav.feed_forward_mps is not None
        seen["feed_forward"] = nav.feed_forward_mps
        # in mid-chase, far from the target: the carrot is a cell ahead, not tens of metres
        vehicle = f.server.world.vehicles[SYSID] if f.server is not None else None
        assert vehicle is not None
        assert nav.setpoint_cells is not None
        seen["carrot_cells"] = math.dist((vehicle.x, vehicle.y), nav.setpoint_cells)
        speeds = []
        for _ in range(20):  # over a second: the vehicle flies the tracker speed, not its limit
            await asyncio.sleep(0.05)
            speeds.append(math.hypot(vehicle.vx_cells_per_step, vehicle.vy_cells_per_step))
        scale = f.mission.map.cell_m / f.mission.mission.tick_s
        seen["speed"] = sum(speeds) / len(speeds) * scale

    in_virtual_time(fleet.fly(watch))
    assert not fleet.errors, fleet.errors
    assert fleet.flights[SYSID].outcome is Outcome.CAUGHT
    assert seen["commanded"] == pytest.approx(pace.speed_mps)
    assert 0 < seen["feed_forward"] <= pace.speed_mps + 1e-3  # float32 on the wire
    assert seen["carrot_cells"] <= pace.lookahead_cells + 0.5
    assert seen["speed"] == pytest.approx(pace.speed_mps, rel=0.03)
    assert not any("not accepted" in line for line in fleet.lines[SYSID])
