"""Benchmark live companions: CPU, memory, setpoint rate and reaction time per fleet size.

For every configuration (N companions, speed K) the tool starts, as separate OS processes bound
to 127.0.0.1 on free ports, the embedded MQTT broker (``python -m companion.adapters.broker``),
the mock autopilots (``python -m sitl_mock serve``) and N ``python -m companion`` processes on a
generated 120x60 open-field mission (VTB-T on, trackers only 5 % faster than the target, so the
chase is still going during the measurement). It waits until every companion streams setpoints
that come from its own decisions (the first setpoint that differs from the take-off hold), lets
the fleet settle, then measures for ``--window-s`` wall seconds and stops every process it
started by pid, even on Ctrl-C, SIGTERM or an error: companions first, then the mock, then the
broker, each with SIGTERM, a second SIGTERM after 2.5 s (a companion should be gone within 2 s;
the footer names any that needed it) and SIGKILL after 5 s. The children also get
``PR_SET_PDEATHSIG``, so even a SIGKILLed benchmark leaves nothing behind.

What is measured, per configuration:

* CPU % of each process: ``utime + stime`` from ``/proc/<pid>/stat`` over the window divided by
  the window's wall time, in percent of one core (on 2 cores the machine is full at 200 %).
  Companions: mean and max over the fleet; the mock (``serve``) and the broker: one value each;
  ``host``: the whole machine's busy time from ``/proc/stat`` (other users included).
* RSS: ``VmRSS`` from ``/proc/<pid>/status``, sampled every 0.5 s, max over samples and
  companions.
* Setpoint rate: outgoing ``SET_POSITION_TARGET_LOCAL_NED`` records in each companion's tlog
  within the window, per wall second (min and median over the fleet) and per simulated second
  (wall / K). The companion streams at 15 Hz of simulated time, so 15 Hz wall at K=1 and 150 Hz
  wall at K=10 is the target.
* Decisions per simulated second: each step's decision and the re-decisions made between
  steps on news (a sighting in a new cell, a new assignment), median over the fleet.
* Reaction time (``tools/bench_decisions.py``): for every own ADS-B sighting that arrived in
  the window, the time from its arrival to the first decision that saw it, both stamps on the
  companion's flight clock, from its input trail and decision log (p50 and p95, pooled over the
  fleet). The decision's setpoint goes out in the same call. ``new-cell`` samples only the
  sightings that put the target in a new cell, where the decision must change: the companion's
  reaction time. The setpoint itself is a carrot a little ahead along the path, so every
  setpoint differs from the one before and the tlog can no longer say which one a decision
  made. Sightings closer than a horizon (2 ticks + 0.2 s) to the end of the window are not
  sampled, so the window's end does not censor long waits; a sampled sighting that no decision
  saw counts as unresolved (named in the footer).

Usage::

    python tools/bench_companion.py [--counts 1,4,8] [--speeds 1,10] [--window-s 15]
                                    [--quick] [--out DIR] [--json FILE]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict
from pathlib import Path
from types import FrameType
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

TOOLS = Path(__file__).resolve().parent
if str(TOOLS) not in sys.path:  # the benchmark's own modules, beside it
    sys.path.insert(0, str(TOOLS))

from bench_companion_mission import FIRST_SYSID, TICK_S, build_mission  # noqa: E402
from bench_companion_report import ConfigResult, render_table  # noqa: E402
from bench_decisions import reaction_stats  # noqa: E402
from bench_procs import (  # noqa: E402
    BenchError,
    Fleet,
    cpu_seconds,
    host_busy_seconds,
    rss_mib,
    wait_until,
)
from bench_tlog import (  # noqa: E402
    COMPANION_COMPID,
    SET_POSITION_TARGET_LOCAL_NED_ID,
    TlogReader,
    analyse_tlog,
    setpoint_position,
)

from companion import processes  # noqa: E402
from companion.adapters.fleet_keys import generate_fleet_keys  # noqa: E402

READY_TIMEOUT_S = 45.0
SAMPLE_PERIOD_S = 0.5


# -- one configuration --------------------------------------------------------------------------------


def read_json(path: Path) -> dict[str, Any] | None:
    try:
        data: dict[str, Any] = json.loads(path.read_text())
    except (OSError, ValueError):
        return None  # not written yet, or caught mid-rewrite
    return data


def run_config(count: int, speed: float, window_s: float, workdir: Path) -> ConfigResult:
    """Start, measure and stop one configuration; never leaves a process behind."""
    result = ConfigResult(count=count, speed=speed)
    workdir.mkdir(parents=True, exist_ok=True)
    mission = workdir / "mission.toml"
    text, parsed = build_mission(count, speed, window_s)
    result.target_speed = parsed.target.speed_cells_per_step
    mission.write_text(text, encoding="utf-8")
    sysids = list(range(FIRST_SYSID, FIRST_SYSID + count))
    fleet = Fleet(workdir)
    t_start = time.monotonic()
    try:
        port = processes.free_tcp_port()
        broker = fleet.start(2, "broker", processes.broker_command(port))
        # sysid S listens on B+S-1: B+1 .. B+N
        base = processes.free_udp_range(count) - FIRST_SYSID + 1
        mock_dir = workdir / "mock"
        serve = fleet.start(
            1,
            "serve",
            [
                sys.executable, "-m", "sitl_mock", "serve", str(mission),
                "--speed", f"{speed:g}", "--base-port", str(base),
                "--out", str(mock_dir), "--grace-s", "60",
            ],
        )  # fmt: skip

        def dead() -> str | None:
            for _, name, proc in fleet.procs:
                if proc.poll() is not None:
                    tail = fleet.stderr_tail(name)
                    return f"{name} exited {proc.returncode}" + (f": {tail}" if tail else "")
            return None

        wait_until(lambda: processes.tcp_accepts(port), 15.0, "broker", dead)
        serve_out = workdir / "serve.out"
        wait_until(
            lambda: serve_out.read_text(errors="replace").startswith(processes.SERVE_READY_PREFIX),
            15.0,
            "sitl-mock serve start line",
            dead,
        )
        keys = generate_fleet_keys(workdir / "keys", sysids)
        companions: dict[int, subprocess.Popen[bytes]] = {}
        for sysid in sysids:
            companions[sysid] = fleet.start(
                0,
                f"uav{sysid}",
                [
                    sys.executable, "-m", "companion", "--sysid", str(sysid),
                    "--mission", str(mission),
                    "--connect", f"udpin:127.0.0.1:{base + sysid - 1}",
                    "--broker", f"mqtt://127.0.0.1:{port}", "--speed", f"{speed:g}",
                    "--out", str(workdir / f"uav{sysid}"), "--quiet",
                    "--fleet-roster", str(keys.roster), "--key-file", str(keys.keys[sysid]),
                ],
            )  # fmt: skip

        # Tracking has begun once a companion streams a setpoint other than its take-off hold:
        # only a behaviour-tree decision (set_waypoints) moves it.
        tails = {s: TlogReader(workdir / f"uav{s}" / f"uav{s}.tlog") for s in sysids}
        first_setpoint: dict[int, tuple[float, float, float]] = {}
        tracking: set[int] = set()
        codec = mavlink.MAVLink(None)

        def all_tracking() -> bool:
            for sysid, tail in tails.items():
                if sysid in tracking:
                    continue
                for rec in tail.read_new():
                    if rec.msgid != SET_POSITION_TARGET_LOCAL_NED_ID:
                        continue
                    if rec.compid != COMPANION_COMPID:
                        continue
                    position = setpoint_position(codec, rec.packet)
                    if position is None:
                        continue
                    if first_setpoint.setdefault(sysid, position) != position:
                        tracking.add(sysid)
                        break
            return len(tracking) == len(tails)

        wait_until(all_tracking, READY_TIMEOUT_S, "all companions tracking", dead)
        result.startup_s = time.monotonic() - t_start
        # A few ticks for VTB-T roles and the MQTT peer tables to settle.
        time.sleep(max(1.0, 3 * TICK_S / speed))

        pids = {f"uav{s}": p.pid for s, p in companions.items()}
        pids |= {"serve": serve.pid, "broker": broker.pid}
        stats_path = mock_dir / "serve_stats.json"
        stats0 = read_json(stats_path)
        cpu0 = {name: cpu_seconds(pid) for name, pid in pids.items()}
        host0 = host_busy_seconds()
        unix0, wall0 = time.time(), time.monotonic()
        peak_rss: dict[str, float] = {}
        while (now := time.monotonic()) < wall0 + window_s:
            for name, pid in pids.items():
                rss = rss_mib(pid)
                if rss is not None:
                    peak_rss[name] = max(rss, peak_rss.get(name, 0.0))
            time.sleep(min(SAMPLE_PERIOD_S, max(0.0, wall0 + window_s - now)))
        unix1, wall1 = time.time(), time.monotonic()
        cpu1 = {name: cpu_seconds(pid) for name, pid in pids.items()}
        host1 = host_busy_seconds()
        stats1 = read_json(stats_path)
        window = wall1 - wall0
        result.window_s = window

        def cpu_pct(name: str) -> float:
            before, after = cpu0[name], cpu1[name]
            if before is None or after is None:
                return math.nan
            return 100.0 * (after - before) / window

        result.companion_cpu = [cpu_pct(f"uav{s}") for s in sysids]
        result.companion_rss_mib = [peak_rss.get(f"uav{s}", math.nan) for s in sysids]
        result.mock_cpu, result.broker_cpu = cpu_pct("serve"), cpu_pct("broker")
        result.mock_rss_mib = peak_rss.get("serve", math.nan)
        result.broker_rss_mib = peak_rss.get("broker", math.nan)
        result.host_cpu = 100.0 * (host1 - host0) / window
        if stats0 and stats1 and stats1["wall_s"] > stats0["wall_s"]:
            result.effective_speed = (stats1["sim_s"] - stats0["sim_s"]) / (
                stats1["wall_s"] - stats0["wall_s"]
            )
            if stats1.get("outcome"):
                result.notes.append(f"chase ended during the window ({stats1['outcome']})")
        for sysid, proc in companions.items():
            if proc.poll() is not None:
                result.notes.append(f"uav{sysid} exited {proc.returncode} during the window")
    except BenchError as exc:
        result.error = str(exc)
    finally:
        # Cleanup first, so an exception (or Ctrl-C) below never leaves processes running.
        result.exit_codes = fleet.stop()
        result.stop_s = dict(fleet.stop_s)
        result.resignalled = sorted(fleet.resignalled)
    if result.error is None:
        horizon_s = 2 * TICK_S / speed + 0.2
        for sysid in sysids:
            folder = workdir / f"uav{sysid}"
            link = analyse_tlog(folder / f"uav{sysid}.tlog", (unix0, unix1))
            result.setpoint_hz_wall.append(link.setpoints / window)
            reaction = reaction_stats(folder, (wall0, wall1), horizon_s)
            result.decisions_hz_sim.append(reaction.decisions / window / speed)
            result.latencies_ms.extend(1000.0 * v for v in reaction.latencies_s)
            result.new_cell_latencies_ms.extend(1000.0 * v for v in reaction.new_cell_latencies_s)
            result.sightings += reaction.sightings
            result.unresolved += reaction.unresolved
    return result


# -- entry point -------------------------------------------------------------------------------------


def _csv_numbers(kind: Callable[[str], float | int]) -> Callable[[str], list[Any]]:
    def parse(text: str) -> list[Any]:
        try:
            values = [kind(v) for v in text.split(",") if v.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a comma-separated list: {text!r}") from None
        if not values or any(v <= 0 for v in values):
            raise argparse.ArgumentTypeError(f"need positive values: {text!r}")
        return values

    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bench_companion", description=(__doc__ or "").splitlines()[0]
    )
    parser.add_argument("--counts", type=_csv_numbers(int), default=None, help="N, e.g. 1,4,8")
    parser.add_argument(
        "--speeds", type=_csv_numbers(float), default=None, help="speed factors K, e.g. 1,10"
    )
    parser.add_argument(
        "--window-s", type=float, default=None, help="measurement window per configuration"
    )
    parser.add_argument(
        "--quick", action="store_true", help="smoke test: counts 1,2, speed 10, 3 s window"
    )
    parser.add_argument("--out", type=Path, help="keep the run folders here (default: temp)")
    parser.add_argument("--json", type=Path, help="also write the raw results as JSON")
    return parser


@contextlib.contextmanager
def _sigterm_as_exit() -> Iterator[None]:
    """SIGTERM unwinds like Ctrl-C, so the ``finally`` cleanup stops every child."""

    def handler(signum: int, frame: FrameType | None) -> None:
        raise SystemExit(128 + signum)

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    counts: list[int] = args.counts or ([1, 2] if args.quick else [1, 4, 8])
    speeds: list[float] = args.speeds or ([10.0] if args.quick else [1.0, 10.0])
    window_s: float = args.window_s or (3.0 if args.quick else 15.0)
    if any(n > 64 for n in counts):
        print("error: --counts: at most 64 trackers per mission", file=sys.stderr)
        return 2
    results: list[ConfigResult] = []
    with contextlib.ExitStack() as stack:
        stack.enter_context(_sigterm_as_exit())
        if args.out is not None:
            root = Path(args.out)
            root.mkdir(parents=True, exist_ok=True)
        else:
            root = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="bench_comp_")))
        try:
            for speed in speeds:
                for count in counts:
                    print(f"measuring N={count} K={speed:g} ...", file=sys.stderr, flush=True)
                    workdir = root / f"n{count}_k{speed:g}"
                    results.append(run_config(count, speed, window_s, workdir))
        except KeyboardInterrupt:
            # run_config has already stopped its processes; show what was measured.
            print("interrupted", file=sys.stderr)
            if results:
                print(render_table(results, window_s))
            return 130
    print(render_table(results, window_s))
    if args.json is not None:
        args.json.write_text(json.dumps([asdict(r) for r in results], indent=1) + "\n")
    return 1 if any(r.error is not None for r in results) else 0


if __name__ == "__main__":
    raise SystemExit(main())
