"""How well this process keeps up: the event loop's lag and resident memory (for benchmarks).

A busy or starved loop shows as oversleep: a task asking for 10 ms and woken later. The flood
and fuzz benchmarks (``tools/bench_flood.py``, ``tools/bench_fuzz.py``) run a ``LagProbe``
beside what they measure; a flying companion runs one too and reports ``LagProbe.report`` in its
result.json (``options.loop_lag``), from a bounded histogram, so an hours-long flight costs no
memory for it.
"""

from __future__ import annotations

import asyncio
import contextlib
import resource
import statistics
from dataclasses import dataclass, field
from pathlib import Path


def rss_mb() -> float:
    """Resident memory now (Linux /proc), else the peak so far (getrusage)."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


#: A lag this long is an event worth counting: the matrix's bound for the loop's lag p99
#: (docs/architecture.md, T10), and under PX4's 125 ms of offboard-loss wall time at --speed 8.
LAG_EVENT_MS = 100.0
#: The histogram's buckets are whole milliseconds up to this; longer lags share the last one
#: (their maximum is kept exactly).
LAG_HISTOGRAM_MS = 1000


@dataclass
class LagProbe:
    """Oversleep of a ``period_s`` sleeper: how long the loop was kept from running it.

    Attributes:
        lags_ms: every sample (``keep_samples``; the benchmarks' percentiles).
        events: samples of ``event_ms`` or more.
        max_ms: the longest lag seen.
    """

    period_s: float = 0.01
    lags_ms: list[float] = field(default_factory=list)
    keep_samples: bool = True
    event_ms: float = LAG_EVENT_MS
    events: int = 0
    max_ms: float = 0.0
    _histogram: list[int] = field(default_factory=lambda: [0] * (LAG_HISTOGRAM_MS + 1))

    async def run(self) -> None:
        """Sample until cancelled."""
        loop = asyncio.get_running_loop()
        while True:
            start = loop.time()
            await asyncio.sleep(self.period_s)
            self.note(max(0.0, (loop.time() - start - self.period_s) * 1000))

    def note(self, lag_ms: float) -> None:
        """One sample (public for tests)."""
        if self.keep_samples:
            self.lags_ms.append(lag_ms)
        self._histogram[min(LAG_HISTOGRAM_MS, int(lag_ms))] += 1
        self.max_ms = max(self.max_ms, lag_ms)
        if lag_ms >= self.event_ms:
            self.events += 1

    def percentile_ms(self, fraction: float) -> float:
        """The ``fraction`` percentile from the histogram, to the millisecond (0 before any
        sample); the last bucket answers with the maximum."""
        total = sum(self._histogram)
        if total == 0:
            return 0.0
        rank = fraction * (total - 1)
        seen = 0
        for bucket, count in enumerate(self._histogram):
            seen += count
            if seen > rank:
                return self.max_ms if bucket == LAG_HISTOGRAM_MS else float(bucket)
        return self.max_ms

    def report(self) -> dict[str, float | int]:
        """What result.json says about the loop: samples, events over ``event_ms``, p95, max."""
        return {
            "period_ms": round(self.period_s * 1000, 3),
            "samples": sum(self._histogram),
            "event_ms": self.event_ms,
            "events": self.events,
            "p95_ms": self.percentile_ms(0.95),
            "max_ms": round(self.max_ms, 3),
        }

    def summary(self) -> tuple[float, float, float]:
        """(p50, p99, max) lag in ms; zeros before any sample."""
        ordered = sorted(self.lags_ms) or [0.0]
        p99 = ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]
        return statistics.median(ordered), p99, ordered[-1]
