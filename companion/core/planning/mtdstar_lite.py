"""MT-D* Lite: incremental search for a moving target on a grid whose blockages change."""

from __future__ import annotations

from collections.abc import Sequence
from heapq import heapify, heappop, heappush, heapreplace

from companion.core.grid import DIAGONAL_COST, DIAGONAL_EXTRA, STRAIGHT_COST, Cell, Grid
from companion.core.planning.astar import (
    CLOCK_CHECK_INTERVAL,
    checked_index,
    clock_deadline,
    expansion_limit,
)
from companion.core.planning.base import UNLIMITED, Budget, Plan, PlanStatus
from companion.core.planning.bound_path import BEND_MARGIN, visit_cap
from companion.core.planning.mtdstar_fresh import fresh_search
from companion.core.planning.mtdstar_proofs import MTDProofs
from companion.core.planning.mtdstar_repair import MTDRepairs
from companion.core.planning.mtdstar_state import INF, UNDER
from companion.core.planning.octile_line import free_octile_line

#: A search re-keys all of OPEN up front when the previous one re-keyed at least this share
#: (1 / REKEY_ALL_SHARE) of it entry by entry: one pass and a heapify then cost less.
REKEY_ALL_SHARE = 3


class MTDStarLite(MTDProofs, MTDRepairs):
    """Moving-Target D* Lite with optimized deletion (Sun, Yeoh & Koenig, AAMAS 2010).

    Names follow the paper: ``g``, ``rhs``, ``par`` per state, ``km``, OPEN (here a lazy heap),
    ``calculate_key``, ``update_state``, ``compute_cost_minimal_path``, ``optimized_deletion``.
    The search runs forward from the tracker (``start``, the root)
    to the target (``goal``):

    - the target moving only shifts the heuristic focus: ``km += h(old_goal, goal)`` on every
      call keeps the stored keys lower bounds, with no re-sort;
    - the tracker moving to a cell inside the old search tree keeps the subtree rooted there
      and deletes the rest in one pass; only the deleted states bordering the kept tree are
      queued again. The root keeps its old ``rhs`` (the offset ``c0``), so a path costs
      ``rhs[goal] - rhs[start]``. A tracker outside the old tree re-initialises the search;
    - a cell that flipped (either way) has every changed edge inside ``{x} ∪ N8(x)``, so the
      ``rhs`` and ``par`` of those nine states are recomputed from scratch. Beyond the paper, a
      state there whose ``par`` edge broke loses its whole par-subtree at once, as in optimized
      deletion, instead of through rounds of under-consistent expansions: the tracker senses
      changes next to itself, at the root of this forward search, where the subtree behind a
      new obstacle is most of the tree and raising it state by state costs more than a fresh
      search (the paper's repair stays behind ``_lazy_repair`` and passes the same tests).

    Beyond the paper, for a tracker that re-plans every tick while the target moves a cell
    (``docs/planner-benchmark.md`` has the figures):

    - a call with a free octile line from tracker to target returns it (``octile_line``):
      no path is shorter, and the tree is left as it is;
    - so does a call whose tracker and target both lie on the last path, with no cell freed
      since: that stretch, bent around the moves now broken at its own cost, is a shortest
      path (``bound_path``);
    - a call whose goal chain already costs the octile distance returns it without a search
      (``mtdstar_proofs``): the very path the search would return from the same tree;
    - the deletion a root move owes waits until a search needs the tree, and is done once for
      all the moves made meanwhile; past ``RESTART_OWED_MOVES`` of them, or when a sensed
      obstacle cuts the goal's chain in its first half, the search starts afresh instead
      (``mtdstar_repair``), run as plain A* on the planner's arrays (``mtdstar_fresh``). Its
      path is as short, but may be another of the equally short ones.

    One deliberate change from the paper: k1 ties are broken toward larger g, as in A*, with
    under-consistent states first (``calculate_key`` gives the reason it stays exact); the
    paper's order is kept behind ``_paper_tie_breaking`` and passes the same oracle tests.

    Cells the caller has not sensed are simply free on the grid it passes. The OPEN list holds
    ``(k1, k2, id)`` entries; an entry is live only while ``_open[id]`` is that very tuple
    (identity test), so updates push and never search the heap.
    """

    def compute_cost_minimal_path(self, budget: Budget) -> tuple[bool, int]:
        """Expand states until the goal is settled; returns ``(finished, expansions)``.

        The loop runs while the top key is below ``key(goal)`` or the goal is inconsistent
        (``!=`` rather than the paper's ``>`` also settles an over-consistent goal, so
        ``g[goal] == rhs[goal]`` afterwards at the price of at most one expansion).
        """
        g, rhs, par = self.g, self.rhs, self.par
        heap, open_ = self._heap, self._open
        expanded = self._expanded
        # Re-keys done here, or by the up-front pass (counted as if done one by one).
        rekeys = 0
        if self._rekeys and self._rekeys * REKEY_ALL_SHARE >= len(open_):
            rekeys = self._rekey_all()
        elif len(heap) > 2 * len(open_) + 1024:
            heap[:] = open_.values()
            heapify(heap)
        blocked = self.grid.blocked
        stride = self.grid.stride
        moves = self._moves
        # Straight moves have no corner cells to test (an expanded over-consistent state has
        # a finite rhs, so it is free); diagonal ones test both.
        straight_moves, diagonal_moves = self.straight_moves, self.diagonal_moves
        ab, goal_row, goal_col = self._ab, self._goal_row, self._goal_col
        straight, diagonal, extra = STRAIGHT_COST, DIAGONAL_COST, DIAGONAL_EXTRA
        start, goal, km, epoch = self._start, self._goal, self.km, self._epoch
        paper = self._paper_tie_breaking
        limit = expansion_limit(budget)
        clock, deadline = clock_deadline(budget)
        count = 0
        # key(goal) changes only when a state is expanded, not when one is re-keyed.
        refresh_goal = True
        goal_k1 = goal_k2 = INF
        goal_done = False
        while True:
            while heap:
                top = heap[0]
                if open_.get(top[2]) is top:
                    break
                heappop(heap)
            else:
                self._rekeys = rekeys
                return True, count
            if refresh_goal:
                refresh_goal = False
                g_goal, rhs_goal = g[goal], rhs[goal]
                m = g_goal if g_goal < rhs_goal else rhs_goal
                # An unreached goal has key (∞, ∞): continue while any finite key remains.
                goal_done = m < INF and g_goal == rhs_goal
                goal_k1 = m + km
                goal_k2 = m if paper else -m
            k1, k2, u, stamp = top
            if goal_done and not (k1 < goal_k1 or (k1 == goal_k1 and k2 < goal_k2)):
                self._rekeys = rekeys
                return True, count
            g_u, rhs_u = g[u], rhs[u]
            if stamp != epoch:
                # Keyed for an earlier goal: a lower bound that may have grown since.
                if g_u < rhs_u:
                    m = g_u
                    new_k2 = g_u if paper else g_u - UNDER
                else:
                    m = rhs_u
                    new_k2 = rhs_u if paper else -rhs_u
                row, col = divmod(u, stride)
                dx, dy = ab[col - goal_col], ab[row - goal_row]
                h = straight * dx + extra * dy if dx > dy else straight * dy + extra * dx
                new_k1 = m + h + km
                if k1 < new_k1 or (k1 == new_k1 and k2 < new_k2):
                    entry = (new_k1, new_k2, u, epoch)
                    open_[u] = entry
                    heapreplace(heap, entry)
                    rekeys += 1
                    continue
            if count >= limit or (
                clock is not None and count % CLOCK_CHECK_INTERVAL == 0 and clock() >= deadline
            ):
                self._rekeys = rekeys
                return False, count
            count += 1
            refresh_goal = True
            if g_u > rhs_u:
                g[u] = rhs_u
                expanded.append(u)
                del open_[u]
                heappop(heap)
                row, col = divmod(u, stride)
                row -= goal_row
                col -= goal_col
                # The cheap test first: most neighbours already hold a smaller rhs (a blocked
                # cell's rhs is ∞, so the move test still follows).
                value = rhs_u + straight
                for delta, mdx, mdy in straight_moves:
                    s = u + delta
                    if rhs[s] > value and not blocked[s] and s != start:
                        par[s] = u
                        rhs[s] = value
                        # update_state(s), inlined: s is now inconsistent unless g[s] == value.
                        g_s = g[s]
                        if g_s != value:
                            if g_s < value:
                                m = g_s
                                k2 = g_s if paper else g_s - UNDER
                            else:
                                m = value
                                k2 = value if paper else -value
                            dx, dy = ab[col + mdx], ab[row + mdy]
                            if dx > dy:
                                entry = (m + straight * dx + extra * dy + km, k2, s, epoch)
                            else:
                                entry = (m + straight * dy + extra * dx + km, k2, s, epoch)
                            open_[s] = entry
                            heappush(heap, entry)
                        elif s in open_:
                            del open_[s]
                value = rhs_u + diagonal
                for delta, ca, cb, mdx, mdy in diagonal_moves:
                    s = u + delta
                    if (
                        rhs[s] > value
                        and not (blocked[s] or blocked[u + ca] or blocked[u + cb])
                        and s != start
                    ):
                        par[s] = u
                        rhs[s] = value
                        g_s = g[s]
                        if g_s != value:
                            if g_s < value:
                                m = g_s
                                k2 = g_s if paper else g_s - UNDER
                            else:
                                m = value
                                k2 = value if paper else -value
                            dx, dy = ab[col + mdx], ab[row + mdy]
                            if dx > dy:
                                entry = (m + straight * dx + extra * dy + km, k2, s, epoch)
                            else:
                                entry = (m + straight * dy + extra * dx + km, k2, s, epoch)
                            open_[s] = entry
                            heappush(heap, entry)
                        elif s in open_:
                            del open_[s]
            else:
                g[u] = INF
                if not blocked[u]:
                    for move in moves:
                        s = u + move[0]
                        if s != start and par[s] == u:
                            # Children of u lose their support: recompute from the others.
                            # Successors that do not hang off u keep their rhs, so their
                            # update_state would only re-key them; it is skipped.
                            rhs[s], par[s] = self.best_pred(s)
                            self.update_state(s)
                self.update_state(u)

    def _answer_off_tree(
        self, ids: tuple[int, ...], cost: int, visits: int, changed_cells: Sequence[Cell]
    ) -> Plan:
        """The plan of a path found without the tree (a free octile line, or the last path
        bent to the lower bound), the tree left untouched.

        Nothing of the tree is updated, not even for the moves of root and goal: the next call
        that needs the tree catches up with them at once (``km`` grows by the octile distance
        the goal moved since, the root moves to wherever the tracker is, or the search
        restarts), and repairs the cells changed meanwhile (``_unrepaired``).
        """
        stride = self.grid.stride
        self._last_proof = None
        if self._start >= 0:
            self._unrepaired.extend(changed_cells)
            # Each such tick may move the root on: counted as owed, as a proof's move is.
            self._moves_owed += 1
        path = tuple((u % stride - 1, u // stride - 1) for u in ids)
        return Plan(PlanStatus.OK, path, cost, visits, 1.0, self.name)

    # -- the planner protocol -------------------------------------------------------------------

    def replan(
        self,
        start: Cell,
        goal: Cell,
        changed_cells: Sequence[Cell] = (),
        budget: Budget = UNLIMITED,
    ) -> Plan:
        """Plan from ``start`` to ``goal``, reusing the previous search; see ``Planner.replan``."""
        self._memory.note_changes(changed_cells)
        plan = self._plan(start, goal, changed_cells, budget)
        self._memory.remember(plan)
        return plan

    def _plan(self, start: Cell, goal: Cell, changed_cells: Sequence[Cell], budget: Budget) -> Plan:
        grid = self.grid
        (sx, sy), (tx, ty) = start, goal
        width, height, stride = grid.width, grid.height, grid.stride
        if 0 <= sx < width and 0 <= sy < height and 0 <= tx < width and 0 <= ty < height:
            # checked_index, inlined: this runs every tick, and most ticks end in a proof.
            s = (int(sy) + 1) * stride + int(sx) + 1
            t = (int(ty) + 1) * stride + int(tx) + 1
        else:
            s = checked_index(grid, start, "start")
            t = checked_index(grid, goal, "goal")
        if s != t and not self._skip_proofs and not (grid.blocked[s] or grid.blocked[t]):
            if self._use_octile_lines:
                line = free_octile_line(grid, s, t)
                if line is not None:
                    return self._answer_off_tree(line, grid.heuristic(s, t), 0, changed_cells)
            if self._use_bound_paths:
                bent = self._memory.answer(s, t, BEND_MARGIN, visit_cap(budget))
                if bent is not None:
                    return self._answer_off_tree(*bent, changed_cells)
        if self._start < 0:
            self._initialize(s, t)
        else:
            old_start, old_goal = self._start, self._goal
            if t != old_goal:
                if not self._skip_km_update:
                    # Keys stay lower bounds (a goal that stays adds 0). A move to a
                    # neighbour costs its octile distance.
                    step = self._move_costs.get(t - old_goal)
                    self.km += grid.heuristic(old_goal, t) if step is None else step
                self._set_goal(t)
                self._epoch += 1
            if s != old_start:
                if self._skip_deletion:
                    self._start = s
                elif (self.par[s] == old_start and self.rhs[s] < INF) or self._in_tree(
                    s, old_start
                ):
                    self._start = s
                    if self._basic_deletion:
                        self.basic_deletion(old_start)
                    else:
                        if self._deleted_from < 0:
                            self._deleted_from = old_start
                        self._moves_owed += 1
                else:
                    self.restarts += 1
                    self._initialize(s, t)
        if changed_cells or self._unrepaired:
            if self._proof_despite(s, t, changed_cells):
                return self._answer_proven(s, t)
            self._unrepaired.extend(changed_cells)
        if self._unrepaired:
            pending, self._unrepaired = self._unrepaired, []
            self._repair(pending)
        if self._restart:
            self._restart = False
            self.restarts += 1
            self._initialize(s, t)
        if s == t:
            return Plan(PlanStatus.OK, (grid.cell(s),), 0, 0, 1.0, self.name)
        if grid.blocked[s] or grid.blocked[t]:
            return Plan(PlanStatus.NO_PATH, (), None, 0, 1.0, self.name)
        proven = (
            None if self._skip_proofs else self._extended_proof(s, t) or self._proven_path(s, t)
        )
        if proven is not None:
            self._last_proof = proven
            return self._answer_proven(s, t)
        self._last_proof = None
        if self._moves_owed >= self._restart_owed_moves:
            self.restarts += 1
            self._initialize(s, t)
        self._delete_behind()
        if self._fresh and not self._paper_tie_breaking:
            finished, count = fresh_search(self, budget)
        else:
            finished, count = self.compute_cost_minimal_path(budget)
        self._fresh = False
        if len(self._expanded) > self._size:
            self._expanded.clear()
            self._overflow = True
        if not finished:
            return Plan(PlanStatus.BUDGET_EXHAUSTED, (), None, count, float("inf"), self.name)
        rhs = self.rhs
        if rhs[t] >= INF:
            return Plan(PlanStatus.NO_PATH, (), None, count, 1.0, self.name)
        return Plan(PlanStatus.OK, self._path(s, t), rhs[t] - rhs[s], count, 1.0, self.name)


def make_mtdstar(grid: Grid) -> MTDStarLite:
    """Registry factory for ``MTDStarLite`` (it takes no options)."""
    return MTDStarLite(grid)
