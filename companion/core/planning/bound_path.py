"""Shortest paths proven by the last answer: its path, bent around what blocks it, at its cost.

A planner that answered a tick ago with a shortest path knows more than the octile distance
about the next call if the tracker and the target are both still on that path (the tracker
moved along it, the target towards the tracker along it, or either stayed), and cells have
only become blocked since: a stretch of a shortest path is a shortest path between its ends,
and blocking cells never shortens one. So the stretch's cost is a lower bound now, a path
of that cost is a shortest one however it was found, and finding one needs no proof that
nothing shorter exists.

When the stretch is still free it is the answer. Where a sensed obstacle broke some of its
moves, ``path_within`` bends it around them, between the states ``BEND_MARGIN`` moves either
side, at that piece's own cost: a depth-first search that takes a move only while
``g + h <= bound`` (octile ``h``, so it enters no state off every path of that cost), the old
path's next cell first and the other moves cheapest ``f`` first, and gives up after a bounded
number of visits, when the obstacle made the trip longer. Then the planner searches as before.
On a head-on pursuit through hidden obstacles this answers most ticks a repeated A* pays for
in full (it must expand every state with ``f`` below the cost to prove it, most of the region
between tracker and target); ``docs/planner-benchmark.md`` has the figures.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

from companion.core.grid import (
    INFINITE_COST,
    Cell,
    Grid,
)
from companion.core.planning.base import Budget, Plan, PlanStatus

INF = INFINITE_COST

#: Moves either side of a stretch of broken moves between which ``PathMemory.answer`` bends the
#: last path: a sensed obstacle is rarely more than a few cells across, and a bend it does not
#: fit in only costs the call the visits of a small search before the planner's own search.
BEND_MARGIN = 8
#: How far from its ends the last path is searched for the tracker's and the target's cells.
END_REACH = 4


def visit_cap(budget: Budget) -> int:
    """The visits a bent path may cost under ``budget``: its expansions, if it limits them."""
    return INF if budget.max_expansions is None else budget.max_expansions


def path_within(
    grid: Grid,
    moves: Sequence[tuple[int, int, int, int]],
    guide: Sequence[int],
    start: int,
    goal: int,
    bound: int,
    visit_limit: int,
) -> tuple[tuple[int, ...], int, int] | tuple[None, None, int]:
    """A path ``start → goal`` costing at most ``bound``: ``(ids, cost, visits)``.

    ``(None, None, visits)`` when none was found within ``visit_limit`` state visits (there may
    be none). ``moves`` is ``grid.moves``; ``guide`` a path whose next cell is tried first
    from each of its states. ``start`` and ``goal`` are free padded ids.
    """
    blocked = grid.blocked
    following = dict(pairwise(guide))
    costs = {delta: cost for delta, cost, _, _ in moves}
    corners = {delta: (ca, cb) for delta, _, ca, cb in moves}
    heuristic = grid.heuristic

    def h(u: int) -> int:
        return heuristic(u, goal)

    if h(start) > bound:
        return None, None, 0
    best = {start: 0}
    # The DFS path: per state its g, and the moves still to try (None: not generated yet).
    path = [start]
    path_g = [0]
    pending: list[list[tuple[int, int, int]] | None] = [None]
    # The guide's next cell is tried before the state's moves are generated.
    guided = [True]
    visits = 1
    while path:
        u = path[-1]
        if u == goal:
            return tuple(path), path_g[-1], visits
        g_u = path_g[-1]
        nxt = -1
        g_next = 0
        if guided[-1]:
            guided[-1] = False
            w = following.get(u, -1)
            delta = w - u
            pair = corners.get(delta) if w >= 0 else None
            if pair is not None and not (
                blocked[w] or blocked[u + pair[0]] or blocked[u + pair[1]]
            ):
                g_w = g_u + costs[delta]
                if g_w + h(w) <= bound and g_w < best.get(w, INF):
                    nxt, g_next = w, g_w
        if nxt < 0:
            options = pending[-1]
            if options is None:
                options = []
                for delta, cost, ca, cb in moves:
                    w = u + delta
                    g_w = g_u + cost
                    if blocked[w] or blocked[u + ca] or blocked[u + cb]:
                        continue
                    f_w = g_w + h(w)
                    if f_w <= bound and g_w < best.get(w, INF):
                        # Popped from the end: cheapest f last, then larger g (deeper) last.
                        options.append((-f_w, g_w, w))
                options.sort()
                pending[-1] = options
            while options:
                _, g_w, w = options.pop()
                if g_w < best.get(w, INF):
                    nxt, g_next = w, g_w
                    break
        if nxt < 0:
            path.pop()
            path_g.pop()
            pending.pop()
            guided.pop()
            continue
        if visits >= visit_limit:
            return None, None, visits
        visits += 1
        best[nxt] = g_next
        path.append(nxt)
        path_g.append(g_next)
        pending.append(None)
        guided.append(True)
    return None, None, visits


class PathMemory:
    """A planner's last exact answer, kept while it bounds the next call's cost from below.

    ``note_changes`` must see every call's changed cells first (a freed cell can shorten
    paths, so the memory is dropped), and ``remember`` every plan returned. Only optimal plans
    (``Plan.bound == 1``) are kept, and as the plan's cells: most calls never read them, and
    only a call that finds both ends on the path turns it into ids.
    """

    def __init__(self, grid: Grid) -> None:
        self.grid = grid
        self._moves = grid.moves
        self._corners = {delta: (ca, cb) for delta, _, ca, cb in grid.moves}
        self._costs = {delta: cost for delta, cost, _, _ in grid.moves}
        self._cells: tuple[Cell, ...] = ()

    def note_changes(self, changed_cells: Sequence[Cell]) -> None:
        """Forget the last answer if one of the cells changed since became free."""
        if self._cells and changed_cells:
            grid = self.grid
            blocked, stride, width, height = grid.blocked, grid.stride, grid.width, grid.height
            for x, y in changed_cells:
                # Off-map cells are the planner's to reject; here they free nothing.
                if 0 <= x < width and 0 <= y < height and not blocked[(y + 1) * stride + x + 1]:
                    self._cells = ()
                    return

    def remember(self, plan: Plan) -> None:
        """Keep ``plan`` if it is an optimal path, else forget the last answer."""
        if plan.status is PlanStatus.OK and plan.bound == 1.0 and plan.cost is not None:
            self._cells = plan.path
        else:
            self._cells = ()

    def answer(
        self, start: int, goal: int, margin: int, max_visits: int
    ) -> tuple[tuple[int, ...], int, int] | None:
        """The stretch of the last path from ``start`` to ``goal``, bent around the moves now
        broken, if that keeps its cost: ``(ids, cost, visits)``, or None.

        Each stretch of broken moves is bent around by ``path_within`` between the states
        ``margin`` moves either side of it, at that piece's own cost; at most ``max_visits``
        states are visited in all.
        """
        cells = self._cells
        if len(cells) < 2:
            return None
        grid = self.grid
        stride = grid.stride
        # Between two calls the tracker moves a few cells along the path and the target a few
        # towards it: both ends are looked for among the path's first and last ends only, so a
        # call that cannot use the path (a target moving away) pays for a few comparisons.
        start_cell = (start % stride - 1, start // stride - 1)
        goal_cell = (goal % stride - 1, goal // stride - 1)
        count = len(cells)
        first = last = -1
        for k in range(min(END_REACH, count)):
            if cells[k] == start_cell:
                first = k
                break
        if first < 0:
            return None
        for k in range(count - 1, max(first, count - 1 - END_REACH), -1):
            if cells[k] == goal_cell:
                last = k
                break
        if last < 0:
            return None
        corners = self._corners
        costs = self._costs
        blocked = grid.blocked
        base = [(y + 1) * stride + x + 1 for x, y in cells[first : last + 1]]
        # Prefix costs along the stretch, and its broken moves.
        prefix = [0]
        broken: list[int] = []
        total = 0
        for k, (u, w) in enumerate(pairwise(base)):
            ca, cb = corners[w - u]
            total += costs[w - u]
            prefix.append(total)
            if blocked[w] or blocked[u + ca] or blocked[u + cb]:
                broken.append(k)
        if not broken:
            return tuple(base), total, 0
        # Stretches of broken moves within two margins of each other are bent around together.
        pieces: list[tuple[int, int]] = []
        for k in broken:
            lo, hi = max(0, k - margin), min(len(base) - 1, k + 1 + margin)
            if pieces and lo <= pieces[-1][1]:
                pieces[-1] = (pieces[-1][0], hi)
            else:
                pieces.append((lo, hi))
        out: list[int] = []
        done = visits = 0
        for lo, hi in pieces:
            out.extend(base[done:lo])
            segment = base[lo : hi + 1]
            limit = min(4 * len(segment), max_visits - visits)
            found, _, n = path_within(
                grid, self._moves, segment, base[lo], base[hi], prefix[hi] - prefix[lo], limit
            )
            visits += n
            if found is None:
                return None
            out.extend(found[:-1])
            done = hi
        out.extend(base[done:])
        return tuple(out), total, visits
