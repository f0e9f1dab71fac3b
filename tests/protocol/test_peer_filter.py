"""PeerFilter: authorship, replays, implausible stamps and epochs, ages, bounded state."""

from __future__ import annotations

import pytest

from companion.protocol.peer_filter import (
    EPOCH_SLACK_S,
    LAG_WINDOW,
    MAX_CLOCK_AHEAD_S,
    STAMP_AHEAD_S,
    PeerFilter,
)
from companion.protocol.peer_wire import EventMsg, PeerMessage, UavStateMsg, UavStatusMsg, kind_of
from companion.protocol.topics import TopicKind, TopicRef
from tests.protocol.samples import SAMPLES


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
