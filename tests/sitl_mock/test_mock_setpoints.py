"""Which position setpoints the mock accepts, and where they point on the map."""

from __future__ import annotations

import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink
from sitl_mock_testkit import write_small_mission

from companion.core.geometry import GridFrame, LocalNED
from companion.core.mission_loader import load_mission
from sitl_mock.setpoints import (
    SetpointRejected,
    check_type_mask,
    global_setpoint_ned,
    local_setpoint,
    local_setpoint_ned,
    to_setpoint,
)

NAN = math.nan
POSITION = 0x0DF8
POSITION_VELOCITY = 0x0DC0
LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED
OFFSET_NED = mavlink.MAV_FRAME_LOCAL_OFFSET_NED
HERE = LocalNED(10.0, 20.0, -5.0)


@pytest.fixture
def mav() -> Any:
    return mavlink.MAVLink(None, srcSystem=255, srcComponent=190)


@pytest.fixture(scope="module")
def frame(tmp_path_factory: pytest.TempPathFactory) -> GridFrame:
    return load_mission(write_small_mission(tmp_path_factory.mktemp("m"))).frame()


def _local(mav: Any, frame_id: int, mask: int, xyz: tuple[float, ...], **kw: float) -> Any:
    v = (kw.get("vx", 0.0), kw.get("vy", 0.0), kw.get("vz", 0.0))
    yaw, yaw_rate = kw.get("yaw", 0.0), kw.get("yaw_rate", 0.0)
    return mav.set_position_target_local_ned_encode(
        0, 2, 1, frame_id, mask, *xyz, *v, 0, 0, 0, yaw, yaw_rate
    )


@pytest.mark.parametrize(
    ("mask", "fields", "reason"),
    [
        pytest.param(POSITION, {}, None, id="position"),
        pytest.param(0x09F8, {"yaw_rate": NAN}, None, id="yaw-rate-ignored"),
        pytest.param(POSITION_VELOCITY, {"vx": 1.0}, None, id="position-velocity"),
        pytest.param(0x0FFF, {}, "unsupported_type_mask", id="nothing-used"),
        pytest.param(0x0DC7, {"x": NAN}, None, id="velocity-only"),
        pytest.param(0x0C3F, {}, "unsupported_type_mask", id="acceleration-only"),
        pytest.param(0x0DC7, {"vy": NAN}, "non_finite", id="nan-velocity-only"),
        pytest.param(POSITION_VELOCITY, {"vz": NAN}, "non_finite", id="nan-velocity"),
        pytest.param(0x09F8, {"yaw": NAN}, "non_finite", id="nan-yaw-used"),
        pytest.param(POSITION, {"vx": NAN}, None, id="nan-velocity-ignored"),
    ],
)
def test_type_mask(mav: Any, mask: int, fields: dict[str, float], reason: str | None) -> None:
    msg = _local(mav, LOCAL_NED, mask, (1.0, 2.0, -3.0), **fields)
    if reason is None:
        check_type_mask(msg)
    else:
        with pytest.raises(SetpointRejected) as rejected:
            check_type_mask(msg)
        assert rejected.value.reason == reason


def test_local_offset_is_from_here(mav: Any) -> None:
    msg = _local(mav, OFFSET_NED, POSITION, (1.0, 2.0, -3.0))
    assert local_setpoint_ned(msg, lambda: HERE) == LocalNED(11.0, 22.0, -8.0)


def test_local_ned_ignores_here(mav: Any) -> None:
    msg = _local(mav, LOCAL_NED, POSITION, (1.0, 2.0, -3.0))
    assert local_setpoint_ned(msg, lambda: HERE) == LocalNED(1.0, 2.0, -3.0)


def test_unknown_local_frame_is_rejected(mav: Any) -> None:
    msg = _local(mav, mavlink.MAV_FRAME_BODY_FRD, POSITION, (1.0, 2.0, -3.0))
    with pytest.raises(SetpointRejected, match="unknown_frame"):
        local_setpoint_ned(msg, lambda: HERE)


@pytest.mark.parametrize(
    ("frame_id", "alt_m"),
    [
        pytest.param(mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 10.0, id="relative"),
        pytest.param(mavlink.MAV_FRAME_GLOBAL_INT, None, id="amsl"),
    ],
)
def test_global_setpoint_lands_on_the_same_local_point(
    mav: Any, frame: GridFrame, frame_id: int, alt_m: float | None
) -> None:
    target = frame.point_to_ned(5.5, 3.5, 10.0)
    pos = frame.ned_to_global(target)
    alt = pos.alt_m if alt_m is None else alt_m
    msg = mav.set_position_target_global_int_encode(
        0, 2, 1, frame_id, POSITION, round(pos.lat_deg * 1e7), round(pos.lon_deg * 1e7), alt,
        0, 0, 0, 0, 0, 0, 0, 0,
    )  # fmt: skip
    ned = global_setpoint_ned(msg, frame)
    assert (ned.north_m, ned.east_m, ned.down_m) == pytest.approx(
        (target.north_m, target.east_m, target.down_m), abs=0.02
    )


def test_global_setpoint_in_a_local_frame_is_rejected(mav: Any, frame: GridFrame) -> None:
    msg = mav.set_position_target_global_int_encode(
        0, 2, 1, LOCAL_NED, POSITION, 0, 0, 10.0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    with pytest.raises(SetpointRejected, match="unknown_frame"):
        global_setpoint_ned(msg, frame)


def test_to_setpoint_gives_cells_and_height(frame: GridFrame) -> None:
    setpoint = to_setpoint(frame.point_to_ned(4.5, 3.5, 10.0), frame)
    assert setpoint.cells == pytest.approx((4.5, 3.5))
    assert setpoint.altitude_m == pytest.approx(10.0)


def test_a_hair_below_ground_counts_as_ground(frame: GridFrame) -> None:
    assert to_setpoint(frame.point_to_ned(4.5, 3.5, -0.005), frame).altitude_m == 0.0


@pytest.mark.parametrize(
    ("ned", "reason"),
    [
        pytest.param(LocalNED(1e6, 0.0, -3.0), "out_of_map", id="off-map"),
        pytest.param(None, "below_ground", id="below-ground"),
        pytest.param(LocalNED(0.0, 0.0, NAN), "non_finite", id="nan-down"),
    ],
)
def test_to_setpoint_rejects(frame: GridFrame, ned: LocalNED | None, reason: str) -> None:
    point = frame.point_to_ned(4.5, 3.5, -1.0) if ned is None else ned
    with pytest.raises(SetpointRejected) as rejected:
        to_setpoint(point, frame)
    assert rejected.value.reason == reason


VELOCITY = 0x0DC7


@pytest.mark.parametrize(
    ("frame_id", "yaw_deg", "expected_ned"),
    [
        pytest.param(LOCAL_NED, 90.0, (2.0, 1.0, -0.5), id="local-ned-not-rotated"),
        pytest.param(mavlink.MAV_FRAME_BODY_NED, 0.0, (2.0, 1.0, -0.5), id="body-facing-north"),
        pytest.param(mavlink.MAV_FRAME_BODY_NED, 90.0, (-1.0, 2.0, -0.5), id="body-facing-east"),
        pytest.param(
            mavlink.MAV_FRAME_BODY_OFFSET_NED, 180.0, (-2.0, -1.0, -0.5), id="body-offset-south"
        ),
    ],
)
def test_velocity_setpoint_frames(
    mav: Any, frame_id: int, yaw_deg: float, expected_ned: tuple[float, float, float]
) -> None:
    msg = _local(mav, frame_id, VELOCITY, (0.0, 0.0, 0.0), vx=2.0, vy=1.0, vz=-0.5)
    command = local_setpoint(msg, lambda: HERE, math.radians(yaw_deg))
    assert command.position is None
    assert command.velocity_ned == pytest.approx(expected_ned)


def test_body_offset_position_is_rotated_from_here(mav: Any) -> None:
    msg = _local(mav, mavlink.MAV_FRAME_BODY_OFFSET_NED, POSITION, (3.0, 0.0, -1.0))
    command = local_setpoint(msg, lambda: HERE, math.radians(90.0))
    assert command.position == pytest.approx(LocalNED(10.0, 23.0, -6.0))
    assert command.velocity_ned is None


def test_yaw_and_yaw_rate_are_passed_when_used(mav: Any) -> None:
    with_yaw = _local(mav, LOCAL_NED, 0x09F8, (1.0, 2.0, -3.0), yaw=1.5)
    with_rate = _local(mav, LOCAL_NED, VELOCITY & ~0x0800 | 0x0400, (0, 0, 0), yaw_rate=0.5)
    assert local_setpoint(with_yaw, lambda: HERE, 0.0).yaw_rad == pytest.approx(1.5)
    rate = local_setpoint(with_rate, lambda: HERE, 0.0)
    assert rate.yaw_rad is None
    assert rate.yaw_rate_rps == pytest.approx(0.5)


def test_local_ned_positions_are_from_the_local_origin_offsets_from_here(mav: Any) -> None:
    origin = LocalNED(100.0, 200.0, 0.0)
    absolute = _local(mav, LOCAL_NED, POSITION, (1.0, 2.0, -3.0))
    offset = _local(mav, mavlink.MAV_FRAME_LOCAL_OFFSET_NED, POSITION, (1.0, 2.0, -3.0))
    assert local_setpoint(absolute, lambda: HERE, 0.0, origin).position == LocalNED(
        101.0, 202.0, -3.0
    )
    assert local_setpoint(offset, lambda: HERE, 0.0, origin).position == LocalNED(11.0, 22.0, -8.0)
