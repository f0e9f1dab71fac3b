"""A vehicle whose companion vanished (``kill -9``: no last words, no heartbeats, no setpoints)
lands and disarms on its own, on both flavours, within the failsafe's configured time
(``sitl_mock.link_loss``), instead of hovering where it was left."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from companion.core.mission_loader import shipped_missions_dir
from companion.mavlink_facts import Flavour, LandedState
from tests.flight.kit import InProcessFleet, in_virtual_time

MISSIONS = shipped_missions_dir()
SYSID = 2
#: Seconds to descend from the mission altitude at the mock's 2.5 m/s, with slack.
DESCENT_S = 15.0 / 2.5 + 2.0
#: From the last setpoint to the failsafe's action: PX4's COM_OF_LOSS_T then COM_FAIL_ACT_T;
#: ArduPilot's FS_GCS_TIMEOUT after the last heartbeat (which may be a second older).
FAILSAFE_S = {Flavour.PX4: 1.0 + 5.0, Flavour.ARDUPILOT: 1.0 + 5.0}


@pytest.mark.parametrize(
    "flavour", [pytest.param(f, id=f.value) for f in (Flavour.PX4, Flavour.ARDUPILOT)]
)
def test_a_vehicle_whose_companion_vanished_lands_and_disarms(
    tmp_path: Path, flavour: Flavour
) -> None:
    fleet = InProcessFleet(MISSIONS / "open_field.toml", tmp_path, flavour=flavour)
    landed: dict[str, float] = {}

    async def kill_the_companion(f: InProcessFleet) -> None:
        await f.wait_line(SYSID, "step 0:")
        loop = asyncio.get_running_loop()
        # no last words: its radio goes silent first, then the process is gone
        f.radios[SYSID].companion_end.dropping = True
        for task in asyncio.all_tasks():
            if task.get_name() == f"uav{SYSID}":
                task.cancel()
        killed_at = loop.time()
        autopilot = f.endpoint_of(SYSID).autopilot
        assert autopilot.in_air
        deadline = killed_at + FAILSAFE_S[flavour] + DESCENT_S
        while loop.time() < deadline:
            if autopilot.landed_state is LandedState.ON_GROUND and not autopilot.armed:
                landed["after_s"] = loop.time() - killed_at
                return
            await asyncio.sleep(0.25)

    in_virtual_time(fleet.fly(kill_the_companion, timeout_s=120.0))
    assert "after_s" in landed, (
        f"still {fleet.endpoint_of(SYSID).autopilot.mode.name} in the air "
        f"{FAILSAFE_S[flavour] + DESCENT_S:g} s after its companion vanished"
    )
    assert landed["after_s"] >= FAILSAFE_S[flavour] - 1.0  # the failsafe waited its time
