"""I-ARA*'s tree upkeep: re-rooting at the tracker's new cell and repairing changed cells."""

from __future__ import annotations

from collections.abc import Sequence
from heapq import heapify, heappop, heappush

from companion.core.grid import Cell
from companion.core.planning.astar import checked_index, neighbours_all_at_least
from companion.core.planning.chain_cut import cut_in_first_half
from companion.core.planning.iara_state import INF, IARAState


class IARARepairs(IARAState):
    """Tree reuse steps 1–3 (``_reroot``) and the repair of changed cells (``_repair``)."""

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
        # Step 3: the fringe — deleted states with an expanded (kept) predecessor. Most of a
        # deleted trail has none: one read of all eight neighbours first.
        stride = self.grid.stride
        for d in deleted:
            if blocked[d]:
                continue
            if neighbours_all_at_least(v, d, stride, INF):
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

    def _cut_near_root(self, changed_cells: Sequence[Cell]) -> bool:
        """Whether an edge no longer legal cuts the goal's chain in its first half
        (``chain_cut``): the search then starts afresh instead of repairing."""
        goal = self._goal
        g, bp, blocked, corners = self.g, self.bp, self.grid.blocked, self._corners
        if goal < 0 or g[goal] >= INF:
            return False
        grid = self.grid
        stride, width, height = grid.stride, grid.width, grid.height
        suspects = set()
        for x, y in changed_cells:
            if 0 <= x < width and 0 <= y < height:
                c = (y + 1) * stride + x + 1
                suspects.add(c)
                suspects.update(c + delta for delta in self._deltas)

        def broken(v: int) -> bool:
            p = bp[v]
            ca, cb = corners[v - p]
            return bool(blocked[v] or blocked[p] or blocked[p + ca] or blocked[p + cb])

        return cut_in_first_half(bp, g, self._root, goal, suspects, broken, self._size)
