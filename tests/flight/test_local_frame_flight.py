"""The vehicle's local frame in whole flights, in one process and virtual time.

The mock puts each vehicle's local NED origin at its home by default, as PX4 SITL does, so the
companion must learn that origin and convert; with the origin at the map's corner nothing needs
converting, and both must catch. A vehicle that never reports its origin, or that stands
elsewhere than its start cell, is never armed: the companion refuses with its own exit code.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.cli import explain
from companion.core.mission_loader import shipped_missions_dir
from companion.core.outcome import Outcome
from companion.errors import FrameRefused
from companion.exit_codes import ExitCode
from sitl_mock.serve import LocalOrigin, Server
from tests.companion.live import mode_changes, truth_summary
from tests.flight.kit import InProcessFleet, in_virtual_time

MISSIONS = shipped_missions_dir()


def _result(folder: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((folder / "result.json").read_text())
    return data


@pytest.mark.parametrize(
    ("origin", "expected_offset_m"),
    [
        # open_field's start cell [2, 10]: its centre is 52.5 m North, 12.5 m East of the corner
        pytest.param("home", (52.5, 12.5), id="origin-at-home-54m-from-the-corner"),
        pytest.param("corner", (0.0, 0.0), id="origin-at-the-corner"),
    ],
)
def test_a_tracker_twice_the_targets_speed_catches_whatever_the_vehicles_origin(
    tmp_path: Path, origin: LocalOrigin, expected_offset_m: tuple[float, float]
) -> None:
    fleet = InProcessFleet(MISSIONS / "open_field.toml", tmp_path, local_origin=origin)
    in_virtual_time(fleet.fly())
    assert not fleet.errors, fleet.errors
    flight = fleet.flights[2]
    truth = truth_summary(tmp_path / "mock")
    assert truth["outcome"] == "caught", (truth["outcome"], fleet.lines[2][-5:])
    assert flight.outcome is Outcome.CAUGHT, (flight.reason, fleet.lines[2][-5:])
    frame = _result(tmp_path / "uav2")["options"]["local_frame"]
    assert frame["source"] == "GPS_GLOBAL_ORIGIN"
    # to the centimetre: the origin travels as 1e-7 degrees
    assert (frame["north_m"], frame["east_m"]) == pytest.approx(expected_offset_m, abs=0.05)
    assert any("local origin from GPS_GLOBAL_ORIGIN" in line for line in fleet.lines[2])


def _no_origin(server: Server) -> None:
    # as a PX4 without a GPS fix: REQUEST_MESSAGE is accepted, the message never comes
    senders = server.endpoint(2).telemetry.senders
    for msg_id in (mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, mavlink.MAVLINK_MSG_ID_HOME_POSITION):
        senders[msg_id] = lambda: None


def _placed_five_cells_east(server: Server) -> None:
    server.world.vehicles[2].x += 5.0


@pytest.mark.parametrize(
    ("prepare", "kind", "words"),
    [
        pytest.param(
            _no_origin,
            "origin_unknown",
            "local origin is unknown: no GPS_GLOBAL_ORIGIN or HOME_POSITION within 5 s",
            id="origin-never-reported",
        ),
        pytest.param(
            _placed_five_cells_east,
            "not_at_start",
            "25.0 m from its start cell [2, 10]",
            id="vehicle-not-at-its-start",
        ),
    ],
)
def test_the_companion_refuses_to_fly_and_says_why(
    tmp_path: Path, prepare: Any, kind: str, words: str
) -> None:
    fleet = InProcessFleet(MISSIONS / "open_field.toml", tmp_path, prepare=prepare)
    in_virtual_time(fleet.fly())
    error = fleet.errors.get(2)
    assert isinstance(error, FrameRefused), (error, fleet.lines[2][-3:])
    assert error.kind == kind
    code, message = explain(error)
    assert code is ExitCode.FRAME
    assert words in message
    assert message.startswith("error: refusing to fly: ")
    assert "\n" not in message
    assert mode_changes(tmp_path / "mock") == []  # never switched, never armed
    assert _result(tmp_path / "uav2")["outcome"] == "aborted"


def test_sysid_1_flies_the_single_vehicle_mission(tmp_path: Path) -> None:
    fleet = InProcessFleet(MISSIONS / "single.toml", tmp_path)
    assert fleet.sysids == (1,)
    in_virtual_time(fleet.fly())
    assert not fleet.errors, fleet.errors
    assert fleet.flights[1].outcome is Outcome.CAUGHT, fleet.lines[1][-5:]
    frame = _result(tmp_path / "uav1")["options"]["local_frame"]
    # home, PX4 SITL's default, is start cell [60, 30]'s centre
    assert (frame["north_m"], frame["east_m"]) == pytest.approx((152.5, 302.5), abs=0.05)
