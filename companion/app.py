"""The composition root of one companion process: one tracker, one autopilot, one bus session.

Flow (DESIGN §6): wait for the autopilot's heartbeat → ask for telemetry rates → stream the
current position for more than a second → OFFBOARD (PX4) or GUIDED (ArduPilot) → arm → climb to
the mission altitude (PX4 climbs to the offboard setpoint; ArduPilot gets NAV_TAKEOFF) → track:
every ``tick_s / speed`` wall seconds the same ``Pursuer.tick`` as the lockstep simulator runs on
what the link and the bus reported, and the setpoint streamer flies its waypoints → on caught,
escaped or timeout: hold, then land. If the flight mode is taken away (a pilot, a failsafe) the
companion stops commanding at once and reports it: it never fights the pilot.

This module is the only one that imports the core, the protocol and the adapters together.
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
import logging
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

from companion.adapters.mavlink_link import MavlinkLink
from companion.adapters.mqtt_bus import InboundMessage, MqttBus
from companion.adapters.setpoint_streamer import SetpointStreamer
from companion.core.decision import Decision, VtSource
from companion.core.geometry import GridFrame, LocalNED
from companion.core.grid import Cell
from companion.core.mission import Mission
from companion.core.observation import Observation, VehicleObs
from companion.core.peers import PeerTable, Sighting
from companion.core.pursuer import Pursuer
from companion.core.result import RunResult, UavResult, track_length_cells
from companion.core.vtbt import VtAssignment
from companion.errors import CompanionError, LinkLost
from companion.mavlink_facts import (
    MAV_SEVERITY_CRITICAL,
    Flavour,
    FlightMode,
    LandedState,
    custom_mode_for,
)
from companion.protocol.mavlink_session import LinkStatusChanged, StatusText
from companion.protocol.peer_wire import (
    EventKind,
    EventMsg,
    ObstaclesMsg,
    TargetMsg,
    UavStateMsg,
    UavStatusMsg,
    VtAssignmentMsg,
)
from companion.protocol.sensing import ObstacleScan, TargetSighting
from companion.protocol.setpoint import WaypointFollower
from companion.protocol.topics import TopicKind
from companion.protocol.vehicle_state import VehicleState, VelocityNED

log = logging.getLogger(__name__)

#: A live capture is declared this far inside the capture radius: it covers the error of the
#: position estimates (telemetry a message period old, the target extrapolated), so the world
#: has really seen the capture by the time the companion stops chasing.
CAPTURE_MARGIN_CELLS = 0.3
#: After an outage ends, a switch to Hold seen this soon (wall seconds) is taken for the
#: autopilot's offboard-loss failsafe, not a pilot, and OFFBOARD is asked for again.
REENGAGE_WINDOW_S = 3.0
#: A setpoint-stream stall this long (simulated seconds) may have tripped the vehicle's
#: offboard-loss timeout (PX4's COM_OF_LOSS_T, 1 s by default) and opens the same window.
STREAM_STALL_SIM_S = 0.5

#: MAVLink message ids whose rate the companion asks for.
LOCAL_POSITION_NED_ID = 32
GLOBAL_POSITION_INT_ID = 33
ADSB_VEHICLE_ID = 246


class Outcome(enum.Enum):
    """How a flight ended, as result.json reports it."""

    CAUGHT = "caught"
    ESCAPED = "escaped"
    TIMEOUT = "timeout"
    ABORTED = "aborted"


#: Documented exit codes of the ``companion`` command (README "Exit codes").
EXIT_CAUGHT = 0
EXIT_NOT_CAUGHT = 1
EXIT_CONFIG = 2
EXIT_NO_AUTOPILOT = 3
EXIT_NO_BROKER = 4
EXIT_ABORTED = 5
EXIT_INTERRUPTED = 130

EXIT_CODE_OF = {
    Outcome.CAUGHT: EXIT_CAUGHT,
    Outcome.ESCAPED: EXIT_NOT_CAUGHT,
    Outcome.TIMEOUT: EXIT_NOT_CAUGHT,
    Outcome.ABORTED: EXIT_ABORTED,
}


@dataclass(frozen=True)
class CompanionSettings:
    """Everything one companion process needs, validated by the CLI.

    Attributes:
        mission: the validated mission.
        sysid: the vehicle's MAVLink system id.
        connect: pymavlink-style connection URL to the autopilot.
        broker_url: ``mqtt://host:port`` of the peer broker.
        out_dir: the run folder for result.json, the tlog and the MQTT log.
        speed: simulation speed factor (1 for a real vehicle).
        username: broker user, if any.
        password: broker password, if any.
        autopilot_timeout_s: how long to wait for the first HEARTBEAT.
        broker_timeout_s: how long to wait for the first MQTT session.
        link_loss_timeout_s: how long a lost autopilot link may stay lost mid-chase before the
            flight is given up (wall seconds); the companion holds and waits meanwhile.
        progress: called with one line of text per progress report (the CLI prints it).
        signing_key: MAVLink 2 signing key for the autopilot link (None = unsigned).
        stop: set by the CLI's signal handler; the flight unwinds as if cancelled at the next
            tick even if a cancellation got lost.
    """

    mission: Mission
    sysid: int
    connect: str
    broker_url: str
    out_dir: Path
    speed: float = 1.0
    username: str | None = None
    password: str | None = None
    autopilot_timeout_s: float = 15.0
    broker_timeout_s: float = 10.0
    link_loss_timeout_s: float = 10.0
    progress: Callable[[str], None] | None = None
    stop: asyncio.Event | None = None
    signing_key: bytes | None = None


@dataclass
class FlightLog:
    """What the companion saw, tick by tick (the companion's part of result.json)."""

    track: list[tuple[float, float]] = field(default_factory=list)
    target_track: list[tuple[float, float]] = field(default_factory=list)
    planner_ticks: Counter[str] = field(default_factory=Counter)
    roles: Counter[str] = field(default_factory=Counter)
    outcome: Outcome = Outcome.ABORTED
    reason: str = ""
    caught_step: int | None = None
    caught_by: int | None = None
    final_distance_cells: float = math.inf
    steps: int = 0
    flavour: str = "unknown"
    #: ticks this tracker flew to a virtual target received from the main hunter over MQTT
    vt_followed_ticks: int = 0
    #: 1 if the autopilot went down reporting a collision (it stays down), else 0
    collisions: int = 0
    #: the last CRITICAL-or-worse STATUSTEXT, the autopilot's own word on why it went down
    critical_text: str | None = None
    #: autopilot link outages survived mid-chase (heartbeat silence over HEARTBEAT_OUTAGE_S)
    link_outages: int = 0
    #: times OFFBOARD was taken back after an outage made the vehicle fail safe into Hold
    reengagements: int = 0


class Companion:
    """One tracker's companion process (the flight, its tasks and its logs)."""

    def __init__(self, settings: CompanionSettings) -> None:
        self.settings = settings
        self.mission = settings.mission
        self.frame: GridFrame = settings.mission.frame()
        self.tick_wall_s = settings.mission.mission.tick_s / settings.speed
        # Live data (states, sightings) older than three ticks is useless for pursuit; never
        # under 0.5 s, so loopback jitter at high --speed does not drop fresh messages.
        self.live_s = max(0.5, 3 * self.tick_wall_s)
        self.flight = FlightLog()
        self.table = PeerTable(settings.sysid)
        self._own_sensed: set[Cell] = set()
        self._sensed_since_publish: set[Cell] = set()
        self._published_obstacles: set[Cell] = set()
        self._own_sighting: TargetSighting | None = None
        self._last_target: tuple[float, float] = (
            self.mission.target.start[0] + 0.5,
            self.mission.target.start[1] + 0.5,
        )
        self._seen_near_exit = False
        self._unseen_ticks = 0
        self.link: MavlinkLink | None = None
        self._link_down_since: float | None = None
        self._outage_heartbeat_s: float | None = None
        self._failsafe_window_until = -math.inf
        self._seen_stall: tuple[float, float] | None = None

    # -- reporting ----------------------------------------------------------------------------

    def _say(self, text: str) -> None:
        log.info("uav %d: %s", self.settings.sysid, text)
        if self.settings.progress is not None:
            self.settings.progress(text)

    def _now(self) -> float:
        return time.monotonic()

    # -- the flight ---------------------------------------------------------------------------

    async def run(self) -> FlightLog:
        """Fly the mission to its end; always writes result.json, even when interrupted.

        Raises:
            LinkTimeout: no autopilot heartbeat in time.
            BusError: no broker session in time.
        """
        s = self.settings
        s.out_dir.mkdir(parents=True, exist_ok=True)
        replaced = self._clear_previous_run()
        if replaced:
            self._say(f"run folder {s.out_dir} reused: replaced {', '.join(replaced)}")
        try:
            await self._fly()
        except asyncio.CancelledError:
            self.flight.outcome, self.flight.reason = Outcome.ABORTED, "interrupted"
            raise
        finally:
            self._write_result()
        return self.flight

    def run_files(self) -> tuple[Path, Path, Path]:
        """This tracker's files in the run folder: the tlog, the MQTT log and result.json."""
        out, sysid = self.settings.out_dir, self.settings.sysid
        return out / f"uav{sysid}.tlog", out / f"mqtt-uav{sysid}.jsonl", out / "result.json"

    def _clear_previous_run(self) -> list[str]:
        # The logs append (a link or bus re-entered within this run keeps its history), so a
        # reused folder would splice two runs into one tlog that no longer matches result.json.
        # One folder holds one run, as the mock's truth log and result.json always did.
        replaced = []
        for path in self.run_files():
            if path.exists():
                path.unlink()
                replaced.append(path.name)
        return replaced

    async def _fly(self) -> None:
        s = self.settings
        # The planning allowance is simulated time like everything else: at --speed K a tick
        # lasts tick_s / K wall seconds, so the wall-clock budget shrinks with it.
        budget_s = self.mission.planners.wall_budget_s / s.speed
        planning = self.mission.with_overrides(planners={"wall_budget_s": budget_s})
        pursuer = Pursuer(
            planning,
            s.sysid,
            clock=time.monotonic,
            capture_margin_cells=min(
                CAPTURE_MARGIN_CELLS, 0.5 * self.mission.mission.capture_radius_cells
            ),
            peer_captures=False,
        )
        tlog, mqtt_log, _ = self.run_files()
        async with MavlinkLink(
            s.connect, s.sysid, frame=self.frame, tlog_path=tlog, signing_key=s.signing_key
        ) as link:
            self.link = link
            state = await link.wait_heartbeat(s.autopilot_timeout_s)
            self.flight.flavour = state.flavour.value
            signed = ", signed" if s.signing_key is not None else ""
            self._say(
                f"autopilot {state.flavour.value}, mode {state.mode_name}, via {s.connect}{signed}"
            )
            rate_hz = min(50.0, 10.0 * s.speed)
            for msgid in (LOCAL_POSITION_NED_ID, GLOBAL_POSITION_INT_ID, ADSB_VEHICLE_ID):
                with contextlib.suppress(CompanionError):
                    await link.set_message_interval(msgid, rate_hz)
            async with asyncio.timeout(s.autopilot_timeout_s):
                await link.wait_for_state(lambda st: st.position_ned is not None)
            bus = MqttBus(
                s.broker_url,
                self.mission.mission.name,
                s.sysid,
                username=s.username,
                password=s.password,
                log_path=mqtt_log,
                stale_after_s=self._stale_bounds(),
            )
            async with bus:
                await bus.wait_connected(s.broker_timeout_s)
                self._say(f"peer bus {s.broker_url}")
                follower = WaypointFollower(self.frame, self.mission.map.altitude_m)
                async with SetpointStreamer(link, follower, speed=s.speed) as streamer:
                    try:
                        engaged_mode = await self._take_off(link, streamer)
                        await self._track(link, bus, streamer, pursuer, engaged_mode)
                    except asyncio.CancelledError:
                        # Ctrl-C / SIGTERM: hold where we are before the links close.
                        streamer.hold()
                        # best effort: a second signal or a silent autopilot must not stop
                        # the shutdown itself
                        with contextlib.suppress(
                            CompanionError, TimeoutError, asyncio.CancelledError
                        ):
                            async with asyncio.timeout(0.7):
                                await link.set_mode(FlightMode.HOLD)
                        raise
                    await self._finish(link, streamer)
        pursuer.close()

    def _stale_bounds(self) -> dict[TopicKind, float | None]:
        return {
            TopicKind.STATE: self.live_s,
            TopicKind.TARGET: self.live_s,
            TopicKind.VT_ASSIGNMENT: max(1.0, 5 * self.tick_wall_s),
            TopicKind.STATUS: None,
            TopicKind.OBSTACLES: None,
            TopicKind.EVENT: None,
        }

    async def _take_off(self, link: MavlinkLink, streamer: SetpointStreamer) -> int:
        """Stream, switch mode, arm and climb; returns the engaged custom_mode."""
        s = self.settings
        altitude_m = self.mission.map.altitude_m
        streamer.hold()
        # PX4 wants the setpoint stream running for more than 1 s (simulated) before OFFBOARD.
        await asyncio.sleep(1.3 / s.speed)
        flavour = link.state.flavour
        await link.set_mode(FlightMode.OFFBOARD)
        state = await link.wait_for_mode(FlightMode.OFFBOARD, timeout_s=max(3.0, 3.0 / s.speed))
        engaged = state.custom_mode
        await link.arm()
        if flavour is Flavour.ARDUPILOT:
            await link.takeoff(altitude_m)
        self._say(f"armed in {link.state.mode_name}, climbing to {altitude_m:g} m")
        climb_timeout_s = 4.0 + 3.0 * altitude_m / s.speed
        async with asyncio.timeout(climb_timeout_s):
            await link.wait_for_state(
                lambda st: (
                    st.position_ned is not None and -st.position_ned.down_m >= 0.9 * altitude_m
                )
            )
        return engaged

    async def _track(
        self,
        link: MavlinkLink,
        bus: MqttBus,
        streamer: SetpointStreamer,
        pursuer: Pursuer,
        engaged_mode: int,
    ) -> None:
        async with asyncio.TaskGroup() as tg:
            pumps = [
                tg.create_task(self._pump_link(link), name="link events"),
                tg.create_task(self._pump_bus(bus), name="bus messages"),
            ]
            try:
                await self._tick_loop(link, bus, streamer, pursuer, engaged_mode)
            finally:
                for task in pumps:
                    task.cancel()

    async def _tick_loop(
        self,
        link: MavlinkLink,
        bus: MqttBus,
        streamer: SetpointStreamer,
        pursuer: Pursuer,
        engaged_mode: int,
    ) -> None:
        mission = self.mission
        max_steps = mission.mission.max_steps
        loop = asyncio.get_running_loop()
        next_tick = loop.time()
        self._say(f"tracking with {mission.pursuers.method}, tick {self.tick_wall_s:.3g} s")
        self._outage_heartbeat_s = link.state.last_outage_end_s  # earlier ones are not ours
        self._seen_stall = streamer.last_stall
        for step in range(max_steps + 1):
            if self.settings.stop is not None and self.settings.stop.is_set():
                raise asyncio.CancelledError  # the signal's cancel was swallowed: honour it
            state = link.state
            if not state.link_alive:
                # Hold on: a radio link comes back more often than not. Meanwhile nothing is
                # published, so peers soon count this tracker out and re-plan without it.
                now = loop.time()
                if self._link_down_since is None:
                    self._link_down_since = now
                    streamer.hold()
                    self._say(
                        f"autopilot link lost: holding, waiting up to "
                        f"{self.settings.link_loss_timeout_s:g} s for it"
                    )
                elif now - self._link_down_since > self.settings.link_loss_timeout_s:
                    return self._end(Outcome.ABORTED, step, "autopilot link lost")
                next_tick = now + self.tick_wall_s
                await asyncio.sleep(self.tick_wall_s)
                continue
            self._link_down_since = None
            if (
                state.last_outage_end_s is not None
                and state.last_outage_end_s != self._outage_heartbeat_s
            ):
                # A heartbeat after a silence (the vehicle's failsafe may have fired): the
                # outage has just ended, whether the link or this process was stalled.
                self._outage_heartbeat_s = state.last_outage_end_s
                self._failsafe_window_until = loop.time() + REENGAGE_WINDOW_S
                self.flight.link_outages += 1
                self._say(f"autopilot link back after {state.last_outage_s:.1f} s")
            stall = streamer.last_stall
            if stall is not None and stall != self._seen_stall:
                # Our own stall (a loaded or paused machine) starves the vehicle just as an
                # outage does; at --speed K a wall stall is K times longer for the autopilot.
                self._seen_stall = stall
                if stall[1] * self.settings.speed >= STREAM_STALL_SIM_S:
                    self._failsafe_window_until = max(
                        self._failsafe_window_until, stall[0] + REENGAGE_WINDOW_S
                    )
                    self._say(f"setpoint stream stalled for {stall[1]:.2f} s")
            if (
                state.custom_mode != engaged_mode
                and state.armed
                and self._failsafe_after_outage(state, loop.time())
                and await self._reengage(link, streamer, engaged_mode)
            ):
                next_tick = loop.time()
                continue
            if not state.armed:
                # Disarmed in flight: a crash, a kill switch, a failure. Nothing left to fly,
                # and nothing to land: stop commanding and say what the autopilot said.
                streamer.hold()
                text = self.flight.critical_text
                if text is not None and "collision" in text.lower():
                    self.flight.collisions = 1
                why = f" ({text})" if text else ""
                return self._end(Outcome.ABORTED, step, f"vehicle disarmed in flight{why}")
            if state.custom_mode != engaged_mode:
                # Someone else (a pilot, a failsafe) has the vehicle now: stop commanding.
                streamer.hold()
                return self._end(Outcome.ABORTED, step, f"mode taken away ({state.mode_name})")
            if self.table.ended is not None:
                outcome, by = self.table.ended
                self.flight.caught_by = by
                return self._end(Outcome(outcome), step, f"announced by UAV {by}")
            if step == max_steps:
                return self._end(Outcome.TIMEOUT, step, "max_steps reached")
            if state.position_ned is None:
                raise LinkLost("no position from the autopilot")
            x, y = self.frame.ned_to_point(state.position_ned)
            decision = pursuer.tick(self._observation(step, x, y))
            if decision.waypoints:
                streamer.set_waypoints(decision.waypoints)
            self._record(step, x, y, decision)
            await self._publish(bus, state.position_ned, (x, y), state.velocity_ned, decision)
            ended = self._check_end(step, decision)
            if ended is not None:
                await bus.publish_event(
                    cast(EventKind, ended.value),
                    {"sysid": self.settings.sysid, "step": step + 1}
                    | ({} if self.flight.caught_by is None else {"by": self.flight.caught_by}),
                )
                return self._end(ended, step + 1, "")
            if step % 10 == 0:
                self._say(
                    f"step {step}: {decision.role} via {decision.planner or '-'}, target "
                    f"{self.flight.target_track[-1][0]:.1f},{self.flight.target_track[-1][1]:.1f}"
                )
            next_tick += self.tick_wall_s
            await asyncio.sleep(max(0.0, next_tick - loop.time()))
        return None

    def _failsafe_after_outage(self, state: VehicleState, now: float) -> bool:
        """Whether a mode change looks like the autopilot's offboard-loss failsafe.

        Only a switch to Hold, seen within ``REENGAGE_WINDOW_S`` of the end of an outage long
        enough for the setpoint stream to have timed out, counts; any other change is someone
        else's (a pilot, another failsafe) and is left alone.
        """
        if now > self._failsafe_window_until:
            return False
        if state.flavour not in (Flavour.PX4, Flavour.ARDUPILOT):
            return False
        return state.custom_mode == custom_mode_for(state.flavour, FlightMode.HOLD)

    async def _reengage(
        self, link: MavlinkLink, streamer: SetpointStreamer, engaged_mode: int
    ) -> bool:
        """Take OFFBOARD back after an outage: hold, prove the stream for > 1 s, switch."""
        s = self.settings
        self._say(f"vehicle in {link.state.mode_name} after the outage: taking OFFBOARD back")
        streamer.hold()
        await asyncio.sleep(1.3 / s.speed)  # PX4's proof of life, counted from the link's return
        try:
            await link.set_mode(FlightMode.OFFBOARD)
            state = await link.wait_for_mode(FlightMode.OFFBOARD, timeout_s=max(3.0, 3.0 / s.speed))
        except (CompanionError, TimeoutError) as exc:
            self._say(f"could not take OFFBOARD back: {exc}")
            return False
        if state.custom_mode != engaged_mode:
            return False
        self.flight.reengagements += 1
        self._failsafe_window_until = -math.inf
        self._say("OFFBOARD again: tracking")
        return True

    def _end(self, outcome: Outcome, steps: int, reason: str) -> None:
        self.flight.outcome = outcome
        self.flight.steps = steps
        self.flight.reason = reason
        if outcome is Outcome.CAUGHT and self.flight.caught_step is None:
            self.flight.caught_step = steps
        self._say(f"{outcome.value} at step {steps}{f' ({reason})' if reason else ''}")

    def _observation(self, step: int, x: float, y: float) -> Observation:
        now = self._now()
        live_s = self.live_s
        sensed = self._own_sensed | set(self.table.take_obstacles())
        self._own_sensed = set()
        return Observation(
            step=step,
            time_s=step * self.mission.mission.tick_s,
            own=VehicleObs(sysid=self.settings.sysid, x=x, y=y),
            target=self.table.target(now, live_s, self.tick_wall_s),
            peers=self.table.live_peers(now, live_s, self.tick_wall_s),
            sensed_cells=tuple(sorted(sensed)),
            vt_assignment=self.table.fresh_assignment(now, 2 * live_s, step),
        )

    def _record(self, step: int, x: float, y: float, decision: Decision) -> None:
        sighting = self.table.target(self._now(), self.live_s, self.tick_wall_s)
        if sighting is not None:
            self._last_target = (sighting.x, sighting.y)
        self.flight.track.append((x, y))
        self.flight.target_track.append(self._last_target)
        if decision.planner:
            self.flight.planner_ticks[decision.planner] += 1
        self.flight.roles[decision.role] += 1
        if decision.goal_notes.vt_source is VtSource.RECEIVED:
            self.flight.vt_followed_ticks += 1
        self.flight.steps = step + 1
        tx, ty = self._last_target
        self.flight.final_distance_cells = math.hypot(tx - x, ty - y)

    def _check_end(self, step: int, decision: Decision) -> Outcome | None:
        if decision.caught:
            by = decision.caught_by
            self.flight.caught_by = int(by) if by is not None else self.settings.sysid
            self.flight.caught_step = step + 1
            self.flight.final_distance_cells = 0.0
            return Outcome.CAUGHT
        # Escaped: the target was last seen at the map's exit edge (or off it) and is gone.
        target = self.table.sighting
        width = self.mission.map.width
        if target is not None and target.x >= width - 1.5:
            self._seen_near_exit = True
        fresh = self.table.sighting is not None and (
            self._now() - self.table.sighting.received_s <= self.live_s
        )
        self._unseen_ticks = 0 if fresh else self._unseen_ticks + 1
        if self._seen_near_exit and self._unseen_ticks >= 3:
            return Outcome.ESCAPED
        return None

    async def _publish(
        self,
        bus: MqttBus,
        position_ned: LocalNED,
        cells: tuple[float, float],
        velocity: VelocityNED | None,
        decision: Decision,
    ) -> None:
        await bus.publish_state(
            position_ned=position_ned,
            position_cells=cells,
            velocity_ned=velocity or VelocityNED(0.0, 0.0, 0.0),
            role=decision.role,
            planner=decision.planner or "-",
            status="tracking",
        )
        sighting = self._own_sighting
        if sighting is not None:
            self._own_sighting = None
            await bus.publish_target(
                cell=sighting.cell,
                position_ned=sighting.position_ned,
                velocity_ned=sighting.velocity_ned,
                source_sysid=self.settings.sysid,
                age_s=max(0.0, self._now() - sighting.time_s),
            )
        new_cells = sorted(self._pending_publish())
        if new_cells:
            await bus.publish_obstacles(new_cells)
        assignment = decision.vt_assignment
        if assignment is not None and assignment.main == self.settings.sysid:
            await bus.publish_assignment(
                term=assignment.term, main_sysid=assignment.main, targets=dict(assignment.targets)
            )

    def _pending_publish(self) -> set[Cell]:
        fresh = self._sensed_since_publish - self._published_obstacles
        self._published_obstacles |= fresh
        self._sensed_since_publish = set()
        return fresh

    async def _finish(self, link: MavlinkLink, streamer: SetpointStreamer) -> None:
        """Hold, then land, unless someone else has the vehicle."""
        streamer.hold()
        if (
            self.flight.reason.startswith("mode taken away")
            or not link.state.link_alive
            or not link.state.armed
        ):
            return
        await asyncio.sleep(min(1.0, 2 * self.tick_wall_s))
        try:
            await link.land()
            self._say("landing")
            async with asyncio.timeout(
                5.0 + 3.0 * self.mission.map.altitude_m / self.settings.speed
            ):
                await link.wait_for_state(
                    lambda st: st.landed_state is LandedState.ON_GROUND or not st.link_alive
                )
        except (CompanionError, TimeoutError) as exc:
            self._say(f"landing not confirmed: {exc}")

    # -- inbound ------------------------------------------------------------------------------

    async def _pump_link(self, link: MavlinkLink) -> None:
        async for event in link.events():
            if isinstance(event, ObstacleScan):
                self._own_sensed |= event.cells
                self._sensed_since_publish |= event.cells
            elif isinstance(event, TargetSighting):
                self._own_sighting = event
                self.table.update_sighting(self._sighting(event.position_cells, event.velocity_ned))
            elif isinstance(event, LinkStatusChanged):
                self._say(f"autopilot link {'up' if event.alive else 'lost'}")
            elif isinstance(event, StatusText):
                log.info("uav %d autopilot: %s", self.settings.sysid, event.text)
                if event.severity <= MAV_SEVERITY_CRITICAL:
                    self.flight.critical_text = event.text
                    self._say(f"autopilot: {event.text}")

    def _cells_per_step(self, velocity: VelocityNED) -> tuple[float, float]:
        # MAVLink velocities are m/s of simulated time; the core wants cells per step.
        scale = self.mission.mission.tick_s / self.mission.map.cell_m
        return (velocity.east_m_s * scale, velocity.north_m_s * scale)

    @staticmethod
    def _transit_s(inbound: InboundMessage) -> float:
        # The bus's age does not trust the sender's clock (drones without NTP disagree by
        # seconds); capped, so one odd delivery cannot age data without bound.
        return min(5.0, max(0.0, inbound.age_s))

    def _sighting(
        self,
        cells: tuple[float, float],
        velocity: VelocityNED | None,
        source: int | None = None,
        age_s: float = 0.0,
    ) -> Sighting:
        vx = vy = None
        if velocity is not None:
            vx, vy = self._cells_per_step(velocity)
        return Sighting(
            x=cells[0],
            y=cells[1],
            vx=vx,
            vy=vy,
            source_sysid=self.settings.sysid if source is None else source,
            received_s=self._now() - age_s,
        )

    async def _pump_bus(self, bus: MqttBus) -> None:
        async for inbound in bus.messages():
            self._on_message(inbound)

    def _on_message(self, inbound: InboundMessage) -> None:
        m = inbound.message
        now = self._now()
        if isinstance(m, UavStateMsg):
            v = self._cells_per_step(m.velocity_ned.to_core())
            x, y = m.position_cells
            self.table.update_state(m.sysid, x, y, m.role, now - self._transit_s(inbound), v)
        elif isinstance(m, UavStatusMsg):
            if m.status == "offline":
                self.table.set_offline(m.sysid)
        elif isinstance(m, TargetMsg):
            point = self.frame.ned_to_point(m.position_ned.to_core())
            velocity = m.velocity_ned.to_core() if m.velocity_ned is not None else None
            # A relayed sighting is as old as the peer says plus its time in transit: dated so,
            # it never displaces a newer sighting of our own.
            age_s = m.age_s + self._transit_s(inbound)
            self.table.update_sighting(
                self._sighting(point, velocity, source=m.source_sysid, age_s=age_s)
            )
        elif isinstance(m, VtAssignmentMsg):
            targets = {int(s): (c[0], c[1]) for s, c in m.targets.items()}
            self.table.update_assignment(
                VtAssignment(term=m.term, main=m.main_sysid, targets=targets), now
            )
        elif isinstance(m, ObstaclesMsg):
            self.table.add_obstacles([(c[0], c[1]) for c in m.cells])
        elif isinstance(m, EventMsg) and m.event in ("caught", "escaped", "aborted"):
            by = m.details.get("by", m.sysid)
            self.table.mark_ended(m.event, int(by) if isinstance(by, int | float) else m.sysid)

    # -- result -------------------------------------------------------------------------------

    def _write_result(self) -> Path:
        f = self.flight
        m = self.mission
        speed = m.pursuers.speed_ratio * m.target.speed_cells_per_step
        track = f.track or [(m.pursuers.starts[0][0] + 0.5, m.pursuers.starts[0][1] + 0.5)]
        target_track = f.target_track or [self._last_target]
        uav = UavResult(
            track=[(round(x, 4), round(y, 4)) for x, y in track],
            speed_cells_per_step=speed,
            path_length_cells=round(track_length_cells(track), 4),
            planner_ticks=dict(sorted(f.planner_ticks.items())),
            collisions=f.collisions,
            roles=dict(sorted(f.roles.items())),
        )
        link = self.link
        result = RunResult(
            mission=m.mission.name,
            mode="live",
            method=m.pursuers.method,
            vtbt=m.pursuers.vtbt,
            seed=m.mission.seed,
            outcome=f.outcome.value,  # type: ignore[arg-type]  # pydantic validates the value
            steps=f.steps,
            caught_step=f.caught_step if f.outcome is Outcome.CAUGHT else None,
            caught_by=f.caught_by if f.outcome is Outcome.CAUGHT else None,
            final_distance_cells=round(
                0.0 if f.outcome is Outcome.CAUGHT else min(f.final_distance_cells, 1e9), 4
            ),
            tick_s=m.mission.tick_s,
            capture_radius_cells=m.mission.capture_radius_cells,
            target_speed_cells_per_step=m.target.speed_cells_per_step,
            target_track=[(round(x, 4), round(y, 4)) for x, y in target_track],
            uavs={str(self.settings.sysid): uav},
            options={
                "sysid": self.settings.sysid,
                "speed": self.settings.speed,
                "connect": self.settings.connect,
                "broker": self.settings.broker_url,
                "flavour": f.flavour,
                "reason": f.reason,
                "vt_followed_ticks": f.vt_followed_ticks,
                "link_outages": f.link_outages,
                "reengagements": f.reengagements,
                "link_drops": dict(link.drops) if link is not None else {},
            },
        )
        path = self.run_files()[2]
        path.write_text(result.to_json() + "\n", encoding="utf-8")
        return path
