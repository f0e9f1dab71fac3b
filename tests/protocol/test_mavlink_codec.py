"""The sans-I/O MAVLink layer: codec round trips, malformed input, commands, the state fold and
sensing."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.core.grid import Grid
from companion.core.sensing import cast_rays, cells_from_rays
from companion.mavlink_facts import Flavour, FlightMode, LandedState, custom_mode_for, mode_name
from companion.protocol.commands import (
    arm_command,
    message_interval_command,
    set_mode_command,
    takeoff_command,
)
from companion.protocol.mavlink_codec import MavlinkDecoder, MavlinkEncoder
from companion.protocol.sensing import UnusableMessage, obstacle_scan, target_sighting
from companion.protocol.vehicle_state import VehicleState, VelocityNED, check_link, fold

S = 2
FRAME = GridFrame(
    cell_m=5.0, width=30, height=20, origin=GlobalPosition(47.397742, 8.545594, 488.0)
)
VEHICLE = mavlink.MAVLink(None, srcSystem=S, srcComponent=1)


def _pack(msg: object) -> bytes:
    data: bytes = msg.pack(VEHICLE)  # type: ignore[attr-defined]
    VEHICLE.seq = (VEHICLE.seq + 1) % 256
    return data


def _decode_one(data: bytes) -> object:
    parser = mavlink.MAVLink(None)
    (msg,) = parser.parse_buffer(data)
    return msg


# -- encoder <-> decoder ----------------------------------------------------------------------


def test_encoder_output_decodes_with_our_ids() -> None:
    enc = MavlinkEncoder(S)
    dec = MavlinkDecoder(S, vehicle_compid=191)  # decode our own side, as a vehicle would
    packets = [
        enc.heartbeat(),
        enc.command_long(S, 1, 400, 2, [1, 0, 0, 0, 0, 0, 0]),
        enc.position_target_local_ned(1234, S, 1, LocalNED(1.5, -2.5, -20.0)),
    ]
    msgs = [m for p in packets for m in dec.feed(p, datagram=True)]
    assert [m.get_type() for m in msgs] == [
        "HEARTBEAT",
        "COMMAND_LONG",
        "SET_POSITION_TARGET_LOCAL_NED",
    ]
    hb, cmd, sp = msgs
    assert (hb.type, hb.autopilot) == (
        mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
        mavlink.MAV_AUTOPILOT_INVALID,
    )
    assert (cmd.command, cmd.confirmation, cmd.param1) == (400, 2, 1.0)
    assert (sp.coordinate_frame, sp.type_mask, sp.x, sp.y, sp.z) == (1, 0x0DF8, 1.5, -2.5, -20.0)
    assert [m.get_seq() for m in msgs] == [0, 1, 2]
    assert dec.drops == {}


@pytest.mark.parametrize(
    "bad",
    [
        pytest.param(LocalNED(math.nan, 0, -20), id="nan"),
        pytest.param(LocalNED(0, math.inf, -20), id="inf"),
        pytest.param(LocalNED(0, 0, -math.inf), id="-inf"),
    ],
)
def test_encoder_refuses_non_finite_setpoints(bad: LocalNED) -> None:
    with pytest.raises(ValueError, match="non-finite"):
        MavlinkEncoder(S).position_target_local_ned(0, S, 1, bad)


@given(st.binary(max_size=600), st.booleans())
def test_random_bytes_never_raise(data: bytes, datagram: bool) -> None:
    dec = MavlinkDecoder(S)
    out = dec.feed(data, datagram=datagram)
    for msg in out:  # anything accepted really is from the vehicle
        assert msg.get_srcSystem() == S


@given(st.binary(max_size=64).filter(lambda b: 0xFD not in b and 0xFE not in b))
def test_garbage_before_a_packet_is_skipped(garbage: bytes) -> None:
    dec = MavlinkDecoder(S)
    hb = _pack(VEHICLE.heartbeat_encode(2, 12, 1, 0, 3))
    msgs = dec.feed(garbage + hb)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"]
    if garbage:
        assert dec.drops["bad_prefix"] >= 1


def test_a_signing_decoder_keeps_genuine_packets_and_names_what_it_drops() -> None:
    key, now_s = bytes(range(32)), 1_797_000_000.0
    dec = MavlinkDecoder(S, signing_key=key, unix_s=now_s)
    autopilot = MavlinkEncoder(S, 1, signing_key=key, unix_s=now_s)
    forger = MavlinkEncoder(S, 1, signing_key=b"\x09" * 32, unix_s=now_s)
    forger._mav.signing.timestamp = (
        2**48 - 10
    )  # the E1 attack (docs/architecture.md §9.2): a forged packet "from the future"
    genuine = autopilot.heartbeat()
    radio = mavlink.MAVLink(None, srcSystem=S, srcComponent=1)
    for data in (
        genuine,
        _pack(VEHICLE.heartbeat_encode(2, 12, 1, 0, 3)),  # unsigned
        forger.heartbeat(),
        genuine,  # replayed
        autopilot.heartbeat(),  # still heard after the forgery
        radio.radio_status_encode(200, 180, 50, 10, 20, 0, 0).pack(radio),  # radios cannot sign
    ):
        dec.feed(data, datagram=True)
    assert dec.drops == {"unsigned": 1, "bad_signature": 2}
    assert dec.accepted == 3
    # and our own packets are signed for the autopilot to check
    ours = MavlinkEncoder(S, signing_key=key, unix_s=now_s).heartbeat()
    assert ours[2] & mavlink.MAVLINK_IFLAG_SIGNED
    assert MavlinkDecoder(S, 191, signing_key=key, unix_s=now_s).feed(ours, datagram=True)


def test_drop_reasons_are_counted() -> None:
    dec = MavlinkDecoder(S)
    hb = _pack(VEHICLE.heartbeat_encode(2, 12, 1, 0, 3))
    bad_crc = bytearray(hb)
    bad_crc[-2] ^= 0x55
    other = mavlink.MAVLink(None, srcSystem=9, srcComponent=1)
    gimbal = mavlink.MAVLink(None, srcSystem=S, srcComponent=154)
    nan_pos = _pack(VEHICLE.local_position_ned_encode(0, 1.0, math.nan, 0, 0, 0, 0))
    for data in (
        bytes(bad_crc),
        other.heartbeat_encode(2, 12, 1, 0, 3).pack(other),
        gimbal.heartbeat_encode(26, 8, 0, 0, 3).pack(gimbal),
        nan_pos,
        hb[:9],
    ):
        assert dec.feed(data, datagram=True) == []
    assert dec.drops == {
        "bad_crc": 1,
        "wrong_sysid": 1,
        "foreign_component": 1,
        "non_finite": 1,
        "truncated": 1,
    }
    # after a truncated datagram the parser is clean again
    assert [m.get_type() for m in dec.feed(hb, datagram=True)] == ["HEARTBEAT"]


# -- the fold ---------------------------------------------------------------------------------


def _fold_all(*msgs: object, now_s: float = 10.0) -> VehicleState:
    state = VehicleState(sysid=S)
    for m in msgs:
        state = fold(state, _decode_one(_pack(m)), now_s)
    return state


@pytest.mark.parametrize(
    ("autopilot", "custom_mode", "flavour", "name"),
    [
        pytest.param(12, 393216, Flavour.PX4, "OFFBOARD", id="px4-offboard"),
        pytest.param(12, 50593792, Flavour.PX4, "AUTO.LOITER", id="px4-hold"),
        pytest.param(3, 4, Flavour.ARDUPILOT, "GUIDED", id="ardupilot-guided"),
        pytest.param(3, 999, Flavour.ARDUPILOT, "CUSTOM(999)", id="ardupilot-unknown-mode"),
    ],
)
def test_heartbeat_fold(autopilot: int, custom_mode: int, flavour: Flavour, name: str) -> None:
    state = _fold_all(VEHICLE.heartbeat_encode(2, autopilot, 1 | 128, custom_mode, 4))
    assert (state.flavour, state.mode_name, state.armed) == (flavour, name, True)
    assert (state.last_heartbeat_s, state.heartbeats, state.link_alive) == (10.0, 1, True)


def test_telemetry_fold() -> None:
    state = _fold_all(
        VEHICLE.heartbeat_encode(2, 12, 1, 0, 3),
        VEHICLE.local_position_ned_encode(0, 10.0, 20.0, -5.0, 1.0, 2.0, -0.5),
        VEHICLE.global_position_int_encode(0, 473977420, 85455940, 493000, 5000, 0, 0, 0, 9000),
        VEHICLE.extended_sys_state_encode(0, LandedState.IN_AIR),
        VEHICLE.extended_sys_state_encode(0, LandedState.UNDEFINED),  # keeps IN_AIR
        VEHICLE.sys_status_encode(0, 0, 0, 500, 0xFFFF, -1, -1, 0, 0, 0, 0, 0, 0),
        VEHICLE.home_position_encode(473977420, 85455940, 488000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0),
        VEHICLE.statustext_encode(4, b"Takeoff detected"),
    )
    assert state.position_ned == LocalNED(10.0, 20.0, -5.0)
    assert state.velocity_ned is not None
    assert state.velocity_ned.down_m_s == -0.5
    assert state.global_position == GlobalPosition(47.397742, 8.545594, 493.0)
    assert state.relative_alt_m == 5.0
    assert state.heading_deg == 90.0
    assert state.landed_state is LandedState.IN_AIR
    assert state.in_air
    assert (state.battery_voltage_v, state.battery_remaining_pct) == (None, None)
    assert state.home is not None
    assert state.home.alt_m == 488.0
    assert state.last_statustext == "Takeoff detected"
    assert not state.armed


def test_gcs_heartbeat_on_compid_1_is_not_the_autopilot() -> None:
    state = _fold_all(VEHICLE.heartbeat_encode(6, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4))
    assert state.heartbeats == 0
    assert state.flavour is Flavour.UNKNOWN


def test_check_link_marks_loss_after_timeout() -> None:
    state = _fold_all(VEHICLE.heartbeat_encode(2, 12, 1, 0, 3), now_s=100.0)
    assert check_link(state, 102.9, 3.0).link_alive
    assert not check_link(state, 103.1, 3.0).link_alive
    never = VehicleState(sysid=S)
    assert check_link(never, 1e9, 3.0) is never


def test_a_heartbeat_records_the_silence_before_it() -> None:
    hb = VEHICLE.heartbeat_encode(2, 12, 1, 0, 3)
    first = fold(VehicleState(sysid=S), hb, 100.0)
    assert first.heartbeat_gap_s == 0.0
    assert fold(first, hb, 101.0).heartbeat_gap_s == pytest.approx(1.0)
    after_an_outage = fold(check_link(first, 104.0, 3.0), hb, 104.5)
    assert after_an_outage.link_alive
    assert after_an_outage.heartbeat_gap_s == pytest.approx(4.5)
    assert (after_an_outage.last_outage_end_s, after_an_outage.last_outage_s) == (104.5, 4.5)
    # heartbeats queued during a stall come in a burst: the outage stays on record
    burst = fold(fold(after_an_outage, hb, 104.501), hb, 104.502)
    assert burst.heartbeat_gap_s < 0.01
    assert burst.last_outage_end_s == 104.5
    assert fold(burst, hb, 105.5).last_outage_end_s == 104.5  # a normal 1 s gap is no outage


# -- commands ---------------------------------------------------------------------------------


def test_mode_commands_per_flavour() -> None:
    px4 = set_mode_command(Flavour.PX4, FlightMode.OFFBOARD, armed=True)
    assert px4.command == 176
    assert px4.params[:3] == (129, 6, 0)
    assert math.isnan(px4.params[3])  # PX4 gets NaN for unused params, as MAVSDK sends
    ardu = set_mode_command(Flavour.ARDUPILOT, FlightMode.OFFBOARD, armed=False)
    assert ardu.params == (1, 4, 0, 0, 0, 0, 0)
    assert custom_mode_for(Flavour.PX4, FlightMode.OFFBOARD) == 393216
    assert custom_mode_for(Flavour.PX4, FlightMode.HOLD) == 50593792
    assert custom_mode_for(Flavour.ARDUPILOT, FlightMode.OFFBOARD) == 4
    assert mode_name(Flavour.PX4, custom_mode_for(Flavour.PX4, FlightMode.LAND)) == "AUTO.LAND"
    with pytest.raises(ValueError, match="flavour"):
        set_mode_command(Flavour.UNKNOWN, FlightMode.HOLD, armed=False)


def test_other_command_builders() -> None:
    assert arm_command(Flavour.ARDUPILOT).params[0] == 1.0
    assert takeoff_command(Flavour.ARDUPILOT, 20.0).params[6] == 20.0
    assert takeoff_command(Flavour.PX4, 20.0, home_alt_amsl_m=488.0).params[6] == 508.0
    assert math.isnan(takeoff_command(Flavour.PX4, 20.0).params[6])
    assert message_interval_command(32, 10.0).params[:2] == (32.0, 100000.0)
    assert message_interval_command(32, 0).params[1] == -1.0
    with pytest.raises(ValueError, match="finite"):
        takeoff_command(Flavour.PX4, math.nan)


# -- sensing ----------------------------------------------------------------------------------


def _state_at(x_cells: float, y_cells: float, heading_deg: float | None = None) -> VehicleState:
    return VehicleState(
        sysid=S,
        position_ned=FRAME.point_to_ned(x_cells, y_cells, 20.0),
        heading_deg=heading_deg,
    )


def _wire(distances_cells: list[float | None], range_cells: float) -> list[int]:
    max_cm = round(range_cells * FRAME.cell_m * 100)
    return [max_cm + 1 if d is None else round(d * FRAME.cell_m * 100) for d in distances_cells]


@pytest.mark.parametrize(
    ("x", "y"),
    [
        pytest.param(5.5, 5.5, id="centre"),
        pytest.param(12.3, 7.8, id="off-centre"),
        pytest.param(1.2, 18.7, id="corner"),
    ],
)
def test_obstacle_distance_matches_the_sensor_model(x: float, y: float) -> None:
    blocked = {(8, y0) for y0 in range(20)} | {(x0, 3) for x0 in range(30)} | {(14, 9), (3, 16)}
    grid = Grid(30, 20, blocked)
    rays = cast_rays(grid, x, y, max_range_cells=6.0)
    msg = VEHICLE.obstacle_distance_encode(
        0, 0, _wire(rays, 6.0), 5, 0, round(6.0 * 500), 0.0, 0.0, mavlink.MAV_FRAME_LOCAL_NED
    )
    scan = obstacle_scan(_decode_one(_pack(msg)), _state_at(x, y), FRAME, now_s=3.0)
    expected = cells_from_rays(x, y, rays, 5.0, 0.0, 30, 20)
    assert scan.cells == expected
    assert expected <= blocked
    assert scan.free_rays == sum(r is None for r in rays)
    assert scan.origin_cells == pytest.approx((x, y))


def test_body_frame_rotates_by_heading_and_increment_f_wins() -> None:
    distances = [0xFFFF] * 72
    distances[0] = 1000  # straight ahead, 10 m = 2 cells
    msg = VEHICLE.obstacle_distance_encode(
        0, 0, distances, 7, 0, 3000, 5.0, 0.0, mavlink.MAV_FRAME_BODY_FRD
    )
    scan = obstacle_scan(_decode_one(_pack(msg)), _state_at(5.5, 5.5, heading_deg=90.0), FRAME, 0.0)
    assert scan.cells == {(7, 5)}  # ahead = East when heading 90°
    assert scan.unknown_rays == 71
    # the one ray that saw something saw the cell before its hit free; unknown rays see nothing
    assert scan.free_cells == {(5, 5), (6, 5)}


def test_a_scan_sees_free_what_its_rays_crossed_and_never_a_blocked_cell() -> None:
    blocked = {(8, y0) for y0 in range(20)}
    rays = cast_rays(Grid(30, 20, blocked), 5.5, 5.5, max_range_cells=6.0)
    msg = VEHICLE.obstacle_distance_encode(
        0, 0, _wire(rays, 6.0), 5, 0, round(6.0 * 500), 0.0, 0.0, mavlink.MAV_FRAME_LOCAL_NED
    )
    scan = obstacle_scan(_decode_one(_pack(msg)), _state_at(5.5, 5.5), FRAME, now_s=3.0)
    assert {(6, 5), (7, 5), (5, 9)} <= scan.free_cells
    assert not scan.free_cells & blocked


@pytest.mark.parametrize(
    ("state", "frame_id", "increment", "reason"),
    [
        pytest.param(VehicleState(sysid=S), 1, 5, "no_position", id="no-position"),
        pytest.param(_state_at(3, 3), 12, 5, "no_heading", id="body-no-heading"),
        pytest.param(_state_at(3, 3), 1, 0, "no_increment", id="no-increment"),
        pytest.param(_state_at(3, 3), 9, 5, "unsupported_frame", id="frame"),
    ],
)
def test_unusable_obstacle_distance(
    state: VehicleState, frame_id: int, increment: int, reason: str
) -> None:
    msg = VEHICLE.obstacle_distance_encode(0, 0, [500] * 72, increment, 0, 3000, 0.0, 0.0, frame_id)
    with pytest.raises(UnusableMessage) as info:
        obstacle_scan(_decode_one(_pack(msg)), state, FRAME, 0.0)
    assert info.value.reason == reason


def test_adsb_to_sighting() -> None:
    ned = LocalNED(42.5, 77.5, -25.0)
    g = FRAME.ned_to_global(ned)
    msg = VEHICLE.adsb_vehicle_encode(
        0x123, round(g.lat_deg * 1e7), round(g.lon_deg * 1e7), 1, round(g.alt_m * 1000),
        18000, 300, 100, b"TGT1", 14, 2, 0x0F, 0,
    )  # fmt: skip
    sighting = target_sighting(_decode_one(_pack(msg)), FRAME, now_s=50.0)
    assert sighting.cell == (15, 8)
    assert sighting.position_ned.north_m == pytest.approx(42.5, abs=0.02)
    assert sighting.position_ned.down_m == pytest.approx(-25.0, abs=0.01)
    assert sighting.velocity_ned is not None
    assert sighting.velocity_ned.north_m_s == pytest.approx(-3.0)
    assert sighting.velocity_ned.down_m_s == pytest.approx(-1.0)
    assert (sighting.time_s, sighting.callsign, sighting.icao_address) == (48.0, "TGT1", 0x123)


def test_adsb_without_valid_coords_is_unusable() -> None:
    msg = VEHICLE.adsb_vehicle_encode(1, 0, 0, 0, 0, 0, 0, 0, b"", 0, 0, 0, 0)
    with pytest.raises(UnusableMessage, match="no_coords"):
        target_sighting(_decode_one(_pack(msg)), FRAME, 0.0)


@pytest.mark.parametrize(
    ("stamped", "phantoms_allowed"),
    [
        pytest.param(True, False, id="scan-time-corrected"),
        pytest.param(False, True, id="unstamped-uses-last-sample"),
    ],
)
def test_scan_is_taken_from_where_the_vehicle_was_at_scan_time(
    stamped: bool, phantoms_allowed: bool
) -> None:
    # A wall of obstacles East of the vehicle; the vehicle flies East at 1 cell/s (5 m/s) and
    # the scan was taken 0.2 s after the last LOCAL_POSITION_NED.
    blocked = {(12, y0) for y0 in range(20)}
    grid = Grid(30, 20, blocked)
    x_sample, y = 6.5, 10.3
    x_true = x_sample + 0.2
    rays = cast_rays(grid, x_true, y, max_range_cells=6.0)
    time_usec = 10_200_000 if stamped else 0
    msg = VEHICLE.obstacle_distance_encode(
        time_usec,
        0,
        _wire(rays, 6.0),
        5,
        0,
        round(6.0 * 500),
        0.0,
        0.0,
        mavlink.MAV_FRAME_LOCAL_NED,
    )
    state = VehicleState(
        sysid=S,
        position_ned=FRAME.point_to_ned(x_sample, y, 20.0),
        velocity_ned=VelocityNED(0.0, 5.0, 0.0),
        position_time_ms=10_000,
    )
    scan = obstacle_scan(_decode_one(_pack(msg)), state, FRAME, now_s=0.0)
    assert scan.cells
    phantoms = scan.cells - blocked
    if phantoms_allowed:
        assert phantoms  # the last sample is 0.2 cells short: hits land in the free column
    else:
        assert phantoms == set()
        assert scan.origin_cells == pytest.approx((x_true, y))
