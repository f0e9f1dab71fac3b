"""MT-D* Lite: incremental search for a moving target on a grid whose blockages change."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from heapq import heapify, heappop, heappush, heapreplace

from companion.core.grid import (
    DIAGONAL_COST,
    DIAGONAL_EXTRA,
    INFINITE_COST,
    STRAIGHT_COST,
    Cell,
    Grid,
)
from companion.core.planning.astar import (
    CLOCK_CHECK_INTERVAL,
    checked_index,
    clock_deadline,
    distance_table,
    expansion_limit,
    moves_with_offsets,
)
from companion.core.planning.base import UNLIMITED, Budget, Plan, PlanStatus
from companion.core.planning.mtdstar_fresh import fresh_search, frontier_entries

INF = INFINITE_COST
#: Shifts an under-consistent state's second key component below every over-consistent one.
UNDER = 2 * INFINITE_COST
#: A search re-keys all of OPEN up front when the previous one re-keyed at least this share
#: (1 / REKEY_ALL_SHARE) of it entry by entry: one pass and a heapify then cost less.
REKEY_ALL_SHARE = 3

#: A search owed the deletions of this many root moves (a tracker answered from proven paths
#: meanwhile) starts afresh instead: the owed part is the trail behind the tracker, which a
#: forward search towards a target ahead never needs, and deleting it state by state costs
#: more than the fresh search (``docs/planner-benchmark.md``).
RESTART_OWED_MOVES = 8

#: ``(k1, k2, id, epoch)``: the key, the state, and the goal epoch the key was computed in.
Entry = tuple[int, int, int, int]


class MTDStarLite:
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

    One deliberate change from the paper: k1 ties are broken toward larger g, as in A*, with
    under-consistent states first (``calculate_key`` gives the reason it stays exact); the
    paper's order is kept behind ``_paper_tie_breaking`` and passes the same oracle tests.

    Cells the caller has not sensed are simply free on the grid it passes. The OPEN list holds
    ``(k1, k2, id)`` entries; an entry is live only while ``_open[id]`` is that very tuple
    (identity test), so updates push and never search the heap.
    """

    name = "mtdstar"

    #: The paper's second key component ``min(g, rhs)`` instead of this module's tie-breaking.
    _paper_tie_breaking = False

    #: Test switches. Mutants the oracle tests must catch: forget ``km += h(old_goal, goal)``;
    #: move the root without deleting the old tree. A correct variant: Basic MT-D* Lite's
    #: deletion (only the old root is detached; the search repairs the rest state by state).
    _skip_km_update = False
    _skip_deletion = False
    _basic_deletion = False
    _lazy_repair = False
    #: Test switch: always search (the proofs must return what the search returns).
    _skip_proofs = False

    def __init__(self, grid: Grid) -> None:
        self.grid = grid
        self._size = grid.stride * (grid.height + 2)
        self._moves = moves_with_offsets(grid)
        self._deltas = [move[0] for move in self._moves]
        self.straight_moves = [
            (d, mdx, mdy) for d, cost, _, _, mdx, mdy in self._moves if cost == STRAIGHT_COST
        ]
        self.diagonal_moves = [
            (d, ca, cb, mdx, mdy) for d, cost, ca, cb, mdx, mdy in self._moves if ca
        ]
        self._grid_moves = grid.moves
        self._move_costs = {delta: cost for delta, cost, _, _ in grid.moves}
        # The corner cells of the move ``delta``, as offsets from its source.
        self._corners = {delta: (ca, cb) for delta, _, ca, cb in grid.moves}
        self.g: list[int] = []
        self.rhs: list[int] = []
        self.par: list[int] = []
        self._clean = False
        self._fresh = False
        # Set by a repair that deleted most of the tree: re-initialise instead of searching.
        self._restart = False
        # The last path answered without a search, its root and goal, and the id of its
        # second cell (``_extended_proof``).
        self._last_proof: tuple[Cell, ...] | None = None
        self._last_ends = (-1, -1)
        self._last_next = -1
        # Cells blocked since the last repair, while proofs answered (``_proof_despite``).
        self._unrepaired: list[Cell] = []
        self._allocate()
        self.km = 0
        # Bumped whenever the goal moves: an entry stamped with the current epoch holds its
        # exact key (keys depend on g, rhs, h(·, goal) and km only), older ones a lower bound.
        self._epoch = 0
        self._open: dict[int, Entry] = {}
        self._heap: list[Entry] = []
        self._start = -1
        self._goal = -1
        # The oldest root a deletion is owed for (-1: none), and for how many moves; see
        # ``_delete_behind``.
        self._deleted_from = -1
        self._moves_owed = 0
        self._ab, self._ab_offset = distance_table(grid)
        # Goal row and column minus the table offset: |Δ| = self._ab[row - self._goal_row].
        self._goal_row = self._goal_col = 0
        #: States removed by the last optimized deletion (diagnostics for benchmarks).
        self.last_deleted = 0
        #: States removed by the last repair of changed cells (diagnostics for benchmarks).
        self.last_deleted_by_changes = 0
        #: Searches started afresh instead of repaired (``_cut_near_root``,
        #: ``RESTART_OWED_MOVES``) or because the tracker left the tree (diagnostics).
        self.restarts = 0
        # Stale entries the last search re-keyed one by one (chooses the next one's re-keying).
        self._rekeys = 0

    def reset(self) -> None:
        """Forget all search state (the next call re-initialises)."""
        self._allocate()
        self._open, self._heap = {}, []
        self._start = self._goal = self._deleted_from = -1
        self.km = 0
        self._rekeys = 0

    # -- what ``mtdstar_fresh.fresh_search`` reads and sets ---------------------------------------

    @property
    def root(self) -> int:
        """The search's root: the tracker's state id."""
        return self._start

    @property
    def goal_id(self) -> int:
        """The target's state id."""
        return self._goal

    def ab_table(self) -> tuple[list[int], int, int]:
        """The distance table and the goal's row and column minus its offset."""
        return self._ab, self._goal_row, self._goal_col

    def h_of(self, s: int) -> int:
        """The octile heuristic from ``s`` to the goal."""
        return self._h(s)

    def adopt_frontier(self, frontier: list[tuple[int, int, int]], expanded: list[int]) -> None:
        """Take a fresh search's A*-style frontier as OPEN, and the states it expanded."""
        self._open, self._heap = frontier_entries(frontier, self.km, self._epoch)
        self._rekeys = 0
        self._expanded.extend(expanded)

    # -- the paper's procedures -----------------------------------------------------------------

    def _allocate(self) -> None:
        # Fresh per-state arrays, made ahead of the first search so it does not pay for them.
        size = self._size
        self.g = [INF] * size
        self.rhs = [INF] * size
        self.par = [-1] * size
        self._clean = True
        self._expanded: list[int] = []
        # The list outgrew its use (a long life without restarts): the next restart allocates.
        self._overflow = False

    def _clear(self) -> None:
        # What a restart must undo: every state with a finite g was expanded (or settled),
        # every other one with a finite rhs is on OPEN, and par is only set beside a finite
        # rhs. Past a quarter of the map, fresh arrays are cheaper than the list.
        touched = self._expanded
        if self._overflow or len(touched) + len(self._open) > self._size // 4:
            self._allocate()
            return
        g, rhs, par = self.g, self.rhs, self.par
        for u in touched:
            g[u] = rhs[u] = INF
            par[u] = -1
        for u in self._open:
            g[u] = rhs[u] = INF
            par[u] = -1
        touched.clear()
        self._clean = True

    def _initialize(self, start: int, goal: int) -> None:
        if not self._clean:
            self._clear()
        self._clean = False
        self._fresh = True
        self._last_proof = None
        self._unrepaired = []
        self.km = 0
        self._start = start
        self._deleted_from = -1
        self._moves_owed = 0
        self._set_goal(goal)
        self.rhs[start] = 0
        self._epoch += 1
        entry = (self._h(start), 0, start, self._epoch)
        self._open = {start: entry}
        self._heap = [entry]
        self._rekeys = 0

    def _set_goal(self, goal: int) -> None:
        self._goal = goal
        goal_row, goal_col = divmod(goal, self.grid.stride)
        self._goal_row = goal_row - self._ab_offset
        self._goal_col = goal_col - self._ab_offset

    def _h(self, s: int) -> int:
        row, col = divmod(s, self.grid.stride)
        dx, dy = self._ab[col - self._goal_col], self._ab[row - self._goal_row]
        if dx > dy:
            return STRAIGHT_COST * dx + DIAGONAL_EXTRA * dy
        return STRAIGHT_COST * dy + DIAGONAL_EXTRA * dx

    def calculate_key(self, s: int) -> tuple[int, int]:
        """``(min(g, rhs) + h(s, goal) + km, k2)``; ``(∞, ∞)`` for unreached states.

        The paper's ``k2 = min(g, rhs)`` breaks ties of k1 toward smaller g. On octile grids
        every search then expands the whole plateau of states whose f equals the goal's (all
        the equally short paths), which A* avoids by preferring larger g. Here k1 ties go
        first to under-consistent states (``k2 = g - UNDER``: smaller g first, as in the
        paper), then to over-consistent ones with larger rhs (``k2 = -rhs``); a consistent
        state is keyed like an over-consistent one.

        Why that stays exact (the LPA* argument, with this one change): following ``par`` back
        from a state, rhs only grows by edge costs until the first under-consistent state x,
        so a value that is too low because of a stale g comes with an x whose k1 is no larger
        (h is consistent) and whose k2 is smaller on a tie; a value that is too high comes with
        a queued state on a true shortest path whose k1 is strictly smaller. Hence an
        over-consistent state is only expanded with its final rhs, the loop only stops with
        ``g[goal]`` exact, and the ``par`` chain from the goal runs through consistent states
        with exact g. Ties among over-consistent states never matter, so the goal (keyed
        ``-g[goal]``) ends the search ahead of the plateau behind it. The Dijkstra oracle tests
        run both orders (``_paper_tie_breaking``).
        """
        g_s, rhs_s = self.g[s], self.rhs[s]
        m = min(g_s, rhs_s)
        if m >= INF:
            return (INF, INF)
        if self._paper_tie_breaking:
            k2 = m
        elif g_s < rhs_s:
            k2 = g_s - UNDER
        else:
            k2 = -rhs_s
        return (m + self._h(s) + self.km, k2)

    def update_state(self, u: int) -> None:
        """Put ``u`` on OPEN with a fresh key if it is locally inconsistent, else take it off."""
        g_u, rhs_u = self.g[u], self.rhs[u]
        if g_u != rhs_u:
            k1, k2 = self.calculate_key(u)
            old = self._open.get(u)
            if old is None or old[0] != k1 or old[1] != k2:
                entry = (k1, k2, u, self._epoch)
                self._open[u] = entry
                heappush(self._heap, entry)
        elif u in self._open:
            del self._open[u]

    def best_pred(self, s: int) -> tuple[int, int]:
        """``min over predecessors p of g[p] + c(p, s)`` and its argmin (-1 when unreachable)."""
        blocked = self.grid.blocked
        if blocked[s]:
            return INF, -1
        g = self.g
        best, best_p = INF, -1
        for delta, cost, ca, cb, _, _ in self._moves:
            p = s + delta
            if blocked[p] or blocked[s + ca] or blocked[s + cb]:
                continue
            value = g[p] + cost
            if value < best:
                best, best_p = value, p
        if best >= INF:
            return INF, -1
        return best, best_p

    def _in_tree(self, s: int, root: int) -> bool:
        """Whether the parent chain from ``s`` reaches ``root`` (the old search tree holds s)."""
        par = self.par
        if self.rhs[s] >= INF:
            return False
        u = s
        # Transient parent cycles can exist in an unfinished repair; the cap ends the walk.
        for _ in range(self._size):
            if u == root:
                return True
            u = par[u]
            if u < 0:
                return False
        return False

    def basic_deletion(self, old_start: int) -> None:
        """Basic MT-D* Lite: detach the new root and make the old root an ordinary state."""
        self.par[self._start] = -1
        self.rhs[old_start], self.par[old_start] = self.best_pred(old_start)
        self.update_state(old_start)

    def optimized_deletion(self, old_start: int) -> None:
        """Delete the old tree outside the subtree of the new root and re-queue its fringe."""
        start = self._start
        g, rhs, par = self.g, self.rhs, self.par
        open_ = self._open
        deltas = self._deltas
        par[start] = -1
        # Walk the par-children from the old root; the list grows while it is read. Each state
        # joins once, from its parent, and clearing par on visit ends a transient cycle. Only
        # a state with a finite g can be a parent (par is only ever set to such a state, and
        # a state raised to g = ∞ hands its children to other parents at once), so the OPEN
        # leaves of the tree skip the scan.
        deleted = [old_start]
        for u in deleted:
            par[u] = -1
            is_parent = g[u] < INF
            g[u] = rhs[u] = INF
            if u in open_:
                del open_[u]
            if is_parent:
                for delta in deltas:
                    v = u + delta
                    if par[v] == u:
                        deleted.append(v)
        blocked = self.grid.blocked
        moves = self._grid_moves
        heap = self._heap
        h = self._h
        km, epoch = self.km, self._epoch
        paper = self._paper_tie_breaking
        for u in deleted:
            if blocked[u]:
                continue
            # best_pred(u), inlined: only kept states have a finite g now.
            best, best_p = INF, -1
            for delta, cost, ca, cb in moves:
                value = g[u + delta] + cost
                if value < best and not (blocked[u + delta] or blocked[u + ca] or blocked[u + cb]):
                    best, best_p = value, u + delta
            if best_p >= 0:
                rhs[u] = best
                par[u] = best_p
                # update_state(u): g[u] is ∞ here, so u is over-consistent and goes on OPEN.
                entry = (best + h(u) + km, best if paper else -best, u, epoch)
                open_[u] = entry
                heappush(heap, entry)
        self.last_deleted = len(deleted)

    def _delete_behind(self) -> None:
        """Run the optimized deletion the moves since the last search put off, in one pass.

        A tracker answered from proven paths moves root to root along them; every old root
        is an ancestor of the new one, so one deletion from the oldest removes exactly what
        deleting at every move would have, and the states it re-queues are rated once.
        """
        if self._deleted_from >= 0:
            old_start, self._deleted_from = self._deleted_from, -1
            self._moves_owed = 0
            self.optimized_deletion(old_start)

    def _repair(self, changed_cells: Sequence[Cell]) -> None:
        """Delete the par-subtrees that hang off a broken edge, then recompute rhs/par of the
        deleted states and of every state a new edge can touch (each freed cell and its eight
        neighbours).

        A blocked cell only removes edges, and rhs is a minimum over the edges left with par
        its argmin: a state whose par edge survives keeps its rhs, so around blocked cells only
        the deleted states are recomputed (the paper's ``_lazy_repair`` recomputes all nine).
        """
        if not changed_cells:
            return
        grid = self.grid
        blocked = grid.blocked
        start = self._start
        g, rhs, par = self.g, self.rhs, self.par
        deltas = self._deltas
        touched: set[int] = set()
        freed: set[int] = set()
        for cell in changed_cells:
            x = checked_index(grid, cell, "changed cell")
            around = [x, *(x + d for d in deltas)]
            touched.update(around)
            if not blocked[x] or self._lazy_repair:
                freed.update(around)
        # Every edge a flip changes joins two touched states: when the search has reached
        # none of them (the root included), it knows nothing the flips make wrong.
        if all(g[v] >= INF and rhs[v] >= INF for v in touched):
            self.last_deleted_by_changes = 0
            return
        touched.discard(start)
        freed.discard(start)
        corners = self._corners

        def broken(v: int) -> bool:
            p = par[v]
            if p < 0:
                return False
            ca, cb = corners[v - p]
            return bool(blocked[v] or blocked[p] or blocked[p + ca] or blocked[p + cb])

        if not freed and not self._lazy_repair:
            cut = [v for v in touched if broken(v)]
            if all(blocked[v] and g[v] >= INF for v in cut):
                # Only OPEN leaves lost their edge, by being blocked themselves: they drop
                # out with rhs ∞, and no g is read, so a deletion owed can wait.
                for v in cut:
                    par[v] = -1
                    rhs[v] = INF
                    self.update_state(v)
                self.last_deleted_by_changes = len(cut)
                return
        if not self._lazy_repair and self._cut_near_root(broken):
            self._restart = True
            return
        if self._moves_owed >= RESTART_OWED_MOVES:
            self._restart = True
            return
        # A repair reads g across the whole tree, so the tree must have its present root.
        self._last_proof = None
        self._delete_behind()
        deleted: list[int] = []
        if not self._lazy_repair:
            open_ = self._open
            for s in touched:
                if not broken(s):
                    continue
                # As in optimized_deletion: the list grows while it is read, each state joins
                # once (from its parent, whose par is cleared on visit), and only a state with
                # a finite g can be a parent.
                i = len(deleted)
                deleted.append(s)
                while i < len(deleted):
                    u = deleted[i]
                    i += 1
                    par[u] = -1
                    is_parent = g[u] < INF
                    g[u] = rhs[u] = INF
                    if u in open_:
                        del open_[u]
                    if is_parent:
                        for delta in deltas:
                            w = u + delta
                            if par[w] == u:
                                deleted.append(w)
        moves = self._grid_moves
        for v in (*deleted, *freed):
            # best_pred(v), inlined (this loop runs for every state a change deletes).
            value, best_p = INF, -1
            if not blocked[v]:
                for delta, cost, ca, cb in moves:
                    q = v + delta
                    candidate = g[q] + cost
                    if candidate < value and not (blocked[q] or blocked[v + ca] or blocked[v + cb]):
                        value, best_p = candidate, q
            par[v] = best_p
            if value != rhs[v]:
                # Same rhs, same g: v's consistency and OPEN membership stand as they are.
                rhs[v] = value
                self.update_state(v)
        self.last_deleted_by_changes = len(deleted)

    def _cut_near_root(self, broken: Callable[[int], bool]) -> bool:
        """Whether a broken edge cuts the goal's chain in the first half of its cost.

        The tracker senses obstacles around itself, at the root of this forward search: a cut
        there puts the goal and most of what the search reached behind it, and deleting,
        re-rating and re-expanding that costs more than a fresh search (which re-expands
        only the first half again, at the lower price per state of ``fresh_search``).
        """
        rhs, par = self.rhs, self.par
        start, goal = self._start, self._goal
        if rhs[goal] >= INF:
            return False
        half = rhs[start] + (rhs[goal] - rhs[start]) // 2
        v = goal
        for _ in range(self._size):
            if v == start:
                return False
            p = par[v]
            if p < 0:
                return False
            if broken(v):
                return rhs[p] <= half
            v = p
        return False

    def _rekey_all(self) -> int:
        """Give every OPEN entry its current key and rebuild the heap (dead entries go too).

        Stored keys are lower bounds of the current ones (that is what ``km`` maintains), and
        an entry is only expanded once its stored key is current, so this changes no
        expansion, only when the re-keying is done: when the target's moves leave most of OPEN
        stale, one pass and a heapify are cheaper than re-keying entries as they reach the top.
        Returns how many keys changed.
        """
        open_ = self._open
        stride = self.grid.stride
        ab, goal_row, goal_col = self._ab, self._goal_row, self._goal_col
        straight, extra = STRAIGHT_COST, DIAGONAL_EXTRA
        km, paper, epoch = self.km, self._paper_tie_breaking, self._epoch
        heap = self._heap
        heap.clear()
        stale = 0
        for u, (k1, k2, _, _) in open_.items():
            # g and rhs have not changed since the entry was made (any change re-keys it),
            # so k2 still holds min(g, rhs): -rhs, or g - UNDER (below -∞) when under-consistent.
            if paper:
                m = k2
            elif k2 > -INF:
                m = -k2
            else:
                m = k2 + UNDER
            row, col = divmod(u, stride)
            dx, dy = ab[col - goal_col], ab[row - goal_row]
            h = straight * dx + extra * dy if dx > dy else straight * dy + extra * dx
            new_k1 = m + h + km
            if new_k1 != k1:
                stale += 1
            entry = (new_k1, k2, u, epoch)
            # Replacing a value while iterating is allowed (the dict's size is fixed).
            open_[u] = entry
            heap.append(entry)
        heapify(heap)
        return stale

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

    # -- the planner protocol -------------------------------------------------------------------

    def replan(
        self,
        start: Cell,
        goal: Cell,
        changed_cells: Sequence[Cell] = (),
        budget: Budget = UNLIMITED,
    ) -> Plan:
        """Plan from ``start`` to ``goal``, reusing the previous search; see ``Planner.replan``."""
        grid = self.grid
        s = checked_index(grid, start, "start")
        t = checked_index(grid, goal, "goal")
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
                    self._repair(changed_cells)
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
        if self._moves_owed >= RESTART_OWED_MOVES:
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

    def _answer_proven(self, s: int, t: int) -> Plan:
        """The plan of the path ``_last_proof`` holds, the goal settled as a search would."""
        assert self._last_proof is not None
        rhs_t = self.rhs[t]
        if self.g[t] > rhs_t:
            self._settle_goal()
        path = self._last_proof
        nx, ny = path[1]
        self._last_next = (ny + 1) * self.grid.stride + nx + 1
        self._last_ends = (s, t)
        return Plan(PlanStatus.OK, path, rhs_t - self.rhs[s], 0, 1.0, self.name)

    def _proof_despite(self, s: int, t: int, changed_cells: Sequence[Cell]) -> bool:
        """Whether a proof holds with the cells just blocked left unrepaired for now.

        Blocked cells only remove edges. If none lies on the proven chain or a corner of it,
        the chain keeps its cost, still the octile distance, and the repair they call for
        deletes no state of it (it deletes the subtrees below broken edges) and rates none
        again; so the search would still return it, and the repair waits for the next search
        (``_unrepaired``). A freed cell is repaired at once: rating its neighbours again may
        pick another parent of the same cost.
        """
        if self._skip_proofs or s == t:
            return False
        grid = self.grid
        blocked = grid.blocked
        stride = grid.stride
        for x, y in changed_cells:
            if not (0 <= x < grid.width and 0 <= y < grid.height):
                return False  # the repair raises the error
            if not blocked[(y + 1) * stride + x + 1]:
                return False
        if blocked[s] or blocked[t]:
            return False
        proven = self._extended_proof(s, t) or self._proven_path(s, t)
        if proven is None:
            return False
        corners = self._corners
        prev = s
        for x, y in proven[1:]:
            q = (y + 1) * stride + x + 1
            ca, cb = corners[q - prev]
            if blocked[q] or blocked[prev + ca] or blocked[prev + cb]:
                return False
            prev = q
        self._unrepaired.extend(changed_cells)
        self._last_proof = proven
        return True

    def _extended_proof(self, s: int, t: int) -> tuple[Cell, ...] | None:
        """The last proven path, one cell on at either end, when it is proven again.

        Since that proof, only ``_settle_goal`` and repairs that found nothing to do have run
        (anything else forgets it), and neither touches a chain of consistent octile-short
        states. So the old chain still stands from wherever the tracker is on it, and a goal
        hanging off the old goal by a consistent link makes a chain of cost
        ``rhs[t] - rhs[s]``; the octile test then proves it, as in ``_proven_path``.
        """
        cells = self._last_proof
        if cells is None:
            return None
        old_s, old_t = self._last_ends
        second = self._last_next
        if s == second:
            kept = cells[1:]
        elif s == old_s:
            kept = cells
        else:
            return None
        rhs = self.rhs
        if t == old_t:
            return kept
        g = self.g
        g_old = g[old_t]
        if (
            self.par[t] != old_t
            or g_old != rhs[old_t]
            or rhs[t] != g_old + self._move_costs.get(t - old_t, INF)
            or rhs[t] - rhs[s] != self._h(s)
        ):
            return None
        row, col = divmod(t, self.grid.stride)
        return (*kept, (col - 1, row - 1))

    def _proven_path(self, s: int, t: int) -> tuple[Cell, ...] | None:
        """The ``par`` chain from the goal to the root when it already is a shortest path.

        The chain is a path of cost ``rhs[t] - rhs[s]`` when every state on it but the goal
        is consistent and every link holds ``rhs[v] == g[par[v]] + c(par[v], v)`` (the sum
        telescopes; the repair keeps every ``par`` edge unblocked). A cost equal to the octile
        distance cannot be beaten on any grid, so the search may stop before it starts. It
        would return this very path: its expansions only ever lower an ``rhs`` strictly, which
        no state of an octile-short chain allows (every prefix is octile-short too), and an
        under-consistent expansion only re-parents the children of an inconsistent state,
        which no link of the chain is. What it would have expanded stays on OPEN, so the
        invariants hold and the next search does that work if it needs it.
        """
        rhs, g, par = self.rhs, self.g, self.par
        rhs_t = rhs[t]
        if rhs_t >= INF or rhs_t - rhs[s] != self._h(s):
            return None
        costs = self._move_costs
        stride = self.grid.stride
        row, col = divmod(t, stride)
        cells = [(col - 1, row - 1)]
        v = t
        rhs_v = rhs_t
        while v != s:
            p = par[v]
            if p < 0:
                return None
            g_p = g[p]
            if g_p != rhs[p] or rhs_v != g_p + costs.get(v - p, INF):
                return None
            row, col = divmod(p, stride)
            cells.append((col - 1, row - 1))
            v, rhs_v = p, g_p
            if len(cells) > self._size:
                return None
        cells.reverse()
        return tuple(cells)

    def _settle_goal(self) -> None:
        """Expand the over-consistent goal, whose ``rhs`` is exact, out of OPEN's order.

        The search ends by expanding the goal; a proven path does it here, so the next call
        finds the cells beyond the goal reached. An exact ``g`` is final whenever it is set.
        (An under-consistent goal is left to the next search: raising it means re-rating its
        children, which is the search's work.)
        """
        g, rhs, par = self.g, self.rhs, self.par
        open_, heap = self._open, self._heap
        blocked = self.grid.blocked
        start, u = self._start, self._goal
        km, epoch, paper = self.km, self._epoch, self._paper_tie_breaking
        g_u = g[u] = rhs[u]
        self._expanded.append(u)
        open_.pop(u, None)
        for delta, cost, ca, cb in self._grid_moves:
            v = u + delta
            value = g_u + cost
            if (
                rhs[v] > value
                and v != start
                and not (blocked[v] or blocked[u + ca] or blocked[u + cb])
            ):
                par[v] = u
                rhs[v] = value
                # update_state(v), inlined; h(v) is the move's cost, v being next to the goal.
                g_v = g[v]
                if g_v != value:
                    if g_v < value:
                        m, k2 = g_v, (g_v if paper else g_v - UNDER)
                    else:
                        m, k2 = value, (value if paper else -value)
                    entry = (m + cost + km, k2, v, epoch)
                    open_[v] = entry
                    heappush(heap, entry)
                elif v in open_:
                    del open_[v]

    def _path(self, s: int, t: int) -> tuple[Cell, ...]:
        par = self.par
        stride = self.grid.stride
        cells = []
        u = t
        for _ in range(self._size):
            row, col = divmod(u, stride)
            cells.append((col - 1, row - 1))
            if u == s:
                cells.reverse()
                return tuple(cells)
            u = par[u]
            if u < 0:
                break
        raise RuntimeError("MT-D* Lite invariant broken: the goal's parents miss the root")


def make_mtdstar(grid: Grid) -> MTDStarLite:
    """Registry factory for ``MTDStarLite`` (it takes no options)."""
    return MTDStarLite(grid)
