"""Where this tick plans to: the target itself, an intercept point, or a VTB-T virtual target.

``GoalSelector`` implements the tree's ``GoalSource``: the get-target-position action asks it
once per tick. Alone (VTB-T off, or no peer known) a tracker aims at the target; with VTB-T the
trackers elect a main hunter, which aims at the target, and the others fly to virtual targets
placed around it (``companion.core.vtbt``), preferring the main hunter's published assignment
while it is fresh. A received assignment is obeyed only when its author is the main hunter this
tracker elected itself, it is not from an older term than one already obeyed (a follower never
acts on two terms at once) and it keeps the trackers apart
(``companion.core.plausibility.assignments``); anything else is counted and our own is flown.
The main hunter holds the role on a lease (``companion.core.lease``): one that has heard no peer
within ``pursuers.leader_lease_s`` steps down and chases alone (role ``solo``).
With ``prediction`` the aim leads the target to where it can be met.
"""

from __future__ import annotations

import math
from dataclasses import replace

from companion.core.decision import GoalChoice, GoalNotes, VtSource
from companion.core.election import MainHunterElection
from companion.core.geometry import Point
from companion.core.grid import Cell, Grid, clamp_cell, find_free_cell
from companion.core.lease import LeaderLease
from companion.core.mission import Mission
from companion.core.observation import Observation, TargetObs
from companion.core.plausibility.assignments import (
    min_slot_separation_cells,
)
from companion.core.plausibility.obey_rule import OLDER_TERM, ObeyRule
from companion.core.vtbt import intercept_point, virtual_targets

__all__ = ["OLDER_TERM", "GoalSelector"]


class GoalSelector:
    """The goal and role decision of one tracker.

    Args:
        mission: the validated mission (VTB-T, prediction and speed settings, map size).
        sysid: this tracker's sysid.
        belief: the pursuer's belief grid; goals are moved onto its free cells.

    Attributes:
        election: this tracker's main-hunter election.
        lease: the main hunter's lease, renewed by the peers heard.
        assignment_drops: received assignments a support tracker did not obey, by reason
            (``stale``, ``older_term``, ``no_slot``, ``not_elected_main``, ``slots_too_close``).
    """

    def __init__(self, mission: Mission, sysid: int, belief: Grid) -> None:
        self._pursuers = mission.pursuers
        self._sysid = sysid
        self._belief = belief
        self._width, self._height = mission.map.width, mission.map.height
        self._speed_cells_per_step = (
            mission.pursuers.speed_ratio * mission.target.speed_cells_per_step
        )
        self._min_separation_cells = min_slot_separation_cells(mission)
        self.election = MainHunterElection()
        self.lease = LeaderLease.of_seconds(mission.pursuers.leader_lease_s, mission.mission.tick_s)
        self._obey = ObeyRule(sysid, belief, self._min_separation_cells)
        self.assignment_drops = self._obey.drops

    def choose_goal(self, observation: Observation) -> GoalChoice:
        """The goal, role and (for the main hunter) the VTB-T assignment of this tick.

        Raises:
            ValueError: the observation has no target.
        """
        target = observation.target
        if target is None:  # the tree checks first; this keeps the contract total
            raise ValueError("no target to select a goal for")
        own = observation.own
        positions: dict[int, Point] = {own.sysid: (own.x, own.y)}
        for peer in observation.peers:
            if peer.sysid != own.sysid:
                positions[peer.sysid] = (peer.x, peer.y)

        step = observation.step
        self.lease.hear(step, (peer.age_steps for peer in observation.peers))
        if not self._pursuers.vtbt or len(positions) == 1:
            if self.election.main == own.sysid and not self.lease.holds(step):
                self._step_down()
            return self._solo(target, own.x, own.y)

        election = self.election
        main = election.elect(
            positions, (target.x, target.y), observation.vt_assignment, observation.step
        )
        if main == own.sysid:
            if not self.lease.holds(step):
                self._step_down()
                return self._solo(target, own.x, own.y)
            self.lease.renewed()
        base, lead_steps = self._aim(target, positions[main])
        assignment = virtual_targets(
            positions,
            base,
            self._belief,
            self._pursuers.vt_spacing_cells,
            main=main,
            assignment=self._pursuers.assignment,
            term=election.term,
        )
        assignment = replace(assignment, step=observation.step)
        notes = GoalNotes(main=main, term=election.term, lead_steps=lead_steps)
        if main == own.sysid:
            goal = self._free_goal(base)
            return GoalChoice(goal=goal, role="main", vt_assignment=assignment, notes=notes)
        received = observation.vt_assignment
        if received is not None and self._obey.obeys(
            received, observation.step, self.election.elected_since
        ):
            target_cell = received.targets[own.sysid]
            notes = replace(notes, vt_source=VtSource.RECEIVED, vt_received_from=received.main)
        else:
            target_cell = assignment.targets[own.sysid]
            notes = replace(notes, vt_source=VtSource.OWN)
        notes = replace(notes, virtual_target=target_cell)
        goal = self._free_goal(target_cell)
        return GoalChoice(goal=goal, role="support", notes=notes)

    def counters(self) -> dict[str, object]:
        """For result.json: lease step-downs and the received assignments not obeyed."""
        return {
            "lease_stepdowns": self.lease.stepdowns,
            "assignment_drops": dict(sorted(self.assignment_drops.items())),
        }

    def _solo(self, target: TargetObs, x: float, y: float) -> GoalChoice:
        aim, lead_steps = self._aim(target, (x, y))
        return GoalChoice(
            goal=self._free_goal(aim), role="solo", notes=GoalNotes(lead_steps=lead_steps)
        )

    def _step_down(self) -> None:
        """The lease lapsed while this tracker held the role: give it up (once per lapse)."""
        self.election.step_down()
        self.lease.step_down()

    def _free_goal(self, cell: Cell) -> Cell:
        """The free cell nearest to ``cell``; ``cell`` on the map when none is free (the planners
        then answer no_path)."""
        found = find_free_cell(self._belief, cell)
        return found if found is not None else clamp_cell(self._belief, cell)

    def _aim(self, target: TargetObs, hunter: Point) -> tuple[Cell, int | None]:
        """The target's cell, or with ``prediction`` the intercept cell for ``hunter``, and the
        lead in steps (None without prediction)."""
        point = (target.x, target.y)
        lead_steps: int | None = None
        if self._pursuers.prediction and target.vx is not None and target.vy is not None:
            intercept = intercept_point(
                point,
                (target.vx, target.vy),
                hunter,
                self._speed_cells_per_step,
                self._width,
                self._height,
            )
            point = intercept.point
            lead_steps = intercept.lead_steps
        cell = (math.floor(point[0]), math.floor(point[1]))
        cell = (min(max(cell[0], 0), self._width - 1), min(max(cell[1], 0), self._height - 1))
        return cell, lead_steps
