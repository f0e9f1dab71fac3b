"""I-ARA*'s search state: the per-state arrays, OPEN, INCONS, the root and the episode record.

``iara_star.IARAStar`` is the planner; this base holds what its parts share (the tree upkeep in
``iara_repair``, the ARA* search and its episodes in ``iara_search``, the fresh search in
``iara_fresh``), so each of them reads one set of names.
"""

from __future__ import annotations

import math
from heapq import heapify

from companion.core.grid import DIAGONAL_EXTRA, INFINITE_COST, STRAIGHT_COST, Cell, Grid
from companion.core.planning.astar import moves_with_offsets
from companion.core.planning.bound_path import PathMemory
from companion.core.planning.goal_distance import GoalDistance

INF = INFINITE_COST


class IARAState(GoalDistance):
    """The state I-ARA* keeps between calls (see ``IARAStar`` for the method)."""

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
    #: Answer from the last path bent to the lower bound its cost gives (``bound_path``); off
    #: with the lines in the tests of the tree's own upkeep.
    _use_bound_paths = True
    #: Start afresh when a changed cell cuts the goal's chain in its first half (``chain_cut``)
    #: instead of repairing; off in the tests that exercise the repair itself.
    _restart_on_cut = True
    _keep_heap = True
    _rehang_orphans = True

    def __init__(self, grid: Grid, epsilon_start: float = 2.0, epsilon_step: float = 0.5) -> None:
        if not (math.isfinite(epsilon_start) and epsilon_start >= 1.0):
            raise ValueError(f"epsilon_start must be a finite number >= 1, got {epsilon_start}")
        if not (math.isfinite(epsilon_step) and epsilon_step > 0.0):
            raise ValueError(f"epsilon_step must be a positive finite number, got {epsilon_step}")
        super().__init__(grid)
        self._memory = PathMemory(grid)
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
        # Calls answered without the tree since it last searched (``RESTART_STALE_ANSWERS``).
        self._answers_off_tree = 0
        self.iteration = 0
        # Set by a (re)initialisation at ε = 1 until the first search: ``iara_fresh``.
        self._fresh_root = False
        # Expansions since the tree was last cleared (how ``_clear_tree`` forgets it).
        self._expanded_since_clear = 0
        self.epsilon = self.epsilon_start
        self._root = -1
        self._straight_deltas = frozenset((1, -1, grid.stride, -grid.stride))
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
        self._answers_off_tree = 0
        self._root = self._goal = -1
        self._new_episode_record()

    # -- what ``iara_fresh.fresh_search`` reads and sets -------------------------------------------

    @property
    def root(self) -> int:
        """The search's root: the tracker's state id."""
        return self._root

    @property
    def straight_moves(self) -> list[tuple[int, int, int]]:
        """The straight moves as ``(delta, dx, dy)``."""
        return self._straight_moves

    @property
    def diagonal_moves(self) -> list[tuple[int, int, int, int, int]]:
        """The diagonal moves as ``(delta, corner_a, corner_b, dx, dy)``."""
        return self._diagonal_moves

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
        self._answers_off_tree = 0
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

    def _octile(self, a: int, b: int) -> int:
        stride = self.grid.stride
        dy, dx = divmod(a, stride)
        by, bx = divmod(b, stride)
        dx, dy = abs(dx - bx), abs(dy - by)
        if dx > dy:
            return STRAIGHT_COST * dx + DIAGONAL_EXTRA * dy
        return STRAIGHT_COST * dy + DIAGONAL_EXTRA * dx
