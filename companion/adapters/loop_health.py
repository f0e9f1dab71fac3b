"""How well this process keeps up: the event loop's lag and resident memory (for benchmarks).

A busy or starved loop shows as oversleep: a task asking for 10 ms and woken later. The flood
and fuzz benchmarks (``tools/bench_flood.py``, ``tools/bench_fuzz.py``) run a ``LagProbe``
beside what they measure.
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


@dataclass
class LagProbe:
    """Oversleep of a ``period_s`` sleeper: how long the loop was kept from running it."""

    period_s: float = 0.01
    lags_ms: list[float] = field(default_factory=list)

    async def run(self) -> None:
        """Sample until cancelled."""
        loop = asyncio.get_running_loop()
        while True:
            start = loop.time()
            await asyncio.sleep(self.period_s)
            self.lags_ms.append(max(0.0, (loop.time() - start - self.period_s) * 1000))

    def summary(self) -> tuple[float, float, float]:
        """(p50, p99, max) lag in ms; zeros before any sample."""
        ordered = sorted(self.lags_ms) or [0.0]
        p99 = ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]
        return statistics.median(ordered), p99, ordered[-1]
