"""What one flight recorded: the steps it saw (through the shared ``RunRecorder``), its counters
and how it ended."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from companion.core.decision import Decision, VtSource
from companion.core.decision_log import header, tick_record
from companion.core.geometry import Point
from companion.core.mission import Mission
from companion.core.observation import Observation
from companion.core.outcome import Outcome
from companion.core.peers import PeerTable
from companion.core.recorder import RunRecorder
from companion.core.result import RunResult
from companion.flight.input_trail import InputTrail
from companion.protocol.vehicle_state import VehicleState


@dataclass
class FlightLog:
    """The companion's own account of its flight (its result.json).

    Steps are recorded once each, on the autopilot's clock (``companion/flight/steps.py``): a
    step the loop saw twice keeps its first decision, one it never saw holds the positions of
    the step before (see docs/run-folders.md).

    Attributes:
        recorder: tracks, planner and role counts, the end.
        last_target: the target as last seen (cells); the mission's start until then.
        outcome, reason: how and why the flight ended.
        caught_by: who caught the target, if it was caught.
        flavour: the autopilot's flavour.
        collisions: 1 if the autopilot went down reporting a collision (it stays down), else 0.
        critical_text: the last CRITICAL-or-worse STATUSTEXT, the autopilot's own word.
        link_outages: autopilot link outages survived mid-chase.
        reengagements: times OFFBOARD was taken back after an offboard-loss Hold.
        redecisions: decisions made between steps on news (``companion/flight/reaction.py``).
        blind_decisions: decisions held because the fleet was not heard (no majority).
        decisions: every pursuer tick, in order (``decisions.jsonl``, see
            ``companion.core.decision_log``); ``decision_times`` the flight clock of each.
        trail: the input trail behind the decisions (``companion.flight.input_trail``), when
            the flight keeps one.
    """

    mission: Mission
    sysid: int
    recorder: RunRecorder = field(init=False)
    last_target: Point = field(init=False)
    last_own: Point | None = None
    outcome: Outcome = Outcome.ABORTED
    reason: str = ""
    caught_by: int | None = None
    flavour: str = "unknown"
    collisions: int = 0
    critical_text: str | None = None
    link_outages: int = 0
    reengagements: int = 0
    redecisions: int = 0
    blind_decisions: int = 0
    decisions: list[dict[str, Any]] = field(default_factory=list)
    decision_times: list[dict[str, Any]] = field(default_factory=list)
    trail: InputTrail | None = None
    _ended: bool = False

    def __post_init__(self) -> None:
        self.recorder = RunRecorder(self.mission, [self.sysid], mode="live")
        tx, ty = self.mission.target.start
        self.last_target = (tx + 0.5, ty + 0.5)

    @property
    def steps(self) -> int:
        """The last step recorded (0 before any)."""
        return max(0, self.recorder.steps)

    @property
    def caught_step(self) -> int | None:
        """The step the capture held at, if caught."""
        return self.recorder.caught_step

    def record(self, step: int, own: Point, decision: Decision, target: Point | None) -> None:
        """One decided step: where we were, where the target was seen, what ran."""
        if target is not None:
            self.last_target = target
        self.last_own = own
        if step <= self.recorder.steps:
            return  # the autopilot's clock has not moved on: this step is on record already
        self.recorder.record_step(step, self.last_target, {self.sysid: own})
        self.recorder.record_decision(
            self.sysid,
            planner=decision.planner,
            role=decision.role,
            followed_vt=decision.goal_notes.vt_source is VtSource.RECEIVED,
        )

    def decided(
        self,
        observation: Observation,
        decision: Decision,
        state: VehicleState,
        table: PeerTable,
        clock_s: float,
    ) -> None:
        """One pursuer tick for the decision log: its observation and decision, and the inputs
        behind them (the telemetry sample, the sighting and the peer reports the table held)."""
        sighting = table.sighting
        inputs = {
            "position_time_ms": state.position_time_ms,
            "sighting": None
            if sighting is None
            else {"source": sighting.source_sysid, "as_of_s": sighting.as_of_s},
            "peers": [
                {"sysid": p.sysid, "step": p.step, "as_of_s": p.as_of_s}
                for _, p in sorted(table.peers.items())
            ],
            "assignment_as_of_s": table.assignment_as_of_s,
        }
        if self.trail is not None:
            inputs.update(self.trail.observation())
        self.decisions.append(
            tick_record(
                tick=len(self.decisions),
                observation=observation,
                decision=decision,
                frame=self.mission.frame(),
                altitude_m=self.mission.map.altitude_m,
                inputs=inputs,
            )
        )
        self.decision_times.append(
            {"tick": len(self.decision_times), "step": observation.step, "clock_s": clock_s}
        )

    def heard(self, event: object) -> None:
        """A link event the flight has taken in (for the input trail)."""
        if self.trail is not None:
            self.trail.link_event(event)

    def decision_header(
        self, *, capture_margin_cells: float, peer_captures: bool, speed: float
    ) -> dict[str, Any]:
        """The first line of ``decisions.jsonl``: the mission and how the pursuer was built."""
        m = self.mission
        return header(
            sysid=self.sysid,
            mission_name=m.mission.name,
            method=m.pursuers.method,
            tick_s=m.mission.tick_s,
            planners=m.planners.model_dump(mode="json"),
            pursuer={"capture_margin_cells": capture_margin_cells, "peer_captures": peer_captures},
            speed=speed,
        )

    def end(
        self,
        outcome: Outcome,
        step: int,
        reason: str,
        own: Point | None = None,
        *,
        caught_step: int | None = None,
    ) -> None:
        """The flight is over at ``step`` (recorded now with ``own`` if not decided on); a
        capture at ``caught_step`` if a peer caught the target earlier than we heard it."""
        if self._ended:
            return
        self._ended = True
        self.outcome, self.reason = outcome, reason
        position = own or self.last_own
        if step > self.recorder.steps and position is not None:
            self.recorder.record_step(step, self.last_target, {self.sysid: position})
        if self.recorder.steps < 0:
            return  # never tracked: nothing to finish, result.json says so
        caught_by = (self.caught_by or self.sysid) if outcome is Outcome.CAUGHT else None
        self.recorder.finish(outcome, caught_by=caught_by, caught_step=caught_step)

    def final_distance_cells(self) -> float:
        """Own distance to the target at the end (0 when caught)."""
        if self.outcome is Outcome.CAUGHT:
            return 0.0
        if self.last_own is None:
            return math.inf
        return math.hypot(
            self.last_target[0] - self.last_own[0], self.last_target[1] - self.last_own[1]
        )

    def result(self, options: dict[str, object]) -> RunResult:
        """The result.json of this flight (also when it never got to track)."""
        if self.recorder.steps < 0:
            start = self.mission.pursuers.starts[
                self.mission.pursuers.sysid_list().index(self.sysid)
            ]
            self.recorder.record_step(
                0, self.last_target, {self.sysid: (start[0] + 0.5, start[1] + 0.5)}
            )
        if self.recorder.outcome is None:
            caught_by = (self.caught_by or self.sysid) if self.outcome is Outcome.CAUGHT else None
            self.recorder.finish(self.outcome, caught_by=caught_by)
        for _ in range(self.collisions - sum(self.recorder.collisions.values())):
            self.recorder.record_collision(self.sysid)
        return self.recorder.build(options=options)
