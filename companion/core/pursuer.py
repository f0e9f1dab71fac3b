"""One tracking UAV's brain: observation in, decision out (DESIGN §5).

``Pursuer.tick(observation) -> Decision`` is the whole interface; the lockstep simulator and the
live companion call exactly this, once per step. A tick:

1. adds the sensed obstacle cells to the belief grid and queues the cells that changed for
   *every* planner instance (a planner that is not ticked now still learns of them later);
2. writes the observation and the start cell to the blackboard and ticks the behaviour tree
   (BT-OPP, paper Fig. 2, or the OPP baseline) once; its get-target-position action asks this
   pursuer for the goal: the target itself, or a VTB-T virtual target (``companion.core.vtbt``);
3. turns the tree's outcome into a decision: the new path when a planner finished, else the
   rest of the previous path (planner unfinished or failed, target lost), else hold.

The belief of BT-OPP starts from the known-area obstacles the mission gives a real drone; the
OPP baseline (paper §5.1) starts with no map at all, every cell free until sensed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
import py_trees
from numpy.typing import NDArray
from py_trees.common import Access

from companion.core.behaviour import keys
from companion.core.behaviour.leaves import GoalChoice, PathSource, PlanAttempt, Role
from companion.core.behaviour.trees import (
    TreeContext,
    create_bt_opp_tree,
    create_opp_tree,
    render_tree,
)
from companion.core.grid import Cell, Grid
from companion.core.line_of_sight import shortcut
from companion.core.mission import AreaKind, Mission, MissionMaps, build_maps
from companion.core.planning import make_planner
from companion.core.planning.base import Budget, Plan, Planner, PlanStatus
from companion.core.vtbt import VtAssignment, intercept_point, nearest_tracker, virtual_targets

__all__ = [
    "OPP_PLANNER",
    "VT_ASSIGNMENT_MAX_AGE_STEPS",
    "Decision",
    "Observation",
    "PeerObs",
    "Pursuer",
    "TargetObs",
    "VehicleObs",
    "VtAssignment",
]

Point = tuple[float, float]
PathFrom = Literal["new", "kept", "hold"]

#: The OPP baseline's only planner (paper §5.1: D* Lite everywhere).
OPP_PLANNER = "mtdstar"
#: A received VTB-T assignment older than this (in steps) is ignored in favour of our own.
VT_ASSIGNMENT_MAX_AGE_STEPS = 2
#: Beyond the paper: the main hunter changes only when another tracker is nearer to the target
#: by more than this. Live, every tracker elects from its own (slightly stale) view of the
#: others; without the margin two near-equal trackers both elect themselves and flip-flop.
MAIN_SWITCH_MARGIN_CELLS = 1.0


def _require_finite(label: str, *values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{label} must be finite, got {values}")


@dataclass(frozen=True, slots=True)
class VehicleObs:
    """This tracker's own state.

    Attributes:
        sysid: MAVLink system id; must match the pursuer's.
        x: position East in cells (continuous; the cell is ``floor(x)``).
        y: position North in cells.
        vx: velocity East in cells per step, if known.
        vy: velocity North in cells per step, if known.
    """

    sysid: int
    x: float
    y: float
    vx: float | None = None
    vy: float | None = None

    def __post_init__(self) -> None:
        _require_finite(f"vehicle {self.sysid} position", self.x, self.y)


@dataclass(frozen=True, slots=True)
class TargetObs:
    """The fused target estimate (ADS-B sighting, own or a peer's).

    Attributes:
        x: position East in cells.
        y: position North in cells.
        vx: velocity East in cells per step, if estimated.
        vy: velocity North in cells per step, if estimated.
        age_steps: how many steps old the sighting is.
    """

    x: float
    y: float
    vx: float | None = None
    vy: float | None = None
    age_steps: int = 0

    def __post_init__(self) -> None:
        _require_finite("target position", self.x, self.y)


@dataclass(frozen=True, slots=True)
class PeerObs:
    """Another tracker as last heard over MQTT.

    Attributes:
        sysid: the peer's system id.
        x: position East in cells.
        y: position North in cells.
        role: the role the peer last announced, if any (informational; roles are recomputed).
        age_steps: how many steps old the report is (the caller drops lost peers).
    """

    sysid: int
    x: float
    y: float
    role: str | None = None
    age_steps: int = 0

    def __post_init__(self) -> None:
        _require_finite(f"peer {self.sysid} position", self.x, self.y)


@dataclass(frozen=True, slots=True)
class Observation:
    """Everything one tick knows.

    Attributes:
        step: the tick index (one step = one BT tick).
        time_s: mission time in seconds (informational; the core never reads a clock).
        own: this tracker's state.
        target: the target estimate, None when there is none.
        peers: the other trackers.
        sensed_cells: obstacle cells sensed since the last tick, by this tracker or shared by
            peers; cells off the map are ignored.
        vt_assignment: the VTB-T assignment received from the main hunter (when this tracker
            is not the main hunter), None if none.
    """

    step: int
    time_s: float
    own: VehicleObs
    target: TargetObs | None = None
    peers: tuple[PeerObs, ...] = ()
    sensed_cells: tuple[Cell, ...] = ()
    vt_assignment: VtAssignment | None = None


@dataclass(frozen=True, slots=True)
class Decision:
    """What the vehicle should do next.

    Attributes:
        waypoints: the polyline to fly next, points in cells: the centres of the path's cells
            after the current one (the first is the next cell's centre). When holding, one point:
            the own position (moved onto the map if it was off it).
        path: the cells of the path being flown, from the current cell.
        role: ``main``, ``support`` or ``solo``.
        goal: the cell planned to this tick (target or virtual target), None if none.
        planner: the planner the tree ran this tick (the last one, after a Straight fallback),
            None if none ran. ``plan_status``/``expansions``/``bound`` describe that run;
            ``diagnostics["path_from"]`` says whether ``path`` is its result or the kept one.
        plan_status: the status of that planner run.
        expansions: states expanded this tick, over all planner runs.
        bound: the suboptimality bound of that run's plan (None if no planner ran).
        caught: the target is within the capture radius of this or another tracker.
        in_area: the target was observed on the map.
        vt_assignment: the VTB-T assignment, set when this tracker is the main hunter.
        diagnostics: JSON-friendly details (cells, area, attempts, tree status, messages).
    """

    waypoints: tuple[Point, ...]
    path: tuple[Cell, ...]
    role: Role
    goal: Cell | None
    planner: str | None
    plan_status: PlanStatus | None
    expansions: int
    bound: float | None
    caught: bool
    in_area: bool
    vt_assignment: VtAssignment | None
    diagnostics: dict[str, Any] = field(default_factory=dict)


class PlannerSlot:
    """One planner instance plus the belief changes it has not been told about yet.

    Implements the tree's ``PathSource``. Changes are queued for every slot when they happen and
    handed over on the slot's next ``replan``, so a planner that sat idle while the target was in
    another area still repairs its search state before planning again.
    """

    def __init__(self, name: str, planner: Planner) -> None:
        self._name = name
        self.planner = planner
        self.pending: list[Cell] = []
        self.calls = 0

    @property
    def name(self) -> str:
        """Registry name of the planner."""
        return self._name

    def notify(self, changed_cells: Iterable[Cell]) -> None:
        """Queue cells whose blocked state changed."""
        self.pending.extend(changed_cells)

    def replan(self, start: Cell, goal: Cell, budget: Budget) -> Plan:
        """Replan, delivering the queued changes; on error reset the planner and re-raise."""
        changed = tuple(self.pending)
        self.pending.clear()
        self.calls += 1
        try:
            return self.planner.replan(start, goal, changed, budget)
        except Exception:
            # Its state may be half-updated; from scratch it reads the whole (current) grid.
            self.planner.reset()
            raise


def nearest_free_cell(grid: Grid, cell: Cell) -> Cell:
    """The free cell nearest (Euclidean) to ``cell``, clamped onto the grid first.

    Ties go to the smaller ``(dy, dx)`` offset in scan order, so the result is deterministic.

    Raises:
        ValueError: the grid has no free cell.
    """
    cx = min(max(cell[0], 0), grid.width - 1)
    cy = min(max(cell[1], 0), grid.height - 1)
    if grid.is_free((cx, cy)):
        return (cx, cy)
    best: Cell | None = None
    best_d2 = math.inf
    radius = 1
    max_radius = max(grid.width, grid.height)
    # Ring r holds distances >= r, so once r*r exceeds the best found, no ring can beat it.
    while radius <= max_radius and radius * radius <= best_d2:
        for dy in range(-radius, radius + 1):
            for dx in range(-radius, radius + 1):
                if max(abs(dx), abs(dy)) != radius:
                    continue
                candidate = (cx + dx, cy + dy)
                d2 = dx * dx + dy * dy
                if d2 < best_d2 and grid.is_free(candidate):
                    best, best_d2 = candidate, d2
        radius += 1
    if best is None:
        raise ValueError("the grid has no free cell")
    return best


def _area_kinds(mission: Mission) -> tuple[AreaKind, ...]:
    kinds: list[AreaKind] = []
    for area in mission.map.areas:
        kinds.extend([area.kind] * (area.x[1] - area.x[0]))
    return tuple(kinds)


def _cell_centre(cell: Cell) -> Point:
    return (cell[0] + 0.5, cell[1] + 0.5)


PlannerFactoryFn = Callable[..., Planner]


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
        planner_factory: PlannerFactoryFn | None = None,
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
        self.method = mission.pursuers.method
        width, height = mission.map.width, mission.map.height
        self._width, self._height = width, height
        self._speed_cells_per_step = (
            mission.pursuers.speed_ratio * mission.target.speed_cells_per_step
        )
        if maps is None:
            maps = build_maps(mission)
        known = maps.known if isinstance(maps, MissionMaps) else np.asarray(maps, dtype=bool)
        if known.shape != (height, width):
            raise ValueError(
                f"known mask has shape {known.shape}, expected (height, width) = {(height, width)}"
            )
        self._area_kinds = _area_kinds(mission)
        # OPP flies with no prior map (paper §5.1); BT-OPP is told the known-area obstacles.
        self.belief = Grid.from_array(known) if self.method == "bt-opp" else Grid(width, height)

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
            select_goal=self._select_goal,
            budget=budget,
        )
        sources: dict[str, PathSource] = dict(self._slots)
        if self.method == "bt-opp":
            self.tree = create_bt_opp_tree(
                context,
                open_planner=sources[planners.open],
                known_planner=sources[planners.known],
                unknown_planner=sources[planners.unknown],
            )
        else:
            self.tree = create_opp_tree(context, planner=sources[OPP_PLANNER])
        # Records which nodes this tick visited, so diagnostics never show stale messages.
        self._snapshot = py_trees.visitors.SnapshotVisitor()
        self.tree.add_visitor(self._snapshot)
        self._blackboard = py_trees.blackboard.Client(
            name=f"Pursuer {sysid}", namespace=self.namespace
        )
        for key in keys.PER_TICK_KEYS:
            self._blackboard.register_key(key, access=Access.WRITE)

        self._last_path: tuple[Cell, ...] = ()
        self._role: Role = "solo"
        self._main: int | None = None
        self._term = 0
        self._closed = False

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
        return render_tree(self.tree, show_status=show_status)

    def close(self) -> None:
        """Release the blackboard keys and clients (the blackboard is process-wide)."""
        if self._closed:
            return
        self._closed = True
        self._blackboard.unregister(clear=True)
        for node in self.tree.root.iterate():
            for client in node.blackboards:
                client.unregister(clear=True)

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

        sensed = [c for c in observation.sensed_cells if self.belief.in_bounds(c)]
        changed = self.belief.apply_sensed(sensed)
        if changed:
            for slot in self._slots.values():
                slot.notify(changed)
        start = nearest_free_cell(self.belief, own_cell)

        bb = self._blackboard
        bb.set(keys.OBSERVATION, observation)
        bb.set(keys.START, start)
        bb.set(keys.GOAL, None)
        bb.set(keys.GOAL_CHOICE, None)
        bb.set(keys.PLAN_ATTEMPTS, ())
        bb.set(keys.CAUGHT_BY, None)
        self.tree.tick()

        caught_by: int | None = bb.get(keys.CAUGHT_BY)
        choice: GoalChoice | None = bb.get(keys.GOAL_CHOICE)
        attempts: tuple[PlanAttempt, ...] = bb.get(keys.PLAN_ATTEMPTS)
        if choice is not None:
            self._role = choice.role
        caught = caught_by is not None
        in_area = observation.target is not None and self._on_map(
            observation.target.x, observation.target.y
        )

        path: tuple[Cell, ...]
        path_from: PathFrom
        last = attempts[-1] if attempts else None
        if caught:
            path, path_from = (), "hold"
            self._last_path = ()
        elif last is not None and last.plan.ok and last.plan.path:
            path, path_from = last.plan.path, "new"
            self._last_path = path
        else:
            path = self._remaining_path(own_cell)
            path_from = "kept" if path else "hold"
        if path:
            straight_line = last is not None and last.planner == "straight" and path_from == "new"
            waypoints = self._waypoints(
                path,
                own_cell,
                (own.x, own.y),
                shortcut_allowed=straight_line or self.mission.planners.shortcut_paths,
            )
        else:
            path = (own_cell,) if self.belief.in_bounds(own_cell) else (start,)
            waypoints = (self._hold_point(own.x, own.y),)

        diagnostics: dict[str, Any] = {
            "step": observation.step,
            "own_cell": own_cell,
            "start_cell": start,
            "sensed_new": len(changed),
            "path_from": path_from,
            "bt_status": self.tree.root.status.value,
            "attempts": [(a.planner, a.plan.status.value, a.plan.expansions) for a in attempts],
            "feedback": self._feedback(),
        }
        if observation.target is not None:
            target_cell = (math.floor(observation.target.x), math.floor(observation.target.y))
            diagnostics["target_cell"] = target_cell
            diagnostics["target_area"] = self.area_at(target_cell[0])
        if caught_by is not None:
            diagnostics["caught_by"] = caught_by
        if choice is not None:
            diagnostics.update(choice.notes)
        if last is not None and last.plan.cost is not None:
            diagnostics["cost"] = last.plan.cost

        return Decision(
            waypoints=waypoints,
            path=path,
            role=self._role,
            goal=choice.goal if choice is not None else None,
            planner=last.planner if last is not None else None,
            plan_status=last.plan.status if last is not None else None,
            expansions=sum(a.plan.expansions for a in attempts),
            bound=last.plan.bound if last is not None else None,
            caught=caught,
            in_area=in_area,
            vt_assignment=choice.vt_assignment if choice is not None else None,
            diagnostics=diagnostics,
        )

    # -- goal selection (called by the tree's get-target-position action) ---------------------

    def _select_goal(self, observation: Observation) -> GoalChoice:
        target = observation.target
        if target is None:  # the tree checks first; this keeps the contract total
            raise ValueError("no target to select a goal for")
        own = observation.own
        own_point = (own.x, own.y)
        target_point = (target.x, target.y)
        positions: dict[int, Point] = {own.sysid: own_point}
        for peer in observation.peers:
            if peer.sysid != own.sysid:
                positions[peer.sysid] = (peer.x, peer.y)

        if not self.mission.pursuers.vtbt or len(positions) == 1:
            aim, notes = self._aim(target, own_point)
            return GoalChoice(goal=nearest_free_cell(self.belief, aim), role="solo", notes=notes)

        main = self._elect(positions, target_point, observation.vt_assignment, observation.step)
        if main != self._main:
            # The step of the election that made this main hunter: monotonic, and the same on
            # every tracker that saw the same positions.
            self._main = main
            self._term = observation.step
        base, notes = self._aim(target, positions[main])
        assignment = virtual_targets(
            positions,
            base,
            self.belief,
            self.mission.pursuers.vt_spacing_cells,
            main=main,
            assignment=self.mission.pursuers.assignment,
            term=self._term,
        )
        assignment = replace(assignment, step=observation.step)
        notes = {**notes, "main": main, "term": self._term}
        if main == own.sysid:
            goal = nearest_free_cell(self.belief, base)
            return GoalChoice(goal=goal, role="main", vt_assignment=assignment, notes=notes)
        received = observation.vt_assignment
        if self._usable(received, observation.step):
            assert received is not None
            target_cell = received.targets[own.sysid]
            notes["vt_source"] = f"received from {received.main}"
        else:
            target_cell = assignment.targets[own.sysid]
            notes["vt_source"] = "own"
        notes["virtual_target"] = target_cell
        goal = nearest_free_cell(self.belief, target_cell)
        return GoalChoice(goal=goal, role="support", notes=notes)

    def _elect(
        self,
        positions: Mapping[int, Point],
        target: Point,
        received: VtAssignment | None,
        step: int,
    ) -> int:
        """Algorithm 2 with hysteresis: the incumbent main hunter keeps the role unless another
        tracker is nearer by ``MAIN_SWITCH_MARGIN_CELLS``. The incumbent is the one we elected
        last tick; when a fresh received assignment names another main hunter (two trackers
        elected themselves from slightly different views), the lower sysid of the two is the
        incumbent on every tracker, so the claims converge instead of swapping."""
        nearest = nearest_tracker(positions, target)
        claims = {m for m in (self._main,) if m is not None and m in positions}
        fresh = received is not None and 0 <= step - received.step <= VT_ASSIGNMENT_MAX_AGE_STEPS
        if fresh and received is not None and received.main in positions:
            claims.add(received.main)
        if not claims:
            return nearest
        incumbent = min(claims)
        if incumbent == nearest:
            return nearest

        def distance(sysid: int) -> float:
            x, y = positions[sysid]
            return math.hypot(x - target[0], y - target[1])

        if distance(nearest) < distance(incumbent) - MAIN_SWITCH_MARGIN_CELLS:
            return nearest
        return incumbent

    def _usable(self, received: VtAssignment | None, step: int) -> bool:
        """Whether a received assignment is fresh and has a slot for us."""
        if received is None or received.main == self.sysid:
            return False
        if not 0 <= step - received.step <= VT_ASSIGNMENT_MAX_AGE_STEPS:
            return False
        cell = received.targets.get(self.sysid)
        return cell is not None and self.belief.in_bounds(cell)

    def _aim(self, target: TargetObs, hunter: Point) -> tuple[Cell, dict[str, object]]:
        """The target's cell, or with ``prediction`` the intercept cell for ``hunter``."""
        point = (target.x, target.y)
        notes: dict[str, object] = {}
        if self.mission.pursuers.prediction and target.vx is not None and target.vy is not None:
            speed = self.mission.pursuers.speed_ratio * self.mission.target.speed_cells_per_step
            intercept = intercept_point(
                point, (target.vx, target.vy), hunter, speed, self._width, self._height
            )
            point = intercept.point
            notes["lead_steps"] = intercept.lead_steps
        cell = (math.floor(point[0]), math.floor(point[1]))
        cell = (min(max(cell[0], 0), self._width - 1), min(max(cell[1], 0), self._height - 1))
        return cell, notes

    # -- helpers ------------------------------------------------------------------------------

    def _on_map(self, x: float, y: float) -> bool:
        return 0.0 <= x < self._width and 0.0 <= y < self._height

    def _remaining_path(self, own_cell: Cell) -> tuple[Cell, ...]:
        """The rest of the last path from the current cell, or () if we are not on it.

        The rest is cut before the first move the belief no longer allows: an obstacle sensed
        since the path was planned must not be flown into while the planner catches up.
        """
        try:
            index = self._last_path.index(own_cell)
        except ValueError:
            return ()
        rest = [own_cell]
        for cell in self._last_path[index + 1 :]:
            if self.belief.step_cost(rest[-1], cell) is None:
                break
            rest.append(cell)
        return tuple(rest) if len(rest) > 1 else ()

    def _waypoints(
        self, path: tuple[Cell, ...], own_cell: Cell, own: Point, *, shortcut_allowed: bool
    ) -> tuple[Point, ...]:
        """The polyline to fly: path cell centres, optionally with line-of-sight shortcuts.

        Vehicles fly straight between waypoints. Straight's cell line stands for a straight
        segment, so it is flown as one (the shortcuts, on the belief grid, never cut a known or
        sensed obstacle); a grid planner's path is flown cell centre to cell centre, as in the
        paper, unless ``planners.shortcut_paths`` is on. Only the first few ticks of travel are
        returned: the next tick replans anyway.
        """
        lookahead = 40 if shortcut_allowed else 0
        if path[0] == own_cell:
            points = shortcut(self.belief, own, path, lookahead)
        else:  # displaced off the path's start (e.g. own cell blocked): go there first
            first = _cell_centre(path[0])
            points = [first, *shortcut(self.belief, first, path, lookahead)]
        if not points:  # already in the goal cell: settle on its centre
            return (_cell_centre(path[-1]),)
        horizon_cells = max(4.0, 3.0 * self._speed_cells_per_step)
        out: list[Point] = []
        here, flown = own, 0.0
        for point in points:
            out.append(point)
            flown += math.hypot(point[0] - here[0], point[1] - here[1])
            here = point
            if flown >= horizon_cells:
                break
        return tuple(out)

    def _hold_point(self, x: float, y: float) -> Point:
        # Hold where we are, but never offer an off-map setpoint.
        return (
            min(max(x, 0.0), math.nextafter(float(self._width), 0.0)),
            min(max(y, 0.0), math.nextafter(float(self._height), 0.0)),
        )

    def _feedback(self) -> dict[str, str]:
        """Feedback messages of the nodes ticked this time (name → message)."""
        visited = self._snapshot.visited
        out: dict[str, str] = {}
        for node in self.tree.root.iterate():
            if node.id in visited and node.feedback_message:
                out[node.name] = node.feedback_message
        return out
