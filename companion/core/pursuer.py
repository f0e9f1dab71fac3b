"""One tracking UAV's brain: observation in, decision out.

``Pursuer.tick(observation) -> Decision`` is the whole interface; the lockstep simulator and the
live companion call exactly this, once per step. A tick:

1. adds the sensed obstacle cells to the belief grid, clears the peers' reported cells its own
   sensor saw free, adds the reported cells that pass ``companion.core.hearsay``'s rules, and
   queues the cells that changed for *every* planner slot (a planner that is not ticked now
   still learns of them later); the cells its own sensor saw free join its known-free record
   (``companion.core.known_free``), blocked ones leave it. With ``[map.changes]`` on
   (``companion.core.map_changes``), its own sensor seeing a cell free also clears an obstacle
   sensed there before (obstacles go as well as come; the prior map's stay), and an unknown
   area's cell stays known free only while the latest scan sees it free;
2. writes the observation and the start cell to the blackboard and ticks the behaviour tree
   (BT-OPP, paper Fig. 2, or the OPP baseline) once; its get-target-position action asks the
   pursuer's ``GoalSelector`` for the goal: the target itself, or a VTB-T virtual target;
3. turns the tree's outcome into a decision: the new path when a planner finished, else the
   rest of the previous path (planner unfinished or failed, target lost), else hold, flown as
   ``planners.path_following`` says (``companion.core.path_following``). A belief with no free
   cell at all is no error: the planners answer no_path and the tracker holds.

The belief of BT-OPP starts from the known-area obstacles the mission gives a real drone, and
its known-free record from the open and known areas' free cells; the OPP baseline (paper §5.1)
starts with no map at all, every cell free until sensed, and knows no cell free until it sees
it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from companion.core.behaviour import keys
from companion.core.behaviour.runner import PursuitTree
from companion.core.behaviour.trees import TreeContext, create_bt_opp_tree, create_opp_tree
from companion.core.decision import (
    Decision,
    GoalNotes,
    PathFrom,
    PathSource,
    Role,
    TickTrace,
)
from companion.core.grid import Cell, Grid, clamp_cell, find_free_cell
from companion.core.hearsay import HearsayLedger
from companion.core.known_free import KnownFree
from companion.core.mission import AreaKind, Mission
from companion.core.mission_maps import MissionMaps, area_kinds, build_maps
from companion.core.observation import Observation
from companion.core.path_following import PathFollower, hold_point
from companion.core.planner_slot import PlannerSlot
from companion.core.planning import make_planner
from companion.core.planning.base import Budget, Planner, PlannerFactory
from companion.core.strategies import goal_source_for

__all__ = ["OPP_PLANNER", "Pursuer"]

#: The OPP baseline's only planner (paper §5.1: D* Lite everywhere).
OPP_PLANNER = "mtdstar"


class Pursuer:
    """The pursuit core of one tracking UAV (BT-OPP or OPP, optionally with VTB-T).

    Args:
        mission: the validated mission.
        sysid: this tracker's sysid; must be one of ``mission.pursuers.sysid_list()``.
        maps: the mission's map layers, or just the known-obstacle mask (``(height, width)``
            bool indexed ``[y, x]``); default ``build_maps(mission)``. Only the known mask and
            the area kinds are used: hidden obstacles stay unknown until sensed.
        clock: a monotonic clock in seconds. When given, each planner call gets a wall-clock
            budget of ``planners.wall_budget_s`` (live flight) instead of the deterministic
            ``planners.expansions_per_tick`` expansions (lockstep).
        planner_factory: ``factory(name, grid, **options) -> Planner``; default
            ``companion.core.planning.make_planner``. Tests inject recording doubles here.
        capture_margin_cells: declare a capture only this much inside the capture radius. Live,
            positions are estimates: declaring at the exact radius can stop a tracker that the
            world still sees just outside it.
        peer_captures: whether our view of a peer inside the radius ends the chase (lockstep:
            yes, positions are exact; live: no, peers announce their own captures).

    Raises:
        ValueError: unknown sysid, a mask of the wrong shape, or an unknown planner name.
    """

    def __init__(
        self,
        mission: Mission,
        sysid: int,
        *,
        maps: MissionMaps | NDArray[np.bool_] | None = None,
        clock: Callable[[], float] | None = None,
        planner_factory: PlannerFactory | None = None,
        capture_margin_cells: float = 0.0,
        peer_captures: bool = True,
    ) -> None:
        radius = mission.mission.capture_radius_cells
        if not 0.0 <= capture_margin_cells < radius:
            raise ValueError(
                f"capture_margin_cells must be in [0, {radius}), got {capture_margin_cells}"
            )
        sysids = mission.pursuers.sysid_list()
        if sysid not in sysids:
            raise ValueError(f"sysid {sysid} is not a tracker of this mission (sysids {sysids})")
        self.mission = mission
        self.sysid = sysid
        #: the distance to the target at which this pursuer declares a capture
        self.capture_radius_cells = radius - capture_margin_cells
        self.method = mission.pursuers.method
        width, height = mission.map.width, mission.map.height
        self._width, self._height = width, height
        if maps is None:
            maps = build_maps(mission)
        known = maps.known if isinstance(maps, MissionMaps) else np.asarray(maps, dtype=bool)
        if known.shape != (height, width):
            raise ValueError(
                f"known mask has shape {known.shape}, expected (height, width) = {(height, width)}"
            )
        self._area_kinds = area_kinds(mission)
        # OPP flies with no prior map (paper §5.1); BT-OPP is told the known-area obstacles.
        self.belief = Grid.from_array(known) if self.method == "bt-opp" else Grid(width, height)
        self.hearsay = HearsayLedger(self.belief)
        self.goals = goal_source_for(mission, sysid, self.belief)
        if self.method == "bt-opp":
            prior_areas = np.array([kind != "unknown" for kind in self._area_kinds], dtype=bool)
            prior_free: NDArray[np.bool_] | None = prior_areas[np.newaxis, :] & ~known
        else:
            prior_free = None
        self.known_free = KnownFree(self.belief, prior_free)
        # With [map.changes], obstacles come and go in the unknown areas: what our own sensor
        # sees free there is believed over any obstacle we sensed, and stays known free only
        # while the sensor still sees it (a cell seen free earlier may hold an obstacle now).
        self._changing = mission.map.changes.enabled
        self._prior_blocked = known
        self._fresh_free: set[Cell] = set()
        self._follower = PathFollower(
            self.belief,
            self.known_free,
            mission.pursuers.speed_ratio * mission.target.speed_cells_per_step,
            mission.planners.path_following,
        )

        planners = mission.planners
        if clock is None:
            budget = Budget(max_expansions=planners.expansions_per_tick)
        else:
            budget = Budget(time_s=planners.wall_budget_s, clock=clock)
        self.budget = budget
        factory = make_planner if planner_factory is None else planner_factory
        names = (
            (planners.open, planners.known, planners.unknown)
            if self.method == "bt-opp"
            else (OPP_PLANNER,)
        )
        self._slots: dict[str, PlannerSlot] = {}
        for name in names:
            if name not in self._slots:
                options: dict[str, Any] = {}
                if name == "iara":
                    options = {
                        "epsilon_start": planners.iara_epsilon_start,
                        "epsilon_step": planners.iara_epsilon_step,
                    }
                self._slots[name] = PlannerSlot(name, factory(name, self.belief, **options))

        self.namespace = keys.namespace_for(sysid)
        context = TreeContext(
            namespace=self.namespace,
            width=width,
            height=height,
            capture_radius_cells=radius - capture_margin_cells,
            peer_captures=peer_captures,
            area_at=self.area_at,
            goals=self.goals,
            budget=budget,
        )
        sources: dict[str, PathSource] = dict(self._slots)
        if self.method == "bt-opp":
            tree = create_bt_opp_tree(
                context,
                open_planner=sources[planners.open],
                known_planner=sources[planners.known],
                unknown_planner=sources[planners.unknown],
            )
        else:
            tree = create_opp_tree(context, planner=sources[OPP_PLANNER])
        self.tree = PursuitTree(tree, self.namespace)
        self._role: Role = "solo"

    # -- introspection ------------------------------------------------------------------------

    @property
    def planners(self) -> Mapping[str, Planner]:
        """The planner instances by registry name (one per planner the tree uses)."""
        return {name: slot.planner for name, slot in self._slots.items()}

    @property
    def slots(self) -> Mapping[str, PlannerSlot]:
        """The planner slots (instance, queued changes, call count) by registry name."""
        return dict(self._slots)

    def area_at(self, x: int) -> AreaKind | None:
        """The area kind of column x, None off the map."""
        return self._area_kinds[x] if 0 <= x < len(self._area_kinds) else None

    def render_tree(self, *, show_status: bool = False) -> str:
        """This pursuer's tree as ASCII art."""
        return self.tree.render(show_status=show_status)

    def close(self) -> None:
        """Release the blackboard keys and clients (the blackboard is process-wide)."""
        self.tree.close()

    # -- the tick -----------------------------------------------------------------------------

    def tick(self, observation: Observation) -> Decision:
        """Run one BT tick on an observation.

        Raises:
            ValueError: the observation is for another sysid.
        """
        own = observation.own
        if own.sysid != self.sysid:
            raise ValueError(f"observation for sysid {own.sysid} given to pursuer {self.sysid}")
        own_cell = (math.floor(own.x), math.floor(own.y))

        target = observation.target
        changed, start = self._update_belief(observation, own_cell)

        ticked = self.tree.tick(observation, start)
        caught_by, choice, attempts = ticked.caught_by, ticked.choice, ticked.attempts
        if choice is not None:
            self._role = choice.role
        in_area = target is not None and self._on_map(target.x, target.y)
        target_cell = (math.floor(target.x), math.floor(target.y)) if target is not None else None

        path: tuple[Cell, ...]
        last = attempts[-1] if attempts else None
        if caught_by is not None:
            path, path_from = (), PathFrom.HOLD
            self._follower.follow(())
        elif last is not None and last.plan.ok and last.plan.path:
            path, path_from = last.plan.path, PathFrom.NEW
            self._follower.follow(path)
        else:
            path = self._follower.remaining(own_cell)
            path_from = PathFrom.KEPT if path else PathFrom.HOLD
        if path:
            straight_line = (
                last is not None and last.planner == "straight" and path_from is PathFrom.NEW
            )
            waypoints = self._follower.waypoints(
                path, own_cell, (own.x, own.y), straight_line=straight_line
            )
        else:
            path = (own_cell,) if self.belief.in_bounds(own_cell) else (start,)
            waypoints = (hold_point(own.x, own.y, self._width, self._height),)

        return Decision(
            waypoints=waypoints,
            path=path,
            role=self._role,
            goal=choice.goal if choice is not None else None,
            planner=last.planner if last is not None else None,
            plan_status=last.plan.status if last is not None else None,
            expansions=sum(a.plan.expansions for a in attempts),
            bound=last.plan.bound if last is not None else None,
            caught_by=caught_by,
            in_area=in_area,
            vt_assignment=choice.vt_assignment if choice is not None else None,
            path_from=path_from,
            goal_notes=choice.notes if choice is not None else GoalNotes(),
            trace=TickTrace(
                own_cell=own_cell,
                start_cell=start,
                sensed_new=len(changed),
                bt_status=ticked.status,
                attempts=attempts,
                feedback=ticked.feedback,
                target_cell=target_cell,
                target_area=self.area_at(target_cell[0]) if target_cell is not None else None,
            ),
        )

    # -- helpers ------------------------------------------------------------------------------

    def _update_belief(self, observation: Observation, own_cell: Cell) -> tuple[list[Cell], Cell]:
        """Apply own sensing, own free space and the peers' reports; the changed cells and the
        start cell (the own cell moved onto a free cell; the own cell clamped onto the map when
        no cell is free, so the planners answer no_path)."""
        belief, hearsay = self.belief, self.hearsay
        sensed = [c for c in observation.sensed_cells if belief.in_bounds(c)]
        changed = belief.apply_sensed(sensed)
        hearsay.own_blocked(sensed)
        self.known_free.forget(sensed)
        if observation.free_cells:
            changed += hearsay.own_free(observation.free_cells)
            if self._changing:
                changed += self._clear_seen_free(observation.free_cells, set(sensed))
            self.known_free.mark_seen_free(observation.free_cells)
        if self._changing:
            self._forget_unseen_free(observation.free_cells)
        start = find_free_cell(belief, own_cell)
        if observation.reported_cells and start is not None:
            target = observation.target
            target_cell = (
                find_free_cell(belief, (math.floor(target.x), math.floor(target.y)))
                if target is not None
                else None
            )
            changed += hearsay.apply_reports(
                observation.reported_cells, own_cell, start, target_cell
            )
            start = find_free_cell(belief, own_cell)
        if changed:
            for slot in self._slots.values():
                slot.notify(changed)
        return changed, start if start is not None else clamp_cell(belief, own_cell)

    def _clear_seen_free(self, cells: tuple[Cell, ...], sensed: set[Cell]) -> list[Cell]:
        """Unblock the cells our sensor sees free that the belief holds blocked on sensing (an
        obstacle that has gone). The prior map's obstacles never change, and a cell this very
        observation also senses blocked stays blocked (the safe reading of a disagreement)."""
        belief, prior = self.belief, self._prior_blocked
        gone = [
            c
            for c in cells
            if belief.in_bounds(c)
            and belief.is_blocked(c)
            and not prior[c[1], c[0]]
            and c not in sensed
        ]
        return belief.set_blocked(gone, blocked=False)

    def _forget_unseen_free(self, cells: tuple[Cell, ...]) -> None:
        """Keep the unknown areas' cells known free only while this tick's scan sees them."""
        fresh = {c for c in cells if self.area_at(c[0]) == "unknown"}
        self.known_free.forget(self._fresh_free - fresh)
        self._fresh_free = fresh

    def _on_map(self, x: float, y: float) -> bool:
        return 0.0 <= x < self._width and 0.0 <= y < self._height
