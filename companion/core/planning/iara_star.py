"""I-ARA*: anytime moving-target search that reuses its search tree, also across map changes."""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import pairwise

from companion.core.grid import DIAGONAL_COST, STRAIGHT_COST, Cell, Grid
from companion.core.planning.astar import checked_index, clock_deadline, expansion_limit
from companion.core.planning.base import UNLIMITED, Budget, Plan, PlanStatus
from companion.core.planning.bound_path import BEND_MARGIN, visit_cap
from companion.core.planning.iara_fresh import fresh_search
from companion.core.planning.iara_repair import IARARepairs
from companion.core.planning.iara_search import IARASearch, SearchResult
from companion.core.planning.iara_state import INF
from companion.core.planning.octile_line import free_octile_line

#: Calls answered without the tree (shortcuts, lines, bent paths) after which the next search
#: starts afresh: the tracker has moved on as many cells, and re-rooting deletes the trail
#: behind it state by state and repairs every cell sensed meanwhile, which costs more than the
#: fresh search (as MT-D* Lite's ``RESTART_OWED_MOVES``; ``docs/planner-benchmark.md``).
RESTART_STALE_ANSWERS = 8


class IARAStar(IARASearch, IARARepairs):
    """Incremental ARA* (Sun, Yeoh, Uras & Koenig, ICAPS 2012) on ARA* (Likhachev, Gordon &
    Thrun, NIPS 2003), in the v/g form of SBPL's ``araplanner``.

    Per state: ``g`` (best cost-to-come found), ``v`` (g at its last expansion), ``bp``
    (back-pointer) and ``closed`` (the iteration that last expanded it, so CLOSED is cleared
    by bumping ``iteration``). OPEN is a lazy heap keyed ``g + ε·h`` (ties: larger g, then id)
    plus the set of its members; INCONS parks states improved after their expansion.

    Each call continues the ε schedule ``epsilon_start, … - epsilon_step …, 1`` and returns
    the best path of the episode with its proven bound ε′ (``Plan.bound``), computed with the
    offset ``g - c0`` where ``c0 = g[root]`` and clamped to ``[1, ε]``. A call whose budget
    runs out after the first iteration still returns ``ok`` with the bound reached so far;
    ``budget_exhausted`` means the first iteration of the episode has not finished yet (the
    next call continues it). A search (re)started by a call with an unlimited budget starts at
    ε = 1: such a call returns only its last iteration's path, the optimal one, so iterations
    at ε > 1 would be work nobody sees; the schedule is for calls a budget can cut short.

    Tree reuse: when the tracker moves to a cell it has expanded, that cell becomes
    the root keeping its value (step 1), the old tree outside its subtree is deleted (step 2),
    the deleted states next to kept expanded states form the new fringe (step 3), and INCONS
    joins OPEN under the new goal's heuristic; ε stays where the schedule was if the kept tree
    already satisfies ImprovePath's stopping rule for the new goal, else it restarts (at
    ``epsilon_start``, or 1 without a budget) (step 4). A tracker on a cell never expanded
    restarts the search.

    Changed cells (beyond the paper, which assumes a static map) are repaired, not restarted
    from (``_repair``): every reached state that is now blocked or whose back-pointer edge is no
    longer a legal move has its subtree deleted as in step 2, and the deleted states and the
    neighbourhoods of the changed cells take their ``g`` from their expanded predecessors as in
    step 3. That restores the invariants ARA*'s bound rests on (``g(s) = v(bp(s)) + c`` over a
    legal edge and ``g(s) <= v(p) + c(p, s)`` for every predecessor, ``v >= g``, every
    over-consistent state on OPEN ∪ INCONS), so step 4 and the ε′ bound hold unchanged; only a
    change that blocks the root restarts the search.

    OPEN's heap persists across calls at ε = 1, the only ε unlimited calls run at: a goal that
    moves leaves every stored key a lower bound of the new one once the octile distance the
    goal moved is added to all keys (``_km``, as in D* Lite). Each entry carries the goal
    ``epoch`` it was keyed for, and an entry keyed for an older goal is re-keyed when it reaches
    the top, so the expansions are those of a full re-key (see ``_current_top``) while a call
    pays only for the entries it touches, not for all of OPEN (unless it touched most of them
    last time, when re-keying all at once is cheaper).

    Savings beyond the papers: a call whose tracker and target moved one cell along and
    beyond the last path is answered without a search when the moved path costs the octile
    distance, which no path beats (``_shortcut_plan``); otherwise a free octile line from
    tracker to target answers it (``octile_line``), or the last path bent around the moves now
    broken at its own cost (``bound_path``), also without touching the tree. The search starts
    afresh instead of re-rooting and repairing after ``RESTART_STALE_ANSWERS`` such answers or
    when a changed cell cuts the goal's chain in its first half (``chain_cut``); a restart
    clears only the states the old tree reached, not the whole map (``_clear_tree``).
    """

    def replan(
        self,
        start: Cell,
        goal: Cell,
        changed_cells: Sequence[Cell] = (),
        budget: Budget = UNLIMITED,
    ) -> Plan:
        """Plan from ``start`` to ``goal`` within ``budget``; see ``base.Planner.replan``."""
        self._memory.note_changes(changed_cells)
        plan = self._plan(start, goal, changed_cells, budget)
        self._memory.remember(plan)
        return plan

    def _plan(self, start: Cell, goal: Cell, changed_cells: Sequence[Cell], budget: Budget) -> Plan:
        grid = self.grid
        s = checked_index(grid, start, "start")
        t = checked_index(grid, goal, "goal")
        if self._shortcut is not None and self._use_shortcut:
            plan = self._shortcut_plan(s, t, changed_cells)
            if plan is not None:
                return plan
        self._shortcut = None
        if s != t and not (grid.blocked[s] or grid.blocked[t]):
            if self._use_octile_lines:
                line = free_octile_line(grid, s, t)
                if line is not None:
                    return self._off_tree_plan(line, grid.heuristic(s, t), 0, changed_cells)
            if self._use_bound_paths:
                bent = self._memory.answer(s, t, BEND_MARGIN, visit_cap(budget))
                if bent is not None:
                    return self._off_tree_plan(*bent, changed_cells)
        if self._unrepaired:
            changed_cells = [*self._unrepaired, *changed_cells]
            self._unrepaired = []
        if s == t or grid.blocked[s] or grid.blocked[t]:
            # No search: this call's episode publishes nothing; the tree stays for later calls
            # (rare enough that changes here are not worth repairing).
            if changed_cells:
                self.reset()
            self._new_episode_record()
            if s == t:
                return Plan(PlanStatus.OK, (grid.cell(s),), 0, 0, 1.0, self.name)
            return Plan(PlanStatus.NO_PATH, (), None, 0, 1.0, self.name)
        unlimited = budget.max_expansions is None and budget.time_s is None
        restart_epsilon = 1.0 if unlimited else self.epsilon_start
        if (
            self._root < 0
            or (s != self._root and self.v[s] >= INF)
            or self._answers_off_tree >= RESTART_STALE_ANSWERS
            or (changed_cells and self._restart_on_cut and self._cut_near_root(changed_cells))
        ):
            self._initialize(s, t, restart_epsilon)
        elif s != self._root or t != self._goal or changed_cells:
            self._answers_off_tree = 0
            if s != self._root:
                self._reroot(s)
            if changed_cells:
                # The root is the tracker's cell, free (tested above), so it stays valid.
                self.last_repaired = self._repair(changed_cells)
            self._begin_episode(t, restart_epsilon)
        return self._anytime(budget)

    def _anytime(self, budget: Budget) -> Plan:
        limit = expansion_limit(budget)
        clock, deadline = clock_deadline(budget)
        count = 0
        while True:
            if self._published_iteration == self.iteration:
                # This iteration is done; a next one only while the bound can still improve.
                if self._pending is None and self._bound <= 1.0:
                    break
                self._next_iteration()
                if self._bound <= 1.0:
                    break
            if self._fresh_root and limit >= INF and clock is None:
                found, n = fresh_search(self)
                result = SearchResult.FOUND if found else SearchResult.NO_PATH
            else:
                result, n = self.improve_path(limit - count, clock, deadline)
            self._fresh_root = False
            count += n
            self._expanded_since_clear += n
            if result is SearchResult.TIMEOUT:
                break
            if result is SearchResult.NO_PATH:
                return Plan(PlanStatus.NO_PATH, (), None, count, 1.0, self.name)
            self._finish_iteration()
            if count >= limit or (clock is not None and clock() >= deadline):
                break
        if self._pending is not None:
            self._publish(self._pending, self.eps_prime())
        if self._published_iteration < 0:
            return Plan(PlanStatus.BUDGET_EXHAUSTED, (), None, count, math.inf, self.name)
        # One path walk per call, not per iteration: g[goal] never increases, and the
        # back-pointer path costs at most g[goal] - c0, so it meets every bound published in
        # this episode even if an iteration was cut short since. An earlier call's path on
        # the same episode may be cheaper still (successive bp paths need not improve).
        cost, ids = self._extract()
        if self._best is None or cost < self._best[0]:
            self._best = (cost, ids)
        cost, ids = self._best
        stride = self.grid.stride
        path = tuple((i % stride - 1, i // stride - 1) for i in ids)
        self._shortcut = (tuple(ids), path, cost)
        return Plan(PlanStatus.OK, path, cost, count, self._bound, self.name)

    def _off_tree_plan(
        self, ids: tuple[int, ...], cost: int, visits: int, changed_cells: Sequence[Cell]
    ) -> Plan:
        """The plan of a path found without the tree (a free octile line, or the last path
        bent to the lower bound), the tree left as it is (as ``_shortcut_plan`` does).

        The path becomes the last path, so the next call may move it on; the cells changed
        meanwhile wait for the next search's repair, as a shortcut's do.
        """
        stride = self.grid.stride
        cells = tuple((u % stride - 1, u // stride - 1) for u in ids)
        self._shortcut = (ids, cells, cost)
        if self._root >= 0:  # without a tree, the first search starts from the grid as it is
            self._unrepaired.extend(changed_cells)
            self._answers_off_tree += 1
        self._new_episode_record()
        return Plan(PlanStatus.OK, cells, cost, visits, 1.0, self.name)

    def _shortcut_plan(self, s: int, t: int, changed_cells: Sequence[Cell]) -> Plan | None:
        """The last path, advanced to ``s`` and moved to ``t``, if that provably is optimal.

        ``s`` must be the path's first or second cell and ``t`` its last cell, the one before,
        or a legal move beyond it; the result is returned only if it costs the octile distance,
        which no path can beat, and every cell and corner on it is free. The tree is left as
        it is: a later search re-roots it at once (a subtree of a subtree is one) and repairs
        the cells changed meanwhile (``_unrepaired``).
        """
        assert self._shortcut is not None
        ids, cells, cost = self._shortcut
        straight_deltas = self._straight_deltas
        if ids[0] == s:
            first = 0
        elif len(ids) > 1 and ids[1] == s:
            first = 1
            cost -= STRAIGHT_COST if s - ids[0] in straight_deltas else DIAGONAL_COST
        else:
            return None
        end = ids[-1]
        blocked = self.grid.blocked
        corners = self._corners
        if t == end:
            ids, cells = ids[first:], cells[first:]
        elif len(ids) - first > 1 and ids[-2] == t:
            cost -= STRAIGHT_COST if end - t in straight_deltas else DIAGONAL_COST
            ids, cells = ids[first:-1], cells[first:-1]
        elif t - end in corners:
            ca, cb = corners[t - end]
            if blocked[t] or blocked[end + ca] or blocked[end + cb]:
                return None
            cost += STRAIGHT_COST if t - end in straight_deltas else DIAGONAL_COST
            stride = self.grid.stride
            ids, cells = (*ids[first:], t), (*cells[first:], (t % stride - 1, t // stride - 1))
        else:
            return None
        if cost != self._octile(s, t):
            return None
        if changed_cells:
            # Cells changed since the path was checked: check it again, move by move.
            if blocked[s]:
                return None
            for p, q in pairwise(ids):
                ca, cb = corners[q - p]
                if blocked[q] or blocked[p + ca] or blocked[p + cb]:
                    return None
            self._unrepaired.extend(changed_cells)
        self._answers_off_tree += 1
        self._shortcut = (ids, cells, cost)
        self._new_episode_record()
        return Plan(PlanStatus.OK, cells, cost, 0, 1.0, self.name)


def make_iara(grid: Grid, epsilon_start: float = 2.0, epsilon_step: float = 0.5) -> IARAStar:
    """Registry factory for ``IARAStar``.

    Args:
        grid: the known map.
        epsilon_start: the first iteration's inflation ε0 (>= 1).
        epsilon_step: how much ε drops per iteration until it reaches 1 (> 0).
    """
    return IARAStar(grid, epsilon_start=epsilon_start, epsilon_step=epsilon_step)
