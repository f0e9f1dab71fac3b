"""The companion's loop-lag account: events over the bound, p95 and max from a bounded histogram."""

from __future__ import annotations

import pytest

from companion.adapters.loop_health import LAG_EVENT_MS, LAG_HISTOGRAM_MS, LagProbe


@pytest.mark.parametrize(
    ("lags_ms", "events", "p95_ms", "max_ms"),
    [
        pytest.param([], 0, 0.0, 0.0, id="no-samples"),
        pytest.param([0.2] * 99 + [150.0], 1, 0.0, 150.0, id="one-spike"),
        pytest.param([5.0] * 90 + [120.0] * 10, 10, 120.0, 120.0, id="a-tenth-lagging"),
        pytest.param(
            [LAG_EVENT_MS - 0.1, LAG_EVENT_MS], 1, float(LAG_EVENT_MS - 1), 100.0, id="at-the-bound"
        ),
        pytest.param([3000.0] * 5, 5, 3000.0, 3000.0, id="past-the-histogram"),
    ],
)
def test_the_report_counts_events_and_summarises(
    lags_ms: list[float], events: int, p95_ms: float, max_ms: float
) -> None:
    probe = LagProbe(keep_samples=False)
    for lag in lags_ms:
        probe.note(lag)
    report = probe.report()
    assert report["samples"] == len(lags_ms)
    assert report["events"] == events
    assert report["p95_ms"] == p95_ms
    assert report["max_ms"] == max_ms
    assert probe.lags_ms == []  # a flight keeps no samples


def test_memory_stays_bounded_however_long_the_flight() -> None:
    probe = LagProbe(keep_samples=False)
    for i in range(20_000):
        probe.note(float(i % 2000))
    assert len(probe._histogram) == LAG_HISTOGRAM_MS + 1
    assert probe.report()["samples"] == 20_000


def test_the_benchmarks_keep_their_samples() -> None:
    probe = LagProbe()
    probe.note(1.5)
    assert probe.lags_ms == [1.5]
    assert probe.summary() == (1.5, 1.5, 1.5)
