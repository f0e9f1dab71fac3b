"""The mock's decoy ADS-B traffic: other addresses, plausible tracks, some beside the target."""

from __future__ import annotations

import math

import pytest
from sitl_mock_testkit import MISSIONS

from companion.core.mission_loader import load_mission
from sitl_mock.decoys import SHADOW_OFFSET_CELLS, DecoyTraffic, target_identity
from sitl_mock.world import World


def test_decoys_have_addresses_of_their_own_and_fly_deterministically() -> None:
    mission = load_mission(MISSIONS / "open_3uav.toml").with_overrides(target={"decoys": 6})
    world = World(mission)
    first = DecoyTraffic(mission).reports(world.target, 3.0)
    assert first == DecoyTraffic(mission).reports(world.target, 3.0)
    addresses = [d.icao_address for d in first]
    assert len(set(addresses)) == 6
    assert target_identity(mission) == (0xA1B2C3, "TARGET")
    assert 0xA1B2C3 not in addresses
    assert [d.callsign for d in first] == [f"TFC{i:02d}" for i in range(6)]


def test_even_decoys_shadow_the_target_and_odd_ones_cross_the_map() -> None:
    mission = load_mission(MISSIONS / "open_3uav.toml").with_overrides(target={"decoys": 4})
    world = World(mission)
    traffic = DecoyTraffic(mission)
    early, late = traffic.reports(world.target, 0.0), None
    for _ in range(20):
        world.advance(1.0)
    late = traffic.reports(world.target, 20.0)
    t = world.target
    for shadow in (late[0], late[2]):
        assert (
            SHADOW_OFFSET_CELLS[0]
            <= math.hypot(shadow.x - t.x, shadow.y - t.y)
            <= SHADOW_OFFSET_CELLS[1]
        )
        assert (shadow.vx, shadow.vy) == (t.vx_cells_per_step, t.vy_cells_per_step)
    for k in (1, 3):
        moved = math.hypot(late[k].x - early[k].x, late[k].y - early[k].y)
        assert moved > 0
        assert (late[k].vx, late[k].vy) == pytest.approx((early[k].vx, early[k].vy))


def test_without_decoys_the_target_flies_alone() -> None:
    mission = load_mission(MISSIONS / "open_field.toml")
    assert DecoyTraffic(mission).reports(World(mission).target, 5.0) == []
