"""Occupancy grid shared by every planner: cell ids, 8-connected moves and integer costs.

The grid stores a one-cell blocked border around the map, so a neighbour id is always
``index + delta`` with no bounds check: planners' inner loops stay branch-light. Cells are
``(x, y)`` with x growing East and y growing North; ``index(x, y)`` is the padded flat id
``(y + 1) * stride + (x + 1)``.

Cost model: a straight move costs ``STRAIGHT_COST`` and a diagonal ``DIAGONAL_COST``; the octile
heuristic is computed from the same two integers, so it is the exact obstacle-free distance of
the integer graph and therefore consistent. A diagonal move needs both side cells free (no
corner cutting).
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import NDArray

Cell = tuple[int, int]

STRAIGHT_COST = 10000
DIAGONAL_COST = 14142
#: Sentinel for "no path / not reached"; larger than any real path cost on any sane map.
INFINITE_COST = 1 << 62

#: What a diagonal move costs beyond a straight one (the octile heuristic's second term).
DIAGONAL_EXTRA = DIAGONAL_COST - STRAIGHT_COST

#: The eight moves as (dx, dy), straight ones first.
MOVE_OFFSETS: tuple[Cell, ...] = (
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
)


def octile_cells(a: Cell, b: Cell) -> int:
    """Octile distance between two cells in the integer cost units."""
    dx = abs(a[0] - b[0])
    dy = abs(a[1] - b[1])
    if dx < dy:
        dx, dy = dy, dx
    return STRAIGHT_COST * dx + DIAGONAL_EXTRA * dy


class Grid:
    """A mutable occupancy grid of ``width x height`` cells (True = blocked).

    Attributes:
        width: cells along x (East).
        height: cells along y (North).
        stride: row length of the padded storage (``width + 2``).
        blocked: padded occupancy, 1 = blocked; the border is always blocked.
        moves: per move ``(delta, cost, corner_a, corner_b)`` as index offsets; for straight
            moves both corners are 0 (the current cell, which is free whenever it is expanded),
            so one legality test ``not blocked[i+d] and not blocked[i+ca] and not blocked[i+cb]``
            covers all eight moves.
    """

    __slots__ = ("blocked", "height", "moves", "stride", "width")

    def __init__(self, width: int, height: int, blocked_cells: Iterable[Cell] = ()) -> None:
        if width < 1 or height < 1:
            raise ValueError(f"grid must be at least 1x1, got {width}x{height}")
        self.width = width
        self.height = height
        self.stride = width + 2
        padded = bytearray(b"\x01" * (self.stride * (height + 2)))
        for y in range(height):
            start = (y + 1) * self.stride + 1
            padded[start : start + width] = bytes(width)
        self.blocked = padded
        s = self.stride
        moves: list[tuple[int, int, int, int]] = []
        for dx, dy in MOVE_OFFSETS:
            delta = dy * s + dx
            if dx and dy:
                moves.append((delta, DIAGONAL_COST, dx, dy * s))
            else:
                moves.append((delta, STRAIGHT_COST, 0, 0))
        self.moves: tuple[tuple[int, int, int, int], ...] = tuple(moves)
        for cell in blocked_cells:
            self.blocked[self.index(*self._checked(cell))] = 1

    # -- construction and export -------------------------------------------------------------

    @classmethod
    def from_array(cls, blocked: NDArray[np.bool_] | Sequence[Sequence[bool]]) -> Grid:
        """Build a grid from a ``(height, width)`` bool array indexed ``[y, x]`` (True = blocked)."""
        array = np.asarray(blocked, dtype=bool)
        if array.ndim != 2:
            raise ValueError(f"expected a 2-D (height, width) array, got shape {array.shape}")
        height, width = array.shape
        grid = cls(width, height)
        padded = np.ones((height + 2, width + 2), dtype=np.uint8)
        padded[1:-1, 1:-1] = array.astype(np.uint8)
        grid.blocked = bytearray(padded.tobytes())
        return grid

    def to_array(self) -> NDArray[np.bool_]:
        """The occupancy as a ``(height, width)`` bool array indexed ``[y, x]``."""
        padded = np.frombuffer(bytes(self.blocked), dtype=np.uint8)
        padded = padded.reshape(self.height + 2, self.stride)
        return padded[1:-1, 1:-1].astype(bool)

    def copy(self) -> Grid:
        """An independent copy (planners get their own belief; the world keeps the truth)."""
        other = Grid.__new__(Grid)
        other.width, other.height, other.stride = self.width, self.height, self.stride
        other.moves = self.moves
        other.blocked = bytearray(self.blocked)
        return other

    # -- ids ----------------------------------------------------------------------------------

    def index(self, x: int, y: int) -> int:
        """Padded flat id of cell ``(x, y)`` (no bounds check)."""
        return (y + 1) * self.stride + x + 1

    def cell(self, index: int) -> Cell:
        """Cell ``(x, y)`` of a padded flat id."""
        row, col = divmod(index, self.stride)
        return (col - 1, row - 1)

    def in_bounds(self, cell: Cell) -> bool:
        """Whether the cell lies on the map."""
        return 0 <= cell[0] < self.width and 0 <= cell[1] < self.height

    def _checked(self, cell: Cell) -> Cell:
        if not self.in_bounds(cell):
            raise ValueError(f"cell {cell} is outside the {self.width}x{self.height} grid")
        return (int(cell[0]), int(cell[1]))

    # -- occupancy ----------------------------------------------------------------------------

    def is_blocked(self, cell: Cell) -> bool:
        """Whether the cell is blocked; cells off the map count as blocked."""
        if not self.in_bounds(cell):
            return True
        return bool(self.blocked[self.index(cell[0], cell[1])])

    def is_free(self, cell: Cell) -> bool:
        """Whether the cell is on the map and free."""
        return not self.is_blocked(cell)

    def set_blocked(self, cells: Iterable[Cell], blocked: bool = True) -> list[Cell]:
        """Mark cells blocked (or free) and return the cells whose state actually changed."""
        value = 1 if blocked else 0
        changed: list[Cell] = []
        for cell in cells:
            x, y = self._checked(cell)
            i = self.index(x, y)
            if self.blocked[i] != value:
                self.blocked[i] = value
                changed.append((x, y))
        return changed

    def apply_sensed(self, cells: Iterable[Cell]) -> list[Cell]:
        """Add sensed obstacle cells to this (belief) grid; returns the newly blocked ones."""
        return self.set_blocked(cells, blocked=True)

    def blocked_count(self) -> int:
        """Number of blocked cells on the map (the border excluded)."""
        return int(self.to_array().sum())

    # -- moves and costs ----------------------------------------------------------------------

    def neighbours(self, index: int) -> Iterator[tuple[int, int]]:
        """Legal moves out of (or, the graph being symmetric, into) a cell: ``(id, cost)``.

        A blocked cell has no incident edges, so it yields nothing.
        """
        blocked = self.blocked
        if blocked[index]:
            return
        for delta, cost, corner_a, corner_b in self.moves:
            if not (
                blocked[index + delta] or blocked[index + corner_a] or blocked[index + corner_b]
            ):
                yield index + delta, cost

    def heuristic(self, a: int, b: int) -> int:
        """Octile distance between two padded ids, in cost units."""
        ay, ax = divmod(a, self.stride)
        by, bx = divmod(b, self.stride)
        dx = abs(ax - bx)
        dy = abs(ay - by)
        if dx < dy:
            dx, dy = dy, dx
        return STRAIGHT_COST * dx + DIAGONAL_EXTRA * dy

    def step_cost(self, a: Cell, b: Cell) -> int | None:
        """Cost of the single move a→b, or None when it is not a legal move on this grid."""
        dx, dy = b[0] - a[0], b[1] - a[1]
        if (dx, dy) == (0, 0) or abs(dx) > 1 or abs(dy) > 1:
            return None
        if self.is_blocked(a) or self.is_blocked(b):
            return None
        if dx and dy:
            if self.is_blocked((a[0] + dx, a[1])) or self.is_blocked((a[0], a[1] + dy)):
                return None
            return DIAGONAL_COST
        return STRAIGHT_COST

    def path_cost(self, path: Sequence[Cell]) -> int | None:
        """Summed cost of a path of cells, or None if any step is illegal."""
        total = 0
        for a, b in itertools.pairwise(path):
            cost = self.step_cost(a, b)
            if cost is None:
                return None
            total += cost
        return total

    def __repr__(self) -> str:
        return f"Grid({self.width}x{self.height}, blocked={self.blocked_count()})"


def nearest_free_cell(grid: Grid, cell: Cell) -> Cell:
    """The free cell nearest (Euclidean) to ``cell``, clamped onto the grid first.

    Ties go to the smaller ``(dy, dx)`` offset in scan order, so the result is deterministic.

    Raises:
        ValueError: the grid has no free cell.
    """
    found = find_free_cell(grid, cell)
    if found is None:
        raise ValueError("the grid has no free cell")
    return found


def clamp_cell(grid: Grid, cell: Cell) -> Cell:
    """``cell`` moved onto the grid (each coordinate clamped)."""
    return (min(max(cell[0], 0), grid.width - 1), min(max(cell[1], 0), grid.height - 1))


def find_free_cell(grid: Grid, cell: Cell) -> Cell | None:
    """``nearest_free_cell``, or None when the grid has no free cell."""
    cx, cy = clamp_cell(grid, cell)
    if grid.is_free((cx, cy)):
        return (cx, cy)
    best: Cell | None = None
    best_d2 = math.inf
    radius = 1
    max_radius = max(grid.width, grid.height)
    # Ring r holds distances >= r, so once r*r exceeds the best found, no ring can beat it.
    while radius <= max_radius and radius * radius <= best_d2:
        for dy in range(-radius, radius + 1):
            for dx in range(-radius, radius + 1):
                if max(abs(dx), abs(dy)) != radius:
                    continue
                candidate = (cx + dx, cy + dy)
                d2 = dx * dx + dy * dy
                if d2 < best_d2 and grid.is_free(candidate):
                    best, best_d2 = candidate, d2
        radius += 1
    return best


def connected(grid: Grid, a: Cell, b: Cell) -> bool:
    """Whether a path of legal moves (the planners' graph) joins two cells; False if either is
    blocked or off the map. Breadth-first over at most every free cell once."""
    if grid.is_blocked(a) or grid.is_blocked(b):
        return False
    start, goal = grid.index(*a), grid.index(*b)
    seen = {start}
    queue = deque((start,))
    while queue:
        index = queue.popleft()
        if index == goal:
            return True
        for neighbour, _ in grid.neighbours(index):
            if neighbour not in seen:
                seen.add(neighbour)
                queue.append(neighbour)
    return False
