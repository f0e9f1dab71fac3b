"""I-ARA*'s search: ARA*'s ImprovePath, its ε schedule and bounds, and the episodes of goals."""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from heapq import heapify, heappop, heappush, heapreplace

from companion.core.grid import DIAGONAL_COST, DIAGONAL_EXTRA, STRAIGHT_COST
from companion.core.planning.astar import CLOCK_CHECK_INTERVAL
from companion.core.planning.iara_state import INF, IARAState

#: Episodes that re-key all of OPEN after one that re-keyed most of it lazily.
FULL_REKEY_CALLS = 8


class SearchResult(enum.Enum):
    """How an ImprovePath run ended."""

    FOUND = "found"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"


class IARASearch(IARAState):
    """ImprovePath, the ε schedule and its bounds, and tree reuse step 4 (``_begin_episode``)."""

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
    ) -> tuple[SearchResult, int]:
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
                return SearchResult.TIMEOUT, count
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
        return (SearchResult.FOUND if g[goal] < INF else SearchResult.NO_PATH), count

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
