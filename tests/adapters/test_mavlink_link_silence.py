"""The autopilot's silence in the vehicle's seconds, our own loop lag left out (pure)."""

from __future__ import annotations

import pytest

from companion.adapters.mavlink_link_silence import (
    LAG_ALLOWANCE_S,
    LINK_TIMEOUT_S,
    MIN_TIMEOUT_WALL_S,
    SilenceWatch,
)


def _ticks(watch: SilenceWatch, start_s: float, until_s: float) -> float | None:
    """Tick every ``tick_s`` from ``start_s``; the wall time the silence was flagged."""
    now_s = start_s
    while now_s < until_s:
        now_s += watch.tick_s
        if watch.tick(now_s):
            return now_s
    return None


@pytest.mark.parametrize(
    ("speed", "flagged_wall_s"),
    [
        pytest.param(1.0, LINK_TIMEOUT_S, id="1x"),
        pytest.param(4.0, LINK_TIMEOUT_S / 4, id="4x"),
        pytest.param(8.0, MIN_TIMEOUT_WALL_S, id="8x-wall-floor"),
    ],
)
def test_a_silence_is_flagged_after_the_timeout_in_the_vehicles_time(
    speed: float, flagged_wall_s: float
) -> None:
    watch = SilenceWatch(speed=speed, tick_s=0.01)
    watch.heard(100.0)
    at = _ticks(watch, 100.0, 110.0)
    assert at is not None
    assert at - 100.0 == pytest.approx(flagged_wall_s, abs=0.011)
    assert watch.silent
    assert not watch.tick(at + 0.01)  # once per silence


def test_the_companions_own_stall_is_not_the_links_silence() -> None:
    """A loaded companion at 8x: its loop stalls 0.4 wall seconds (3.2 of the vehicle's, over
    the timeout) between two packets; only a tick and the allowance are counted."""
    watch = SilenceWatch(speed=8.0, tick_s=0.02)
    watch.heard(0.0)
    assert not watch.tick(0.4)
    assert watch.silence_s == pytest.approx((0.02 + LAG_ALLOWANCE_S) * 8)
    assert not watch.silent


def test_ticks_a_loaded_machine_delays_a_little_count_in_full() -> None:
    watch = SilenceWatch(speed=4.0, tick_s=0.02)
    watch.heard(0.0)
    now_s = 0.0
    while not watch.tick(now_s := now_s + 0.05):  # every tick 30 ms late
        assert now_s < 1.0
    assert now_s == pytest.approx(LINK_TIMEOUT_S / 4, abs=0.051)


def test_nothing_is_flagged_before_the_first_packet() -> None:
    watch = SilenceWatch(speed=4.0, tick_s=0.02)
    assert _ticks(watch, 0.0, 5.0) is None


@pytest.mark.parametrize(
    ("silence_wall_s", "outage"),
    [
        pytest.param(0.05, False, id="a-few-packets-late"),
        pytest.param(0.15, True, id="over-half-a-vehicle-second"),
    ],
)
def test_a_silence_of_half_a_vehicle_second_counts_as_an_outage_when_it_ends(
    silence_wall_s: float, outage: bool
) -> None:
    watch = SilenceWatch(speed=4.0, tick_s=0.01)
    watch.heard(0.0)
    _ticks(watch, 0.0, silence_wall_s - 1e-9)
    ended = watch.heard(silence_wall_s)
    assert (ended is not None) is outage
    assert not watch.silent


@pytest.mark.parametrize(
    "bad",
    [pytest.param({"timeout_s": 0.0}, id="zero"), pytest.param({"speed": -1.0}, id="negative")],
)
def test_a_watch_that_cannot_work_is_refused(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="must be finite and > 0"):
        SilenceWatch(**bad)
