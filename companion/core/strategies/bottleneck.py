"""Bottleneck assignment for a small fleet: the worst cost as low as it can be, then the least sum.

The interception strategy gives each tracker one cut-off point. What counts is the worst
tracker's predicted time (the net is only closed when its last tracker is in place), so the
assignment first minimises the largest cost (the bottleneck); among the assignments that reach
it, it takes the one with the least total cost. With costs that grow with distance a least-sum
assignment never sends two trackers across each other's paths (swapping the ends of two crossing
segments makes both shorter), so the tie-break also removes crossings.

Pure Python for the few trackers a mission has (N <= 8): the companion's lean install has no
scipy. Deterministic: ties go to the lowest row and column indices.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["bottleneck_assignment", "least_sum_assignment"]


def least_sum_assignment(cost: Sequence[Sequence[float]]) -> tuple[int, ...]:
    """The column of each row in an assignment of least total cost (Hungarian method).

    Args:
        cost: ``rows x cols`` costs with ``rows <= cols``; ``math.inf`` forbids a pair.

    Returns:
        ``columns[r]`` for every row ``r`` (distinct columns).

    Raises:
        ValueError: more rows than columns, ragged rows, or no assignment avoids ``inf``.
    """
    rows = len(cost)
    if rows == 0:
        return ()
    cols = len(cost[0])
    if any(len(row) != cols for row in cost):
        raise ValueError("every row of the cost matrix needs the same number of columns")
    if rows > cols:
        raise ValueError(f"{rows} rows cannot be assigned to {cols} columns")
    finite = [c for row in cost for c in row if math.isfinite(c)]
    # A forbidden pair costs more than any assignment of allowed ones, so it is never chosen
    # while an assignment without one exists.
    big = (max(finite, default=0.0) - min(finite, default=0.0) + 1.0) * (rows + 1)
    base = min(finite, default=0.0)
    a = [[(c - base) if math.isfinite(c) else big for c in row] for row in cost]
    # Potentials u (rows), v (columns) and the matching p (column -> row, 1-based; 0 = free).
    u = [0.0] * (rows + 1)
    v = [0.0] * (cols + 1)
    p = [0] * (cols + 1)
    way = [0] * (cols + 1)
    for i in range(1, rows + 1):
        p[0] = i
        j0 = 0
        minv = [math.inf] * (cols + 1)
        used = [False] * (cols + 1)
        while p[j0] != 0:
            used[j0] = True
            i0 = p[j0]
            delta = math.inf
            j1 = 0
            for j in range(1, cols + 1):
                if used[j]:
                    continue
                reduced = a[i0 - 1][j - 1] - u[i0] - v[j]
                if reduced < minv[j]:
                    minv[j] = reduced
                    way[j] = j0
                if minv[j] < delta:
                    delta = minv[j]
                    j1 = j
            for j in range(cols + 1):
                if used[j]:
                    u[p[j]] += delta
                    v[j] -= delta
                else:
                    minv[j] -= delta
            j0 = j1
        while j0:
            j1 = way[j0]
            p[j0] = p[j1]
            j0 = j1
    columns = [0] * rows
    for j in range(1, cols + 1):
        if p[j]:
            columns[p[j] - 1] = j - 1
    if any(not math.isfinite(cost[r][c]) for r, c in enumerate(columns)):
        raise ValueError("no assignment avoids the forbidden pairs")
    return tuple(columns)


def bottleneck_assignment(
    cost: Sequence[Sequence[float]], tie_cost: Sequence[Sequence[float]] | None = None
) -> tuple[int, ...]:
    """The column of each row: least possible largest cost, then least total ``tie_cost``.

    The threshold search tries the distinct costs in increasing order (there are at most
    ``8 x cols`` of them) and keeps the first for which every row can get a column no dearer;
    the least-sum assignment restricted to those pairs is the answer.

    Args:
        cost: ``rows x cols`` costs with ``rows <= cols``; all finite costs are allowed pairs.
        tie_cost: what the tie-break sums, same shape (default ``cost``). Give distances or
            travel times here when ``cost`` saturates (e.g. a meeting time that is the target's
            arrival for every tracker in time): their least sum is what avoids crossings.

    Returns:
        ``columns[r]`` for every row ``r`` (distinct columns).

    Raises:
        ValueError: more rows than columns, ragged rows, or no complete assignment exists.
    """
    rows = len(cost)
    if rows == 0:
        return ()
    cols = len(cost[0])
    if rows > cols or any(len(row) != cols for row in cost):
        raise ValueError(f"a {rows}-row cost matrix needs at least as many columns, all equal")
    levels = sorted({c for row in cost for c in row if math.isfinite(c)})
    lo, hi = 0, len(levels) - 1
    if hi < 0 or not _complete(cost, levels[hi]):
        raise ValueError("no complete assignment exists")
    while lo < hi:  # the least level that still admits a complete matching
        mid = (lo + hi) // 2
        if _complete(cost, levels[mid]):
            hi = mid
        else:
            lo = mid + 1
    limit = levels[lo]
    ties = cost if tie_cost is None else tie_cost
    capped = [
        [t if c <= limit else math.inf for c, t in zip(row, tie_row, strict=True)]
        for row, tie_row in zip(cost, ties, strict=True)
    ]
    return least_sum_assignment(capped)


def _complete(cost: Sequence[Sequence[float]], limit: float) -> bool:
    """Whether every row can be matched to its own column at a cost of at most ``limit``
    (augmenting paths)."""
    cols = len(cost[0])
    owner: list[int | None] = [None] * cols

    def augment(row: int, seen: list[bool]) -> bool:
        for col in range(cols):
            if cost[row][col] <= limit and not seen[col]:
                seen[col] = True
                holder = owner[col]
                if holder is None or augment(holder, seen):
                    owner[col] = row
                    return True
        return False

    return all(augment(row, [False] * cols) for row in range(len(cost)))
