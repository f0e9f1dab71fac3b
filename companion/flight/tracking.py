"""The tracking loop: one pursuit decision per step, guarded by the failsafe rules.

Each step of ``tick_s`` on the autopilot's clock (``companion/flight/steps.py``): ask the
``FailsafeMonitor`` what this tick is for (track, wait for the link, take OFFBOARD back, or end),
then run the same ``Pursuer.tick`` as the lockstep simulator on what the link and the peers
reported, hand its waypoints to the setpoint stream, record the step, publish to the peers and
check for the end of the chase. Between steps, a sighting in another cell or a new assignment
is decided on at once (``companion/flight/reaction.py``). A step that passed while the link was
down or the process was stalled is not replayed: the next decision is labelled with the step the
autopilot's clock is in.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from companion.adapters.bus_api import PeerBus
from companion.core.capture_judgement import DatedPosition, Verdict, judge_capture
from companion.core.decision import Decision
from companion.core.geometry import Point
from companion.core.mission import Mission
from companion.core.observation import Observation, VehicleObs
from companion.core.outcome import Outcome
from companion.core.path_following import from_where_it_sensed
from companion.core.pursuer import Pursuer
from companion.core.run_out import RunOut
from companion.core.separation import SeparationGuard
from companion.errors import LinkLost
from companion.flight.end_watch import EscapeWatch
from companion.flight.event_pump import LinkEventPump
from companion.flight.failsafe import (
    Action,
    FailsafeMonitor,
    VehicleView,
)
from companion.flight.fleet_hearing import FleetHearing
from companion.flight.fleet_steps import (
    behind_the_capture,
    relayed_capture_step,
)
from companion.flight.flight_log import FlightLog
from companion.flight.peer_exchange import PeerExchange
from companion.flight.ports import Clock, EventLink, Streamer
from companion.flight.reaction import DecisionInputs, Reaction, news_first
from companion.flight.sequence import Sequencer
from companion.flight.steps import StepClock
from companion.mavlink_facts import Flavour, FlightMode, custom_mode_for
from companion.protocol.vehicle_state import VehicleState

log = logging.getLogger(__name__)

#: A stall of this process (the setpoint stream held) this long, as a fraction of the peers'
#: freshness bound, means the peers may have counted it out and the bus was not read: its
#: view is stale until it has caught up.
STALL_OF_THE_FRESHNESS = 0.5
#: How long (ticks of wall time) a stalled tracker waits for the peers' news before deciding
#: anyway (alone, or every peer silent).
CATCH_UP_TICKS = 1.0

#: How long (ticks of wall time) a step waits for the autopilot's clock to reach it before the
#: failsafe rules run anyway: telemetry that stops is the link rules' business, not a hang.
STEP_WAIT_TICKS = 1.5


def vehicle_view(state: VehicleState) -> VehicleView:
    """The failsafe machine's view of a vehicle state."""
    known = state.flavour is not Flavour.UNKNOWN
    hold = custom_mode_for(state.flavour, FlightMode.HOLD) if known else None
    return VehicleView(
        link_alive=state.link_alive,
        armed=state.armed,
        custom_mode=state.custom_mode,
        mode_name=state.mode_name,
        in_failsafe_hold=hold is not None and state.custom_mode == hold,
        last_outage_end_s=state.last_outage_end_s,
        last_outage_s=state.last_outage_s,
    )


@dataclass
class TrackingLoop:
    """Runs the chase until it ends; the outcome lands in ``log``.

    Args:
        mission: the mission being flown.
        sysid: this tracker.
        link, streamer, clock: the vehicle, its setpoint stream, the flight's clock.
        sequencer: for taking OFFBOARD back.
        pursuer: the pursuit core.
        exchange: the peer exchange; ``bus`` the bus under it (for the end announcement).
        events: the link's events, already pumped into ``exchange`` and ``log``.
        monitor: the failsafe rules for this flight.
        log: what the flight records (tracks, counters, outcome).
        tick_wall_s: one tick in wall seconds (``tick_s / speed``).
        say: where progress lines go.
        stop: set by a signal handler; honoured at the next tick even if a cancel was lost.
    """

    mission: Mission
    sysid: int
    link: EventLink
    streamer: Streamer
    clock: Clock
    sequencer: Sequencer
    pursuer: Pursuer
    exchange: PeerExchange
    bus: PeerBus
    events: LinkEventPump
    monitor: FailsafeMonitor
    log: FlightLog
    tick_wall_s: float
    say: Callable[[str], None]
    stop: asyncio.Event | None = None
    reaction: Reaction = field(default_factory=Reaction)
    _stalls_seen_s: float = -math.inf
    _watching_stalls: bool = False
    _steps: StepClock | None = None
    hearing: FleetHearing = field(default_factory=FleetHearing)

    async def run(self) -> None:
        """Track until caught, escaped, timed out or aborted."""
        max_steps = self.mission.mission.max_steps
        escape = EscapeWatch(self.mission.map.width)
        self.say(f"tracking with {self.mission.pursuers.method}, tick {self.tick_wall_s:.3g} s")
        state = self.link.state
        self.monitor.begin(
            vehicle_view(state),
            self.streamer.recent_stalls,
            self.sequencer.engaged_at_s,
            climb_reengagements=self.sequencer.climb_reengagements,
        )
        self.log.reengagements = self.monitor.reengagements
        steps = self._steps = StepClock(self.mission.mission.tick_s, state.position_time_ms or 0)
        step = 0
        while True:
            if self.stop is not None and self.stop.is_set():
                raise asyncio.CancelledError  # the signal's cancel was swallowed: honour it
            await self._catch_up_after_a_stall()
            state = self.link.state
            if state.position_time_ms is not None:
                self._join_the_fleet(steps, state.position_time_ms)
                step = min(max_steps, steps.step_at(state.position_time_ms))
            verdict = self.monitor.assess(
                self.clock.now(),
                vehicle_view(state),
                self.streamer.recent_stalls,
                self.log.critical_text,
                self.events.failsafe_text,
            )
            for notice in verdict.notices:
                self.say(notice)
            if verdict.action in (Action.WAIT_FOR_LINK, Action.SETTLE):
                # Hold on: a radio link comes back more often than not, and an autopilot that
                # left OFFBOARD on its own says so within a heartbeat. Meanwhile nothing is
                # published, so peers soon count this tracker out and re-plan without it.
                self.streamer.hold()
                await self.clock.sleep(self.tick_wall_s)
                continue
            if verdict.action is Action.REENGAGE:
                if await self.sequencer.reengage(self.monitor.engaged_mode):
                    self.monitor.reengaged(self.clock.now(), announced=verdict.announced)
                    self.log.reengagements = self.monitor.reengagements
                    continue
                verdict = self.monitor.after_failed_reengage(
                    vehicle_view(self.link.state), self.log.critical_text
                )
            self.log.link_outages = self.monitor.link_outages
            if verdict.action is Action.ABORT:
                # Someone else has the vehicle, or it is down or unreachable: stop commanding.
                self.streamer.hold()
                self.log.collisions = int(verdict.collision)
                self.log.end(Outcome.ABORTED, step, verdict.reason, self._own(state))
                return
            announced = self.exchange.ended
            if announced is not None and not self._behind_the_capture(step):
                outcome, by = announced
                self.log.caught_by = by
                self.log.end(
                    Outcome(outcome),
                    step,
                    f"announced by UAV {by}",
                    self._own(state),
                    caught_step=relayed_capture_step(outcome, self.exchange.ended_step, step),
                )
                return
            if step >= max_steps:
                self.log.end(Outcome.TIMEOUT, step, "max_steps reached", self._own(state))
                return
            if state.position_ned is None:
                raise LinkLost("no position from the autopilot")
            decision, ended = self._decide(step, state, escape)
            await self._publish(state, decision)
            if ended is not None:
                await self._announce()
                return
            if await self._wait_for_step(steps, step + 1, escape) is not None:
                return

    async def _catch_up_after_a_stall(self) -> None:
        """After this process was stopped or starved long enough for the peers to count it
        out, read what they said meanwhile before deciding: a main hunter woken from a stall
        must see the newer main and its lease before it acts as main again.

        The setpoint stream's stalls say whether the event loop itself was held (a slow
        decision in the planner's thread is not: the bus is read meanwhile)."""
        if not self._watching_stalls:
            # before the first decision: the climb's stalls are the sequencer's business, and
            # step 0 is decided before anything else is read (the log starts at step 0)
            ends = [end for end, _ in self.streamer.recent_stalls]
            self._stalls_seen_s = max(ends, default=-math.inf)
            self._watching_stalls = True
            return
        await asyncio.sleep(0)  # the stream's first send after a stall records it
        stalls = self.streamer.recent_stalls
        new = [length for end, length in stalls if end > self._stalls_seen_s]
        self._stalls_seen_s = max((end for end, _ in stalls), default=self._stalls_seen_s)
        live_wall_s = (
            self.exchange.table.freshness.live_s * self.tick_wall_s / self.mission.mission.tick_s
        )
        held_s = max(new, default=0.0)
        if held_s < STALL_OF_THE_FRESHNESS * live_wall_s:
            return
        self.say(f"stalled {held_s:.1f} s: reading the peers' news before deciding")
        await self.exchange.caught_up(CATCH_UP_TICKS * self.tick_wall_s)

    def _behind_the_capture(self, step: int) -> bool:
        announced = self.exchange.ended
        outcome = announced[0] if announced is not None else None
        return behind_the_capture(outcome, self.exchange.ended_step, step)

    def _join_the_fleet(self, steps: StepClock, time_ms: int) -> None:
        joined_s = steps.join_fleet(time_ms, self.exchange.fleet_chase_s())
        if joined_s is not None:
            step = steps.step_at(time_ms)
            self.say(f"joined the fleet's chase clock at {joined_s:.2f} s (step {step})")

    def _decide(
        self, step: int, state: VehicleState, escape: EscapeWatch, *, redecision: bool = False
    ) -> tuple[Decision, Outcome | None]:
        """One pursuit decision for ``step``, and the outcome if the chase ended on it."""
        assert state.position_ned is not None
        own: Point = self.mission.frame().ned_to_point(state.position_ned)
        self.exchange.own_position(own[0], own[1])
        sensed, seen_free = self.events.take_sensed()
        observation = Observation(
            step=step,
            time_s=step * self.mission.mission.tick_s,
            own=VehicleObs(sysid=self.sysid, x=own[0], y=own[1]),
            target=self.exchange.target(),
            peers=self.exchange.peers(),
            sensed_cells=tuple(sorted(sensed)),
            reported_cells=self.exchange.take_obstacles(),
            free_cells=tuple(sorted(seen_free)),
            vt_assignment=self.exchange.assignment(step),
        )
        decision = self.pursuer.tick(observation)
        inputs = DecisionInputs.of(observation.target, observation.vt_assignment)
        if redecision:
            self.reaction.redecided(step, inputs)
        else:
            self.reaction.decided(step, inputs)
        # logged as the core made it (a replay re-runs the core), flown as the veto leaves it
        self.log.decided(observation, decision, state, self.exchange.table, self.clock.now())
        decision = self._vet_capture(step, decision, own, observation)
        target = observation.target
        blind = self._blind(step)
        # the same guard as the lockstep's, between the decision and the wire
        verdict = SeparationGuard.for_mission(self.mission).apply(
            self.sysid,
            own,
            decision.waypoints,
            self.exchange.neighbours(),
            None if target is None else (target.x, target.y),
            self.pursuer.known_free.corridor_clear,
            blind=blind,
        )
        waypoints = verdict.waypoints
        if waypoints:
            self.streamer.set_waypoints(
                from_where_it_sensed(own, waypoints),
                # yielding, at the fence, or with unchecked cells past the end: stop there
                stop_at_end=verdict.action != "clear"
                or RunOut.for_mission(self.mission).stops(
                    own, waypoints, self.pursuer.known_free.corridor_clear
                ),
            )
        self.log.record(step, own, decision, None if target is None else (target.x, target.y))
        if decision.caught:
            self.log.caught_by = (
                decision.caught_by if decision.caught_by is not None else self.sysid
            )
            self.log.end(Outcome.CAUGHT, step, "")
            return decision, Outcome.CAUGHT
        last = self.exchange.table.sighting
        if escape.escaped(
            None if last is None else last.x, self.exchange.fresh_sighting() is not None
        ):
            self.log.end(Outcome.ESCAPED, step, "")
            return decision, Outcome.ESCAPED
        if step % 10 == 0 and not redecision:
            tx, ty = self.log.last_target
            self.say(
                f"step {step}: {decision.role} via {decision.planner or '-'}, target "
                f"{tx:.1f},{ty:.1f}"
            )
        return decision, None

    def _blind(self, step: int) -> bool:
        """Whether the fleet is out of hearing (no majority): then the guard holds us."""
        blind, notice = self.hearing.assess(step, self.exchange.heard())
        if notice is not None:
            self.say(notice)
        self.log.blind_decisions = self.hearing.held_decisions
        return blind

    def _vet_capture(
        self, step: int, decision: Decision, own: Point, observation: Observation
    ) -> Decision:
        """The decision, or, if it declares a capture that a fresh same-instant view does not
        bear out, the same decision flying at the target instead (``core.capture_judgement``)."""
        target = observation.target
        if not decision.caught or target is None:
            return decision
        sighting = self.exchange.fresh_sighting()
        age_s = self.link.position_age_s()
        reason = "no dated view"
        if sighting is not None and age_s is not None:
            now_s = self.exchange.now_s()
            tick_s = self.mission.mission.tick_s
            judgement = judge_capture(
                DatedPosition(own[0], own[1], now_s - age_s * tick_s / self.tick_wall_s),
                DatedPosition(sighting.x, sighting.y, sighting.as_of_s, sighting.vx, sighting.vy),
                now_s,
                tick_s=tick_s,
                radius_cells=self.pursuer.capture_radius_cells,
                target_speed_cells_per_step=self.mission.target.speed_cells_per_step,
            )
            if judgement.verdict is Verdict.CAUGHT:
                return decision
            reason = judgement.reason
        self.say(f"step {step}: no capture yet ({reason})")
        return replace(decision, caught_by=None, waypoints=((target.x, target.y),))

    def _own(self, state: VehicleState) -> Point | None:
        if state.position_ned is None:
            return None
        return self.mission.frame().ned_to_point(state.position_ned)

    async def _publish(self, state: VehicleState, decision: Decision) -> None:
        assert state.position_ned is not None
        await self.exchange.publish(
            position_ned=state.position_ned,
            position_cells=self.mission.frame().ned_to_point(state.position_ned),
            velocity_ned=state.velocity_ned,
            decision=decision,
            step=self.log.steps,
            chase_s=self._chase_s_now(),
        )

    def _chase_s_now(self) -> float | None:
        """Our chase clock as the message leaves (the newest sample's autopilot time: the
        decision it follows may have taken a good part of the step)."""
        time_ms = self.link.state.position_time_ms
        if self._steps is None or time_ms is None:
            return None
        return max(0.0, self._steps.chase_s(time_ms))

    async def _announce(self) -> None:
        """Tell the peers the chase is over."""
        details: dict[str, int] = {"sysid": self.sysid, "step": self.log.steps}
        if self.log.caught_by is not None:
            details["by"] = self.log.caught_by
        await self.bus.publish_event(self.log.outcome.value, details)  # type: ignore[arg-type]

    async def _wait_for_step(
        self, steps: StepClock, step: int, escape: EscapeWatch
    ) -> Outcome | None:
        """Until the autopilot's clock reaches ``step`` (or a tick and a half of wall time),
        deciding again for the step before it whenever news calls for it
        (``companion/flight/reaction.py``); the outcome if the chase ended on such a decision."""
        boundary_ms = steps.boundary_ms(step)
        try:
            async with asyncio.timeout(STEP_WAIT_TICKS * self.tick_wall_s):
                while True:
                    boundary = self.link.wait_for_state(
                        lambda st: (
                            not st.link_alive
                            or (
                                st.position_time_ms is not None
                                and st.position_time_ms >= boundary_ms
                            )
                        )
                    )
                    if not await news_first(boundary, self.exchange.updated):
                        return None
                    self.exchange.updated.clear()
                    ended = await self._react(step - 1, escape)
                    if ended is not None:
                        return ended
        except TimeoutError:
            return None

    async def _react(self, step: int, escape: EscapeWatch) -> Outcome | None:
        """Decide again for ``step`` if what changed since its decision calls for it."""
        state = self.link.state
        if not state.link_alive or state.position_ned is None:
            return None  # the failsafe rules have the next word, at the step
        inputs = DecisionInputs.of(self.exchange.target(), self.exchange.assignment(step))
        if not self.reaction.worth_redeciding(step, inputs):
            return None
        decision, ended = self._decide(step, state, escape, redecision=True)
        self.log.redecisions = self.reaction.redecisions
        await self._publish(state, decision)
        if ended is not None:
            await self._announce()
        return ended
