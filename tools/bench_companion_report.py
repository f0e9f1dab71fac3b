"""The companion benchmark's result rows and its printed table (``tools/bench_companion.py``)."""

from __future__ import annotations

import math
import os
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field

from bench_procs import RESIGNAL_AFTER_S

#: The companion's streaming rate in simulated Hz (SetpointStreamer's default).
STREAM_SIM_HZ = 15.0


@dataclass
class ConfigResult:
    """The measured row of one configuration (``error`` set when it could not be measured)."""

    count: int
    speed: float
    window_s: float = 0.0
    target_speed: float = math.nan
    startup_s: float = 0.0
    companion_cpu: list[float] = field(default_factory=list)
    companion_rss_mib: list[float] = field(default_factory=list)
    setpoint_hz_wall: list[float] = field(default_factory=list)
    decisions_hz_sim: list[float] = field(default_factory=list)
    latencies_ms: list[float] = field(default_factory=list)
    new_cell_latencies_ms: list[float] = field(default_factory=list)
    sightings: int = 0
    unresolved: int = 0
    mock_cpu: float = math.nan
    broker_cpu: float = math.nan
    host_cpu: float = math.nan
    mock_rss_mib: float = math.nan
    broker_rss_mib: float = math.nan
    effective_speed: float = math.nan
    exit_codes: dict[str, int | None] = field(default_factory=dict)
    stop_s: dict[str, float] = field(default_factory=dict)
    resignalled: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    error: str | None = None


def percentile(values: Sequence[float], q: float) -> float:
    """Linear-interpolation percentile (q in 0..100); NaN for no values."""
    data = sorted(v for v in values if not math.isnan(v))
    if not data:
        return math.nan
    pos = (len(data) - 1) * q / 100.0
    lo = math.floor(pos)
    hi = min(lo + 1, len(data) - 1)
    return data[lo] + (data[hi] - data[lo]) * (pos - lo)


def _f(value: float, digits: int = 1) -> str:
    return "-" if math.isnan(value) else f"{value:.{digits}f}"


def _finite(values: Sequence[float]) -> list[float]:
    return [v for v in values if not math.isnan(v)]


HEADERS = [
    ("N", ""),
    ("speed", ""),
    ("cpu%", "mean"),
    ("cpu%", "max"),
    ("RSS MiB", "max"),
    ("sp Hz wall", "min"),
    ("sp Hz wall", "median"),
    ("sp Hz sim", "min"),
    ("sp Hz sim", "median"),
    ("decisions/sim s", "median"),
    ("sighting ms", "p50"),
    ("sighting ms", "p95"),
    ("new-cell ms", "p50"),
    ("new-cell ms", "p95"),
    ("mock", "cpu%"),
    ("broker", "cpu%"),
    ("host", "cpu%"),
    ("sim speed", "achieved"),
]


def table_row(r: ConfigResult) -> list[str]:
    head = [str(r.count), f"{r.speed:g}"]
    if r.error is not None:
        return [*head, *(["-"] * (len(HEADERS) - 2))]
    cpu = _finite(r.companion_cpu)
    rss = _finite(r.companion_rss_mib)
    hz = r.setpoint_hz_wall
    return [
        *head,
        _f(statistics.fmean(cpu)) if cpu else "-",
        _f(max(cpu)) if cpu else "-",
        _f(max(rss)) if rss else "-",
        _f(min(hz)),
        _f(statistics.median(hz)),
        _f(min(hz) / r.speed),
        _f(statistics.median(hz) / r.speed),
        _f(statistics.median(r.decisions_hz_sim), 2),
        _f(percentile(r.latencies_ms, 50), 0),
        _f(percentile(r.latencies_ms, 95), 0),
        _f(percentile(r.new_cell_latencies_ms, 50), 0),
        _f(percentile(r.new_cell_latencies_ms, 95), 0),
        _f(r.mock_cpu),
        _f(r.broker_cpu),
        _f(r.host_cpu),
        _f(r.effective_speed, 2),
    ]


def render_table(results: Sequence[ConfigResult], window_s: float) -> str:
    rows = [table_row(r) for r in results]
    widths = [
        max(len(h[0]), len(h[1]), *(len(row[i]) for row in rows)) for i, h in enumerate(HEADERS)
    ]
    lines = [
        "  ".join(h[0].rjust(w) for h, w in zip(HEADERS, widths, strict=True)),
        "  ".join(h[1].rjust(w) for h, w in zip(HEADERS, widths, strict=True)),
        "  ".join("-" * w for w in widths),
    ]
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)) for row in rows]
    cores = os.cpu_count() or 1
    expected = ", ".join(f"{STREAM_SIM_HZ * k:g} Hz wall at K={k:g}" for k in _speeds(results))
    lines += [
        "",
        f"window {window_s:g} s wall per configuration after all companions track; CPU % is of "
        f"one core ({cores} cores here: the machine is full at {100 * cores} %); cpu%/RSS are per "
        "companion process; host = the whole machine, other users included.",
        f"sp Hz = outgoing SET_POSITION_TARGET_LOCAL_NED per second from each companion's tlog "
        f"(min/median over the fleet; sim = wall / K). The companion streams {STREAM_SIM_HZ:g} Hz "
        f"simulated: {expected}.",
        "decisions/sim s = the companion's decisions (each step's, and the re-decisions on "
        "news between steps) per simulated second, median over the fleet.",
        "sighting ms = from an own ADS-B sighting's arrival to the first decision that saw it, "
        "both on the companion's flight clock, from its input trail and decision log (pooled "
        "over the fleet); the decision's setpoint goes out in the same call. new-cell = the "
        "same, for the sightings that put the target in a new cell: the companion's reaction "
        "time (goal: p95 < 50 ms at 1x with 8 companions).",
        "sim speed achieved = simulated seconds per wall second of the mock's world loop "
        "(below K: the mock cannot keep up).",
    ]
    for r in results:
        tag = f"N={r.count} K={r.speed:g}"
        if r.error is not None:
            lines.append(f"{tag}: not measured: {r.error}")
            continue
        extra = [f"target {r.target_speed:g} cells/step", *r.notes]
        if r.unresolved:
            extra.append(f"{r.unresolved} of {r.sightings} sampled sightings unresolved")
        extra.append(
            f"start-up {r.startup_s:.1f} s, {len(r.latencies_ms)} sighting samples "
            f"({len(r.new_cell_latencies_ms)} new-cell)"
        )
        stops = [v for k, v in r.stop_s.items() if k.startswith("uav")]
        if stops:
            extra.append(f"companions exited {max(stops):.1f} s after SIGTERM at the latest")
        if r.resignalled:
            extra.append(
                f"still running {RESIGNAL_AFTER_S:g} s after SIGTERM, sent a second one: "
                + ", ".join(
                    f"{n} (exited {r.stop_s.get(n, math.nan):.1f} s)" for n in r.resignalled
                )
            )
        bad = {k: v for k, v in r.exit_codes.items() if k.startswith("uav") and v != 130}
        if bad:
            extra.append(f"companion exit codes other than 130 (-9 = SIGKILLed): {bad}")
        lines.append(f"{tag}: " + "; ".join(extra))
    return "\n".join(lines)


def _speeds(results: Sequence[ConfigResult]) -> list[float]:
    return sorted({r.speed for r in results})
