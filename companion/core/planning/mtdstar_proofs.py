"""MT-D* Lite's answers without a search: a goal chain that is provably a shortest path."""

from __future__ import annotations

from collections.abc import Sequence
from heapq import heappush

from companion.core.grid import Cell
from companion.core.planning.base import Plan, PlanStatus
from companion.core.planning.mtdstar_state import INF, UNDER, MTDState


class MTDProofs(MTDState):
    """Proofs from the octile distance, the paths they return and the goal they settle."""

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
        children, which is the search's work.) While a deletion is owed, the goal is left
        alone too if it would re-parent a state that has a g, hence perhaps a subtree: were
        that state behind the root, its subtree would escape the owed deletion with values
        measured from an old root.
        """
        g, rhs, par = self.g, self.rhs, self.par
        open_, heap = self._open, self._heap
        blocked = self.grid.blocked
        start, u = self._start, self._goal
        km, epoch, paper = self.km, self._epoch, self._paper_tie_breaking
        g_u = rhs[u]
        better = []
        for delta, cost, ca, cb in self._grid_moves:
            v = u + delta
            if (
                rhs[v] > g_u + cost
                and not (blocked[v] or blocked[u + ca] or blocked[u + cb])
                and v != start
            ):
                better.append((v, cost))
        if self._deleted_from >= 0 and any(g[v] < INF for v, _ in better):
            return
        g[u] = g_u
        self._expanded.append(u)
        open_.pop(u, None)
        for v, cost in better:
            value = g_u + cost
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
