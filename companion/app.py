"""The composition root of one companion process: one tracker, one autopilot, one bus session.

Wiring only. The flight itself lives in ``companion.flight``: the take-off, re-engage and finish
sequences, the tracking loop, the failsafe rules and the peer exchange. This module builds them
around what it is given (``link_factory`` and ``bus_factory`` open the vehicle link and the peer
bus; ``clock`` is the flight's time) and writes the run folder. The command (``cli.py``) gives
it a MAVLink link over UDP/TCP/serial and an MQTT bus; the in-process flight tests give it an
in-memory MAVLink pair to the mock's vehicle, a ``MemoryBus`` and a fast-forwarded loop clock.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import AsyncIterator, Callable
from contextlib import AbstractAsyncContextManager
from pathlib import Path

import numpy as np

from companion.adapters.loop_health import LagProbe
from companion.adapters.mavlink_link import MavlinkLink
from companion.adapters.mqtt_bus import MqttBus
from companion.adapters.peer_bus import PeerBusBase
from companion.adapters.run_manifest import write_run_description
from companion.adapters.setpoint_streamer import SetpointStreamer
from companion.core.goal_selection import GoalSelector
from companion.core.mission import Mission
from companion.core.mission_maps import build_maps
from companion.core.outcome import Outcome
from companion.core.pace import Pace
from companion.core.pursuer import Pursuer
from companion.errors import CompanionError
from companion.flight.event_pump import LinkEventPump
from companion.flight.failsafe import FailsafeMonitor
from companion.flight.flight_log import FlightLog
from companion.flight.input_trail import InputTrail, RecordingClock
from companion.flight.local_origin import learn_local_frame
from companion.flight.peer_exchange import PeerExchange
from companion.flight.ports import Clock, LoopClock
from companion.flight.sequence import Sequencer
from companion.flight.tracking import TrackingLoop
from companion.mavlink_facts import (
    MSG_ID_ADSB_VEHICLE,
    MSG_ID_GLOBAL_POSITION_INT,
    MSG_ID_LOCAL_POSITION_NED,
)
from companion.protocol.setpoint import WaypointFollower
from companion.settings import CompanionSettings

__all__ = [
    "BusFactory",
    "Companion",
    "CompanionSettings",
    "LinkFactory",
    "mavlink_link",
    "mqtt_bus",
]

log = logging.getLogger(__name__)

#: A live capture is declared this far inside the capture radius: it covers the error of the
#: position estimates (telemetry a message period old, the target extrapolated), so the world
#: has really seen the capture by the time the companion stops chasing.
CAPTURE_MARGIN_CELLS = 0.3


def capture_margin_cells(mission: Mission) -> float:
    """How far inside the capture radius this companion declares a capture."""
    return min(CAPTURE_MARGIN_CELLS, 0.5 * mission.mission.capture_radius_cells)


#: Opens the vehicle link (entered, not yet heard from): settings, tlog path, the flight clock.
LinkFactory = Callable[
    [CompanionSettings, Path, Callable[[], float]], AbstractAsyncContextManager[MavlinkLink]
]
#: Opens the peer bus with a session up: settings, traffic-log path.
BusFactory = Callable[[CompanionSettings, Path], AbstractAsyncContextManager[PeerBusBase]]


@contextlib.asynccontextmanager
async def mavlink_link(
    settings: CompanionSettings, tlog_path: Path, clock: Callable[[], float]
) -> AsyncIterator[MavlinkLink]:
    """The real link: ``settings.connect`` over UDP, TCP or serial."""
    frame = settings.mission.frame()
    async with MavlinkLink(
        settings.connect,
        settings.sysid,
        frame=frame,
        tlog_path=tlog_path,
        signing_key=settings.signing_key,
        clock=clock,
        # 1 Hz of simulated time, like every rate and timeout of a sped-up run: an autopilot's
        # heartbeat-loss failsafe (ArduPilot's FS_GCS_TIMEOUT) counts simulated seconds
        heartbeat_period_s=1.0 / settings.speed,
        silence_timeout_s=settings.link_timeout_s,
        vehicle_speed=settings.speed,
        learn_frame=True,
    ) as link:
        yield link


@contextlib.asynccontextmanager
async def mqtt_bus(settings: CompanionSettings, log_path: Path) -> AsyncIterator[PeerBusBase]:
    """The real bus: an MQTT session to ``settings.broker_url``."""
    bus = MqttBus(
        settings.broker_url,
        settings.mission.mission.name,
        settings.sysid,
        username=settings.username,
        password=settings.password,
        log_path=log_path,
        **settings.bus_auth,
    )
    async with bus:
        await bus.wait_connected(settings.broker_timeout_s)
        yield bus


class Companion:
    """One tracker's companion process: the flight, its links and its run folder."""

    def __init__(
        self,
        settings: CompanionSettings,
        *,
        link_factory: LinkFactory = mavlink_link,
        bus_factory: BusFactory = mqtt_bus,
        clock: Clock | None = None,
    ) -> None:
        self.settings = settings
        self.mission = settings.mission
        self.link_factory = link_factory
        self.bus_factory = bus_factory
        self.clock = clock or LoopClock()
        self.flight = FlightLog(settings.mission, settings.sysid)
        self.link: MavlinkLink | None = None
        self.pursuer: Pursuer | None = None
        self.exchange: PeerExchange | None = None
        self.bus: PeerBusBase | None = None
        self.streamer: SetpointStreamer | None = None
        #: the event loop's own lag while tracking (result.json ``options.loop_lag``)
        self.loop_lag = LagProbe(period_s=0.02, keep_samples=False)

    def _say(self, text: str) -> None:
        log.info("uav %d: %s", self.settings.sysid, text)
        if self.settings.progress is not None:
            self.settings.progress(text)

    def run_files(self) -> tuple[Path, Path, Path]:
        """This tracker's files in the run folder: the tlog, the MQTT log and result.json."""
        out, sysid = self.settings.out_dir, self.settings.sysid
        return out / f"uav{sysid}.tlog", out / f"mqtt-uav{sysid}.jsonl", out / "result.json"

    async def run(self) -> FlightLog:
        """Fly the mission to its end; always writes result.json, even when interrupted.

        Raises:
            LinkTimeout: no autopilot heartbeat in time.
            BusError: no broker session in time.
        """
        out = self.settings.out_dir
        out.mkdir(parents=True, exist_ok=True)
        replaced = self._clear_previous_run()
        if replaced:
            self._say(f"run folder {out} reused: replaced {', '.join(replaced)}")
        try:
            await self._fly()
        except asyncio.CancelledError:
            self.flight.end(Outcome.ABORTED, self.flight.steps, "interrupted")
            raise
        except CompanionError as exc:
            self.flight.end(Outcome.ABORTED, self.flight.steps, str(exc))
            raise
        finally:
            self._write_result()
            self._write_world()
            self._write_description()
        return self.flight

    def _clear_previous_run(self) -> list[str]:
        # The logs append (a link or bus re-entered within this run keeps its history), so a
        # reused folder would splice two runs into one tlog that no longer matches result.json.
        replaced = []
        for path in self.run_files():
            if path.exists():
                path.unlink()
                replaced.append(path.name)
        return replaced

    async def _fly(self) -> None:
        s, clock = self.settings, self.clock
        tlog, mqtt_log, _ = self.run_files()
        async with self.link_factory(s, tlog, clock.now) as link:
            self.link = link
            state = await link.wait_heartbeat(s.autopilot_timeout_s)
            self.flight.flavour = state.flavour.value
            signed = ", signed" if s.signing_key is not None else ""
            self._say(
                f"autopilot {state.flavour.value}, mode {state.mode_name}, via {s.connect}{signed}"
            )
            rate_hz = min(50.0, 10.0 * s.speed)
            for msgid in (
                MSG_ID_LOCAL_POSITION_NED,
                MSG_ID_GLOBAL_POSITION_INT,
                MSG_ID_ADSB_VEHICLE,
            ):
                with contextlib.suppress(CompanionError):
                    await link.set_message_interval(msgid, rate_hz)
            async with asyncio.timeout(s.autopilot_timeout_s):
                await link.wait_for_state(lambda st: st.position_ned is not None)
            sysids = self.mission.pursuers.sysid_list()
            start = self.mission.pursuers.starts[sysids.index(s.sysid)]
            await learn_local_frame(
                link, self.mission, start, timeout_s=s.origin_timeout_s, say=self._say
            )
            async with self.bus_factory(s, mqtt_log) as bus:
                self._say(f"peer bus {s.broker_url}")
                await self._with_bus(link, bus)

    async def _with_bus(self, link: MavlinkLink, bus: PeerBusBase) -> None:
        s, clock = self.settings, self.clock
        follower = WaypointFollower(
            self.mission.frame(),
            self.mission.map.altitude_m,
            fence_margin_cells=self.mission.map.fence_margin_cells(),
            pace=Pace.of_mission(self.mission),
        )
        async with SetpointStreamer(link, follower, speed=s.speed) as streamer:
            self.streamer = streamer
            sequencer = Sequencer(
                link,
                streamer,
                clock,
                s.speed,
                self.mission.map.altitude_m,
                self._say,
                ground_speed_mps=Pace.of_mission(self.mission).speed_mps,
            )
            try:
                engaged_mode = await sequencer.take_off()
                await self._track(link, bus, streamer, sequencer, engaged_mode)
            except asyncio.CancelledError:
                await sequencer.hold_now()  # Ctrl-C / SIGTERM: hold before the links close
                raise
            await sequencer.finish(
                mode_taken=self.flight.reason.startswith("mode taken away"),
                tick_wall_s=s.tick_wall_s,
            )

    async def _track(
        self,
        link: MavlinkLink,
        bus: PeerBusBase,
        streamer: SetpointStreamer,
        sequencer: Sequencer,
        engaged_mode: int,
    ) -> None:
        s, clock = self.settings, self.clock
        self.bus = bus
        trail = self.flight.trail = InputTrail(RecordingClock(clock.now))
        exchange = self.exchange = PeerExchange(
            bus, self.mission, self.mission.frame(), clock=trail.clock, speed=s.speed
        )
        events = LinkEventPump(exchange, self.flight, s.sysid, self._say)
        pursuer = self.pursuer = self._pursuer()
        loop = TrackingLoop(
            mission=self.mission,
            sysid=s.sysid,
            link=link,
            streamer=streamer,
            clock=clock,
            sequencer=sequencer,
            pursuer=pursuer,
            exchange=exchange,
            bus=bus,
            events=events,
            monitor=FailsafeMonitor(
                engaged_mode, link_loss_timeout_s=s.link_loss_timeout_s, speed=s.speed
            ),
            log=self.flight,
            tick_wall_s=s.tick_wall_s,
            say=self._say,
            stop=s.stop,
        )
        try:
            async with asyncio.TaskGroup() as tg:
                pumps = [
                    tg.create_task(events.run(link), name="link events"),
                    tg.create_task(trail.pump(bus, exchange), name="bus messages"),
                    tg.create_task(self.loop_lag.run(), name="loop lag"),
                ]
                try:
                    await loop.run()
                finally:
                    for task in pumps:
                        task.cancel()
        finally:
            pursuer.close()
        self._say(
            f"{self.flight.outcome.value} at step {self.flight.steps}"
            + (f" ({self.flight.reason})" if self.flight.reason else "")
        )

    def _pursuer(self) -> Pursuer:
        # The planning allowance is simulated time like everything else: at --speed K a tick
        # lasts tick_s / K wall seconds, so the wall-clock budget shrinks with it. Planning
        # compute is real time, whatever clock the flight runs on.
        budget_s = self.mission.planners.wall_budget_s / self.settings.speed
        planning = self.mission.with_overrides(planners={"wall_budget_s": budget_s})
        return Pursuer(
            planning,
            self.settings.sysid,
            clock=time.monotonic,
            capture_margin_cells=capture_margin_cells(self.mission),
            peer_captures=False,
        )

    def _write_world(self) -> None:
        """world.npz: the map as this tracker knew it (docs/run-folders.md)."""
        maps = build_maps(self.mission)
        belief = self.pursuer.belief.to_array() if self.pursuer is not None else maps.known
        np.savez_compressed(
            self.settings.out_dir / "world.npz",
            truth=belief,
            known=maps.known,
            sensed=belief & ~maps.known,
            area_kinds=np.array(maps.area_kinds),
        )

    def _local_frame(self) -> dict[str, object] | None:
        frame = self.link.local_frame if self.link is not None else None
        if frame is None or frame.source == "map":
            return None
        return {"north_m": frame.north_m, "east_m": frame.east_m, "source": frame.source}

    def _write_description(self) -> None:
        """The mission, the decision log, versions and key fingerprints (docs/run-folders.md)."""
        s, f = self.settings, self.flight
        write_run_description(
            s.out_dir,
            mission=s.mission,
            sysid=s.sysid,
            signing_key=s.signing_key,
            bus_auth=s.bus_auth,
            decisions_header=f.decision_header(
                capture_margin_cells=capture_margin_cells(s.mission),
                peer_captures=False,
                speed=s.speed,
            ),
            decisions=f.decisions,
            decision_times=f.decision_times,
            decision_inputs=f.trail.entries if f.trail is not None else (),
            mission_text=s.mission_text,
        )

    def _election_counters(self) -> dict[str, object]:
        goals = self.pursuer.goals if self.pursuer is not None else None
        return goals.counters() if isinstance(goals, GoalSelector) else {}

    def _write_result(self) -> Path:
        f, s, link = self.flight, self.settings, self.link
        result = f.result(
            options={
                "sysid": s.sysid,
                "speed": s.speed,
                "connect": s.connect,
                "broker": s.broker_url,
                "flavour": f.flavour,
                "local_frame": self._local_frame(),
                "reason": f.reason,
                "link_outages": f.link_outages,
                "reengagements": f.reengagements,
                "redecisions": f.redecisions,
                "blind_decisions": f.blind_decisions,
                "link_drops": dict(link.drops) if link is not None else {},
                "bus_drops": dict(self.bus.drops) if self.bus is not None else {},
                "peer_drops": self.exchange.drops() if self.exchange is not None else {},
                "setpoint_guard": self.streamer.guard_counts() if self.streamer is not None else {},
                "loop_lag": self.loop_lag.report(),
                "election": self._election_counters(),
            }
        )
        path = self.run_files()[2]
        path.write_text(result.to_json() + "\n", encoding="utf-8")
        return path
