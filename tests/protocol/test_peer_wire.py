"""MQTT payload schemas, their core objects, topics, and the duplicate filter with its ages."""

from __future__ import annotations

import json
import math

import pytest

from companion.core.vtbt import VtAssignment
from companion.errors import ProtocolError
from companion.protocol.peer_wire import (
    EPOCH_SLACK_S,
    LAG_WINDOW,
    MAX_CLOCK_AHEAD_S,
    STAMP_AHEAD_S,
    EventMsg,
    NedModel,
    ObstaclesMsg,
    PeerFilter,
    PeerMessage,
    Stamper,
    TargetMsg,
    UavStateMsg,
    UavStatusMsg,
    VelocityModel,
    VtAssignmentMsg,
    decode,
    encode,
    kind_of,
)
from companion.protocol.topics import TopicKind, TopicRef, Topics

ENV = {"sysid": 3, "epoch": 1000, "seq": 7, "t": 50.0}
NED = NedModel(north_m=1.0, east_m=2.0, down_m=-20.0)
VEL = VelocityModel(north_m_s=0.0, east_m_s=1.0, down_m_s=0.0)

SAMPLES: list[PeerMessage] = [
    UavStateMsg(**ENV, position_ned=NED, position_cells=(0.4, 0.2), cell=(0, 0), velocity_ned=VEL, role="main", planner="mtdstar", status="tracking"),
    UavStatusMsg(**ENV, status="offline", reason="lost"),
    TargetMsg(**ENV, cell=(9, 4), position_ned=NED, velocity_ned=None, source_sysid=2, age_s=0.0),
    VtAssignmentMsg(**ENV, term=2, main_sysid=3, targets={2: (9, 7), 4: (9, 1)}),
    ObstaclesMsg(**ENV, cells=[(1, 2), (3, 4)]),
    EventMsg(**ENV, event="collision", details={"cell": "5,5", "step": 12, "fatal": True}),
]  # fmt: skip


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


def _event(sysid: int = 3, epoch: int = 1000, seq: int = 7, t: float = 50.0) -> EventMsg:
    return EventMsg(sysid=sysid, epoch=epoch, seq=seq, t=t, event="caught")


def _state(seq: int, t: float) -> UavStateMsg:
    return SAMPLES[0].model_copy(update={"seq": seq, "t": t})  # type: ignore[return-value]


EVENTS = TopicRef(TopicKind.EVENT, 3)


def test_filter_duplicates_and_epochs() -> None:
    f = PeerFilter(own_sysid=2)
    assert f.check(EVENTS, _event(seq=7), 50.0) is None
    assert f.check(EVENTS, _event(seq=7), 50.0) == "duplicate"
    assert f.check(EVENTS, _event(seq=6), 50.0) == "duplicate"
    assert f.check(EVENTS, _event(seq=8), 50.0) is None
    assert f.check(EVENTS, _event(epoch=999, seq=100), 50.0) == "old_epoch"
    assert f.check(EVENTS, _event(epoch=2000, seq=0), 50.0) is None  # a reboot starts over
    assert f.check(TopicRef(TopicKind.EVENT, 4), _event(sysid=4, seq=0), 50.0) is None
    assert f.check(TopicRef(TopicKind.EVENT, 2), _event(sysid=2, seq=50), 50.0) == "own"


def test_the_filter_measures_ages_but_drops_nothing_for_age() -> None:
    f = PeerFilter(own_sysid=2)
    ref = TopicRef(TopicKind.STATE, 3)
    # The first message sets the sender's baseline (transit plus clock offset) ...
    assert f.check(ref, _state(1, 50.0), now_s=50.01) is None
    assert f.last_age_s == 0.0
    # ... against which one that arrives 3 s later than its stamp says is 3 s old: kept, the
    # peer table decides whether that is too old
    assert f.check(ref, _state(2, 47.0), now_s=50.02) is None
    assert f.last_age_s == pytest.approx(3.01)
    assert f.check(EVENTS, _event(t=0.0), now_s=1e6) is None


@pytest.mark.parametrize("skew_s", [-5.0, 5.0, 3600.0], ids=["behind-5s", "ahead-5s", "hour"])
def test_a_peer_with_a_skewed_clock_is_aged_by_its_transit_only(skew_s: float) -> None:
    # Reliability matrix T13 (docs/architecture.md): drones without NTP. Transit times are
    # 5..40 ms; the sender's stamps are off by skew_s. Every message is aged by its transit.
    f = PeerFilter(own_sysid=2)
    ref = TopicRef(TopicKind.STATE, 3)
    transits = [0.012, 0.005, 0.040, 0.020, 0.007, 0.031] * 6
    for seq, transit in enumerate(transits):
        sent = 100.0 + 0.1 * seq
        assert f.check(ref, _state(seq, sent + skew_s), now_s=sent + transit) is None
        assert 0.0 <= f.last_age_s <= 0.040 - 0.005 + 1e-9
    # a message that sat 3 s in a queue is still found out
    late = len(transits)
    sent = 100.0 + 0.1 * late
    assert f.check(ref, _state(late, sent + skew_s), now_s=sent + 3.0) is None
    assert f.last_age_s == pytest.approx(3.0 - 0.005)


def test_a_clock_stepped_back_is_forgotten_after_a_window() -> None:
    f = PeerFilter(own_sysid=2)
    ref = TopicRef(TopicKind.STATE, 3)
    for seq in range(LAG_WINDOW):
        assert f.check(ref, _state(seq, 100.0 + seq), now_s=100.0 + seq) is None
    # NTP steps the sender's clock 10 s back: its messages look 10 s late ...
    ages = []
    for k in range(LAG_WINDOW + 2):
        sent, now = 90.0 + LAG_WINDOW + k, 100.0 + LAG_WINDOW + k
        assert f.check(ref, _state(LAG_WINDOW + k, sent), now_s=now) is None
        ages.append(f.last_age_s)
    assert ages[0] == pytest.approx(10.0)
    # ... until the window no longer holds a lag from before the step
    assert ages[-1] == pytest.approx(0.0)


def test_filter_rejects_topic_payload_mismatch() -> None:
    f = PeerFilter(own_sysid=2)
    assert f.check(TopicRef(TopicKind.STATE, 4), _state(1, 50.0), 50.0) == "topic_sysid_mismatch"
    assert f.check(TopicRef(TopicKind.TARGET, 3), _event(), 50.0) == "topic_mismatch"
    assert f.drops == {}  # counting is the caller's (it also counts what never got here)


@pytest.mark.parametrize(
    "msg",
    [
        pytest.param(SAMPLES[2].model_copy(update={"source_sysid": 4}), id="sighting-for-another"),
        pytest.param(SAMPLES[3].model_copy(update={"main_sysid": 4}), id="assignment-for-another"),
    ],
)
def test_a_tracker_speaks_only_for_itself(msg: PeerMessage) -> None:
    f = PeerFilter(own_sysid=2)
    assert f.check(TopicRef(kind_of(msg), 3), msg, 50.0) == "author_mismatch"


def test_senders_outside_the_fleet_are_not_tracked() -> None:
    f = PeerFilter(own_sysid=2, fleet=frozenset({3}))
    for sysid in range(4, 255):
        ref = TopicRef(TopicKind.EVENT, sysid)
        assert f.check(ref, _event(sysid=sysid), 50.0) == "unknown_sender"
    assert f.check(EVENTS, _event(), 50.0) is None
    assert list(f.senders) == [3]


def test_one_far_future_stamp_does_not_age_the_genuine_ones() -> None:
    # issue 8: a single message stamped far ahead became the lag baseline, so every genuine
    # message after it looked old and the peer vanished for good
    f = PeerFilter(own_sysid=2)
    ref = TopicRef(TopicKind.STATE, 3)
    assert f.check(ref, _state(1, 100.0), now_s=100.01) is None
    assert f.check(ref, _state(2, 100.0 + 3600.0), now_s=100.02) == "implausible_stamp"
    assert f.check(ref, _state(3, 100.02 + STAMP_AHEAD_S / 2), now_s=100.03) is None  # jitter
    assert f.check(ref, _state(4, 100.1), now_s=100.11) is None
    assert f.last_age_s < STAMP_AHEAD_S


@pytest.mark.parametrize(
    "epoch",
    [pytest.param(2**62, id="2^62"), pytest.param(int((100.0 + 2 * EPOCH_SLACK_S) * 1000), id="2-min-ahead")],
)  # fmt: skip
def test_an_epoch_no_reboot_explains_is_dropped_not_adopted(epoch: int) -> None:
    f = PeerFilter(own_sysid=2)
    assert f.check(EVENTS, _event(epoch=90_000, seq=1, t=100.0), 100.0) is None
    assert f.check(EVENTS, _event(epoch=epoch, seq=0, t=100.0), 100.0) == "implausible_epoch"
    assert f.check(EVENTS, _event(epoch=90_000, seq=2, t=100.1), 100.1) is None
    # a genuine reboot: booted "now" on the sender's clock, which runs an hour behind ours
    g = PeerFilter(own_sysid=2)
    assert g.check(EVENTS, _event(epoch=1_000, seq=1, t=100.0), 3700.0) is None
    assert g.check(EVENTS, _event(epoch=110_000, seq=0, t=111.0), 3711.0) is None
    assert g.senders[3].epoch == 110_000


def test_a_first_message_from_a_day_ahead_is_dropped() -> None:
    f = PeerFilter(own_sysid=2)
    far_ms = int((100.0 + 2 * MAX_CLOCK_AHEAD_S) * 1000)
    assert f.check(EVENTS, _event(epoch=far_ms, seq=1, t=100.0), 100.0) == "implausible_epoch"
    assert f.check(EVENTS, _event(seq=1, t=100.0 + 2 * MAX_CLOCK_AHEAD_S), 100.0) == (
        "implausible_stamp"
    )
    assert f.senders == {}


@pytest.mark.parametrize("authenticated", [True, False], ids=["signed", "unsigned"])
def test_a_clock_stepped_forward_is_adopted_only_when_signed(authenticated: bool) -> None:
    f = PeerFilter(own_sysid=2, authenticated=authenticated)
    ref = TopicRef(TopicKind.STATE, 3)
    assert f.check(ref, _state(0, 100.0), now_s=100.0) is None
    verdicts = [
        f.check(ref, _state(k, 200.0 + k), now_s=100.0 + k) for k in range(1, LAG_WINDOW + 2)
    ]
    assert verdicts[: LAG_WINDOW - 1] == ["implausible_stamp"] * (LAG_WINDOW - 1)
    if authenticated:  # only the sender itself signs: its clock really jumped
        assert verdicts[LAG_WINDOW - 1 :] == [None, None]
        assert f.last_age_s == 0.0
    else:  # a forger could do the same: never adopted
        assert set(verdicts) == {"implausible_stamp"}


def test_retained_messages_are_judged_but_never_adopted() -> None:
    f = PeerFilter(own_sysid=2)
    ref = TopicRef(TopicKind.STATUS, 3)
    old = UavStatusMsg(sysid=3, epoch=5_000, seq=9, t=10.0, status="offline")
    assert f.check(ref, old, now_s=4000.0, retained=True) is None
    assert f.senders == {}  # an hour-old retained status sets no baseline ...
    fresh = UavStatusMsg(sysid=3, epoch=3_990_000, seq=0, t=3999.9, status="online")
    assert f.check(ref, fresh, now_s=4000.0) is None  # ... so the new boot is not refused
    assert f.check(ref, old, now_s=4000.1, retained=True) == "old_epoch"


def test_the_filter_state_stays_flat_under_a_flood() -> None:
    f = PeerFilter(own_sysid=2)
    for k in range(10_000):
        sysid = 3 + k % 250
        ref = TopicRef(TopicKind.STATE, sysid)
        msg = _state(k, 100.0 + k * 0.001).model_copy(update={"sysid": sysid, "epoch": k})
        f.check(ref, msg, now_s=100.0 + k * 0.001)
    assert len(f.senders) == 250
    assert all(len(s.lags) <= LAG_WINDOW and len(s.last_seq) <= 1 for s in f.senders.values())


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
