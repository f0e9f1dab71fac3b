"""Shortest paths read off the map without a search: free octile lines.

On an 8-connected grid no path from ``a`` to ``b`` costs less than the octile distance, and the
path made of ``min(|dx|, |dy|)`` diagonal moves and ``| |dx| - |dy| |`` straight ones costs
exactly that. So when such a path is free (every cell, and both corner cells of every diagonal
move), it is a shortest path, found by reading about as many cells as it has. A tracker that
trails or meets its target across open ground re-plans onto such a path nearly every tick; the
incremental planners try one before they touch their search trees (``docs/planner-benchmark.md``
has what it saves), and the trees then catch up with the moves when a search is needed.

Two shapes are tried, in this order: the diagonal moves first, then the straight ones first.
"""

from __future__ import annotations

from companion.core.grid import Grid


def free_octile_line(grid: Grid, s: int, t: int) -> tuple[int, ...] | None:
    """The ids of a free path from ``s`` to ``t`` costing the octile distance, or None.

    ``s`` and ``t`` are padded ids of free cells; ``s != t``.
    """
    stride = grid.stride
    s_row, s_col = divmod(s, stride)
    t_row, t_col = divmod(t, stride)
    dx, dy = t_col - s_col, t_row - s_row
    step_x = (dx > 0) - (dx < 0)
    step_y = (dy > 0) - (dy < 0)
    ax, ay = abs(dx), abs(dy)
    diagonal = step_y * stride + step_x
    if ax > ay:
        straight, n_diagonal, n_straight = step_x, ay, ax - ay
    else:
        straight, n_diagonal, n_straight = step_y * stride, ax, ay - ax
    blocked = grid.blocked
    # The diagonal move's corner cells, as offsets from its source.
    corner_a, corner_b = step_x, step_y * stride
    for diagonal_first in (True, False):
        ids = [s]
        u = s
        runs = ((diagonal, n_diagonal), (straight, n_straight))
        for delta, count in runs if diagonal_first else runs[::-1]:
            if delta == diagonal:
                for _ in range(count):
                    v = u + delta
                    if blocked[v] or blocked[u + corner_a] or blocked[u + corner_b]:
                        break
                    ids.append(v)
                    u = v
                else:
                    continue
                break
            for _ in range(count):
                u += delta
                if blocked[u]:
                    break
                ids.append(u)
            else:
                continue
            break
        else:
            return tuple(ids)
        if n_diagonal == 0 or n_straight == 0:
            return None  # one run only: the second shape is the same line
    return None
