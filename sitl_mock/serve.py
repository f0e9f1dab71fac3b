"""``sitl-mock serve``: the world, the target and one mock autopilot per tracker, live over UDP.

One asyncio loop runs the world at a fixed *simulated* rate (``--rate-hz``, default 50 Hz): each
iteration advances simulated time by ``1 / rate_hz`` seconds (``dt_steps = (1/rate_hz)/tick_s``
mission steps) and sleeps so that the wall period is ``1 / (rate_hz * speed)``. If the machine
cannot keep up, simulated time runs slower than ``speed`` times real time rather than taking
bigger steps (the achieved loop rate and effective speed are in ``serve_stats.json``). A loop
that fell behind catches up at most ``MAX_CATCH_UP_SIM_S`` of simulated time in a burst: the
companions live on the wall clock, so a longer burst would fly the target on for seconds of
simulated time while their setpoints, decisions and the offboard-loss timer could not follow.

Iteration order: every vehicle's autopilot applies its timed rules and steers its world vehicle,
the world advances (split at whole steps so ``truth.jsonl`` gets one snapshot per step), the
vehicles react to world events (collision → crashed; caught/escaped → STATUSTEXT), then each
vehicle sends the telemetry that is due.

The chase clock: by default the target and the chase clock wait (the vehicles already fly) until
the first tracker has climbed to 90 % of the mission altitude, where the companion starts
tracking too, so step 0 is the same moment on both sides and a slow start-up does not eat into
``max_steps``;
``--target-starts airborne`` starts it at take-off, ``immediately`` at once. Landed or
disarmed vehicles never move. The run ends on SIGINT/SIGTERM (within one loop iteration), or
``--grace-s`` wall seconds after the mission ends (caught, escaped, max_steps) so the companions
can see the outcome.

Run folder (``--out``, default ``runs/<mission>-serve-<UTC timestamp>/``): see
``sitl_mock.run_folder``. The command line is ``sitl_mock.serve_cli``.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import signal
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

from companion.core.mission import ConfigError
from companion.core.mission_loader import load_mission
from companion.mavlink_facts import Flavour
from sitl_mock.clock import Clock
from sitl_mock.endpoint import VehicleEndpoint
from sitl_mock.params import initial_params
from sitl_mock.run_folder import RunLog, default_out_dir, write_world_npz
from sitl_mock.truth import WorldEvent
from sitl_mock.udp_link import DatagramLinkFactory, UdpLink
from sitl_mock.world import World

#: The most simulated time a late loop catches up in a burst (back-to-back iterations); further
#: behind, it drops the lag and simulated time slips. One stream period of a companion's
#: setpoints (15 Hz): the vehicles never run a burst longer than a setpoint's gap at full speed.
MAX_CATCH_UP_SIM_S = 0.07
STATS_INTERVAL_S = 1.0

#: PX4 SITL's ports: the companion (offboard API) of instance S listens on 14540+S-1; every
#: instance sends to the one GCS port 14550, where QGroundControl tells them apart by sysid.
COMPANION_BASE_PORT = 14540
GCS_PORT = 14550
DEFAULT_RATE_HZ = 50.0
DEFAULT_GRACE_S = 2.0
#: With ``--target-starts altitude`` the chase starts when a tracker has climbed this share of
#: the mission altitude (where the companion starts tracking too).
CHASE_START_ALTITUDE_FRACTION = 0.9
#: Left-over fractions of a step below this are rounding, not time to advance.
_STEP_EPS = 1e-12

TargetStart = Literal["altitude", "airborne", "immediately"]
LocalOrigin = Literal["corner", "home"]


@dataclass(frozen=True)
class ServeConfig:
    """Everything ``serve`` needs; the CLI flags map one to one."""

    mission_path: Path
    speed: float = 1.0
    flavour: Flavour = Flavour.PX4
    gcs: bool = False
    base_port: int = COMPANION_BASE_PORT
    gcs_port: int = GCS_PORT
    out_dir: Path | None = None
    seed: int | None = None
    rate_hz: float = DEFAULT_RATE_HZ
    grace_s: float = DEFAULT_GRACE_S
    target_starts: TargetStart = "altitude"
    autopilot_params: tuple[tuple[str, float], ...] = ()
    signing_key: bytes | None = None
    #: the vehicles' local NED origin: each vehicle's home (as PX4's and ArduPilot's EKF put it),
    #: or the map's south-west corner
    local_origin: LocalOrigin = "home"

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


def _check_params(config: ServeConfig) -> None:
    try:
        initial_params(config.flavour, dict(config.autopilot_params))
    except KeyError as exc:
        raise ConfigError("command line", "--param", str(exc.args[0])) from None


def next_deadline(
    deadline_s: float, now_s: float, period_s: float, max_lag_s: float
) -> tuple[float, bool]:
    """The loop's next wall deadline after one at ``deadline_s``, and whether it overran: a loop
    more than ``max_lag_s`` behind drops the lag (simulated time slips) instead of bursting."""
    deadline_s += period_s
    if deadline_s < now_s - max_lag_s:
        return now_s, True
    return deadline_s, False


def _advance(world: World, dt_steps: float, log: RunLog) -> list[WorldEvent]:
    """Advance in pieces that end on whole steps, logging one snapshot per step."""
    events: list[WorldEvent] = []
    remaining = dt_steps
    while remaining > _STEP_EPS and not world.finished:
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

    def __init__(
        self,
        config: ServeConfig,
        *,
        install_signal_handlers: bool = True,
        link_factory: DatagramLinkFactory = UdpLink,
    ) -> None:
        self.config = config
        self._link_factory = link_factory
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
        self._log: RunLog | None = None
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
        # The vehicles' wall time is the event loop's (time.monotonic on the default loop), so a
        # fast-forwarded test loop runs the whole world in virtual time.
        self.clock = Clock(asyncio.get_running_loop().time)
        config, world, clock = self.config, self.world, self.clock
        log = RunLog(self.out_dir)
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
                gcs_port=config.gcs_port if config.gcs else None,
                autopilot_params=dict(config.autopilot_params),
                on_effect=lambda s, e: log.effect(clock.sim_s, s, e),
                link_factory=self._link_factory,
                signing_key=config.signing_key,
                local_origin_at_home=config.local_origin == "home",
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
        return (
            ep.autopilot.altitude_m
            >= CHASE_START_ALTITUDE_FRACTION * self.world.mission.map.altitude_m
        )

    async def run(self) -> ServeReport:
        """Serve until the mission ends (plus the grace period) or ``stop`` is set."""
        assert self._log is not None, "use Server as an async context manager"
        config, world, clock, log = self.config, self.world, self.clock, self._log
        loop = asyncio.get_running_loop()
        dt_sim_s = 1.0 / config.rate_hz
        dt_steps = dt_sim_s / world.tick_s
        period_s = 1.0 / (config.rate_hz * config.speed)
        max_lag_s = MAX_CATCH_UP_SIM_S / config.speed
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
            deadline, overran = next_deadline(deadline, now, period_s, max_lag_s)
            if overran:
                self.overruns += 1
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
