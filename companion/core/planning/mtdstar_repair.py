"""MT-D* Lite's tree upkeep: deleting what no longer hangs off the root, repairing flips."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from heapq import heappush

from companion.core.grid import Cell
from companion.core.planning.astar import checked_index, neighbours_all_at_least
from companion.core.planning.chain_cut import cut_in_first_half
from companion.core.planning.mtdstar_state import INF, MTDState

#: A search owed the deletions of this many root moves (a tracker answered from proven paths
#: meanwhile) starts afresh instead: the owed part is the trail behind the tracker, which a
#: forward search towards a target ahead never needs, and deleting it state by state costs
#: more than the fresh search (``docs/planner-benchmark.md``).
RESTART_OWED_MOVES = 8


class MTDRepairs(MTDState):
    """Optimized deletion (the paper's), owed deletions, and the repair of changed cells."""

    #: Owed root moves after which a search starts afresh (a test switch may raise it).
    _restart_owed_moves = RESTART_OWED_MOVES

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
        par[start] = -1
        deleted = [old_start]
        self._delete_below(deleted, 0)
        blocked = self.grid.blocked
        moves = self._grid_moves
        heap = self._heap
        h = self._h
        km, epoch = self.km, self._epoch
        paper = self._paper_tie_breaking
        stride = self.grid.stride
        for u in deleted:
            if blocked[u]:
                continue
            # Most of a deleted trail has no kept neighbour: one read of all eight first.
            if neighbours_all_at_least(g, u, stride, INF):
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

    def _delete_below(self, deleted: list[int], first: int) -> None:
        """Delete ``deleted[first:]`` and their par-subtrees, appending what it deletes.

        The list grows while it is read. Each state joins once, from its parent, and clearing
        par on visit ends a transient cycle. Only a state with a finite g can be a parent (par
        is only ever set to such a state, and a state raised to g = ∞ hands its children to
        other parents at once), so the OPEN leaves of the tree skip the scan.
        """
        g, rhs, par = self.g, self.rhs, self.par
        open_ = self._open
        deltas = self._deltas
        i = first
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
                    v = u + delta
                    if par[v] == u:
                        deleted.append(v)

    def _delete_behind(self) -> None:
        """Run the optimized deletion the moves since the last search put off, in one pass.

        A tracker answered from proven paths moves root to root along them; every old root
        is an ancestor of the new one, so one deletion from the oldest removes exactly what
        deleting at every move would have, and the states it re-queues are rated once.
        """
        self._moves_owed = 0
        if self._deleted_from >= 0:
            old_start, self._deleted_from = self._deleted_from, -1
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
        if self._moves_owed >= self._restart_owed_moves:
            # The search restarts anyway: what the tree would learn here is wasted.
            self._restart = True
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
        if not self._lazy_repair and self._cut_near_root(touched, broken):
            self._restart = True
            return
        # A repair reads g across the whole tree, so the tree must have its present root.
        self._last_proof = None
        self._delete_behind()
        deleted: list[int] = []
        if not self._lazy_repair:
            for s in touched:
                if broken(s):
                    deleted.append(s)
                    self._delete_below(deleted, len(deleted) - 1)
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

    def _cut_near_root(self, suspects: set[int], broken: Callable[[int], bool]) -> bool:
        """Whether a broken edge cuts the goal's chain in the first half of its cost."""
        if self.rhs[self._goal] >= INF:
            return False
        return cut_in_first_half(
            self.par, self.rhs, self._start, self._goal, suspects, broken, self._size
        )
