"""``pursuers.strategy = "intercept"``: cooperative interception on the target's predicted track.

Each tick the tracker predicts the target's track from its sightings
(``companion.core.strategies.target_prediction``), computes for every tracker of the fleet the
earliest time it can meet the target on that track (geodesic arrival times on its belief,
``companion.core.strategies.arrival``), elects the tracker with the earliest meeting as the main
hunter, which flies to its meeting point, and sends the others to cut-off points ahead of that
meeting (``companion.core.strategies.fleet_plan``). When the prediction is poor (the target
turned or slowed) the track is the target's position alone, so every tracker chases the target
itself: pure pursuit.

The plan travels as the VTB-T assignment (``VtAssignment``: the same MQTT message and the same
trust rules as the paper's strategy): the main hunter publishes it, and a support flies its
slot from a fresh received assignment whose author it elected itself and whose slots keep the
trackers apart, else its own plan. The election follows ``companion.core.election``'s rules on
meeting times instead of distances: the incumbent keeps the role unless another tracker meets
the target more than ``MAIN_SWITCH_MARGIN_STEPS`` sooner, and when a fresh received assignment
names another main hunter the lower sysid of the two claims is the incumbent.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping

from companion.core.decision import GoalChoice, GoalNotes, VtSource
from companion.core.election import VT_ASSIGNMENT_MAX_AGE_STEPS, assignment_is_fresh
from companion.core.geometry import Point
from companion.core.grid import Cell, Grid, clamp_cell, find_free_cell
from companion.core.mission import Mission
from companion.core.observation import Observation
from companion.core.plausibility.assignments import (
    min_slot_separation_cells,
)
from companion.core.plausibility.obey_rule import ObeyRule
from companion.core.separation import BUFFER_CELLS, CONE_RATE, HORIZON_STEPS, SeparationGuard
from companion.core.strategies.arrival import ArrivalTimes
from companion.core.strategies.fleet_plan import (
    Meeting,
    arrival_times,
    best_meeting,
    cut_off_points,
    support_slots,
)
from companion.core.strategies.target_prediction import (
    PredictedTrack,
    Quality,
    TargetHistory,
    predict_track,
)
from companion.core.vtbt import VtAssignment

__all__ = [
    "APPROACH_CLEARANCE_SHARE",
    "MAIN_SWITCH_MARGIN_STEPS",
    "InterceptStrategy",
    "MeetingElection",
]

#: Cut-off points closer than this share of ``vt_spacing_cells`` to the main hunter's approach
#: are a last resort (``companion.core.strategies.fleet_plan.support_slots``).
APPROACH_CLEARANCE_SHARE = 0.8
#: The main hunter changes only when another tracker meets the target sooner by more than this.
MAIN_SWITCH_MARGIN_STEPS = 1.0


class MeetingElection:
    """One tracker's running election of the main hunter by predicted meeting time.

    Attributes:
        main: the main hunter elected last, None before the first election.
        term: the step of the election that made ``main`` the main hunter.
    """

    def __init__(self) -> None:
        self.main: int | None = None
        self.term = 0
        self._history: deque[tuple[int, int]] = deque(maxlen=VT_ASSIGNMENT_MAX_AGE_STEPS + 1)

    def elected_since(self, main: int, step: int) -> bool:
        """Whether this tracker elected ``main`` at an election held at ``step`` or later."""
        return any(s >= step and m == main for s, m in self._history)

    def elect(
        self, meeting_steps: Mapping[int, float], received: VtAssignment | None, step: int
    ) -> int:
        """Elect the main hunter from every tracker's meeting time and remember it."""
        earliest = min(sorted(meeting_steps), key=lambda s: meeting_steps[s])
        claims = {m for m in (self.main,) if m is not None and m in meeting_steps}
        fresh = received is not None and assignment_is_fresh(received, step)
        if fresh and received is not None and received.main in meeting_steps:
            claims.add(received.main)
        main = earliest
        if claims:
            incumbent = min(claims)
            margin = meeting_steps[incumbent] - meeting_steps[earliest]
            main = earliest if margin > MAIN_SWITCH_MARGIN_STEPS else incumbent
        if main != self.main:
            self.main = main
            self.term = step
        self._history.append((step, main))
        return main


class InterceptStrategy:
    """The interception goal source of one tracker.

    Args:
        mission: the validated mission (speeds, spacing, map size).
        sysid: this tracker's sysid.
        belief: the pursuer's belief grid (read only).

    Attributes:
        election: this tracker's main-hunter election.
        assignment_drops: received assignments a support did not obey, by reason (``stale``,
            ``no_slot``, ``not_elected_main``, ``slots_too_close``).
    """

    def __init__(self, mission: Mission, sysid: int, belief: Grid) -> None:
        self._sysid = sysid
        self._belief = belief
        self._speed_cells_per_step = (
            mission.pursuers.speed_ratio * mission.target.speed_cells_per_step
        )
        self._spacing_cells = float(mission.pursuers.vt_spacing_cells)
        self._min_separation_cells = min_slot_separation_cells(mission)
        self._reach_cells = mission.mission.capture_radius_cells
        # Where the separation guard starts making the later of two trackers in its order give
        # way: the separation, its buffer, and the growth of the peer's cone over its horizon.
        self._passing_cells = (
            SeparationGuard.for_mission(mission).separation_cells
            + BUFFER_CELLS
            + CONE_RATE * self._speed_cells_per_step * HORIZON_STEPS
        )
        self._history = TargetHistory()
        self.election = MeetingElection()
        self._obey = ObeyRule(sysid, belief, self._min_separation_cells)
        self.assignment_drops = self._obey.drops

    def choose_goal(self, observation: Observation) -> GoalChoice:
        """The goal, role and (for the main hunter) the published plan of this tick.

        Raises:
            ValueError: the observation has no target.
        """
        target = observation.target
        if target is None:
            raise ValueError("no target to select a goal for")
        self._history.record(observation.step - target.age_steps, target)
        track = predict_track(self._belief, target, self._history)
        own = observation.own
        positions: dict[int, Point] = {own.sysid: (own.x, own.y)}
        for peer in observation.peers:
            if peer.sysid != own.sysid:
                positions[peer.sysid] = (peer.x, peer.y)
        arrivals = {
            s: arrival_times(self._belief, p, self._speed_cells_per_step)
            for s, p in sorted(positions.items())
        }
        meetings = {s: best_meeting(a, track, self._reach_cells) for s, a in arrivals.items()}
        quality = str(track.quality)
        if len(positions) == 1:
            mine = meetings[own.sysid]
            notes = GoalNotes(lead_steps=mine.lead_steps, prediction=quality)
            return GoalChoice(goal=self._free_goal(mine.point), role="solo", notes=notes)

        received = observation.vt_assignment
        main = self.election.elect(
            {s: m.time_steps for s, m in meetings.items()}, received, observation.step
        )
        term = self.election.term
        notes = GoalNotes(main=main, term=term, prediction=quality)
        if main == own.sysid:
            mine = meetings[own.sysid]
            goal = self._free_goal(mine.point)
            plan = self._plan(track, meetings, arrivals, main, goal, term, observation.step)
            notes = GoalNotes(main=main, term=term, lead_steps=mine.lead_steps, prediction=quality)
            return GoalChoice(goal=goal, role="main", vt_assignment=plan, notes=notes)
        if track.quality is not Quality.GOOD:
            # Pure pursuit: the cut-off points of a poor prediction would be guesses.
            mine = meetings[own.sysid]
            cell = self._free_goal(mine.point)
            return GoalChoice(
                goal=cell,
                role="support",
                notes=GoalNotes(
                    main=main,
                    term=term,
                    lead_steps=mine.lead_steps,
                    vt_source=VtSource.OWN,
                    virtual_target=cell,
                    prediction=quality,
                ),
            )
        main_goal = self._free_goal(meetings[main].point)
        if received is not None and self._obey.obeys(
            received, observation.step, self.election.elected_since
        ):
            slot = received.targets[own.sysid]
            source, author = VtSource.RECEIVED, received.main
        else:
            plan = self._plan(track, meetings, arrivals, main, main_goal, term, observation.step)
            assert plan is not None
            slot = plan.targets[own.sysid]
            source, author = VtSource.OWN, None
        notes = GoalNotes(
            main=main,
            term=term,
            vt_source=source,
            vt_received_from=author,
            virtual_target=slot,
            prediction=quality,
        )
        return GoalChoice(goal=self._free_goal_cell(slot), role="support", notes=notes)

    def _plan(
        self,
        track: PredictedTrack,
        meetings: Mapping[int, Meeting],
        arrivals: Mapping[int, ArrivalTimes],
        main: int,
        main_goal: Cell,
        term: int,
        step: int,
    ) -> VtAssignment | None:
        """The fleet's plan with ``main`` as the main hunter; None when the prediction is poor
        (every tracker then chases the target itself and there is nothing to share)."""
        if track.quality is not Quality.GOOD:
            return None
        supports = sorted(s for s in meetings if s != main)
        candidates = cut_off_points(
            track, meetings[main].lead_steps, self._spacing_cells, len(supports)
        )
        slots = support_slots(
            self._belief,
            arrivals,
            supports,
            candidates,
            meetings,
            (arrivals[main].position, meetings[main].point),
            APPROACH_CLEARANCE_SHARE * self._spacing_cells,
            self._passing_cells,
        )
        targets: dict[int, Cell] = {main: main_goal}
        for sysid, (point, _k) in slots.items():
            targets[sysid] = self._free_goal(point)
        return VtAssignment(
            term=term, main=main, targets=dict(sorted(targets.items())), base=main_goal, step=step
        )

    def _free_goal(self, point: Point) -> Cell:
        return self._free_goal_cell((math.floor(point[0]), math.floor(point[1])))

    def _free_goal_cell(self, cell: Cell) -> Cell:
        """The free cell nearest to ``cell``; ``cell`` on the map when none is free."""
        found = find_free_cell(self._belief, cell)
        return found if found is not None else clamp_cell(self._belief, cell)
