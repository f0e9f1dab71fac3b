"""Benchmark live companions: CPU, memory, setpoint rate and decision latency per fleet size.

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
* New-setpoint rate: setpoints whose position differs from the previous setpoint (a new
  decision, or a waypoint passed), per simulated second, median over the fleet. The setpoint is
  the centre of the goal cell, so this follows the target's cell changes (about the target's
  speed in cells per step when no change is missed), not the tick rate.
* Decision latency: for every incoming ``ADSB_VEHICLE`` (a target sighting) recorded in a
  companion's tlog during the window, the wall time until the first outgoing
  ``SET_POSITION_TARGET_LOCAL_NED`` after it whose position differs from the setpoint sent just
  before it (p50 and p95, pooled over the fleet). Both stamps come from the companion's own tlog
  (receive time and send time in one clock), so this is the companion's sighting-to-new-command
  time. The companion decides once per behaviour-tree tick (every ``tick_s / K`` wall s) and its
  setpoints are the centres of goal cells, so most sightings wait for the next tick *and* for
  the target to cross into another cell; this latency therefore grows when the target is slow
  in cells per wall second. ``new-cell`` is the same measurement sampled only at the first
  sighting that reports the target in a new cell, where a decision must change: it is the
  tick wait + processing + the next streaming slot, the companion's own reaction time.
  Sightings closer than a horizon (2 ticks + 0.2 s) to the end of the window are not sampled,
  so the window's end does not censor long latencies; a sampled sighting that no changed
  setpoint follows within the window counts as unresolved (named in the footer).

Usage::

    python tools/bench_companion.py [--counts 1,4,8] [--speeds 1,10] [--window-s 15]
                                    [--quick] [--out DIR] [--json FILE]
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import math
import os
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from companion import processes
from companion.adapters.fleet_keys import generate_fleet_keys
from companion.core.geometry import GridFrame
from companion.core.grid import Cell
from companion.core.mission import Mission
from companion.core.mission_loader import parse_mission
from companion.protocol.sensing import target_sighting

REPO = Path(__file__).resolve().parents[1]
FIRST_SYSID = 2
MAP_WIDTH, MAP_HEIGHT = 120, 60
TARGET_START = (20, 30)
ALTITUDE_M = 10.0  # low, so the climb (2.5 m/s in the mock) does not dominate start-up at K=1
TICK_S = 1.0
#: The companion's streaming rate in simulated Hz (SetpointStreamer's default).
STREAM_SIM_HZ = 15.0

SET_POSITION_TARGET_LOCAL_NED_ID = 84
ADSB_VEHICLE_ID = 246
VEHICLE_COMPID = 1
COMPANION_COMPID = 191

READY_TIMEOUT_S = 45.0
STOP_TIMEOUT_S = 5.0
RESIGNAL_AFTER_S = 2.5
SAMPLE_PERIOD_S = 0.5
CLK_TCK = os.sysconf("SC_CLK_TCK")
PR_SET_PDEATHSIG = 1


# -- the mission ----------------------------------------------------------------------------------


def target_speed(speed: float, window_s: float) -> float:
    """Target speed (cells/step) that keeps it on the map through start-up and the window.

    The route is ~100 cells; at K=10 a 1-cell/step target would leave in 10 wall seconds, so it
    slows down until the route lasts the window plus a generous start-up margin.
    """
    route_cells = MAP_WIDTH - 1 - TARGET_START[0]
    wall_needed_s = window_s + 25.0
    steps_needed = wall_needed_s * speed / TICK_S
    return round(min(1.0, route_cells / steps_needed), 4)


def tracker_starts(count: int) -> list[tuple[int, int]]:
    """N trackers at x=2, spread evenly over the map's height."""
    return [(2, round((i + 1) * MAP_HEIGHT / (count + 1))) for i in range(count)]


def build_mission(count: int, speed: float, window_s: float) -> tuple[str, Mission]:
    """The generated mission for N trackers at speed K: its TOML text, validated."""
    sysids = list(range(FIRST_SYSID, FIRST_SYSID + count))
    starts = [list(s) for s in tracker_starts(count)]
    name = f"bench_n{count}_k{speed:g}".replace(".", "p")
    text = f"""# generated by tools/bench_companion.py
[mission]
name = "{name}"
seed = 7
tick_s = {TICK_S}
max_steps = 100000
capture_radius_cells = 1.0

[map]
width = {MAP_WIDTH}
height = {MAP_HEIGHT}
cell_m = 5.0
altitude_m = {ALTITUDE_M}

[[map.areas]]
kind = "open"
x = [0, {MAP_WIDTH}]

[target]
start = {list(TARGET_START)}
speed_cells_per_step = {target_speed(speed, window_s)}
route = {{ kind = "waypoints", waypoints = [[{MAP_WIDTH - 1}, {TARGET_START[1]}]] }}
icao_address = 0xA1B2C3

[pursuers]
count = {count}
sysids = {sysids}
starts = {starts}
speed_ratio = 1.05
method = "bt-opp"
vtbt = true
"""
    return text, parse_mission(text, source=f"<{name}>")  # ConfigError names the bad key


# -- tlogs ----------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Record:
    """One tlog record: stamp (UNIX s), message id, sender component and the raw packet."""

    time_s: float
    msgid: int
    compid: int
    packet: bytes


class TlogReader:
    """Reads the complete records appended to a tlog since the last call.

    Our own splitter rather than ``mavutil.mavlink_connection``: it can tail a file that is still
    being written (the companion flushes every 0.25 s, possibly mid-record) and it decodes only
    the two message types we need, which keeps the analysis of 8 x 150 Hz logs quick.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._offset = 0
        self._pending = b""

    def read_new(self) -> list[Record]:
        try:
            with self.path.open("rb") as fh:
                fh.seek(self._offset)
                data = fh.read()
        except FileNotFoundError:
            return []
        self._offset += len(data)
        buf = self._pending + data
        records: list[Record] = []
        i = 0
        while len(buf) - i >= 8 + 6:
            p = i + 8
            magic = buf[p]
            if magic == 0xFD:  # MAVLink 2: 10-byte header, CRC, optional 13-byte signature
                if len(buf) - p < 10:
                    break
                size = 12 + buf[p + 1] + (13 if buf[p + 2] & 0x01 else 0)
                compid = buf[p + 6]
                msgid = int.from_bytes(buf[p + 7 : p + 10], "little")
            elif magic == 0xFE:  # MAVLink 1: 6-byte header, CRC
                size = 8 + buf[p + 1]
                compid = buf[p + 4]
                msgid = buf[p + 5]
            else:
                i += 1  # not a record boundary (a torn file): resynchronise byte by byte
                continue
            if len(buf) - p < size:
                break
            (usec,) = struct.unpack_from(">Q", buf, i)
            records.append(Record(usec / 1e6, msgid, compid, bytes(buf[p : p + size])))
            i = p + size
        self._pending = buf[i:]
        return records


def setpoint_position(codec: Any, packet: bytes) -> tuple[float, float, float] | None:
    """(x, y, z) of a SET_POSITION_TARGET_LOCAL_NED packet, None if it does not decode."""
    try:
        msg = codec.decode(bytearray(packet))
    except Exception:  # a corrupt packet is skipped, like pymavlink's robust parsing does
        return None
    return (float(msg.x), float(msg.y), float(msg.z))


@dataclass
class LinkStats:
    """What one companion's tlog says about the window."""

    setpoints: int = 0
    changed_setpoints: int = 0
    sightings: int = 0
    latencies_s: list[float] = field(default_factory=list)
    unresolved: int = 0
    #: latencies from the first sighting of the target in a new cell (a decision must change)
    new_cell_latencies_s: list[float] = field(default_factory=list)


def sighting_cell(codec: Any, packet: bytes, frame: GridFrame) -> Cell | None:
    """The target's cell in an ADSB_VEHICLE packet, None if it does not decode or is flagged."""
    try:
        msg = codec.decode(bytearray(packet))
        return target_sighting(msg, frame, 0.0).cell
    except Exception:  # corrupt, or coordinates flagged invalid: not a usable sighting
        return None


def analyse_tlog(
    path: Path, window: tuple[float, float], horizon_s: float, frame: GridFrame
) -> LinkStats:
    """Count setpoints and measure sighting-to-new-setpoint latencies within ``window``."""
    t0, t1 = window
    codec = mavlink.MAVLink(None)
    stats = LinkStats()
    previous: tuple[float, float, float] | None = None
    last_cell: Cell | None = None
    # sampled sightings still waiting for a changed setpoint: (time, first in a new cell?)
    pending: list[tuple[float, bool]] = []
    for rec in TlogReader(path).read_new():
        if rec.msgid == ADSB_VEHICLE_ID and rec.compid == VEHICLE_COMPID:
            cell = sighting_cell(codec, rec.packet, frame)
            new_cell = cell is not None and last_cell is not None and cell != last_cell
            last_cell = cell if cell is not None else last_cell
            if t0 <= rec.time_s <= t1 - horizon_s:
                stats.sightings += 1
                pending.append((rec.time_s, new_cell))
        elif rec.msgid == SET_POSITION_TARGET_LOCAL_NED_ID and rec.compid == COMPANION_COMPID:
            position = setpoint_position(codec, rec.packet)
            if position is None:
                continue
            changed = previous is not None and position != previous
            previous = position
            if rec.time_s > t1:
                break  # after the window: the shutdown hold would fake a decision
            if rec.time_s < t0:
                continue
            stats.setpoints += 1
            if not changed:
                continue
            stats.changed_setpoints += 1
            for ts, new_cell in pending:
                stats.latencies_s.append(rec.time_s - ts)
                if new_cell:
                    stats.new_cell_latencies_s.append(rec.time_s - ts)
            pending = []
    stats.unresolved = len(pending)
    return stats


# -- /proc ------------------------------------------------------------------------------------------


def cpu_seconds(pid: int) -> float | None:
    """utime + stime of a process in seconds (None once it is gone)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # The command name may hold spaces and parentheses: split after the last ")".
    fields = text.rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def rss_mib(pid: int) -> float | None:
    """VmRSS of a process in MiB (None once it is gone or a zombie)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def host_busy_seconds() -> float:
    """Busy CPU seconds of the whole machine, all cores summed (from /proc/stat)."""
    first = Path("/proc/stat").read_text().splitlines()[0].split()
    values = [int(v) for v in first[1:9]]  # user nice system idle iowait irq softirq steal
    idle = values[3] + values[4]
    return (sum(values) - idle) / CLK_TCK


# -- processes --------------------------------------------------------------------------------------


def _die_with_parent() -> None:
    """In the child before exec: get SIGTERM if the benchmark dies, even by SIGKILL.

    The ``finally`` cleanup covers Ctrl-C, SIGTERM and errors; this covers the one case it cannot
    (the benchmark itself killed), so no companion or broker is ever left behind.
    """
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


class Fleet:
    """The child processes of one configuration, each stopped by the pid we started.

    Stop order: companions first (on SIGTERM they hold and tell the mock, which must still be
    there), then the mock, then the broker; each tier gets SIGTERM, then SIGKILL after a timeout.
    """

    def __init__(self, workdir: Path) -> None:
        self.workdir = workdir
        self.procs: list[tuple[int, str, subprocess.Popen[bytes]]] = []
        self.stop_s: dict[str, float] = {}
        self.resignalled: set[str] = set()

    def start(self, tier: int, name: str, cmd: list[str]) -> subprocess.Popen[bytes]:
        out = (self.workdir / f"{name}.out").open("wb")
        err = (self.workdir / f"{name}.err").open("wb")
        try:
            proc = subprocess.Popen(
                cmd,
                cwd=REPO,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=err,
                # Our own session: a Ctrl-C at the terminal reaches only us, and we stop the
                # children in order instead of all at once.
                start_new_session=True,
                # the benchmark starts children from its one thread (preexec_fn is not thread-safe)
                preexec_fn=_die_with_parent,
            )
        finally:
            out.close()
            err.close()
        self.procs.append((tier, name, proc))
        return proc

    def stderr_tail(self, name: str, chars: int = 600) -> str:
        with contextlib.suppress(OSError):
            return (self.workdir / f"{name}.err").read_text(errors="replace")[-chars:].strip()
        return ""

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> dict[str, int | None]:
        """Stop everything still running; returns each process's exit code.

        ``stop_s`` gets how long each one took to exit after its signal (SIGKILL after
        ``timeout_s``; at once on a second Ctrl-C).
        """
        kill_now = False
        for tier in sorted({t for t, _, _ in self.procs}):
            waiting = {n: p for t, n, p in self.procs if t == tier and p.poll() is None}
            signalled_s = time.monotonic()
            for proc in waiting.values():
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signal.SIGKILL if kill_now else signal.SIGTERM)
            # Poll rather than wait() one by one, so every exit time is measured.
            while waiting and not kill_now and time.monotonic() - signalled_s < timeout_s:
                try:
                    for name, proc in list(waiting.items()):
                        if proc.poll() is not None:
                            self.stop_s[name] = time.monotonic() - signalled_s
                            del waiting[name]
                        elif (
                            name not in self.resignalled
                            and time.monotonic() - signalled_s > RESIGNAL_AFTER_S
                        ):
                            # The companions promise to exit within 2 s of SIGTERM. One that
                            # has not gets a second SIGTERM: if that works, the first one was
                            # lost (not a hang in its shutdown), which the table footer reports.
                            self.resignalled.add(name)
                            with contextlib.suppress(ProcessLookupError):
                                proc.send_signal(signal.SIGTERM)
                    time.sleep(0.02)
                except KeyboardInterrupt:
                    kill_now = True  # a second Ctrl-C: no more patience
            for name, proc in waiting.items():
                if proc.poll() is None:
                    with contextlib.suppress(ProcessLookupError):
                        proc.kill()
                proc.wait()
                self.stop_s[name] = time.monotonic() - signalled_s
        return {name: proc.returncode for _, name, proc in self.procs}


def wait_until(
    check: Callable[[], bool], timeout_s: float, what: str, alive: Callable[[], str | None]
) -> None:
    """Poll ``check`` until true; ``alive`` returns a reason when a process died meanwhile."""
    deadline = time.monotonic() + timeout_s
    while not check():
        dead = alive()
        if dead is not None:
            raise BenchError(f"{what}: {dead}")
        if time.monotonic() > deadline:
            raise BenchError(f"{what}: not within {timeout_s:g} s")
        time.sleep(0.1)


class BenchError(RuntimeError):
    """A configuration could not be measured (named in the table instead of a row of numbers)."""


# -- one configuration --------------------------------------------------------------------------------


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
    changed_hz_sim: list[float] = field(default_factory=list)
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
            link = analyse_tlog(
                workdir / f"uav{sysid}" / f"uav{sysid}.tlog",
                (unix0, unix1),
                horizon_s,
                parsed.frame(),
            )
            result.setpoint_hz_wall.append(link.setpoints / window)
            result.changed_hz_sim.append(link.changed_setpoints / window / speed)
            result.latencies_ms.extend(1000.0 * v for v in link.latencies_s)
            result.new_cell_latencies_ms.extend(1000.0 * v for v in link.new_cell_latencies_s)
            result.sightings += link.sightings
            result.unresolved += link.unresolved
    return result


# -- the table --------------------------------------------------------------------------------------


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
    ("new sp/sim s", "median"),
    ("latency ms", "p50"),
    ("latency ms", "p95"),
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
        _f(statistics.median(r.changed_hz_sim), 2),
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
        "new sp/sim s = setpoints whose position differs from the previous one, per simulated "
        "second (median over the fleet). Setpoints are goal-cell centres, so this follows the "
        "target's cell changes (about its speed in cells/step, given below), not the tick rate.",
        "latency = from an incoming ADSB_VEHICLE (target sighting) to the first outgoing "
        "setpoint after it whose position differs from the setpoint before it, both stamped in "
        "the companion's own tlog (wall ms, pooled over the fleet). Setpoints are goal-cell "
        "centres, so this includes the wait for the next behaviour-tree tick (tick_s / K wall s) "
        "and for the target to enter another cell.",
        "new-cell = the same latency, sampled only at the first sighting that puts the target in "
        "a new cell (where the decision has to change): tick wait + processing + stream slot.",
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
            f"start-up {r.startup_s:.1f} s, {len(r.latencies_ms)} latency samples "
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
