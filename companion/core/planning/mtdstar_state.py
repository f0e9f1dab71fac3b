"""MT-D* Lite's search state: the per-state arrays, keys, OPEN and the root bookkeeping.

``mtdstar_lite.MTDStarLite`` is the planner; this base holds what its parts share (the repair
in ``mtdstar_repair``, the answers without a search in ``mtdstar_proofs``, the fresh search in
``mtdstar_fresh``), so each of them reads one set of names.
"""

from __future__ import annotations

from heapq import heapify, heappush

from companion.core.grid import (
    DIAGONAL_EXTRA,
    INFINITE_COST,
    STRAIGHT_COST,
    Cell,
    Grid,
)
from companion.core.planning.astar import moves_with_offsets
from companion.core.planning.bound_path import PathMemory
from companion.core.planning.goal_distance import GoalDistance

INF = INFINITE_COST
#: Shifts an under-consistent state's second key component below every over-consistent one.
UNDER = 2 * INFINITE_COST

#: ``(k1, k2, id, epoch)``: the key, the state, and the goal epoch the key was computed in.
Entry = tuple[int, int, int, int]


def frontier_entries(
    frontier: list[tuple[int, int, int]], km: int, epoch: int
) -> tuple[dict[int, tuple[int, int, int, int]], list[tuple[int, int, int, int]]]:
    """OPEN's dict and heap for A*-style ``(f, -g, id)`` frontier entries (one per state)."""
    open_: dict[int, tuple[int, int, int, int]] = {}
    for f, neg, u in frontier:
        if u not in open_:
            open_[u] = (f + km, neg, u, epoch)
    heap = list(open_.values())
    heapify(heap)
    return open_, heap


class MTDState(GoalDistance):
    """The state MT-D* Lite keeps between calls (see ``MTDStarLite`` for the method)."""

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
    #: Answer from a free octile line before the tree (``octile_line``); tests of the tree's
    #: own upkeep switch it off, so that open maps still exercise the tree.
    _use_octile_lines = True
    #: Answer from the last path bent to the lower bound its cost gives (``bound_path``); off
    #: with the lines in the tests of the tree's own upkeep.
    _use_bound_paths = True

    def __init__(self, grid: Grid) -> None:
        super().__init__(grid)
        self._memory = PathMemory(grid)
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
        # The oldest root a deletion is owed for (-1: none), and for how many moves; see
        # ``_delete_behind``.
        self._deleted_from = -1
        self._moves_owed = 0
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
