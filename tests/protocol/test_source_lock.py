"""Whom the session believes: the autopilot it first heard, from the address it first spoke from.

Every attack injects N packets and checks that the state did not move and that the counter of
its drop reason is exactly N.
"""

from __future__ import annotations

from typing import Any

import pytest

from companion.mavlink_facts import Flavour, FlightMode, custom_mode_for
from companion.protocol.command_state import CommandDone, CommandPhase
from companion.protocol.mavlink_session import Heard, LinkStatusChanged, MavlinkSession
from companion.protocol.source_lock import MAX_REPORTED_SOURCES, ForeignSetpoint
from tests.protocol.test_mavlink_session import FRAME, KEY, UNIX_S, S, Vehicle

VEHICLE_AT = ("127.0.0.1", 18570)
SPOOFER_AT = ("127.0.0.1", 40000)
OFFBOARD = custom_mode_for(Flavour.PX4, FlightMode.OFFBOARD)
HOLD = custom_mode_for(Flavour.PX4, FlightMode.HOLD)


@pytest.fixture
def session() -> MavlinkSession:
    return MavlinkSession(S, frame=FRAME, now_s=100.0)


@pytest.fixture
def locked(session: MavlinkSession) -> MavlinkSession:
    """A session that heard its autopilot (in OFFBOARD) from ``VEHICLE_AT``."""
    session.receive(Vehicle().heartbeat(OFFBOARD), 100.0, datagram=True, source=VEHICLE_AT)
    assert session.locked_address == VEHICLE_AT
    return session


def _not_heard(outputs: list[Any]) -> list[Any]:
    return [o for o in outputs if not isinstance(o, Heard)]


def _setpoint(sender: Vehicle, target_system: int = S) -> bytes:
    return sender.pack(
        sender.mav.set_position_target_local_ned_encode(
            0, target_system, 1, 1, 0b110111111000, 10.0, 0, -20.0, 0, 0, 0, 0, 0, 0, 0, 0
        )
    )


def test_twenty_spoofed_heartbeats_from_another_port_do_not_change_the_mode(
    locked: MavlinkSession,
) -> None:
    spoofer = Vehicle()  # the autopilot's own ids: only the address gives it away
    for k in range(20):
        out = locked.receive(spoofer.heartbeat(HOLD), 100.05 * k, datagram=True, source=SPOOFER_AT)
        assert _not_heard(out) == []
    assert locked.state.mode_name == "OFFBOARD"
    assert locked.state.heartbeats == 1
    assert locked.drops == {"foreign_source": 20}
    assert locked.locked_address == VEHICLE_AT


def test_a_spoofed_ack_finishes_no_command_and_spoofed_telemetry_moves_nothing(
    locked: MavlinkSession,
) -> None:
    locked.start_command(400, [1.0], 100.0, timeout_s=0.5, retries=0)
    spoofer = Vehicle()
    out = locked.receive(spoofer.ack(400, 0), 100.1, datagram=True, source=SPOOFER_AT)
    out += locked.receive(spoofer.local_position(5.0, 5.0), 100.1, datagram=True, source=SPOOFER_AT)
    assert _not_heard(out) == []
    assert locked.state.position_ned is None
    (done,) = locked.poll(100.6)
    assert isinstance(done, CommandDone)
    assert done.phase is CommandPhase.TIMED_OUT
    assert locked.drops == {"foreign_source": 2}
    # the genuine ack from the locked address still lands
    locked.start_command(400, [1.0], 101.0, timeout_s=0.5, retries=0)
    out = locked.receive(Vehicle().ack(400, 0), 101.1, datagram=True, source=VEHICLE_AT)
    assert [o.phase for o in out if isinstance(o, CommandDone)] == [CommandPhase.ACCEPTED]


@pytest.mark.parametrize(
    ("sysid", "compid", "reason"),
    [
        pytest.param(S, 154, "foreign_component", id="a-gimbal-of-ours"),
        pytest.param(S, 191, "foreign_component", id="our-own-ids"),
        pytest.param(S + 1, 1, "wrong_sysid", id="another-vehicle"),
        pytest.param(255, 190, "wrong_sysid", id="a-ground-station"),
    ],
)
def test_other_senders_are_counted_by_reason_wherever_they_speak_from(
    locked: MavlinkSession, sysid: int, compid: int, reason: str
) -> None:
    other = Vehicle(sysid)
    other.mav.srcComponent = compid
    for source in (VEHICLE_AT, SPOOFER_AT, None):
        locked.receive(other.heartbeat(HOLD), 101.0, datagram=True, source=source)
    assert locked.drops == {reason: 3}
    assert locked.state.mode_name == "OFFBOARD"


def test_the_first_address_wins_and_a_reopen_releases_it(session: MavlinkSession) -> None:
    vehicle = Vehicle()
    session.receive(vehicle.heartbeat(), 100.0, datagram=True, source=SPOOFER_AT)
    session.receive(vehicle.heartbeat(), 100.1, datagram=True, source=VEHICLE_AT)
    assert session.locked_address == SPOOFER_AT
    assert session.drops == {"foreign_source": 1}
    session.open(200.0)
    assert session.locked_address is None
    session.receive(vehicle.heartbeat(), 200.1, datagram=True, source=VEHICLE_AT)
    assert session.locked_address == VEHICLE_AT


def test_a_link_without_addresses_locks_on_the_ids_only(session: MavlinkSession) -> None:
    for k in range(3):
        session.receive(Vehicle().heartbeat(), 100.0 + k, datagram=False)
    assert session.state.heartbeats == 3
    assert session.locked_address is None
    assert session.drops == {}


def test_with_signing_the_lock_still_holds() -> None:
    session = MavlinkSession(S, signing_key=KEY, unix_s=UNIX_S)
    genuine = Vehicle(signing_key=KEY)
    session.receive(genuine.heartbeat(OFFBOARD), 1.0, datagram=True, source=VEHICLE_AT)
    # a replayer (or a key holder) on another port is still not the autopilot we heard
    for k in range(5):
        session.receive(genuine.heartbeat(HOLD), 1.1 + k, datagram=True, source=SPOOFER_AT)
    assert session.state.mode_name == "OFFBOARD"
    assert session.drops == {"foreign_source": 5}


# -- a second pilot --------------------------------------------------------------------------


def test_a_foreign_setpoint_stream_is_reported_once_per_sender_and_counted(
    locked: MavlinkSession,
) -> None:
    gcs = Vehicle(255)
    gcs.mav.srcComponent = 190
    events = []
    for k in range(10):
        out = locked.receive(_setpoint(gcs), 101.0 + k, datagram=True, source=SPOOFER_AT)
        events += _not_heard(out)
    assert events == [ForeignSetpoint(255, 190, "SET_POSITION_TARGET_LOCAL_NED", SPOOFER_AT, 101.0)]
    assert events[0].describe().startswith("another setpoint source: sysid 255 compid 190")
    assert locked.drops == {"foreign_setpoint": 10}
    assert locked.foreign_senders == {(255, 190): 10}


@pytest.mark.parametrize(
    ("build", "reason"),
    [
        pytest.param(lambda v: _setpoint(v, 0), "foreign_setpoint", id="broadcast-setpoint"),
        pytest.param(
            lambda v: v.pack(v.mav.command_long_encode(S, 1, 176, 0, 1, 4, 0, 0, 0, 0, 0)),
            "foreign_setpoint",
            id="set-mode-command",
        ),
        pytest.param(
            lambda v: v.pack(v.mav.manual_control_encode(S, 0, 0, 500, 0, 0)),
            "foreign_setpoint",
            id="stick-input",
        ),
        pytest.param(lambda v: _setpoint(v, S + 1), "wrong_sysid", id="for-another-vehicle"),
    ],
)
def test_steering_traffic_for_our_vehicle_is_a_second_pilot(
    locked: MavlinkSession, build: Any, reason: str
) -> None:
    gcs = Vehicle(255)
    out = locked.receive(build(gcs), 101.0, datagram=True, source=None)
    assert len([o for o in out if isinstance(o, ForeignSetpoint)]) == (reason == "foreign_setpoint")
    assert locked.drops == {reason: 1}


def test_the_autopilots_own_commands_to_its_components_are_not_a_second_pilot(
    locked: MavlinkSession,
) -> None:
    autopilot = Vehicle()
    command = autopilot.mav.command_long_encode(S, 154, 205, 0, 0, 0, 0, 0, 0, 0, 0)
    out = locked.receive(autopilot.pack(command), 101.0, datagram=True, source=VEHICLE_AT)
    assert _not_heard(out) == []
    assert locked.drops == {}


def test_reported_senders_are_bounded(locked: MavlinkSession) -> None:
    reports = 0
    for sysid in range(100, 100 + MAX_REPORTED_SOURCES + 10):
        out = locked.receive(_setpoint(Vehicle(sysid)), 101.0, datagram=True, source=SPOOFER_AT)
        reports += sum(isinstance(o, ForeignSetpoint) for o in out)
    assert reports == len(locked.foreign_senders) == MAX_REPORTED_SOURCES
    assert locked.drops == {"foreign_setpoint": MAX_REPORTED_SOURCES + 10}


def test_the_link_comes_up_only_for_the_locked_autopilot(session: MavlinkSession) -> None:
    spoofed = session.receive(Vehicle(9).heartbeat(), 100.0, datagram=True, source=SPOOFER_AT)
    assert _not_heard(spoofed) == []
    out = session.receive(Vehicle().heartbeat(), 100.1, datagram=True, source=VEHICLE_AT)
    assert _not_heard(out) == [LinkStatusChanged(True, 100.1)]
