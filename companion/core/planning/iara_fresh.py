"""I-ARA*'s first search from a fresh root at ε = 1, run as plain A* on the planner's arrays.

Right after ``IARAStar`` (re)initialises at ε = 1, OPEN holds the root alone and every other
state is unreached. ``improve_path`` is then A* with A*'s own order (keys ``g + h``, larger g
first, then the id) and A*'s stopping point (the goal at the top of OPEN), and the heuristic is
consistent, so no expanded state is ever improved (INCONS stays empty). This loop expands the
same states in the same order and leaves the same ``g``, ``v``, ``bp``, CLOSED marks, OPEN and
cached ``h``; it skips what ``improve_path`` pays for the general case (the OPEN set on every
pop and push, float keys, key epochs), and builds OPEN once, when it stops. Restarts (the first search, a tracker that left the tree)
make this their price too.
"""

from __future__ import annotations

from heapq import heappop, heappush
from typing import TYPE_CHECKING

from companion.core.grid import DIAGONAL_COST, DIAGONAL_EXTRA, INFINITE_COST, STRAIGHT_COST

if TYPE_CHECKING:
    from companion.core.planning.iara_state import IARAState

INF = INFINITE_COST


def fresh_search(planner: IARAState) -> tuple[bool, int]:
    """Expand from the just-initialised root until the goal tops OPEN; ``(found, count)``."""
    g, v, bp, closed = planner.g, planner.v, planner.bp, planner.closed
    blocked = planner.grid.blocked
    stride = planner.grid.stride
    ab, goal_row, goal_col = planner.ab_table()
    straight_moves, diagonal_moves = planner.straight_moves, planner.diagonal_moves
    straight, diagonal, extra = STRAIGHT_COST, DIAGONAL_COST, DIAGONAL_EXTRA
    root, goal, iteration = planner.root, planner.goal_id, planner.iteration
    heap: list[tuple[int, int, int]] = [(planner.h_of(root) + g[root], -g[root], root)]
    count = 0
    while heap:
        _, neg_g, s = entry = heappop(heap)
        v_s = -neg_g
        if v_s != g[s] or closed[s] == iteration:
            continue  # superseded by a better entry, or already expanded
        if s == goal:
            # The goal tops OPEN: improve_path stops here (g[goal] <= every key), unexpanded.
            heappush(heap, entry)
            break
        v[s] = v_s
        closed[s] = iteration
        count += 1
        row, col = divmod(s, stride)
        row -= goal_row
        col -= goal_col
        value = v_s + straight
        for delta, mdx, mdy in straight_moves:
            t = s + delta
            if value < g[t] and not blocked[t]:
                g[t] = value
                bp[t] = s
                dx, dy = ab[col + mdx], ab[row + mdy]
                if dx > dy:
                    heappush(heap, (value + straight * dx + extra * dy, -value, t))
                else:
                    heappush(heap, (value + straight * dy + extra * dx, -value, t))
        value = v_s + diagonal
        for delta, ca, cb, mdx, mdy in diagonal_moves:
            t = s + delta
            if value < g[t] and not (blocked[t] or blocked[s + ca] or blocked[s + cb]):
                g[t] = value
                bp[t] = s
                dx, dy = ab[col + mdx], ab[row + mdy]
                if dx > dy:
                    heappush(heap, (value + straight * dx + extra * dy, -value, t))
                else:
                    heappush(heap, (value + straight * dy + extra * dx, -value, t))
    frontier = {s: f for f, neg_g, s in heap if -neg_g == g[s] and closed[s] != iteration}
    planner.adopt_frontier(frontier)
    return g[goal] < INF, count
