"""The mission protocol state machine: upload, download, clear, per mission type."""

from __future__ import annotations

import pytest

from companion.mavlink_facts import (
    MAV_MISSION_ACCEPTED,
    MAV_MISSION_INVALID_SEQUENCE,
    MAV_MISSION_NO_SPACE,
    MAV_MISSION_TYPE_ALL,
    MAV_MISSION_TYPE_FENCE,
    MAV_MISSION_TYPE_MISSION,
    MAV_MISSION_TYPE_RALLY,
    MAV_MISSION_UNSUPPORTED,
)
from sitl_mock.mission_protocol import (
    MAX_ITEMS,
    MissionItem,
    MissionProtocol,
    SendAck,
    SendCount,
    SendItem,
    SendRequest,
)

TYPES = [
    pytest.param(MAV_MISSION_TYPE_MISSION, id="mission"),
    pytest.param(MAV_MISSION_TYPE_FENCE, id="fence"),
    pytest.param(MAV_MISSION_TYPE_RALLY, id="rally"),
]


def item(seq: int, mission_type: int = MAV_MISSION_TYPE_MISSION, current: int = 0) -> MissionItem:
    return MissionItem(
        seq, 6, 16, current, 1, 0.0, 1.0, 0.0, 0.0, 470000000 + seq, 85000000, 20.0, mission_type
    )


def upload(p: MissionProtocol, mission_type: int, n: int) -> None:
    replies = p.on_count(mission_type, n)
    for seq in range(n):
        assert replies == [SendRequest(mission_type, seq)]
        replies = p.on_item(item(seq, mission_type))
    assert replies == [SendAck(mission_type, MAV_MISSION_ACCEPTED)]


@pytest.mark.parametrize("mission_type", TYPES)
def test_upload_then_download_returns_the_items(mission_type: int) -> None:
    p = MissionProtocol()
    upload(p, mission_type, 3)
    assert p.versions[mission_type] == 1
    assert p.on_request_list(mission_type) == [SendCount(mission_type, 3)]
    assert p.on_request(mission_type, 2) == [SendItem(item(2, mission_type))]
    assert p.on_request(mission_type, 3) == [SendAck(mission_type, MAV_MISSION_INVALID_SEQUENCE)]
    others = [t for t in (0, 1, 2) if t != mission_type]
    assert all(p.plans[t] == [] for t in others)


def test_the_current_flag_is_not_stored() -> None:
    p = MissionProtocol()
    p.on_count(MAV_MISSION_TYPE_MISSION, 1)
    p.on_item(item(0, current=1))
    assert p.plans[MAV_MISSION_TYPE_MISSION][0].current == 0


def test_a_repeated_or_skipped_item_re_requests_the_expected_one() -> None:
    p = MissionProtocol()
    p.on_count(MAV_MISSION_TYPE_MISSION, 3)
    p.on_item(item(0))
    assert p.on_item(item(0)) == [SendRequest(MAV_MISSION_TYPE_MISSION, 1)]
    assert p.on_item(item(2)) == [SendRequest(MAV_MISSION_TYPE_MISSION, 1)]
    assert p.uploading


def test_a_new_count_restarts_the_upload_and_items_of_another_type_are_ignored() -> None:
    p = MissionProtocol()
    p.on_count(MAV_MISSION_TYPE_MISSION, 3)
    p.on_item(item(0))
    assert p.on_item(item(1, MAV_MISSION_TYPE_FENCE)) == []
    upload(p, MAV_MISSION_TYPE_MISSION, 2)
    assert len(p.plans[MAV_MISSION_TYPE_MISSION]) == 2


def test_an_item_outside_an_upload_is_ignored_and_requests_wait_for_its_end() -> None:
    p = MissionProtocol()
    assert p.on_item(item(0)) == []
    p.on_count(MAV_MISSION_TYPE_MISSION, 2)
    assert p.on_request(MAV_MISSION_TYPE_MISSION, 0) == []


def test_count_zero_clears_and_too_many_is_refused() -> None:
    p = MissionProtocol()
    upload(p, MAV_MISSION_TYPE_MISSION, 2)
    ack = [SendAck(MAV_MISSION_TYPE_MISSION, MAV_MISSION_ACCEPTED)]
    assert p.on_count(MAV_MISSION_TYPE_MISSION, 0) == ack
    assert p.plans[MAV_MISSION_TYPE_MISSION] == []
    too_many = p.on_count(MAV_MISSION_TYPE_MISSION, MAX_ITEMS + 1)
    assert too_many == [SendAck(MAV_MISSION_TYPE_MISSION, MAV_MISSION_NO_SPACE)]
    assert not p.uploading


@pytest.mark.parametrize(
    ("cleared", "left"),
    [
        pytest.param(MAV_MISSION_TYPE_FENCE, {0: 1, 1: 0, 2: 1}, id="fence-only"),
        pytest.param(MAV_MISSION_TYPE_ALL, {0: 0, 1: 0, 2: 0}, id="all"),
    ],
)
def test_clear_all(cleared: int, left: dict[int, int]) -> None:
    p = MissionProtocol()
    for t in (0, 1, 2):
        upload(p, t, 1)
    assert p.on_clear_all(cleared) == [SendAck(cleared, MAV_MISSION_ACCEPTED)]
    assert {t: len(items) for t, items in p.plans.items()} == left


def test_an_unknown_mission_type_is_unsupported() -> None:
    p = MissionProtocol()
    unsupported = [SendAck(7, MAV_MISSION_UNSUPPORTED)]
    assert p.on_count(7, 1) == unsupported
    assert p.on_request_list(7) == unsupported
    assert p.on_request(7, 0) == unsupported
    assert p.on_clear_all(7) == unsupported
