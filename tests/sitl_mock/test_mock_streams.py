"""Telemetry stream scheduling and SET_MESSAGE_INTERVAL."""

from __future__ import annotations

import math

import pytest

from companion.mavlink_facts import MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_UNSUPPORTED
from sitl_mock.streams import (
    DEFAULT_INTERVALS_S,
    HEARTBEAT_ID,
    LOCAL_POSITION_ID,
    MIN_INTERVAL_S,
    StreamSchedule,
)

HOME_POSITION_ID = 242
AUTOPILOT_VERSION_ID = 148


def _sent(schedule: StreamSchedule, wall_s: float) -> list[int]:
    sent: list[int] = []
    schedule.send_due(wall_s, sent.append)
    return sent


def test_everything_with_a_rate_is_due_at_start_in_table_order() -> None:
    expected = [mid for mid, iv in DEFAULT_INTERVALS_S.items() if iv is not None]
    assert _sent(StreamSchedule(), 0.0) == expected


def test_streams_keep_their_phase() -> None:
    schedule = StreamSchedule()
    counts = {HEARTBEAT_ID: 0, LOCAL_POSITION_ID: 0}
    for ms in range(0, 10_001, 7):  # 10 wall seconds in 7 ms loop steps
        for mid in _sent(schedule, ms / 1000):
            if mid in counts:
                counts[mid] += 1
    # 1 Hz and 10 Hz over 10 s, starting at 0: the 7 ms jitter does not add up to lost sends.
    assert counts[HEARTBEAT_ID] == 10
    assert counts[LOCAL_POSITION_ID] == 100


def test_a_late_loop_does_not_burst_to_catch_up() -> None:
    schedule = StreamSchedule()
    _sent(schedule, 0.0)
    assert _sent(schedule, 5.0).count(HEARTBEAT_ID) == 1
    assert HEARTBEAT_ID not in _sent(schedule, 5.5)
    assert HEARTBEAT_ID in _sent(schedule, 6.0)


@pytest.mark.parametrize(
    ("msg_id", "interval_us", "result", "interval_s"),
    [
        pytest.param(HOME_POSITION_ID, 2e6, MAV_RESULT_ACCEPTED, 2.0, id="on-request-to-0.5hz"),
        pytest.param(LOCAL_POSITION_ID, -1, MAV_RESULT_ACCEPTED, None, id="off"),
        pytest.param(LOCAL_POSITION_ID, 1.0, MAV_RESULT_ACCEPTED, MIN_INTERVAL_S, id="capped"),
        pytest.param(LOCAL_POSITION_ID, math.nan, MAV_RESULT_DENIED, 0.1, id="nan-interval"),
        pytest.param(math.inf, 1e6, MAV_RESULT_DENIED, None, id="inf-id"),
        pytest.param(AUTOPILOT_VERSION_ID, 1e6, MAV_RESULT_UNSUPPORTED, None, id="no-stream"),
        pytest.param(32.5, 1e6, MAV_RESULT_UNSUPPORTED, 0.1, id="fractional-id"),
    ],
)
def test_set_interval(
    msg_id: float, interval_us: float, result: int, interval_s: float | None
) -> None:
    schedule = StreamSchedule()
    assert schedule.set_interval(msg_id, interval_us, 0.0) == result
    if math.isfinite(msg_id) and int(msg_id) in DEFAULT_INTERVALS_S:
        assert schedule.interval_s(int(msg_id)) == interval_s


def test_zero_restores_the_default_and_a_change_is_due_at_once() -> None:
    schedule = StreamSchedule()
    _sent(schedule, 0.0)
    schedule.set_interval(LOCAL_POSITION_ID, 1e6, 0.05)
    assert _sent(schedule, 0.05) == [LOCAL_POSITION_ID]
    schedule.set_interval(LOCAL_POSITION_ID, 0, 0.06)
    assert schedule.interval_s(LOCAL_POSITION_ID) == DEFAULT_INTERVALS_S[LOCAL_POSITION_ID]
    assert schedule.is_on(LOCAL_POSITION_ID)
