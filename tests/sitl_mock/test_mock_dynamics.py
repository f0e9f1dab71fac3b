"""A mock vehicle's horizontal dynamics over MAVLink, in one process on a hand-driven clock:
acceleration and speed limits from the flavour's parameters (and PARAM_SET), DO_CHANGE_SPEED,
the setpoint's velocity feed-forward, and a heading that follows the flight."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.core.mission_loader import load_mission
from companion.mavlink_facts import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_PARAM_TYPE_REAL32,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_FAILED,
    POSITION_ONLY_TYPE_MASK,
    POSITION_VELOCITY_TYPE_MASK,
    Flavour,
    LandedState,
)
from sitl_mock.clock import Clock
from sitl_mock.endpoint import VehicleEndpoint
from sitl_mock.framing import Address
from sitl_mock.world import World

SYSID = 2
DT_S = 0.02
ALTITUDE_M = 10.0
#: An empty field of 5 m cells, the tracker at cell (2, 2).
OPEN_FIELD = """
[mission]
name = "field"
[map]
width = 60
height = 40
cell_m = 5.0
altitude_m = 10.0
[[map.areas]]
kind = "open"
x = [0, 60]
[target]
start = [30, 30]
speed_cells_per_step = 0.1
route = { kind = "waypoints", waypoints = [[59, 30]] }
[pursuers]
count = 1
starts = [[2, 2]]
"""


class CapturedLink:
    """The vehicle's side of the link: what it sends is kept, nothing goes on a socket."""

    local_port = 0

    def __init__(self, **_: object) -> None:
        self.sent: list[bytes] = []

    async def start(self) -> None:
        """Nothing to bind."""

    def close(self) -> None:
        """Nothing to close."""

    @property
    def peers(self) -> list[Address]:
        return [("companion", 0)]

    def learn(self, addr: Address) -> None:
        """One peer only."""

    def sendto_peers(self, buf: bytes) -> None:
        self.sent.append(buf)


@dataclass
class Rig:
    world: World
    endpoint: VehicleEndpoint
    link: CapturedLink
    wall: list[float]
    mav: Any = field(
        default_factory=lambda: mavlink.MAVLink(None, srcSystem=SYSID, srcComponent=191)
    )
    rx: Any = field(default_factory=lambda: mavlink.MAVLink(None))
    acks: dict[int, int] = field(default_factory=dict)
    received: list[Any] = field(default_factory=list)

    @property
    def now_s(self) -> float:
        return self.endpoint.clock.sim_s

    def send(self, msg: Any) -> None:
        self.endpoint.handle_datagram(msg.pack(self.mav), ("companion", 0))

    def command(self, command: int, *params: float) -> int:
        p = [*params] + [math.nan] * (7 - len(params))
        self.send(self.mav.command_long_encode(SYSID, 1, command, 0, *p))
        self.run(DT_S)
        return self.acks[command]

    def setpoint(
        self, east_m: float, north_m: float, velocity_ne: tuple[float, float] | None = None
    ) -> None:
        vn, ve = velocity_ne or (0.0, 0.0)
        mask = POSITION_ONLY_TYPE_MASK if velocity_ne is None else POSITION_VELOCITY_TYPE_MASK
        self.send(
            self.mav.set_position_target_local_ned_encode(
                0, SYSID, 1, mavlink.MAV_FRAME_LOCAL_NED, mask,
                north_m, east_m, -ALTITUDE_M, vn, ve, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            )
        )  # fmt: skip

    def param_set(self, name: str, value: float) -> None:
        self.send(self.mav.param_set_encode(SYSID, 1, name.encode(), value, MAV_PARAM_TYPE_REAL32))

    def run(self, seconds: float, each: Callable[[], None] | None = None) -> None:
        end = self.now_s + seconds
        while self.now_s < end - 1e-9:
            if each is not None:
                each()
            self.endpoint.clock.sim_s += DT_S
            self.wall[0] += DT_S
            self.endpoint.control()
            self.world.fly_vehicles(DT_S / self.world.tick_s)
            self.endpoint.send_telemetry()
            self._read()

    def _read(self) -> None:
        for buf in self.link.sent:
            for msg in self.rx.parse_buffer(buf) or []:
                if msg.get_type() == "COMMAND_ACK":
                    self.acks[msg.command] = msg.result
                self.received.append(msg)
        self.link.sent.clear()

    def last(self, name: str) -> Any:
        return next(m for m in reversed(self.received) if m.get_type() == name)

    @property
    def position_m(self) -> tuple[float, float]:
        v = self.world.vehicles[SYSID]
        cell_m = self.world.mission.map.cell_m
        return (v.x * cell_m, v.y * cell_m)

    @property
    def speed_mps(self) -> float:
        v = self.world.vehicles[SYSID]
        scale = self.world.mission.map.cell_m / self.world.tick_s
        return math.hypot(v.vx_cells_per_step, v.vy_cells_per_step) * scale

    def local(self, east_m: float, north_m: float) -> tuple[float, float]:
        """A point relative to where the vehicle is, as local NED (east, north) setpoint."""
        origin = self.endpoint.telemetry.local_origin
        x, y = self.position_m
        if origin is not None:
            x, y = x - origin.east_m, y - origin.north_m
        return (x + east_m, y + north_m)


def make_rig(tmp_path: Path, flavour: Flavour, params: dict[str, float] | None = None) -> Rig:
    path = tmp_path / "field.toml"
    path.write_text(OPEN_FIELD, encoding="utf-8")
    mission = load_mission(path)
    world = World(mission)
    wall = [0.0]
    clock = Clock(wall=lambda: wall[0])
    links: list[CapturedLink] = []

    def factory(**kw: Any) -> CapturedLink:
        links.append(CapturedLink(**kw))
        return links[-1]

    endpoint = VehicleEndpoint(
        world, SYSID, clock=clock, flavour=flavour, autopilot_params=params, link_factory=factory
    )
    return Rig(world, endpoint, links[0], wall)


def in_the_air(rig: Rig) -> None:
    """Take off in OFFBOARD (PX4) or GUIDED (ArduPilot) and settle at the altitude."""
    here = rig.local(0.0, 0.0)
    if rig.endpoint.autopilot.flavour is Flavour.PX4:
        rig.run(1.5, lambda: rig.setpoint(*here))
        assert rig.command(176, 129.0, 6.0) == MAV_RESULT_ACCEPTED  # OFFBOARD
        assert rig.command(400, 1.0) == MAV_RESULT_ACCEPTED
        rig.run(ALTITUDE_M / 2.5 + 1.0, lambda: rig.setpoint(*here))
    else:
        assert rig.command(176, 129.0, 4.0) == MAV_RESULT_ACCEPTED  # GUIDED
        assert rig.command(400, 1.0) == MAV_RESULT_ACCEPTED
        assert rig.command(22, 0, 0, 0, 0, 0, 0, ALTITUDE_M) == MAV_RESULT_ACCEPTED
        rig.run(ALTITUDE_M / 2.5 + 1.0)
        rig.setpoint(*here)
    assert rig.endpoint.autopilot.landed_state is LandedState.IN_AIR


FLAVOURS = [pytest.param(f, id=f.value) for f in (Flavour.PX4, Flavour.ARDUPILOT)]
#: (acceleration, speed) in m/s², m/s by default: PX4's MPC_ACC_HOR and MPC_XY_VEL_MAX,
#: ArduCopter's WPNAV_ACCEL and WPNAV_SPEED (in cm).
DEFAULTS = {Flavour.PX4: (3.0, 12.0), Flavour.ARDUPILOT: (2.5, 10.0)}


def fly_far(rig: Rig, east_m: float) -> list[tuple[float, float]]:
    """Position setpoint ``east_m`` East of the vehicle; (time, speed) samples until it stops."""
    target = rig.local(east_m, 0.0)
    samples: list[tuple[float, float]] = []
    t0 = rig.now_s

    def stream() -> None:
        rig.setpoint(*target)
        samples.append((rig.now_s - t0, rig.speed_mps))

    rig.run(4.0, stream)
    while rig.speed_mps > 0 or rig.now_s - t0 < 5.0:
        rig.run(0.5, stream)
        assert rig.now_s - t0 < 120.0, "never stopped"
    return samples


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_a_far_setpoint_is_flown_within_the_speed_and_acceleration_limits(
    tmp_path: Path, flavour: Flavour
) -> None:
    rig = make_rig(tmp_path, flavour)
    in_the_air(rig)
    start_x = rig.position_m[0]
    samples = fly_far(rig, 100.0)
    accel, vmax = DEFAULTS[flavour]
    speeds = [s for _, s in samples]
    assert max(speeds) == pytest.approx(vmax, abs=0.01)  # it reaches its limit, not more
    rates = [abs(b[1] - a[1]) / (b[0] - a[0]) for a, b in itertools.pairwise(samples)]
    assert max(rates) <= accel * 1.05  # accelerating and braking within the limit
    assert rig.position_m[0] - start_x == pytest.approx(100.0, abs=0.05)  # no overshoot
    # the trapezoid: d/v + v/a seconds from rest to rest
    moving = [t for t, s in samples if s > 0]
    assert moving[-1] - moving[0] == pytest.approx(100.0 / vmax + vmax / accel, abs=0.2)


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_param_set_changes_the_limits(tmp_path: Path, flavour: Flavour) -> None:
    rig = make_rig(tmp_path, flavour)
    if flavour is Flavour.PX4:
        rig.param_set("MPC_ACC_HOR", 1.5)
        rig.param_set("MPC_XY_VEL_MAX", 6.0)
    else:
        rig.param_set("WPNAV_ACCEL", 150.0)
        rig.param_set("WPNAV_SPEED", 600.0)
    in_the_air(rig)
    samples = fly_far(rig, 60.0)
    speeds = [s for _, s in samples]
    assert max(speeds) == pytest.approx(6.0, abs=0.01)
    rates = [abs(b[1] - a[1]) / (b[0] - a[0]) for a, b in itertools.pairwise(samples)]
    assert max(rates) <= 1.5 * 1.05
    assert max(rates) >= 1.5 * 0.9  # and it does use it


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_a_feed_forward_sets_the_speed(tmp_path: Path, flavour: Flavour) -> None:
    rig = make_rig(tmp_path, flavour)
    in_the_air(rig)

    def carrot() -> None:  # a carrot 0.4 m ahead, moving East at 4 m/s
        rig.setpoint(*rig.local(0.4, 0.0), velocity_ne=(0.0, 4.0))

    rig.run(6.0, carrot)
    # the feed-forward plus the position gain's pull toward the carrot
    gain = 0.95 if flavour is Flavour.PX4 else 1.0
    assert rig.speed_mps == pytest.approx(4.0 + gain * 0.4, abs=0.05)


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_a_fixed_point_with_a_feed_forward_settles_past_it(
    tmp_path: Path, flavour: Flavour
) -> None:
    """As PX4's and ArduPilot's controllers do: the feed-forward balances the pull back."""
    rig = make_rig(tmp_path, flavour)
    in_the_air(rig)
    target = rig.local(30.0, 0.0)
    start = rig.position_m[0]
    rig.run(30.0, lambda: rig.setpoint(*target, velocity_ne=(0.0, 1.0)))
    gain = 0.95 if flavour is Flavour.PX4 else 1.0
    assert rig.position_m[0] - start == pytest.approx(30.0 + 1.0 / gain, abs=0.1)


def test_px4_honours_do_change_speed_in_its_auto_modes(tmp_path: Path) -> None:
    rig = make_rig(tmp_path, Flavour.PX4)
    in_the_air(rig)
    fly_far(rig, 60.0)
    assert rig.command(MAV_CMD_DO_CHANGE_SPEED, 1.0, 3.0, -1.0) == MAV_RESULT_ACCEPTED
    assert rig.command(20) == MAV_RESULT_ACCEPTED  # Return: flown at the commanded 3 m/s
    rig.run(5.0)
    assert rig.speed_mps == pytest.approx(3.0, abs=0.01)


def test_ardupilot_honours_do_change_speed_in_guided_only(tmp_path: Path) -> None:
    rig = make_rig(tmp_path, Flavour.ARDUPILOT)
    assert rig.command(MAV_CMD_DO_CHANGE_SPEED, 1.0, 3.0, -1.0) == MAV_RESULT_FAILED  # STABILIZE
    in_the_air(rig)
    assert rig.command(MAV_CMD_DO_CHANGE_SPEED, 1.0, 3.0, -1.0) == MAV_RESULT_ACCEPTED
    samples = fly_far(rig, 40.0)
    assert max(s for _, s in samples) == pytest.approx(3.0, abs=0.01)


@pytest.mark.parametrize("flavour", FLAVOURS)
@pytest.mark.parametrize(
    ("east_m", "north_m"), [pytest.param(50.0, 0.0, id="east"), pytest.param(30.0, 30.0, id="ne")]
)
def test_the_heading_follows_the_flight(
    tmp_path: Path, flavour: Flavour, east_m: float, north_m: float
) -> None:
    rig = make_rig(tmp_path, flavour)
    in_the_air(rig)
    target = rig.local(east_m, north_m)
    rig.run(3.0, lambda: rig.setpoint(*target))
    course_deg = math.degrees(math.atan2(east_m, north_m)) % 360
    attitude_deg = math.degrees(rig.last("ATTITUDE").yaw) % 360
    hdg_deg = rig.last("GLOBAL_POSITION_INT").hdg / 100.0
    assert attitude_deg == pytest.approx(course_deg, abs=0.5)
    assert hdg_deg == pytest.approx(course_deg, abs=0.5)
    v = rig.world.vehicles[SYSID]
    assert math.degrees(math.atan2(v.vx_cells_per_step, v.vy_cells_per_step)) % 360 == (
        pytest.approx(course_deg, abs=0.5)
    )


def test_a_hold_brakes_to_a_stop_instead_of_stopping_dead(tmp_path: Path) -> None:
    rig = make_rig(tmp_path, Flavour.PX4)
    in_the_air(rig)
    target = rig.local(200.0, 0.0)
    rig.run(8.0, lambda: rig.setpoint(*target))  # 12 m/s East by now
    assert rig.speed_mps == pytest.approx(12.0, abs=0.01)
    x0 = rig.position_m[0]
    assert rig.command(176, 129.0, 4.0, 3.0) == MAV_RESULT_ACCEPTED  # Hold
    rig.run(6.0)
    assert rig.speed_mps == 0.0
    # 12²/(2·3) = 24 m of braking (plus the one control step before Hold took effect)
    assert rig.position_m[0] - x0 == pytest.approx(24.0, abs=0.5)
