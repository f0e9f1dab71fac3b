"""MQTT payload schemas, their core objects, and the topics they travel on."""

from __future__ import annotations

import json
import math

import pytest

from companion.core.vtbt import VtAssignment
from companion.errors import ProtocolError
from companion.protocol.peer_wire import (
    NedModel,
    ObstaclesMsg,
    PeerMessage,
    Stamper,
    VtAssignmentMsg,
    decode,
    encode,
    kind_of,
)
from companion.protocol.topics import TopicKind, TopicRef, Topics
from tests.protocol.samples import ENV, SAMPLES


@pytest.mark.parametrize("msg", [pytest.param(m, id=m.type) for m in SAMPLES])
def test_round_trip(msg: PeerMessage) -> None:
    data = encode(msg)
    back = decode(data)
    assert back == msg
    assert json.loads(data)["v"] == 1
    assert kind_of(back).value == msg.type


@pytest.mark.parametrize(
    "payload",
    [
        pytest.param(b"{nope", id="not-json"),
        pytest.param(b"[]", id="not-object"),
        pytest.param(json.dumps({"v": 2, "type": "event", **ENV, "event": "caught"}).encode(), id="future-version"),
        pytest.param(json.dumps({"v": 1, "type": "bogus", **ENV}).encode(), id="unknown-type"),
        pytest.param(json.dumps({"v": 1, "type": "event", **ENV, "event": "exploded"}).encode(), id="bad-event"),
        pytest.param(json.dumps({"v": 1, "type": "event", **ENV, "sysid": 0, "event": "caught"}).encode(), id="sysid-0"),
        pytest.param(b'{"v":1,"type":"target","sysid":3,"epoch":1,"seq":1,"t":NaN,"cell":[0,0],"position_ned":{"north_m":0,"east_m":0,"down_m":0},"velocity_ned":null,"source_sysid":3,"age_s":0}', id="nan"),
        pytest.param(b"\xff\xfe", id="binary"),
    ],
)  # fmt: skip
def test_invalid_payloads_raise_protocol_error(payload: bytes) -> None:
    with pytest.raises(ProtocolError):
        decode(payload)


def test_extra_fields_are_ignored_for_forward_compatibility() -> None:
    data = json.loads(encode(SAMPLES[1]))
    data["battery_pct"] = 80
    assert decode(json.dumps(data)) == SAMPLES[1]


def test_non_finite_values_are_refused_at_build_time() -> None:
    with pytest.raises(ValueError, match="finite"):
        NedModel(north_m=math.nan, east_m=0, down_m=0)


def test_stamper_counts_up() -> None:
    s = Stamper(2, 99)
    assert s.envelope(1.0)["seq"] == 0
    assert s.envelope(2.0) == {"sysid": 2, "epoch": 99, "seq": 1, "t": 2.0}
    with pytest.raises(ValueError, match="finite"):
        s.envelope(math.inf)


def test_topics_build_and_parse() -> None:
    t = Topics("three_areas")
    assert t.state(2) == "uavtrack/three_areas/uav/2/state"
    assert t.status(12) == "uavtrack/three_areas/uav/12/status"
    assert t.for_kind(TopicKind.VT_ASSIGNMENT, 4) == "uavtrack/three_areas/uav/4/vt"
    assert t.for_kind(TopicKind.OBSTACLES, 4) == "uavtrack/three_areas/uav/4/obstacles"
    assert t.for_kind(TopicKind.EVENT, 4) == "uavtrack/three_areas/uav/4/events"
    assert t.for_kind(TopicKind.TARGET, 4) == "uavtrack/three_areas/uav/4/target"
    for kind in TopicKind:
        topic = t.for_kind(kind, 5)
        assert topic.startswith(t.subtree(5))  # every kind in its author's subtree
        assert t.parse(topic) == TopicRef(kind, 5)
    assert all(f.startswith("uavtrack/three_areas/uav/+/") for f in t.subscriptions())
    assert len(t.subscriptions()) == len(TopicKind)


@pytest.mark.parametrize(
    "topic",
    [
        pytest.param("uavtrack/other/target", id="other-mission"),
        pytest.param("swarm/uav1/status", id="other-app"),
        pytest.param("uavtrack/three_areas/uav/0/state", id="sysid-0"),
        pytest.param("uavtrack/three_areas/uav/02/state", id="leading-zero"),
        pytest.param("uavtrack/three_areas/uav/x/state", id="not-a-number"),
        pytest.param("uavtrack/three_areas/uav/2/battery", id="unknown-leaf"),
        pytest.param("uavtrack/three_areas/uav/2/target/extra", id="too-deep"),
        pytest.param("uavtrack/three_areas/target", id="shared-target"),
        pytest.param("uavtrack/three_areas/events", id="shared-events"),
        pytest.param("uavtrack/three_areas/vt/assignment", id="shared-vt"),
        pytest.param("uavtrack/three_areas/map/obstacles", id="shared-obstacles"),
        pytest.param("uavtrack/three_areas/uav/\u00b2/state", id="unicode-digit"),
    ],
)
def test_foreign_topics_do_not_parse(topic: str) -> None:
    assert Topics("three_areas").parse(topic) is None


def test_mission_name_must_be_a_topic_level() -> None:
    with pytest.raises(ValueError, match="topic level"):
        Topics("a/b")
    with pytest.raises(ValueError, match="topic level"):
        Topics("#")


ASSIGNMENT = VtAssignment(term=4, main=3, targets={2: (9, 7), 4: (9, 1)}, base=(9, 4), step=12)


def test_an_assignment_crosses_the_wire_as_the_core_object() -> None:
    msg = VtAssignmentMsg.of(ASSIGNMENT, Stamper(3, 1000).envelope(50.0))
    back = decode(encode(msg))
    assert isinstance(back, VtAssignmentMsg)
    assert (back.sysid, back.term, back.main_sysid) == (3, 4, 3)
    # base and step are the sender's: the receiver dates an assignment by its arrival
    assert back.to_core() == VtAssignment(term=4, main=3, targets={2: (9, 7), 4: (9, 1)})


def test_obstacle_cells_come_back_as_core_cells() -> None:
    msg = ObstaclesMsg(**ENV, cells=[(1, 2), (3, 4)])
    back = decode(encode(msg))
    assert isinstance(back, ObstaclesMsg)
    cells = back.to_core()
    assert cells == [(1, 2), (3, 4)]
    assert all(type(c) is tuple for c in cells)
