"""MT-D* Lite's first search from a fresh root, run as plain A* on the planner's arrays.

Right after ``MTDStarLite`` (re)initialises, every state but the root has ``g = rhs = ∞``, ``km``
is 0 and OPEN holds the root alone. The general loop then only ever meets over-consistent
states with current keys, and its keys ``(g + h, -g)`` with the state id as the last tie-break
are A*'s own order: this loop expands exactly the states that loop would, in the same order,
and leaves the same ``g``, ``rhs`` and ``par``. It skips what that loop pays for the cases a
fresh search never has (the OPEN dict on every push, key epochs, under-consistent states) and
builds the OPEN dict once, from the heap, when it stops. A repair that deletes most of the tree
re-initialises, so this is the price of those ticks too; the benchmark
(``docs/planner-benchmark.md``) measured the general loop at 1.6–1.7 times A*'s time there.
"""

from __future__ import annotations

from heapq import heappop, heappush
from typing import TYPE_CHECKING

from companion.core.grid import DIAGONAL_COST, DIAGONAL_EXTRA, INFINITE_COST, STRAIGHT_COST
from companion.core.planning.astar import CLOCK_CHECK_INTERVAL, clock_deadline, expansion_limit
from companion.core.planning.base import Budget

if TYPE_CHECKING:
    from companion.core.planning.mtdstar_state import MTDState

INF = INFINITE_COST


def fresh_search(planner: MTDState, budget: Budget) -> tuple[bool, int]:
    """Expand from the just-initialised root until the goal is expanded; ``(finished, count)``.

    ``finished`` is False when the budget ran out first; OPEN then holds the frontier, as the
    general loop would leave it, and the next call resumes with that loop.
    """
    g, rhs, par = planner.g, planner.rhs, planner.par
    blocked = planner.grid.blocked
    stride = planner.grid.stride
    ab, goal_row, goal_col = planner.ab_table()
    straight_moves, diagonal_moves = planner.straight_moves, planner.diagonal_moves
    straight, diagonal, extra = STRAIGHT_COST, DIAGONAL_COST, DIAGONAL_EXTRA
    start, goal = planner.root, planner.goal_id
    limit = expansion_limit(budget)
    clock, deadline = clock_deadline(budget)
    heap: list[tuple[int, int, int]] = [(planner.h_of(start) + rhs[start], -rhs[start], start)]
    expanded: list[int] = []
    # One comparison per expansion: the next count at which budget or clock is checked.
    checkpoint = 0 if clock is not None else limit
    count = 0
    finished = True  # unless the budget runs out; an empty OPEN means no path
    while heap:
        entry = heappop(heap)
        u = entry[2]
        rhs_u = -entry[1]
        if rhs_u != rhs[u] or g[u] < INF:
            continue  # superseded by a better entry, or already expanded
        if count >= checkpoint:
            if count >= limit or (clock is not None and clock() >= deadline):
                heappush(heap, entry)
                finished = False
                break
            checkpoint = min(limit, count + CLOCK_CHECK_INTERVAL) if clock else limit
        count += 1
        g[u] = rhs_u
        expanded.append(u)
        row, col = divmod(u, stride)
        row -= goal_row
        col -= goal_col
        value = rhs_u + straight
        for delta, mdx, mdy in straight_moves:
            s = u + delta
            if rhs[s] > value and not blocked[s] and s != start:
                par[s] = u
                rhs[s] = value
                dx, dy = ab[col + mdx], ab[row + mdy]
                if dx > dy:
                    heappush(heap, (value + straight * dx + extra * dy, -value, s))
                else:
                    heappush(heap, (value + straight * dy + extra * dx, -value, s))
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
                dx, dy = ab[col + mdx], ab[row + mdy]
                if dx > dy:
                    heappush(heap, (value + straight * dx + extra * dy, -value, s))
                else:
                    heappush(heap, (value + straight * dy + extra * dx, -value, s))
        if u == goal:
            break
    planner.adopt_frontier(
        [(f, neg, u) for f, neg, u in heap if -neg == rhs[u] and g[u] >= INF], expanded
    )
    return finished, count
