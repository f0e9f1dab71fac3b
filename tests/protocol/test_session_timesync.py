"""The session measures the radio's round trip from TIMESYNC and dates the vehicle's position."""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.core.geometry import GlobalPosition, GridFrame
from companion.protocol.mavlink_session import MavlinkSession, Transmit

S = 2
FRAME = GridFrame(cell_m=5.0, width=20, height=10, origin=GlobalPosition(47.0, 8.0, 488.0))


class Autopilot:
    """Packs what the vehicle says and answers a TIMESYNC request as PX4 does."""

    def __init__(self) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=S, srcComponent=1)
        self.parser = mavlink.MAVLink(None)

    def pack(self, msg: Any) -> bytes:
        data: bytes = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return data

    def answer(self, request: Transmit, own_ns: int = 5_000_000_000) -> bytes:
        (msg,) = self.parser.parse_buffer(request.packet)
        assert msg.get_type() == "TIMESYNC"
        assert msg.tc1 == 0
        return self.pack(self.mav.timesync_encode(own_ns, msg.ts1))


@pytest.fixture
def session() -> MavlinkSession:
    session = MavlinkSession(S, frame=FRAME, now_s=100.0)
    autopilot = Autopilot()
    # the source lock adopts the autopilot on its first packet
    session.receive(
        autopilot.pack(autopilot.mav.heartbeat_encode(2, 12, 129, 0, 4)), 100.0, datagram=True
    )
    return session


def test_a_timesync_reply_measures_the_round_trip(session: MavlinkSession) -> None:
    autopilot = Autopilot()
    autopilot.mav.seq = 1
    request = session.timesync_request(200.0)
    session.receive(autopilot.answer(request), 200.25, datagram=True)
    assert session.round_trip.smoothed_s == pytest.approx(0.25)
    # each request counts once: a duplicated reply is no second sample
    session.receive(autopilot.answer(request), 201.0, datagram=True)
    assert session.round_trip.samples == 1


@pytest.mark.parametrize(
    ("tc1", "ts1"),
    [
        pytest.param(0, 200_000_000_000, id="the-autopilots-own-request"),
        pytest.param(7, 123_456_789, id="an-echo-of-someone-elses-request"),
    ],
)
def test_other_timesync_traffic_is_no_round_trip(
    session: MavlinkSession, tc1: int, ts1: int
) -> None:
    autopilot = Autopilot()
    autopilot.mav.seq = 1
    session.timesync_request(200.0)
    session.receive(autopilot.pack(autopilot.mav.timesync_encode(tc1, ts1)), 200.2, datagram=True)
    assert session.round_trip.samples == 0


def test_the_position_is_dated_when_it_arrives(session: MavlinkSession) -> None:
    autopilot = Autopilot()
    autopilot.mav.seq = 1
    assert session.position_received_s is None
    position = autopilot.mav.local_position_ned_encode(1000, 1.0, 2.0, -20.0, 0, 0, 0)
    session.receive(autopilot.pack(position), 150.5, datagram=True)
    assert session.position_received_s == 150.5
