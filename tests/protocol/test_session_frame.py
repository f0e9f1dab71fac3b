"""The session converts positions between the vehicle's local frame and the map, both ways, and
notices autopilots of other sysids."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.core.geometry import LocalNED
from companion.core.local_frame import MAP_FRAME, LocalFrame
from companion.protocol.mavlink_session import MavlinkSession
from companion.protocol.sensing import ObstacleScan
from tests.protocol.test_mavlink_session import FRAME, S, Vehicle

#: The vehicle's local origin 20 m North and 10 m East of the map's corner.
MOVED = LocalFrame(20.0, 10.0, "GPS_GLOBAL_ORIGIN")


@pytest.fixture
def session() -> MavlinkSession:
    return MavlinkSession(S, frame=FRAME, now_s=100.0)


@pytest.mark.parametrize(
    ("frame", "map_ned"),
    [
        pytest.param(MAP_FRAME, (12.5, 12.5), id="corner"),
        pytest.param(MOVED, (32.5, 22.5), id="moved-20m-north-10m-east"),
    ],
)
def test_positions_are_read_in_the_map_frame(
    session: MavlinkSession, frame: LocalFrame, map_ned: tuple[float, float]
) -> None:
    session.set_local_frame(frame)
    session.receive(Vehicle().local_position(12.5, 12.5), 101.0, datagram=True)
    position = session.state.position_ned
    assert position is not None
    assert (position.north_m, position.east_m, position.down_m) == (*map_ned, -20.0)
    assert session.state.position_local == LocalNED(12.5, 12.5, -20.0)


def test_learning_the_frame_converts_what_is_already_known(session: MavlinkSession) -> None:
    vehicle = Vehicle()
    session.receive(vehicle.local_position(0.0, 0.0), 101.0, datagram=True)
    session.receive(
        vehicle.pack(
            vehicle.mav.home_position_encode(
                470000000, 80000000, 488000, 1.0, 2.0, 0.0, [1, 0, 0, 0], 0, 0, 0
            )
        ),
        101.0,
        datagram=True,
    )
    session.set_local_frame(MOVED)
    assert session.state.position_ned == LocalNED(20.0, 10.0, -20.0)
    assert session.state.home_ned == LocalNED(21.0, 12.0, 0.0)
    assert session.local_frame == MOVED


def test_setpoints_leave_in_the_vehicle_frame(session: MavlinkSession) -> None:
    session.set_local_frame(MOVED)
    transmit = session.position_target(LocalNED(32.5, 22.5, -20.0), 101.0)
    assert transmit is not None
    msg = Vehicle().parse(transmit)
    assert (msg.x, msg.y, msg.z) == (12.5, 12.5, -20.0)


def test_the_map_guard_judges_the_map_position_not_the_wire_one(session: MavlinkSession) -> None:
    session.set_local_frame(LocalFrame(-200.0, -200.0, "HOME_POSITION"))
    # on the map (row 1, column 1), though far off the map once in the vehicle's frame
    assert session.position_target(LocalNED(7.5, 7.5, -20.0), 101.0) is not None
    # off the map (north of row 10), though in the vehicle's frame it looks like the middle
    assert session.position_target(LocalNED(60.0, 7.5, -20.0), 101.0) is None
    assert session.drops["setpoint_refused"] == 1


def test_an_obstacle_scan_is_placed_where_the_vehicle_is_on_the_map(
    session: MavlinkSession,
) -> None:
    vehicle = Vehicle()
    session.set_local_frame(LocalFrame(0.0, 5.0, "GPS_GLOBAL_ORIGIN"))  # one cell east
    session.receive(vehicle.local_position(12.5, 12.5), 101.0, datagram=True)
    distances = [600] * 72
    distances[18] = 500  # East: 5 m = one cell
    packet = vehicle.pack(vehicle.mav.obstacle_distance_encode(0, 0, distances, 5, 10, 500))
    (scan,) = [
        o for o in session.receive(packet, 101.1, datagram=True) if isinstance(o, ObstacleScan)
    ]
    assert scan.cells == frozenset({(4, 2)})  # the corner-frame reading would be (3, 2)


def test_gps_global_origin_is_kept(session: MavlinkSession) -> None:
    vehicle = Vehicle()
    packet = vehicle.pack(vehicle.mav.gps_global_origin_encode(470001234, 80005678, 488500))
    session.receive(packet, 101.0, datagram=True)
    origin = session.state.gps_origin
    assert origin is not None
    assert math.isclose(origin.lat_deg, 47.0001234)
    assert math.isclose(origin.lon_deg, 8.0005678)
    assert math.isclose(origin.alt_m, 488.5)


@pytest.mark.parametrize(
    ("autopilot", "counted"),
    [
        pytest.param(mavlink.MAV_AUTOPILOT_PX4, {1: 2}, id="an-autopilot"),
        pytest.param(mavlink.MAV_AUTOPILOT_INVALID, {}, id="a-ground-station"),
    ],
)
def test_heartbeats_of_other_sysids_are_noted(
    session: MavlinkSession, autopilot: int, counted: dict[int, int]
) -> None:
    other = Vehicle(sysid=1)
    for t in (101.0, 102.0):
        session.receive(other.heartbeat(autopilot=autopilot), t, datagram=True)
    assert dict(session.other_autopilots) == counted
    assert session.state.heartbeats == 0
    assert session.drops["wrong_sysid"] == 2


def _origin(vehicle: Vehicle, north_m: float, east_m: float) -> bytes:
    """GPS_GLOBAL_ORIGIN of a vehicle whose local origin lies north_m, east_m from the corner."""
    where = FRAME.ned_to_global(LocalNED(north_m, east_m, 0.0))
    return vehicle.pack(
        vehicle.mav.gps_global_origin_encode(
            round(where.lat_deg * 1e7), round(where.lon_deg * 1e7), round(where.alt_m * 1000)
        )
    )


def _scans(outputs: list[object]) -> list[ObstacleScan]:
    return [o for o in outputs if isinstance(o, ObstacleScan)]


def _scan(vehicle: Vehicle) -> bytes:
    distances = [600] * 72
    distances[18] = 500  # East: 5 m = one cell
    return vehicle.pack(vehicle.mav.obstacle_distance_encode(0, 0, distances, 5, 10, 500))


def test_a_learning_session_adopts_the_frame_on_the_packet_and_scans_only_after() -> None:
    session = MavlinkSession(S, frame=FRAME, now_s=100.0, learn_frame=True)
    vehicle = Vehicle()
    session.receive(vehicle.local_position(12.5, 12.5), 101.0, datagram=True)
    assert not _scans(session.receive(_scan(vehicle), 101.1, datagram=True))
    assert session.drops["obstacle_before_frame"] == 1
    session.receive(_origin(vehicle, 20.0, 10.0), 101.2, datagram=True)
    assert session.local_frame.north_m == pytest.approx(20.0, abs=0.01)
    assert session.local_frame.east_m == pytest.approx(10.0, abs=0.01)
    position = session.state.position_ned
    assert position is not None
    assert (position.north_m, position.east_m) == pytest.approx((32.5, 22.5), abs=0.01)
    assert len(_scans(session.receive(_scan(vehicle), 101.3, datagram=True))) == 1


def test_a_session_that_is_not_learning_keeps_the_frame_it_is_given(
    session: MavlinkSession,
) -> None:
    vehicle = Vehicle()
    session.receive(vehicle.local_position(12.5, 12.5), 100.9, datagram=True)
    session.receive(_origin(vehicle, 20.0, 10.0), 101.0, datagram=True)
    assert session.local_frame == MAP_FRAME
    assert len(_scans(session.receive(_scan(vehicle), 101.1, datagram=True))) == 1
