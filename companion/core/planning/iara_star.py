"""I-ARA*: anytime moving-target search that reuses its search tree, also across map changes."""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from heapq import heapify, heappop, heappush, heapreplace
from itertools import pairwise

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
from companion.core.planning.iara_fresh import fresh_search
from companion.core.planning.octile_line import free_octile_line

INF = INFINITE_COST
#: Episodes that re-key all of OPEN after one that re-keyed most of it lazily.
FULL_REKEY_CALLS = 8


class _Search(enum.Enum):
    FOUND = "found"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"


class IARAStar:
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
    tracker to target answers it (``octile_line``), also without touching the tree; a restart
    clears only the states the old tree reached, not the whole map (``_clear_tree``).
    """

    name = "iara"

    #: Mutation switches for the tests only: ε′ from raw g (no offset), or cost = g[goal], or a
    #: repair that deletes only the states whose own edge broke, not their subtrees.
    _skip_offset_in_bound = False
    _skip_offset_in_cost = False
    _shallow_repair = False
    #: Whether a proven-optimal continuation of the last path skips the search (tests of the
    #: tree reuse switch it off), whether OPEN's heap is kept across calls at ε = 1 (else every
    #: call re-keys all of OPEN), and whether a repair re-hangs broken states at equal g.
    _use_shortcut = True
    #: Answer from a free octile line before the tree (``octile_line``); tests of the tree's
    #: own upkeep switch it off, so that open maps still exercise the tree.
    _use_octile_lines = True
    _keep_heap = True
    _rehang_orphans = True

    def __init__(self, grid: Grid, epsilon_start: float = 2.0, epsilon_step: float = 0.5) -> None:
        if not (math.isfinite(epsilon_start) and epsilon_start >= 1.0):
            raise ValueError(f"epsilon_start must be a finite number >= 1, got {epsilon_start}")
        if not (math.isfinite(epsilon_step) and epsilon_step > 0.0):
            raise ValueError(f"epsilon_step must be a positive finite number, got {epsilon_step}")
        self.grid = grid
        self.epsilon_start = float(epsilon_start)
        self.epsilon_step = float(epsilon_step)
        self._size = grid.stride * (grid.height + 2)
        self._moves = moves_with_offsets(grid)
        self._deltas = [move[0] for move in self._moves]
        self._grid_moves = grid.moves
        # The corner cells of the move ``delta``, as offsets from its source.
        self._corners = {delta: (ca, cb) for delta, _, ca, cb in grid.moves}
        self._straight_moves = [
            (d, mdx, mdy) for d, cost, _, _, mdx, mdy in self._moves if cost == STRAIGHT_COST
        ]
        self._diagonal_moves = [
            (d, ca, cb, mdx, mdy) for d, cost, ca, cb, mdx, mdy in self._moves if ca
        ]
        self.g: list[int] = []
        self.v: list[int] = []
        self.bp: list[int] = []
        self.closed: list[int] = []
        self._hval: list[int] = []
        self._clean = False
        self._allocate()
        self.open_set: set[int] = set()
        self.incons: set[int] = set()
        # Entries (key, -g, id, epoch); every OPEN member has one, and stale ones (a state no
        # longer on OPEN, or with another g) are dropped when they reach the top.
        self._heap: list[tuple[float, int, int, int]] = []
        # Octile distance the goal moved since the keys were last all recomputed (then 0).
        self._km = 0
        # Bumped whenever the goal or ε changes: entries of an older epoch may be re-keyed.
        self._epoch = 0
        # Entries re-keyed one at a time since the episode began, and how many more episodes
        # re-key all of OPEN instead (see ``_begin_episode``).
        self._rekeyed = 0
        self._full_rekeys_left = 0
        # States put on OPEN by re-rooting or repair since the last heap update.
        self._fresh: list[int] = []
        # The path the last call returned (ids and cells, start first, and its cost), and the
        # cells changed since the tree was last repaired (calls answered by ``_shortcut_plan``
        # do not touch the tree).
        self._shortcut: tuple[tuple[int, ...], tuple[Cell, ...], int] | None = None
        self._unrepaired: list[Cell] = []
        self.iteration = 0
        # Set by a (re)initialisation at ε = 1 until the first search: ``iara_fresh``.
        self._fresh_root = False
        # Expansions since the tree was last cleared (how ``_clear_tree`` forgets it).
        self._expanded_since_clear = 0
        self.epsilon = self.epsilon_start
        self._root = -1
        self._goal = -1
        self._ab, self._ab_offset = distance_table(grid)
        self._straight_deltas = frozenset((1, -1, grid.stride, -grid.stride))
        # Goal row and column minus the table offset: |Δ| = self._ab[row - self._goal_row].
        self._goal_row = self._goal_col = 0
        self._best: tuple[int, list[int]] | None = None
        self._bound = math.inf
        self._published_iteration = -1
        # g[goal] of a finished iteration whose ε′ is not computed yet.
        self._pending: int | None = None
        #: Per finished iteration of the current episode: ``(g[goal] - c0, ε′)``, the cost
        #: ImprovePath proves for the back-pointer path (which costs at most that) and its bound.
        self.published: list[tuple[int, float]] = []
        #: States removed by the last re-rooting (diagnostics for benchmarks).
        self.last_deleted = 0
        #: States removed by the last repair of changed cells (diagnostics for benchmarks).
        self.last_repaired = 0

    def reset(self) -> None:
        """Forget all search state (the next call starts a fresh search)."""
        self._allocate()
        self.open_set, self.incons, self._heap = set(), set(), []
        self._fresh = []
        self._km = 0
        self._shortcut = None
        self._unrepaired = []
        self._root = self._goal = -1
        self._new_episode_record()

    # -- what ``iara_fresh.fresh_search`` reads and sets -------------------------------------------

    @property
    def root(self) -> int:
        """The search's root: the tracker's state id."""
        return self._root

    @property
    def goal_id(self) -> int:
        """The target's state id."""
        return self._goal

    @property
    def straight_moves(self) -> list[tuple[int, int, int]]:
        """The straight moves as ``(delta, dx, dy)``."""
        return self._straight_moves

    @property
    def diagonal_moves(self) -> list[tuple[int, int, int, int, int]]:
        """The diagonal moves as ``(delta, corner_a, corner_b, dx, dy)``."""
        return self._diagonal_moves

    def ab_table(self) -> tuple[list[int], int, int]:
        """The distance table and the goal's row and column minus its offset."""
        return self._ab, self._goal_row, self._goal_col

    def h_of(self, s: int) -> int:
        """The octile heuristic from ``s`` to the goal."""
        return self._h(s)

    def adopt_frontier(self, frontier: dict[int, int]) -> None:
        """Take a fresh search's frontier (state: key ``g + h``) as OPEN, keyed at ε = 1."""
        g, hval, epoch = self.g, self._hval, self._epoch
        heap: list[tuple[float, int, int, int]] = []
        for s, f in frontier.items():
            hval[s] = f - g[s]
            heap.append((f, -g[s], s, epoch))
        heapify(heap)
        self._heap = heap
        self.open_set = set(frontier)

    # -- heuristic ------------------------------------------------------------------------------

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

    # -- episodes -------------------------------------------------------------------------------

    def _allocate(self) -> None:
        # Fresh per-state arrays, made ahead of the first search so it does not pay for them.
        size = self._size
        self.g = [INF] * size
        self.v = [INF] * size
        self.bp = [-1] * size
        self.closed = [0] * size
        # h of OPEN ∪ INCONS members for the current goal (written whenever h is computed).
        self._hval = [0] * size
        self._clean = True

    def _initialize(self, start: int, goal: int, epsilon: float) -> None:
        if not self._clean:
            self._clear_tree()
        self._clean = False
        # Monotonic, so CLOSED marks of earlier searches never match a new iteration.
        self.iteration += 1
        self.epsilon = epsilon
        self._root = start
        self._set_goal(goal)
        self.g[start] = 0
        self.open_set = {start}
        self.incons = set()
        self._fresh = []
        self._km = 0
        self._epoch += 1
        h = self._hval[start] = self._h(start)
        self._heap = [(self.epsilon * h, 0, start, self._epoch)]
        self._fresh_root = epsilon == 1.0
        self._new_episode_record()

    def _clear_tree(self) -> None:
        """Forget g, v and bp of every reached state: the bp-tree of the root holds them all,
        and walking it costs the tree, not the map (a restart on a large map stays cheap).
        A tree that expanded more than 1/32 of the map is cheaper to forget with fresh arrays
        (CLOSED marks and cached h need no clearing)."""
        expanded, self._expanded_since_clear = self._expanded_since_clear, 0
        if expanded * 32 >= self._size:
            size = self._size
            self.g, self.v, self.bp = [INF] * size, [INF] * size, [-1] * size
            return
        g, v, bp, deltas = self.g, self.v, self.bp, self._deltas
        tree = [self._root]
        for u in tree:
            if v[u] < INF:
                for delta in deltas:
                    w = u + delta
                    if bp[w] == u:
                        tree.append(w)
            g[u] = v[u] = INF
            bp[u] = -1

    def _new_episode_record(self) -> None:
        self._best = None
        self._bound = math.inf
        self._published_iteration = -1
        self._pending = None
        self.published = []

    def _reroot(self, start: int) -> None:
        """Tree reuse steps 1–3: keep the subtree of ``start``, delete the rest, refill."""
        g, v, bp = self.g, self.v, self.bp
        open_set, incons = self.open_set, self.incons
        blocked = self.grid.blocked
        deltas = self._deltas
        old_root = self._root
        # Step 1: the new root keeps the value its children were computed from.
        open_set.discard(start)
        incons.discard(start)
        g[start] = v[start]
        bp[start] = -1
        # Step 2: delete the old tree outside the new subtree, walking bp-children from the
        # old root (the list grows while it is read; bp strictly decreases g along a chain, so
        # each state joins once, from its parent). Re-hanging states at equal g as ``_prune``
        # does saves almost nothing here: a state behind the old root is nearer to it than to
        # the new root.
        deleted = [old_root]
        for u in deleted:
            # Only expanded states (finite v) are back-pointer targets: skip the OPEN leaves.
            if v[u] < INF:
                for delta in deltas:
                    w = u + delta
                    if bp[w] == u:
                        deleted.append(w)
            g[u] = v[u] = INF
            bp[u] = -1
        # (CLOSED needs no clearing: step 4 starts a new iteration.)
        open_set.difference_update(deleted)
        incons.difference_update(deleted)
        # Step 3: the fringe — deleted states with an expanded (kept) predecessor.
        for d in deleted:
            if blocked[d]:
                continue
            best, best_p = INF, -1
            for delta, cost, ca, cb in self._grid_moves:
                value = v[d + delta] + cost
                if value < best and not (blocked[d + delta] or blocked[d + ca] or blocked[d + cb]):
                    best, best_p = value, d + delta
            if best_p >= 0:
                g[d] = best
                bp[d] = best_p
                open_set.add(d)
                self._fresh.append(d)
        self._root = start
        self.last_deleted = len(deleted)

    def _prune(self, orphans: list[int]) -> list[int]:
        """Delete the ``orphans`` (states whose back-pointer edge is gone) and their subtrees,
        except where an orphan has another legal parent at the same ``g``; returns the deleted.

        An orphan re-hung on an expanded state ``q`` with ``v(q) + c(q, s) = g(s)`` keeps its
        ``g`` and its subtree, and every invariant still holds. ``q`` is safe to hang on if it
        is not itself to be deleted: orphans are settled in increasing ``g``, and ``v(q) < g(s)``
        while every unsettled orphan and its subtree lie at ``g >= g(s)`` (``g`` grows along
        back-pointers), so the states ``q`` hangs from were all settled before ``s``.
        """
        g, v, bp, blocked = self.g, self.v, self.bp, self.grid.blocked
        moves, deltas = self._grid_moves, self._deltas
        shallow = self._shallow_repair
        heap = [(g[o], o) for o in orphans]
        heapify(heap)
        deleted: list[int] = []
        while heap:
            gs, s = heappop(heap)
            if g[s] != gs:
                continue  # deleted already (a state can be orphaned twice)
            if self._rehang_orphans and not blocked[s]:
                for delta, cost, ca, cb in moves:
                    q = s + delta
                    if v[q] + cost == gs and not (blocked[q] or blocked[s + ca] or blocked[s + cb]):
                        bp[s] = q
                        break
                else:
                    q = -1
                if q >= 0:
                    continue
            # Only expanded states (finite v) are back-pointer targets: skip the OPEN leaves.
            if v[s] < INF and not shallow:
                for delta in deltas:
                    w = s + delta
                    if bp[w] == s:
                        heappush(heap, (g[w], w))
            deleted.append(s)
            g[s] = v[s] = INF
            bp[s] = -1
        return deleted

    def _repair(self, changed_cells: Sequence[Cell]) -> int:
        """Make the tree valid on the changed grid; returns the states it deleted.

        Every changed edge has both ends in ``{x} ∪ N8(x)`` of a flipped cell ``x``, so only
        states there can hold an illegal back-pointer edge, and only those around a freed
        cell can gain a cheaper predecessor.
        """
        grid = self.grid
        g, v, bp = self.g, self.v, self.bp
        open_set, incons = self.open_set, self.incons
        blocked = grid.blocked
        deltas = self._deltas
        moves = self._grid_moves
        root = self._root
        touched: set[int] = set()
        # A blocked cell only removes edges: a kept state's g, a minimum over the edges left,
        # then stands, so only freed cells' neighbourhoods are rated again in step 3.
        freed: set[int] = set()
        for cell in changed_cells:
            x = checked_index(grid, cell, "changed cell")
            around = [x, *(x + delta for delta in deltas)]
            touched.update(around)
            if not blocked[x]:
                freed.update(around)
        touched.discard(root)
        corners = self._corners
        broken = []
        for s in touched:
            if g[s] >= INF:
                continue
            p = bp[s]
            ca, cb = corners[s - p]
            if blocked[s] or blocked[p] or blocked[p + ca] or blocked[p + cb]:
                broken.append(s)
        # Step 2 from the broken states: their bp-subtrees lose their support.
        deleted = self._prune(broken) if broken else []
        if deleted:
            open_set.difference_update(deleted)
            incons.difference_update(deleted)
        # Step 3 for the deleted states and the changed neighbourhoods: the best legal move
        # from an expanded state. A kept state's bp edge is still legal, so its g only falls.
        for d in (*deleted, *freed):
            if blocked[d] or d == root:
                continue
            best, best_p = g[d], -1
            for delta, cost, ca, cb in moves:
                value = v[d + delta] + cost
                if value < best and not (blocked[d + delta] or blocked[d + ca] or blocked[d + cb]):
                    best, best_p = value, d + delta
            if best_p >= 0:
                g[d] = best
                bp[d] = best_p
                if v[d] > best:
                    incons.discard(d)
                    open_set.add(d)
                    self._fresh.append(d)
        return len(deleted)

    def _begin_episode(self, goal: int, restart_epsilon: float) -> None:
        """Tree reuse step 4: new goal, INCONS into OPEN, choose ε, re-key OPEN.

        The schedule restarts unless the kept tree already satisfies ImprovePath's stopping
        rule for the new goal (``g[goal] <= min key``). At ε = 1 staying at ε = 1 the heap is
        kept (see the class docstring); otherwise every key is recomputed.
        """
        old_goal = self._goal
        self._set_goal(goal)
        self.iteration += 1
        g_goal = self.g[goal]
        open_set = self.open_set
        if self._rekeyed * 2 > len(open_set):
            # The last call re-keyed most of OPEN one entry at a time (OPEN hugs the path, as
            # on a short chase): a full re-key is cheaper for a while.
            self._full_rekeys_left = FULL_REKEY_CALLS
        self._rekeyed = 0
        lazy = self._keep_heap and self._full_rekeys_left == 0
        self._full_rekeys_left = max(0, self._full_rekeys_left - 1)
        if lazy and self.epsilon == 1.0 and (restart_epsilon == 1.0 or g_goal < INF):
            self._km += self._octile(old_goal, goal)
            self._epoch += 1
            # INCONS and the states re-rooting or repair opened join OPEN with current keys.
            joining = [*self.incons, *(s for s in self._fresh if s in open_set)]
            open_set |= self.incons
            self.incons = set()
            self._fresh = []
            self._push_current(joining)
            if restart_epsilon == 1.0 or g_goal <= self._current_top():
                self._new_episode_record()
                if len(self._heap) > 4 * len(open_set) + 256:
                    # Mostly stale entries: a compact heap of the same keys.
                    self._rekey(1.0)
                return
            # The kept tree does not prove ε = 1 for this goal: the schedule restarts.
            self.epsilon = restart_epsilon
        else:
            open_set |= self.incons
            self.incons = set()
            self._fresh = []
            # Unless the goal is reached and the kept tree already proves the current ε for
            # it, the schedule restarts (a restart at the same ε needs no second re-key).
            if g_goal < INF and (
                g_goal <= self._rekey(self.epsilon) or restart_epsilon == self.epsilon
            ):
                self._new_episode_record()
                return
            self.epsilon = restart_epsilon
        self._rekey(self.epsilon)
        self._new_episode_record()

    def _octile(self, a: int, b: int) -> int:
        stride = self.grid.stride
        dy, dx = divmod(a, stride)
        by, bx = divmod(b, stride)
        dx, dy = abs(dx - bx), abs(dy - by)
        if dx > dy:
            return STRAIGHT_COST * dx + DIAGONAL_EXTRA * dy
        return STRAIGHT_COST * dy + DIAGONAL_EXTRA * dx

    def _push_current(self, states: Sequence[int]) -> None:
        """Push OPEN members with their keys for the current goal, ε and drift."""
        g, hval, ab, stride = self.g, self._hval, self._ab, self.grid.stride
        goal_row, goal_col = self._goal_row, self._goal_col
        straight, extra = STRAIGHT_COST, DIAGONAL_EXTRA
        epsilon, km, epoch, heap = self.epsilon, self._km, self._epoch, self._heap
        for s in states:
            row, col = divmod(s, stride)
            dx, dy = ab[col - goal_col], ab[row - goal_row]
            h = hval[s] = straight * dx + extra * dy if dx > dy else straight * dy + extra * dx
            gs = g[s]
            heappush(heap, (gs + epsilon * (h + km), -gs, s, epoch))

    def _rekey(self, epsilon: float) -> float:
        """A new heap of every OPEN member keyed ``g + ε·h`` for the current goal (no drift);
        returns the smallest key (∞ on an empty OPEN)."""
        self._km = 0
        self._epoch += 1
        epoch = self._epoch
        g, hval, ab, stride = self.g, self._hval, self._ab, self.grid.stride
        goal_row, goal_col = self._goal_row, self._goal_col
        straight, extra = STRAIGHT_COST, DIAGONAL_EXTRA
        heap = []
        for s in self.open_set:
            row, col = divmod(s, stride)
            dx, dy = ab[col - goal_col], ab[row - goal_row]
            h = hval[s] = straight * dx + extra * dy if dx > dy else straight * dy + extra * dx
            gs = g[s]
            heap.append((gs + epsilon * h, -gs, s, epoch))
        heapify(heap)
        self._heap = heap
        return heap[0][0] if heap else math.inf

    def _current_top(self) -> float:
        """The smallest current key on OPEN, less the drift (∞ on an empty OPEN).

        Drops stale entries and re-keys those of an older epoch until the top is current:
        stored keys are lower bounds of current ones, so a current top is the true minimum.
        """
        heap, open_set, g, hval = self._heap, self.open_set, self.g, self._hval
        epoch, km, epsilon = self._epoch, self._km, self.epsilon
        while heap:
            f, neg_g, s, e = heap[0]
            if s not in open_set or -neg_g != g[s]:
                heappop(heap)
                continue
            if e == epoch:
                return f - epsilon * km
            h = hval[s] = self._h(s)
            heapreplace(heap, (-neg_g + epsilon * (h + km), neg_g, s, epoch))
            self._rekeyed += 1
        return math.inf

    def _next_iteration(self) -> None:
        """ARA*: decrease ε, move INCONS into OPEN, logically clear CLOSED, re-key.

        The re-key visits OPEN ∪ INCONS anyway, so it also yields ε′ of the iteration that
        just finished (``_pending``) without a separate scan.
        """
        previous_epsilon = self.epsilon
        epsilon = self.epsilon = max(1.0, previous_epsilon - self.epsilon_step)
        self.open_set |= self.incons
        self.incons = set()
        self.iteration += 1
        self._km = 0
        self._epoch += 1
        epoch = self._epoch
        g, hval = self.g, self._hval
        lower = INF
        heap = []
        # An episode at ε > 1 began with a full re-key for its goal, so every cached h is
        # current.
        for s in self.open_set:
            gs = g[s]
            h = hval[s]
            if gs + h < lower:
                lower = gs + h
            heap.append((gs + epsilon * h, -gs, s, epoch))
        heapify(heap)
        self._heap = heap
        if self._pending is not None:
            self._publish(self._pending, self._bound_from(lower, self._pending, previous_epsilon))

    # -- ARA* -----------------------------------------------------------------------------------

    def improve_path(
        self, limit: int, clock: Callable[[], float] | None, deadline: float
    ) -> tuple[_Search, int]:
        """Weighted A* with the current ε until ``g[goal] <= min key``; ``(result, expansions)``."""
        g, v, bp, closed, hval = self.g, self.v, self.bp, self.closed, self._hval
        open_set, incons, heap = self.open_set, self.incons, self._heap
        epoch, km = self._epoch, self._km
        blocked = self.grid.blocked
        straight_moves, diagonal_moves = self._straight_moves, self._diagonal_moves
        ab, goal_row, goal_col = self._ab, self._goal_row, self._goal_col
        stride = self.grid.stride
        straight, diagonal, extra = STRAIGHT_COST, DIAGONAL_COST, DIAGONAL_EXTRA
        goal = self._goal
        epsilon, iteration = self.epsilon, self.iteration
        # Keys hold the drift: ``g[goal] <= g + ε·h`` reads ``g[goal] + shift <= key``.
        shift = epsilon * km
        count = rekeyed = 0
        while heap:
            f, neg_g, s, e = heap[0]
            if s not in open_set or -neg_g != g[s]:
                heappop(heap)
                continue
            if e != epoch:
                # Keyed for an older goal: a lower bound, so re-key it and look again.
                row, col = divmod(s, stride)
                dx, dy = ab[col - goal_col], ab[row - goal_row]
                h = straight * dx + extra * dy if dx > dy else straight * dy + extra * dx
                hval[s] = h
                heapreplace(heap, (-neg_g + epsilon * (h + km), neg_g, s, epoch))
                rekeyed += 1
                continue
            if g[goal] + shift <= f:
                break
            if count >= limit or (
                clock is not None and count % CLOCK_CHECK_INTERVAL == 0 and clock() >= deadline
            ):
                self._rekeyed += rekeyed
                return _Search.TIMEOUT, count
            heappop(heap)
            open_set.discard(s)
            v_s = v[s] = -neg_g
            closed[s] = iteration
            count += 1
            row, col = divmod(s, stride)
            row -= goal_row
            col -= goal_col
            # The cheap test first (a blocked cell's g stays ∞, so the move test follows). The
            # root never improves: every g in the tree exceeds g[root], so does every value.
            # Straight moves have no corner cells to test (s itself is free); diagonal ones
            # test both.
            value = v_s + straight
            for delta, mdx, mdy in straight_moves:
                t = s + delta
                if value < g[t] and not blocked[t]:
                    g[t] = value
                    bp[t] = s
                    if closed[t] != iteration:
                        open_set.add(t)
                        dx, dy = ab[col + mdx], ab[row + mdy]
                        h = straight * dx + extra * dy if dx > dy else straight * dy + extra * dx
                        hval[t] = h
                        heappush(heap, (value + epsilon * (h + km), -value, t, epoch))
                    else:
                        incons.add(t)
            value = v_s + diagonal
            for delta, ca, cb, mdx, mdy in diagonal_moves:
                t = s + delta
                if value < g[t] and not (blocked[t] or blocked[s + ca] or blocked[s + cb]):
                    g[t] = value
                    bp[t] = s
                    if closed[t] != iteration:
                        open_set.add(t)
                        dx, dy = ab[col + mdx], ab[row + mdy]
                        h = straight * dx + extra * dy if dx > dy else straight * dy + extra * dx
                        hval[t] = h
                        heappush(heap, (value + epsilon * (h + km), -value, t, epoch))
                    else:
                        incons.add(t)
        self._rekeyed += rekeyed
        return (_Search.FOUND if g[goal] < INF else _Search.NO_PATH), count

    def eps_prime(self) -> float:
        """The bound the current solution provably meets: ``(g[goal] - c0) / min (g - c0 + h)``
        over OPEN ∪ INCONS, clamped to ``[1, ε]``."""
        epsilon = self.epsilon
        if epsilon <= 1.0:
            return 1.0
        g = self.g
        hval = self._hval
        lower = INF
        for members in (self.open_set, self.incons):
            for s in members:
                f = g[s] + hval[s]
                if f < lower:
                    lower = f
        return self._bound_from(lower, g[self._goal], epsilon)

    def _bound_from(self, lower: int, g_goal: int, epsilon: float) -> float:
        """ε′ from ``lower = min (g + h)`` over OPEN ∪ INCONS, both sides less ``c0``."""
        if lower >= INF:
            return 1.0
        c0 = 0 if self._skip_offset_in_bound else self.g[self._root]
        lower -= c0
        if lower <= 0:
            return epsilon
        return max(1.0, min(epsilon, (g_goal - c0) / lower))

    def _extract(self) -> tuple[int, list[int]]:
        """The back-pointer path (ids, root first) and its cost summed edge by edge."""
        bp, root = self.bp, self._root
        straight_deltas = self._straight_deltas
        ids = [self._goal]
        u = ids[0]
        cost = 0
        while u != root:
            p = bp[u]
            if p < 0 or len(ids) > self._size:
                raise RuntimeError("I-ARA* invariant broken: back-pointers miss the root")
            # Every bp edge is a legal move: _repair deletes the states whose edge is not.
            cost += STRAIGHT_COST if u - p in straight_deltas else DIAGONAL_COST
            ids.append(p)
            u = p
        ids.reverse()
        if self._skip_offset_in_cost:
            return self.g[self._goal], ids
        return cost, ids

    def _finish_iteration(self) -> None:
        self._published_iteration = self.iteration
        g_goal = self.g[self._goal]
        if self.epsilon <= 1.0:
            self._publish(g_goal, 1.0)
        else:
            # ε′ comes with the next re-key's scan (or eps_prime() if the call ends first).
            self._pending = g_goal

    def _publish(self, g_goal: int, bound: float) -> None:
        self._pending = None
        self._bound = min(self._bound, bound)
        self.published.append((g_goal - self.g[self._root], self._bound))

    # -- the planner protocol -------------------------------------------------------------------

    def replan(
        self,
        start: Cell,
        goal: Cell,
        changed_cells: Sequence[Cell] = (),
        budget: Budget = UNLIMITED,
    ) -> Plan:
        """Plan from ``start`` to ``goal`` within ``budget``; see ``base.Planner.replan``."""
        grid = self.grid
        s = checked_index(grid, start, "start")
        t = checked_index(grid, goal, "goal")
        if self._shortcut is not None and self._use_shortcut:
            plan = self._shortcut_plan(s, t, changed_cells)
            if plan is not None:
                return plan
        self._shortcut = None
        if self._use_octile_lines and s != t and not (grid.blocked[s] or grid.blocked[t]):
            line = free_octile_line(grid, s, t)
            if line is not None:
                return self._line_plan(line, changed_cells)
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
        if self._root < 0 or (s != self._root and self.v[s] >= INF):
            self._initialize(s, t, restart_epsilon)
        elif s != self._root or t != self._goal or changed_cells:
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
                result = _Search.FOUND if found else _Search.NO_PATH
            else:
                result, n = self.improve_path(limit - count, clock, deadline)
            self._fresh_root = False
            count += n
            self._expanded_since_clear += n
            if result is _Search.TIMEOUT:
                break
            if result is _Search.NO_PATH:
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

    def _line_plan(self, line: tuple[int, ...], changed_cells: Sequence[Cell]) -> Plan:
        """The plan of a free octile line, the tree left as it is (as ``_shortcut_plan`` does).

        The line becomes the last path, so the next call may move it on; the cells changed
        meanwhile wait for the next search's repair, as a shortcut's do.
        """
        stride = self.grid.stride
        cells = tuple((u % stride - 1, u // stride - 1) for u in line)
        cost = self.grid.heuristic(line[0], line[-1])
        self._shortcut = (line, cells, cost)
        if self._root >= 0:  # without a tree, the first search starts from the grid as it is
            self._unrepaired.extend(changed_cells)
        self._new_episode_record()
        return Plan(PlanStatus.OK, cells, cost, 0, 1.0, self.name)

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
