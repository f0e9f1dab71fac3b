"""What the companion puts on the wire to command its speed: DO_CHANGE_SPEED and the setpoint's
velocity feed-forward."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.core.geometry import LocalNED
from companion.mavlink_facts import MAV_CMD_DO_CHANGE_SPEED, Flavour
from companion.protocol.commands import change_speed_command
from companion.protocol.mavlink_codec import MavlinkEncoder

S = 2


@pytest.mark.parametrize(
    ("flavour", "unused"),
    [pytest.param(Flavour.PX4, math.nan, id="px4"), pytest.param(Flavour.ARDUPILOT, 0.0, id="ap")],
)
def test_do_change_speed_asks_for_a_ground_speed(flavour: Flavour, unused: float) -> None:
    spec = change_speed_command(flavour, 7.5)
    assert spec.command == MAV_CMD_DO_CHANGE_SPEED
    assert spec.params[:3] == (1.0, 7.5, -1.0)  # ground speed, 7.5 m/s, throttle unchanged
    assert all(p == unused or (math.isnan(p) and math.isnan(unused)) for p in spec.params[3:])


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_do_change_speed_refuses_a_speed_that_is_not_one(bad: float) -> None:
    with pytest.raises(ValueError, match="ground speed"):
        change_speed_command(Flavour.PX4, bad)


def _decode(data: bytes) -> mavlink.MAVLink_set_position_target_local_ned_message:
    (msg,) = mavlink.MAVLink(None).parse_buffer(data)
    return msg


def test_a_setpoint_with_a_feed_forward_carries_it_and_says_so() -> None:
    packet = MavlinkEncoder(S).position_target_local_ned(
        0, S, 1, LocalNED(10.0, 20.0, -15.0), (3.0, -4.0, 0.0)
    )
    sp = _decode(packet)
    assert sp.type_mask == 0x0DC0  # position and velocity used; acceleration and yaw ignored
    assert (sp.x, sp.y, sp.z, sp.vx, sp.vy, sp.vz) == (10.0, 20.0, -15.0, 3.0, -4.0, 0.0)


def test_a_setpoint_without_one_stays_position_only() -> None:
    sp = _decode(MavlinkEncoder(S).position_target_local_ned(0, S, 1, LocalNED(1.0, 2.0, -3.0)))
    assert sp.type_mask == 0x0DF8


def test_a_non_finite_feed_forward_never_reaches_the_wire() -> None:
    with pytest.raises(ValueError, match="non-finite"):
        MavlinkEncoder(S).position_target_local_ned(
            0, S, 1, LocalNED(1.0, 2.0, -3.0), (math.nan, 0.0, 0.0)
        )
