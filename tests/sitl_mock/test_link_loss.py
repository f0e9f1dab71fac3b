"""Which heartbeats keep a mock vehicle's ground link alive, and what it does without them
(``sitl_mock.link_loss``), driven event by event with time as an argument."""

from __future__ import annotations

import math

import pytest

from companion.mavlink_facts import (
    MAV_TYPE_ONBOARD_CONTROLLER,
    Flavour,
    LandedState,
)
from sitl_mock.autopilot import Autopilot
from sitl_mock.autopilot_commands import handle_command
from sitl_mock.link_loss import MAV_TYPE_GCS
from sitl_mock.params import initial_params

SYSID = 2
COMPANION = (SYSID, MAV_TYPE_ONBOARD_CONTROLLER)
QGC = (255, MAV_TYPE_GCS)


def ardupilot_in_guided(params: dict[str, float] | None = None) -> tuple[Autopilot, float]:
    ap = Autopilot(Flavour.ARDUPILOT, params=params, sysid=SYSID)
    now = 0.0
    for command in ((176, 1.0, 4.0), (400, 1.0), (22, 0, 0, 0, 0, 0, 0, 10.0)):
        p = [*command[1:]] + [math.nan] * (8 - len(command))
        assert handle_command(ap, int(command[0]), p, now).result == 0
    while ap.landed_state is not LandedState.IN_AIR:
        now += 0.1
        ap.update(now)
    return ap, now


def run(ap: Autopilot, now: float, seconds: float, beats: tuple[int, int] | None) -> float:
    """``seconds`` of updates at 10 Hz, with a heartbeat from ``beats`` every second."""
    end = now + seconds
    while now < end - 1e-9:
        now += 0.1
        if beats is not None and round(now * 10) % 10 == 0:
            ap.note_heartbeat(now, *beats)
        ap.update(now)
    return now


def test_ardupilot_lands_when_its_companion_falls_silent() -> None:
    ap, now = ardupilot_in_guided()
    now = run(ap, now, 10.0, COMPANION)
    assert ap.mode.name == "GUIDED"
    now = run(ap, now, 5.5, None)  # FS_GCS_TIMEOUT 5 s
    assert ap.mode.name == "LAND"


def test_ardupilot_waits_for_a_gcs_to_have_been_heard() -> None:
    ap, now = ardupilot_in_guided()
    run(ap, now, 30.0, None)
    assert ap.mode.name == "GUIDED"  # nobody ever talked: no GCS to lose


def test_ardupilot_listens_only_to_sysid_mygcs() -> None:
    ap, now = ardupilot_in_guided({"SYSID_MYGCS": 255})
    now = run(ap, now, 3.0, COMPANION)  # not its GCS: never counted
    now = run(ap, now, 30.0, COMPANION)
    assert ap.mode.name == "GUIDED"
    now = run(ap, now, 3.0, QGC)
    now = run(ap, now, 5.5, COMPANION)
    assert ap.mode.name == "LAND"


@pytest.mark.parametrize(("action", "mode"), [(1, "RTL"), (5, "LAND"), (7, "LAND")])
def test_ardupilot_fs_gcs_enable_picks_the_action(action: int, mode: str) -> None:
    ap, now = ardupilot_in_guided({"FS_GCS_ENABLE": action})
    now = run(ap, now, 2.0, COMPANION)
    run(ap, now, 6.0, None)
    assert ap.mode.name == mode


def test_ardupilot_fs_gcs_disabled_hovers() -> None:
    ap, now = ardupilot_in_guided({"FS_GCS_ENABLE": 0})
    now = run(ap, now, 2.0, COMPANION)
    run(ap, now, 30.0, None)
    assert ap.mode.name == "GUIDED"


def test_px4_counts_only_ground_station_heartbeats_for_the_data_link() -> None:
    ap = Autopilot(Flavour.PX4, params={"NAV_DLL_ACT": 2}, sysid=SYSID)
    now = 0.0
    assert handle_command(ap, 400, [1.0] + [math.nan] * 6, now).result == 0
    assert handle_command(ap, 22, [math.nan] * 7, now).result == 0
    now = run(ap, now, 9.0, QGC)
    assert ap.mode.name == "AUTO.LOITER"
    now = run(ap, now, 10.5, COMPANION)  # an onboard controller is not a GCS
    assert ap.mode.name == "AUTO.RTL"


def test_the_mocks_failsafe_defaults_are_a_deployments() -> None:
    px4, ardupilot = initial_params(Flavour.PX4), initial_params(Flavour.ARDUPILOT)
    assert (px4["COM_OBL_RC_ACT"], px4["COM_FAIL_ACT_T"], px4["NAV_DLL_ACT"]) == (4.0, 5.0, 0.0)
    assert (ardupilot["FS_GCS_ENABLE"], ardupilot["FS_GCS_TIMEOUT"]) == (5.0, 5.0)
    assert Autopilot(Flavour.ARDUPILOT, sysid=7).params["SYSID_MYGCS"] == 7.0
    assert Autopilot(Flavour.ARDUPILOT).params["SYSID_MYGCS"] == 255.0  # without a sysid
