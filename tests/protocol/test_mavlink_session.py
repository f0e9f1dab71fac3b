"""MavlinkSession, in process: bytes and made-up times in, state, events and packets out."""

from __future__ import annotations

import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.core.signing import install_signing
from companion.errors import LinkLost
from companion.mavlink_facts import Flavour, FlightMode, custom_mode_for
from companion.protocol import vehicle_state
from companion.protocol.command_state import CommandDone, CommandPhase
from companion.protocol.mavlink_session import (
    Heard,
    LinkStatusChanged,
    MavlinkSession,
    SessionOutput,
    StatusText,
    Transmit,
)
from companion.protocol.sensing import ObstacleScan, TargetSighting

S = 2
FRAME = GridFrame(cell_m=5.0, width=20, height=10, origin=GlobalPosition(47.0, 8.0, 488.0))
KEY = bytes(range(32))
UNIX_S = 1.8e9


class Vehicle:
    """The autopilot's side of the wire, packing with pymavlink and parsing what we send."""

    def __init__(self, sysid: int = S, signing_key: bytes | None = None) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
        if signing_key is not None:
            install_signing(self.mav, signing_key, unix_s=UNIX_S, sign_outgoing=True)
        self.parser = mavlink.MAVLink(None)

    def pack(self, msg: Any) -> bytes:
        data: bytes = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return data

    def heartbeat(self, custom_mode: int = 0, autopilot: int = mavlink.MAV_AUTOPILOT_PX4) -> bytes:
        return self.pack(
            self.mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, autopilot, 129, custom_mode, 4)
        )

    def ack(
        self, command: int, result: int, target_system: int = S, target_comp: int = 191
    ) -> bytes:
        return self.pack(
            self.mav.command_ack_encode(command, result, 0, 0, target_system, target_comp)
        )

    def local_position(self, north_m: float, east_m: float) -> bytes:
        return self.pack(self.mav.local_position_ned_encode(1000, north_m, east_m, -20.0, 0, 0, 0))

    def parse(self, transmit: Transmit) -> Any:
        (msg,) = self.parser.parse_buffer(transmit.packet)
        return msg


@pytest.fixture
def vehicle() -> Vehicle:
    return Vehicle()


@pytest.fixture
def session() -> MavlinkSession:
    return MavlinkSession(S, frame=FRAME, link_timeout_s=3.0, now_s=100.0)


def _events(outputs: list[SessionOutput]) -> list[SessionOutput]:
    return [o for o in outputs if not isinstance(o, Heard)]


def _only(outputs: list[SessionOutput], kind: type) -> list[Any]:
    return [o for o in outputs if isinstance(o, kind)]


# -- heartbeats and the link --------------------------------------------------------------


def test_first_heartbeat_brings_the_link_up(session: MavlinkSession, vehicle: Vehicle) -> None:
    offboard = custom_mode_for(Flavour.PX4, FlightMode.OFFBOARD)
    out = session.receive(vehicle.heartbeat(offboard), 101.0, datagram=True)
    assert _events(out) == [LinkStatusChanged(True, 101.0)]
    assert len(_only(out, Heard)) == 1
    assert session.state.flavour is Flavour.PX4
    assert session.state.mode_name == "OFFBOARD"
    assert session.state.armed
    # a second heartbeat is no news
    assert _events(session.receive(vehicle.heartbeat(offboard), 102.0, datagram=True)) == []
    assert session.accepted == 2


def test_heartbeat_silence_loses_the_link_and_one_heartbeat_restores_it(
    session: MavlinkSession, vehicle: Vehicle
) -> None:
    session.receive(vehicle.heartbeat(), 101.0, datagram=True)
    assert session.poll(103.9) == []
    assert session.lost_error() is None
    assert session.poll(104.1) == [LinkStatusChanged(False, 104.1)]
    assert session.poll(105.0) == []  # reported once
    lost = session.lost_error()
    assert isinstance(lost, LinkLost)
    assert "no heartbeat" in lost.reason
    out = session.receive(vehicle.heartbeat(), 106.0, datagram=True)
    assert _events(out) == [LinkStatusChanged(True, 106.0)]
    assert session.state.last_outage_s == pytest.approx(5.0)


def test_a_lost_transport_is_lost_for_good(session: MavlinkSession, vehicle: Vehicle) -> None:
    session.receive(vehicle.heartbeat(), 101.0, datagram=True)
    assert session.transport_lost("tcp connection closed", 101.5) == [
        LinkStatusChanged(False, 101.5)
    ]
    assert not session.state.link_alive
    lost = session.lost_error()
    assert lost is not None
    assert lost.reason == "tcp connection closed"
    session.open(200.0)
    assert session.closed_reason is None


def test_only_our_vehicle_is_heard(session: MavlinkSession) -> None:
    stranger = Vehicle(sysid=7)
    out = session.receive(stranger.heartbeat(), 101.0, datagram=True)
    assert _events(out) == []
    assert len(_only(out, Heard)) == 1  # the tlog still records it
    assert session.drops["wrong_sysid"] == 1
    assert session.state.heartbeats == 0


def test_garbage_is_counted_not_heard(session: MavlinkSession, vehicle: Vehicle) -> None:
    good = vehicle.heartbeat()
    bad = bytearray(good)
    bad[-1] ^= 0xFF
    assert session.receive(bytes(bad), 101.0, datagram=True) == []
    assert session.receive(good[:7], 101.0, datagram=True) == []
    assert session.drops["bad_crc"] == 1
    assert session.drops["truncated"] == 1


def test_a_handler_bug_is_counted_and_the_next_message_still_lands(
    session: MavlinkSession, vehicle: Vehicle, monkeypatch: pytest.MonkeyPatch
) -> None:
    real_fold = vehicle_state.fold

    def fold_that_breaks_on_heartbeats(state: Any, msg: Any, now_s: float) -> Any:
        if msg.get_type() == "HEARTBEAT":
            raise RuntimeError("bug")
        return real_fold(state, msg, now_s)

    monkeypatch.setattr("companion.protocol.mavlink_session.fold", fold_that_breaks_on_heartbeats)
    data = vehicle.heartbeat() + vehicle.local_position(5.0, 6.0)
    session.receive(data, 101.0, datagram=False)
    assert session.drops["handler_error"] == 1
    assert session.state.position_ned == LocalNED(5.0, 6.0, -20.0)


def test_statustext_becomes_an_event(session: MavlinkSession, vehicle: Vehicle) -> None:
    data = vehicle.pack(vehicle.mav.statustext_encode(2, b"Motor failure"))
    assert _events(session.receive(data, 101.0, datagram=True)) == [
        StatusText(2, "Motor failure", 101.0)
    ]


# -- sensing ------------------------------------------------------------------------------


def _obstacle_distance(vehicle: Vehicle) -> bytes:
    distances = [600] * 72
    distances[18] = 500  # East: 5 m = one cell
    return vehicle.pack(vehicle.mav.obstacle_distance_encode(0, 0, distances, 5, 10, 500))


def test_obstacle_distance_becomes_a_scan_once_the_position_is_known(
    session: MavlinkSession, vehicle: Vehicle
) -> None:
    assert _events(session.receive(_obstacle_distance(vehicle), 101.0, datagram=True)) == []
    assert session.drops["obstacle_no_position"] == 1
    session.receive(vehicle.local_position(12.5, 12.5), 101.1, datagram=True)
    (scan,) = _events(session.receive(_obstacle_distance(vehicle), 101.2, datagram=True))
    assert isinstance(scan, ObstacleScan)
    assert scan.cells == frozenset({(3, 2)})


def test_without_a_frame_sensing_is_ignored(vehicle: Vehicle) -> None:
    session = MavlinkSession(S)
    session.receive(vehicle.local_position(12.5, 12.5), 101.1, datagram=True)
    assert _events(session.receive(_obstacle_distance(vehicle), 101.2, datagram=True)) == []
    assert session.drops == {}


def test_adsb_becomes_the_latest_sighting(session: MavlinkSession, vehicle: Vehicle) -> None:
    target = FRAME.ned_to_global(LocalNED(7.5 * 5, 10.5 * 5, -20.0))
    data = vehicle.pack(
        vehicle.mav.adsb_vehicle_encode(
            0xABC,
            int(target.lat_deg * 1e7),
            int(target.lon_deg * 1e7),
            1,
            int(target.alt_m * 1000),
            9000,
            500,
            0,
            b"TARGET",
            14,
            1,
            0x1F,
            0,
        )
    )
    (sighting,) = _events(session.receive(data, 101.0, datagram=True))
    assert isinstance(sighting, TargetSighting)
    assert sighting.cell == (10, 7)
    assert session.latest_sighting == sighting


# -- sending ------------------------------------------------------------------------------


def test_heartbeat_is_an_onboard_controller(session: MavlinkSession, vehicle: Vehicle) -> None:
    transmit = session.heartbeat()
    assert transmit.kind == "HEARTBEAT"
    msg = vehicle.parse(transmit)
    assert (msg.get_srcSystem(), msg.get_srcComponent()) == (S, 191)
    assert (msg.type, msg.autopilot) == (18, 8)


def test_position_target_carries_our_boot_time(session: MavlinkSession, vehicle: Vehicle) -> None:
    transmit = session.position_target(LocalNED(10.0, 20.0, -20.0), 102.5)
    assert transmit is not None
    msg = vehicle.parse(transmit)
    assert msg.time_boot_ms == 2500
    assert (msg.x, msg.y, msg.z, msg.type_mask) == (10.0, 20.0, -20.0, 0x0DF8)


@pytest.mark.parametrize(
    "position",
    [
        pytest.param(LocalNED(math.nan, 0.0, -20.0), id="nan"),
        pytest.param(LocalNED(-5.0, 0.0, -20.0), id="off-map"),
        pytest.param(LocalNED(10.0, math.inf, -20.0), id="inf"),
    ],
)
def test_bad_setpoints_never_become_packets(session: MavlinkSession, position: LocalNED) -> None:
    assert session.position_target(position, 101.0) is None
    assert session.drops["setpoint_refused"] == 1


def test_a_signing_session_signs_and_drops_the_unsigned(vehicle: Vehicle) -> None:
    session = MavlinkSession(S, signing_key=KEY, unix_s=UNIX_S)
    packet = session.heartbeat().packet
    assert packet[0] == mavlink.PROTOCOL_MARKER_V2
    assert packet[2] & mavlink.MAVLINK_IFLAG_SIGNED
    assert _events(session.receive(vehicle.heartbeat(), 1.0, datagram=True)) == []
    assert session.drops["unsigned"] == 1
    signed = Vehicle(signing_key=KEY)
    out = session.receive(signed.heartbeat(), 2.0, datagram=True)
    assert _events(out) == [LinkStatusChanged(True, 2.0)]


# -- commands -----------------------------------------------------------------------------


@pytest.fixture
def heard(session: MavlinkSession, vehicle: Vehicle) -> MavlinkSession:
    session.receive(vehicle.heartbeat(), 100.0, datagram=True)
    return session


def test_command_ack_finishes_the_command(heard: MavlinkSession, vehicle: Vehicle) -> None:
    transmit = heard.start_command(400, [1.0], 100.0, timeout_s=0.5, retries=2)
    msg = vehicle.parse(transmit)
    assert (msg.command, msg.confirmation, msg.param1, msg.param7) == (400, 0, 1.0, 0.0)
    assert (msg.target_system, msg.target_component) == (S, 1)
    (done,) = _only(heard.receive(vehicle.ack(400, 0), 100.2, datagram=True), CommandDone)
    assert done.phase is CommandPhase.ACCEPTED
    assert done.waited_s == pytest.approx(0.2)


def test_silence_resends_with_confirmation_then_times_out(
    heard: MavlinkSession, vehicle: Vehicle
) -> None:
    heard.start_command(176, [1, 6], 100.0, timeout_s=0.5, retries=1)
    key = heard.command_key(176)
    assert heard.command_deadline_s(key) == pytest.approx(100.5)
    assert heard.poll_commands(100.4) == []
    (resend,) = heard.poll_commands(100.5)
    assert isinstance(resend, Transmit)
    assert vehicle.parse(resend).confirmation == 1
    (done,) = heard.poll(101.0)
    assert isinstance(done, CommandDone)
    assert (done.phase, done.attempts) == (CommandPhase.TIMED_OUT, 2)


@pytest.mark.parametrize(
    ("target_system", "target_comp", "reason"),
    [
        pytest.param(S + 1, 191, "ack_for_other", id="other-system"),
        pytest.param(S, 190, "ack_for_other", id="other-component"),
        pytest.param(S, 191, "ack_unmatched", id="nothing-in-flight"),
    ],
)
def test_acks_that_are_not_ours_are_counted(
    heard: MavlinkSession, vehicle: Vehicle, target_system: int, target_comp: int, reason: str
) -> None:
    out = heard.receive(vehicle.ack(400, 0, target_system, target_comp), 100.1, datagram=True)
    assert _only(out, CommandDone) == []
    assert heard.drops[reason] == 1


def test_a_cancelled_command_leaves_its_late_ack_unmatched(
    heard: MavlinkSession, vehicle: Vehicle
) -> None:
    heard.start_command(400, [1.0], 100.0, timeout_s=0.5, retries=0)
    heard.cancel_command(heard.command_key(400))
    assert _only(heard.receive(vehicle.ack(400, 0), 100.1, datagram=True), CommandDone) == []
    assert heard.drops["ack_unmatched"] == 1


def test_too_many_params_are_refused(heard: MavlinkSession) -> None:
    with pytest.raises(ValueError, match="at most 7"):
        heard.start_command(400, [0.0] * 8, 100.0, timeout_s=0.5, retries=0)
