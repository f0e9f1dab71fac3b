"""``sitl-mock serve``: the world, the target and one mock autopilot per tracker, live over UDP.

One asyncio loop runs the world at a fixed *simulated* rate (``--rate-hz``, default 50 Hz): each
iteration advances simulated time by ``1 / rate_hz`` seconds (``dt_steps = (1/rate_hz)/tick_s``
mission steps) and sleeps so that the wall period is ``1 / (rate_hz * speed)``. If the machine
cannot keep up, simulated time runs slower than ``speed`` times real time rather than taking
bigger steps (the achieved loop rate and effective speed are in ``serve_stats.json``).

Iteration order: every vehicle's autopilot applies its timed rules and steers its world vehicle,
the world advances (split at whole steps so ``truth.jsonl`` gets one snapshot per step), the
vehicles react to world events (collision → crashed; caught/escaped → STATUSTEXT), then each
vehicle sends the telemetry that is due.

The chase clock: by default the target and the chase clock wait (the vehicles already fly) until
the first tracker has climbed to 90 % of the mission altitude, where the companion starts tracking too, so step 0 is the same
moment on both sides and a slow start-up does not eat into ``max_steps``;
``--target-starts airborne`` starts it at take-off, ``immediately`` at once. Landed or
disarmed vehicles never move. The run ends on SIGINT/SIGTERM (within one loop iteration), or
``--grace-s`` wall seconds after the mission ends (caught, escaped, max_steps) so the companions
can see the outcome.

Run folder (``--out``, default ``runs/<mission>-serve-<UTC timestamp>/``):
    ``truth.jsonl``   one ``{"type": "snapshot", ...World.snapshot()}`` line per step (with
                      that step's events), then one ``{"type": "summary", ...}`` line.
    ``autopilot.jsonl`` one line per autopilot effect (mode change, arming, STATUSTEXT).
    ``world.npz``     ``truth`` and ``known`` ``(height, width)`` bool ``[y, x]``,
                      ``area_kinds`` per column.
    ``serve_stats.json`` loop rate, effective speed and per-vehicle link counters (rewritten
                      every second and at the end).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import datetime as dt
import json
import math
import signal
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import IO, Any, Literal

import numpy as np

from companion.core.mission import ConfigError, load_mission
from companion.core.signing import load_key_file
from sitl_mock.autopilot import Autopilot
from sitl_mock.effects import Effect
from sitl_mock.endpoint import Clock, VehicleEndpoint
from sitl_mock.mav_numbers import Flavour
from sitl_mock.world import World, WorldEvent

#: If the loop falls this far behind its schedule it stops trying to catch up.
MAX_LAG_S = 0.25
STATS_INTERVAL_S = 1.0

TargetStart = Literal["altitude", "airborne", "immediately"]


@dataclass(frozen=True)
class ServeConfig:
    """Everything ``serve`` needs; the CLI flags map one to one."""

    mission_path: Path
    speed: float = 1.0
    flavour: Flavour = Flavour.PX4
    gcs: bool = False
    base_port: int = 14540
    gcs_base_port: int = 14550
    out_dir: Path | None = None
    seed: int | None = None
    rate_hz: float = 50.0
    grace_s: float = 2.0
    target_starts: TargetStart = "altitude"
    autopilot_params: tuple[tuple[str, float], ...] = ()
    signing_key: bytes | None = None

    def __post_init__(self) -> None:
        for name in ("speed", "rate_hz"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError("command line", f"--{name.replace('_', '-')}", "must be > 0")
        if not (math.isfinite(self.grace_s) and self.grace_s >= 0):
            raise ConfigError("command line", "--grace-s", "must be >= 0")


@dataclass(frozen=True)
class ServeReport:
    outcome: str | None
    steps: int
    iterations: int
    wall_s: float
    sim_s: float
    out_dir: Path
    stopped_by_signal: bool


def default_out_dir(mission_name: str) -> Path:
    stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    base = Path("runs") / f"{mission_name}-serve-{stamp}"
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out


class _RunLog:
    """The run folder's line files (small buffered writes: fine on the loop)."""

    def __init__(self, out_dir: Path) -> None:
        out_dir.mkdir(parents=True, exist_ok=True)
        self.out_dir = out_dir
        self._truth: IO[str] = (out_dir / "truth.jsonl").open("w", encoding="utf-8")
        self._autopilot: IO[str] = (out_dir / "autopilot.jsonl").open("w", encoding="utf-8")

    def snapshot(self, world: World) -> None:
        self._truth.write(json.dumps({"type": "snapshot", **world.snapshot()}) + "\n")
        self._truth.flush()  # at most a few steps per wall second: let readers follow live

    def summary(self, record: dict[str, Any]) -> None:
        self._truth.write(json.dumps({"type": "summary", **record}) + "\n")

    def effect(self, sim_s: float, sysid: int, effect: Effect) -> None:
        record = {"time_s": round(sim_s, 6), "sysid": sysid, "kind": type(effect).__name__}
        self._autopilot.write(json.dumps({**record, **asdict(effect)}) + "\n")

    def stats(self, record: dict[str, Any]) -> None:
        path = self.out_dir / "serve_stats.json"
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
        tmp.replace(path)  # readers (the bench) never see a half-written file

    def close(self) -> None:
        self._truth.close()
        self._autopilot.close()


def write_world_npz(world: World, out_dir: Path) -> None:
    maps = world.maps
    np.savez_compressed(
        out_dir / "world.npz",
        truth=maps.truth,
        known=maps.known,
        area_kinds=np.array(maps.area_kinds),
    )


def _check_params(config: ServeConfig) -> None:
    try:
        Autopilot(config.flavour, params=dict(config.autopilot_params))
    except KeyError as exc:
        raise ConfigError("command line", "--param", str(exc.args[0])) from None


def _advance(world: World, dt_steps: float, log: _RunLog) -> list[WorldEvent]:
    """Advance in pieces that end on whole steps, logging one snapshot per step."""
    events: list[WorldEvent] = []
    remaining = dt_steps
    while remaining > 1e-12 and not world.finished:
        chunk = min(remaining, world.step_index + 1 - world.time_steps)
        before = world.step_index
        events += world.advance(chunk)
        remaining -= chunk
        if world.step_index != before:
            log.snapshot(world)
    return events


class Server:
    """A serve session: world, endpoints and run log. ``async with Server(cfg) as s: await s.run()``.

    In-process users (tests) get at ``world``, ``endpoints`` and ``clock`` while it runs.
    """

    def __init__(self, config: ServeConfig, *, install_signal_handlers: bool = True) -> None:
        self.config = config
        mission = load_mission(config.mission_path)
        _check_params(config)
        self.mission = mission
        self.world = World(mission, seed=config.seed)
        self.out_dir = config.out_dir or default_out_dir(mission.mission.name)
        self.clock = Clock()
        self.endpoints: list[VehicleEndpoint] = []
        self.stop = asyncio.Event()
        self.ready_line = ""
        self.started = config.target_starts == "immediately"
        self.iterations = 0
        self.overruns = 0
        self._install_signal_handlers = install_signal_handlers
        self._stack = contextlib.AsyncExitStack()
        self._log: _RunLog | None = None
        self._wall0 = 0.0
        self._window = (0.0, 0)

    async def __aenter__(self) -> Server:
        try:
            await self._open()
        except BaseException:
            await self._stack.aclose()
            raise
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self._stack.aclose()

    async def _open(self) -> None:
        config, world, clock = self.config, self.world, self.clock
        log = _RunLog(self.out_dir)
        self._log = log
        self._stack.callback(log.close)
        write_world_npz(world, self.out_dir)
        for sysid in sorted(world.vehicles):
            ep = VehicleEndpoint(
                world,
                sysid,
                clock=clock,
                flavour=config.flavour,
                target_port=config.base_port + sysid - 1,
                gcs_port=config.gcs_base_port + sysid - 1 if config.gcs else None,
                autopilot_params=dict(config.autopilot_params),
                on_effect=lambda s, e: log.effect(clock.sim_s, s, e),
                signing_key=config.signing_key,
            )
            self.endpoints.append(await self._stack.enter_async_context(ep))
        if self._install_signal_handlers:
            loop = asyncio.get_running_loop()
            for sig in (signal.SIGINT, signal.SIGTERM):
                with contextlib.suppress(NotImplementedError, RuntimeError):
                    loop.add_signal_handler(sig, self.stop.set)
                    self._stack.callback(loop.remove_signal_handler, sig)
        links = ", ".join(
            f"sysid {ep.sysid} 127.0.0.1:{ep.local_port} -> "
            + " ".join(str(p[1]) for p in ep.peers)
            for ep in self.endpoints
        )
        self.ready_line = (
            f"sitl-mock serve: mission {self.mission.mission.name} flavour {config.flavour} "
            f"speed {config.speed:g}{', signed' if config.signing_key else ''}; {links}; "
            f"out {self.out_dir}"
        )

    def endpoint(self, sysid: int) -> VehicleEndpoint:
        return next(ep for ep in self.endpoints if ep.sysid == sysid)

    def stats_record(self, final: bool) -> dict[str, Any]:
        loop = asyncio.get_running_loop()
        now = loop.time()
        elapsed = max(1e-9, now - self._wall0)
        w_start, w_iter = self._window
        return {
            "final": final,
            "mission": self.mission.mission.name,
            "flavour": str(self.config.flavour),
            "speed": self.config.speed,
            "rate_hz": self.config.rate_hz,
            "target_loop_hz": self.config.rate_hz * self.config.speed,
            "loop_hz": (self.iterations - w_iter) / max(1e-9, now - w_start),
            "mean_loop_hz": self.iterations / elapsed,
            "iterations": self.iterations,
            "overruns": self.overruns,
            "wall_s": elapsed,
            "sim_s": self.clock.sim_s,
            "effective_speed": self.clock.sim_s / elapsed,
            "chase_started": self.started,
            "step": self.world.step_index,
            "outcome": self.world.outcome,
            "vehicles": {str(ep.sysid): ep.stats.as_dict() for ep in self.endpoints},
        }

    def _chase_may_start(self, ep: VehicleEndpoint) -> bool:
        if not ep.autopilot.in_air:
            return False
        if self.config.target_starts == "airborne":
            return True
        return ep.autopilot.altitude_m >= 0.9 * self.world.mission.map.altitude_m

    async def run(self) -> ServeReport:
        """Serve until the mission ends (plus the grace period) or ``stop`` is set."""
        assert self._log is not None, "use Server as an async context manager"
        config, world, clock, log = self.config, self.world, self.clock, self._log
        loop = asyncio.get_running_loop()
        dt_sim_s = 1.0 / config.rate_hz
        dt_steps = dt_sim_s / world.tick_s
        period_s = 1.0 / (config.rate_hz * config.speed)
        if self.started:
            log.snapshot(world)
        end_wall_s: float | None = None
        self._wall0 = deadline = loop.time()
        self._window = (self._wall0, 0)
        stats_due = self._wall0 + STATS_INTERVAL_S
        while not self.stop.is_set():
            clock.sim_s += dt_sim_s
            for ep in self.endpoints:
                ep.control()
            if not self.started and any(self._chase_may_start(ep) for ep in self.endpoints):
                self.started = True
                log.snapshot(world)
            if self.started and not world.finished:
                events = _advance(world, dt_steps, log)
            else:
                # Outside the chase the vehicles still fly (climb-out, hold, land).
                events = world.fly_vehicles(dt_steps)
            if events:
                for ep in self.endpoints:
                    ep.on_world_events(events)
            for ep in self.endpoints:
                ep.send_telemetry()
            self.iterations += 1
            now = loop.time()
            if world.finished and end_wall_s is None:
                end_wall_s = now + config.grace_s
            if end_wall_s is not None and now >= end_wall_s:
                break
            if now >= stats_due:
                log.stats(self.stats_record(final=False))
                self._window = (now, self.iterations)
                stats_due = now + STATS_INTERVAL_S
            deadline += period_s
            if deadline < now - MAX_LAG_S:
                self.overruns += 1
                deadline = now
            # Always yield, even when late, so datagrams get handled.
            await asyncio.sleep(max(0.0, deadline - now))
        stopped_by_signal = self.stop.is_set()
        final = self.stats_record(final=True)
        log.stats(final)
        log.summary(
            {
                "outcome": world.outcome,
                "steps": world.step_index,
                "time_s": world.time_s,
                "events": [asdict(e) for e in world.events],
                "stopped_by_signal": stopped_by_signal,
                "effective_speed": final["effective_speed"],
                "vehicles": {
                    str(s): {
                        "path_length_cells": v.path_length_cells,
                        "collisions": v.collisions,
                        "crashed": v.crashed,
                    }
                    for s, v in world.vehicles.items()
                },
            }
        )
        return ServeReport(
            outcome=world.outcome,
            steps=world.step_index,
            iterations=self.iterations,
            wall_s=loop.time() - self._wall0,
            sim_s=clock.sim_s,
            out_dir=self.out_dir,
            stopped_by_signal=stopped_by_signal,
        )


async def serve(
    config: ServeConfig, *, on_ready: Callable[[str], None] | None = None
) -> ServeReport:
    """Open a ``Server``, announce it and run it to the end.

    Raises:
        ConfigError: the mission file (or a --param) is invalid.
        OSError: a socket could not be bound.
    """
    async with Server(config) as server:
        if on_ready is not None:
            on_ready(server.ready_line)
        return await server.run()


# -- CLI ----------------------------------------------------------------------------------------


def _positive_float(text: str) -> float:
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text}")
    return value


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text}")
    return (name.strip().upper(), float(value))


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register the ``serve`` subcommand."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "serve",
        help="run the world and one mock autopilot per tracker over MAVLink/UDP",
        description=(
            "Run the mission's world and target, and one PX4- or ArduPilot-flavoured mock "
            "autopilot per tracker sysid S, sending MAVLink 2 to 127.0.0.1:(BASE_PORT+S-1). "
            "The target starts moving when the first tracker reaches the mission altitude "
            "(see --target-starts)."
        ),
    )
    parser.add_argument("mission", type=Path, help="mission TOML file, or a bundled name")
    parser.add_argument(
        "--speed", type=_positive_float, default=1.0, help="simulated time per wall second"
    )
    parser.add_argument(
        "--flavour", choices=[f.value for f in Flavour], default="px4", help="autopilot flavour"
    )
    parser.add_argument(
        "--gcs", action="store_true", help="also send to the GCS port 14550+S-1 (QGC, MAVProxy)"
    )
    parser.add_argument("--base-port", type=int, default=14540, help="companion port of sysid 1")
    parser.add_argument("--gcs-base-port", type=int, default=14550, help="GCS port of sysid 1")
    parser.add_argument("--out", type=Path, help="run folder (default runs/<mission>-serve-<ts>)")
    parser.add_argument("--seed", type=int, help="override mission.seed")
    parser.add_argument(
        "--rate-hz", type=_positive_float, default=50.0, help="world updates per simulated second"
    )
    parser.add_argument(
        "--grace-s",
        type=float,
        default=2.0,
        help="wall seconds to keep serving after the mission ends",
    )
    parser.add_argument(
        "--target-starts",
        choices=["altitude", "airborne", "immediately"],
        default="altitude",
        help=(
            "start the chase when the first tracker reaches 90%% of the mission altitude "
            "(default; the companion starts tracking there too), takes off, or at once"
        ),
    )
    parser.add_argument(
        "--param",
        type=_param,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override an autopilot parameter, e.g. COM_OF_LOSS_T=2 (repeatable)",
    )
    parser.add_argument(
        "--signing-key-file",
        type=Path,
        help="MAVLink 2 signing key file (64 hex digits, or a passphrase); unsigned input is dropped",
    )
    parser.set_defaults(handler=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """The ``serve`` subcommand: 0 on a normal end or a signal, 2 on a config error."""
    config = ServeConfig(
        mission_path=args.mission,
        speed=args.speed,
        flavour=Flavour(args.flavour),
        gcs=args.gcs,
        base_port=args.base_port,
        gcs_base_port=args.gcs_base_port,
        out_dir=args.out,
        seed=args.seed,
        rate_hz=args.rate_hz,
        grace_s=args.grace_s,
        target_starts=args.target_starts,
        autopilot_params=tuple(args.param),
        signing_key=load_key_file(args.signing_key_file) if args.signing_key_file else None,
    )
    try:
        report = asyncio.run(serve(config, on_ready=lambda line: print(line, flush=True)))
    except OSError as exc:
        print(f"error: cannot open the vehicle sockets: {exc}", file=sys.stderr)
        return 1
    how = "stopped" if report.stopped_by_signal else "ended"
    print(
        f"sitl-mock serve: {how}: outcome {report.outcome or 'none'} at step {report.steps}, "
        f"{report.iterations / max(1e-9, report.wall_s):.0f} loop/s, run folder {report.out_dir}",
        flush=True,
    )
    return 0
