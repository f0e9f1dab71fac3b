"""The navigator flies missions, orbits, repositions, velocities and follows, on a real world."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from sitl_mock_testkit import write_small_mission

from companion.core.geometry import GlobalPosition
from companion.core.mission_loader import load_mission
from companion.mavlink_facts import (
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_DO_SET_MODE,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    MAV_FRAME_MISSION,
    MAV_MISSION_TYPE_MISSION,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_UNSUPPORTED,
    Flavour,
    LandedState,
)
from sitl_mock.autopilot import Autopilot
from sitl_mock.autopilot_commands import handle_command
from sitl_mock.effects import Effect
from sitl_mock.endpoint import HOME_RADIUS_CELLS
from sitl_mock.mission_flight import MissionEvent
from sitl_mock.mission_protocol import MissionItem, MissionProtocol
from sitl_mock.modes import Behaviour
from sitl_mock.navigator import Navigator
from sitl_mock.world import World

SYSID = 2
DT_S = 0.02
CELL_M = 5.0
NAN = math.nan


@dataclass
class Rig:
    world: World
    ap: Autopilot
    nav: Navigator
    missions: MissionProtocol
    now_s: float = 0.0
    events: list[MissionEvent] = field(default_factory=list)

    def run(self, seconds: float) -> None:
        end = self.now_s + seconds
        while self.now_s < end - 1e-9:
            self.now_s += DT_S
            self.ap.update(self.now_s)
            home = math.dist(self.cells, self.nav.home_cells)
            if self.ap.horizontal is Behaviour.RTL and home <= HOME_RADIUS_CELLS:
                self.ap.home_reached(self.now_s)  # the endpoint's rule
            self.nav.steer(self.now_s)
            self.world.fly_vehicles(DT_S / self.world.tick_s)

    def command(self, command: int, *params: float) -> int:
        p = [*params] + [NAN] * (7 - len(params))
        return handle_command(self.ap, command, p, self.now_s).result

    def take_off(self, altitude_m: float = 10.0) -> None:
        self.ap.params["MIS_TAKEOFF_ALT"] = altitude_m
        assert self.command(MAV_CMD_COMPONENT_ARM_DISARM, 1) == MAV_RESULT_ACCEPTED
        assert self.command(MAV_CMD_NAV_TAKEOFF) == MAV_RESULT_ACCEPTED
        self.run(altitude_m / 2.5 + 0.5)
        assert self.ap.landed_state is LandedState.IN_AIR

    @property
    def cells(self) -> tuple[float, float]:
        v = self.world.vehicles[SYSID]
        return (v.x, v.y)

    def global_of(self, x: float, y: float) -> GlobalPosition:
        frame = self.world.mission.frame()
        return frame.ned_to_global(frame.point_to_ned(x, y, 0.0))


@pytest.fixture
def rig(tmp_path: Path) -> Rig:
    return make_rig(tmp_path, Flavour.PX4)


def make_rig(tmp_path: Path, flavour: Flavour) -> Rig:
    world = World(load_mission(write_small_mission(tmp_path)))
    ap = Autopilot(flavour, home_alt_amsl_m=world.mission.frame().origin.alt_m)
    missions = MissionProtocol()
    effects: list[Effect] = []
    events: list[MissionEvent] = []
    v = world.vehicles[SYSID]
    nav = Navigator(
        world=world,
        sysid=SYSID,
        frame=world.mission.frame(),
        autopilot=ap,
        home_cells=(v.x, v.y),
        mission=missions,
        on_effects=effects.extend,
        on_mission=events.append,
    )
    return Rig(world, ap, nav, missions, events=events)


def _item(
    rig: Rig, seq: int, command: int, x: float = 0.0, y: float = 0.0, z: float = 0.0
) -> MissionItem:
    if command in (MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LAND) and (x, y) != (0.0, 0.0):
        p = rig.global_of(x, y)
        lat, lon = round(p.lat_deg * 1e7), round(p.lon_deg * 1e7)
        frame = MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    else:
        lat = lon = 0
        frame = (
            MAV_FRAME_MISSION
            if command == MAV_CMD_DO_CHANGE_SPEED
            else MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        )
    return MissionItem(seq, frame, command, 0, 1, 0.0, 1.0, 0.0, NAN, lat, lon, z)


def _upload(rig: Rig, items: list[MissionItem]) -> None:
    rig.missions.on_count(MAV_MISSION_TYPE_MISSION, len(items))
    for i in items:
        rig.missions.on_item(i)


AUTO_MISSION = (MAV_CMD_DO_SET_MODE, 1.0, 4.0, 4.0)


def test_mission_mode_needs_a_mission(rig: Rig) -> None:
    rig.run(0.1)
    assert rig.command(*AUTO_MISSION) == MAV_RESULT_DENIED
    _upload(rig, [_item(rig, 0, MAV_CMD_NAV_WAYPOINT, 5.5, 5.5, 10.0)])
    rig.run(0.1)
    assert rig.command(*AUTO_MISSION) == MAV_RESULT_ACCEPTED


def test_px4_flies_a_mission_from_the_ground_and_returns(rig: Rig) -> None:
    _upload(
        rig,
        [
            _item(rig, 0, MAV_CMD_NAV_WAYPOINT, 6.5, 2.5, 10.0),
            _item(rig, 1, MAV_CMD_DO_CHANGE_SPEED),
            _item(rig, 2, MAV_CMD_NAV_WAYPOINT, 6.5, 8.5, 10.0),
            _item(rig, 3, MAV_CMD_NAV_RETURN_TO_LAUNCH),
        ],
    )
    rig.run(0.1)
    assert rig.command(MAV_CMD_COMPONENT_ARM_DISARM, 1) == MAV_RESULT_ACCEPTED
    assert rig.command(*AUTO_MISSION) == MAV_RESULT_ACCEPTED
    rig.run(4.5)  # the automatic take-off to the first waypoint's 10 m
    assert rig.ap.altitude_m == pytest.approx(10.0, abs=0.05)
    rig.run(30.0)
    reached = [e.reached for e in rig.events if e.reached is not None]
    assert reached == [0, 1, 2, 3]  # every item, DO_CHANGE_SPEED at once (not flown)
    assert rig.ap.mode.name in ("AUTO.RTL", "AUTO.LOITER")
    rig.run(30.0)
    assert rig.ap.landed_state is LandedState.ON_GROUND
    assert not rig.ap.armed
    assert rig.cells == pytest.approx((2.5, 2.5), abs=0.06)


def test_mission_land_item_lands_where_it_says(rig: Rig) -> None:
    rig.take_off()
    _upload(rig, [_item(rig, 0, MAV_CMD_NAV_LAND, 5.5, 4.5)])
    rig.run(0.1)
    assert rig.command(*AUTO_MISSION) == MAV_RESULT_ACCEPTED
    rig.run(20.0)
    assert rig.cells == pytest.approx((5.5, 4.5), abs=0.11)
    assert rig.ap.landed_state is LandedState.ON_GROUND


def test_set_current_skips_ahead(rig: Rig) -> None:
    _upload(rig, [_item(rig, s, MAV_CMD_NAV_WAYPOINT, 3.5 + s, 3.5, 10.0) for s in range(3)])
    rig.run(0.1)
    assert rig.nav.set_current(2)
    assert not rig.nav.set_current(3)
    assert rig.events[-1] == MissionEvent(current=2)


def test_reposition_holds_at_the_new_point_and_height(rig: Rig) -> None:
    rig.take_off()
    target = rig.global_of(8.5, 6.5)
    p = (NAN, 1.0, NAN, NAN, target.lat_deg * 1e7, target.lon_deg * 1e7, target.alt_m + 15.0)
    assert rig.nav.reposition(p, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT).result == MAV_RESULT_ACCEPTED
    assert rig.ap.mode.name == "AUTO.LOITER"
    rig.run(10.0)
    assert rig.cells == pytest.approx((8.5, 6.5), abs=1e-6)
    assert rig.ap.altitude_m == pytest.approx(15.0, abs=0.05)


def test_reposition_during_the_take_off_climb_flies_to_its_height(rig: Rig) -> None:
    """MAVSDK's goto example sends goto_location a second after takeoff(): on a loaded box the
    climb is still on, and the reposition's height must win over the take-off height."""
    rig.ap.params["MIS_TAKEOFF_ALT"] = 2.5
    assert rig.command(MAV_CMD_COMPONENT_ARM_DISARM, 1) == MAV_RESULT_ACCEPTED
    assert rig.command(MAV_CMD_NAV_TAKEOFF) == MAV_RESULT_ACCEPTED
    rig.run(0.3)
    assert rig.ap.landed_state is LandedState.TAKEOFF
    target = rig.global_of(8.5, 6.5)
    p = (NAN, 1.0, NAN, NAN, target.lat_deg * 1e7, target.lon_deg * 1e7, target.alt_m + 20.0)
    assert rig.nav.reposition(p, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT).result == MAV_RESULT_ACCEPTED
    rig.run(20.0)
    assert rig.ap.landed_state is LandedState.IN_AIR
    assert rig.cells == pytest.approx((8.5, 6.5), abs=1e-6)
    assert rig.ap.altitude_m == pytest.approx(20.0, abs=0.05)


def test_reposition_off_the_map_is_denied(rig: Rig) -> None:
    rig.take_off()
    p = (NAN, 1.0, NAN, NAN, 10.0, 10.0, NAN)  # COMMAND_LONG: degrees, far away
    assert rig.nav.reposition(p, None).result == MAV_RESULT_DENIED


def test_orbit_circles_the_centre_at_its_radius_and_speed(rig: Rig) -> None:
    rig.take_off()
    centre = rig.global_of(10.0, 10.0)
    p = (10.0, 2.0, 0.0, NAN, centre.lat_deg * 1e7, centre.lon_deg * 1e7, NAN)
    assert rig.nav.do_orbit(p, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT).result == MAV_RESULT_ACCEPTED
    assert rig.ap.mode.name == "POSCTL.ORBIT"
    rig.run(20.0)
    angles = []
    for _ in range(5):
        x, y = rig.cells
        assert math.hypot(x - 10.0, y - 10.0) * CELL_M == pytest.approx(10.0, abs=0.1)
        angles.append(math.atan2(y - 10.0, x - 10.0))
        rig.run(1.0)
    # 2 m/s on a 10 m radius: 0.2 rad/s, clockwise (positive radius).
    steps = [math.remainder(b - a, 2 * math.pi) for a, b in itertools.pairwise(angles)]
    assert steps == pytest.approx([-0.2] * 4, abs=0.01)


def test_velocity_setpoints_move_at_the_velocity_bounded_by_the_speed(rig: Rig) -> None:
    rig.take_off()
    rig.ap.note_setpoint(rig.now_s, None, climb_mps=0.0)
    assert rig.command(MAV_CMD_DO_SET_MODE, 1.0, 6.0) == MAV_RESULT_ACCEPTED
    start = rig.cells
    for _ in range(50):  # 1 s North at 2 m/s, setpoints at 50 Hz
        rig.nav.set_velocity((2.0, 0.0, 0.0))
        rig.ap.note_setpoint(rig.now_s, None, climb_mps=0.0)
        rig.run(DT_S)
    # from rest at MPC_ACC_HOR (3 m/s²): 2 m in 1 s less the 2²/(2·3) m lost accelerating
    assert (rig.cells[1] - start[1]) * CELL_M == pytest.approx(2.0 - 4.0 / 6.0, abs=0.05)
    for _ in range(250):  # far faster than the vehicle: it flies at MPC_XY_VEL_MAX
        rig.nav.set_velocity((0.0, 100.0, 0.0))
        rig.ap.note_setpoint(rig.now_s, None, climb_mps=0.0)
        rig.run(DT_S)
    v = rig.world.vehicles[SYSID]
    velocity_mps = (v.vx_cells_per_step * CELL_M, v.vy_cells_per_step * CELL_M)
    assert velocity_mps == pytest.approx((rig.ap.params["MPC_XY_VEL_MAX"], 0.0), abs=0.05)


def test_follow_target_keeps_the_distance_in_front_of_the_target_course(rig: Rig) -> None:
    rig.take_off()
    rig.ap.params.update({"FLW_TGT_DST": 10.0, "FLW_TGT_FA": 0.0, "FLW_TGT_HT": 12.0})
    assert rig.command(MAV_CMD_DO_SET_MODE, 1.0, 4.0, 8.0) == MAV_RESULT_ACCEPTED
    target = rig.global_of(10.0, 5.0)
    lat, lon = round(target.lat_deg * 1e7), round(target.lon_deg * 1e7)
    rig.nav.on_follow_target(lat, lon, target.alt_m, 0.0, 1.0)  # moving East
    rig.run(20.0)  # 49 m at 3.75 m/s
    assert rig.cells == pytest.approx((12.0, 5.0), abs=0.01)  # 10 m ahead, to the East
    assert rig.ap.altitude_m == pytest.approx(12.0, abs=0.05)


GUIDED = (MAV_CMD_DO_SET_MODE, 1.0, 4.0)
FOLLOW = (MAV_CMD_DO_SET_MODE, 1.0, 23.0)
LOITER = (MAV_CMD_DO_SET_MODE, 1.0, 5.0)


def _ardupilot_in_the_air(tmp_path: Path) -> Rig:
    rig = make_rig(tmp_path, Flavour.ARDUPILOT)
    assert rig.command(*GUIDED) == MAV_RESULT_ACCEPTED
    assert rig.command(MAV_CMD_COMPONENT_ARM_DISARM, 1) == MAV_RESULT_ACCEPTED
    assert rig.command(MAV_CMD_NAV_TAKEOFF, *[NAN] * 6, 10.0) == MAV_RESULT_ACCEPTED
    rig.run(5.0)
    assert rig.ap.landed_state is LandedState.IN_AIR
    return rig


def test_ardupilot_follow_needs_foll_enable_and_keeps_the_ned_offset(tmp_path: Path) -> None:
    rig = _ardupilot_in_the_air(tmp_path)
    assert rig.command(*FOLLOW) == MAV_RESULT_DENIED
    rig.ap.params.update({"FOLL_ENABLE": 1.0, "FOLL_OFS_X": -5.0, "FOLL_OFS_Z": -8.0})
    assert rig.command(*FOLLOW) == MAV_RESULT_ACCEPTED
    target = rig.global_of(8.0, 6.0)
    lat, lon = round(target.lat_deg * 1e7), round(target.lon_deg * 1e7)
    rig.nav.on_follow_target(lat, lon, target.alt_m + 4.0, 0.0, 0.0)
    rig.run(15.0)
    assert rig.cells == pytest.approx((8.0, 5.0), abs=0.01)  # 5 m South of the target
    assert rig.ap.altitude_m == pytest.approx(12.0, abs=0.05)  # 8 m above its 4 m


def test_ardupilot_reposition_flies_in_guided(tmp_path: Path) -> None:
    rig = _ardupilot_in_the_air(tmp_path)
    assert rig.command(*LOITER) == MAV_RESULT_ACCEPTED
    target = rig.global_of(7.5, 4.5)
    p = (NAN, 1.0, NAN, NAN, target.lat_deg * 1e7, target.lon_deg * 1e7, target.alt_m + 6.0)
    assert rig.nav.reposition(p, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT).result == MAV_RESULT_ACCEPTED
    assert rig.ap.mode.name == "GUIDED"
    rig.run(10.0)
    assert rig.cells == pytest.approx((7.5, 4.5), abs=1e-6)
    assert rig.ap.altitude_m == pytest.approx(6.0, abs=0.05)


def test_ardupilot_stops_when_velocity_targets_stop_for_guid_timeout(tmp_path: Path) -> None:
    rig = _ardupilot_in_the_air(tmp_path)
    rig.nav.set_velocity((0.0, 2.0, -1.0))
    rig.ap.note_setpoint(rig.now_s, None, climb_mps=1.0)
    start, height = rig.cells, rig.ap.altitude_m
    rig.run(5.0)  # GUID_TIMEOUT is 3 s: 3 s East and up, then it stops
    assert (rig.cells[0] - start[0]) * CELL_M == pytest.approx(6.0, abs=0.1)
    assert rig.ap.altitude_m - height == pytest.approx(3.0, abs=0.05)


def test_ardupilot_has_no_orbit(tmp_path: Path) -> None:
    rig = _ardupilot_in_the_air(tmp_path)
    p = (10.0, 2.0, 0.0, NAN, NAN, NAN, NAN)
    assert rig.nav.do_orbit(p, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT).result == MAV_RESULT_UNSUPPORTED
