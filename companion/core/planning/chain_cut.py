"""Where a sensed obstacle cuts the goal's chain in a search tree rooted at the tracker.

The tracker senses obstacles around itself, at the root of the planners' forward searches. A
cut in the first half of the goal's chain puts the goal and most of what the search reached
behind it, and deleting, re-rating and re-expanding all that costs more than a fresh search,
which re-expands only the first half again, at plain A*'s price per state (``mtdstar_fresh``,
``iara_fresh``). Both planners start afresh on such a cut (``docs/planner-benchmark.md``).
"""

from __future__ import annotations

from collections.abc import Callable, Container, Sequence


def cut_in_first_half(
    parent: Sequence[int],
    value: Sequence[int],
    root: int,
    goal: int,
    suspects: Container[int],
    broken: Callable[[int], bool],
    limit: int,
) -> bool:
    """Whether a state on the chain ``goal → root`` whose ``broken`` parent edge hangs off a
    state in the first half of the chain's cost (``value`` grows from root to goal).

    Only the ``suspects`` (the states next to a changed cell: no other edge changed) are
    tested with ``broken``. ``parent`` holds each state's parent (-1: none); ``limit`` caps the
    walk (a transient cycle ends it). ``value[goal]`` must be finite.
    """
    half = value[root] + (value[goal] - value[root]) // 2
    v = goal
    for _ in range(limit):
        if v == root:
            return False
        p = parent[v]
        if p < 0:
            return False
        if v in suspects and broken(v):
            return value[p] <= half
        v = p
    return False
