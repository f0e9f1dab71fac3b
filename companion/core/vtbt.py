"""Virtual-target-based tracking (VTB-T, paper §4, Algorithms 1–3) as pure functions.

One tracker, the one nearest to the target, is the main hunter and chases the target itself; the
others fly to *virtual targets* placed in rows above and below the target, ``t`` rows apart, to
round it up. Every tracker can run this election itself: given the same positions the result is
the same everywhere (ties go to the lowest sysid).

Frames. Our grid has y growing North ("above" = larger y). The paper's pseudo-code
uses image coordinates with y growing down: Algorithm 3 caps "above" at ``y_target`` rows, which
is the count of rows with a *smaller* y. Everything below is written in our frame and mirrored
where the paper's formulas assume theirs.

Slips in the paper fixed here (each is marked at its line):

* Algorithm 2 compares ``d_i < k_min`` and never updates ``d_min``; we compare ``d_i < d_min``
  and update it, so the result really is the nearest tracker.
* Algorithm 1 lets ``i`` run over the trackers' indices ``[1, N]`` minus the main hunter's, and
  then uses ``i`` as a *slot* index in ``y = y_target + t(i - N_above)``. Taken literally, with
  N = 3 and UAV2 as main, UAV1 lands on the target's own row and UAV3 two spacings away, on one
  side only. The evident intent (Fig. 3 and the text: "half above, half below") is a column of
  N slots ``i = 0..N-1`` with the main hunter in slot ``N_above`` (the target itself) and the
  non-main trackers in the other N-1 slots: ``N_above`` above, ``N_below`` below. So ``i`` runs
  over the non-main *slots*, and which tracker gets which slot is a separate choice (below).
* Algorithm 3 caps the number of virtual targets above by the number of *rows* above the target,
  ignoring the spacing ``t``; with ``t > 1`` the slots would overflow the map edge. We cap by the
  number of slots that fit, ``rows // t`` (``spacing_t=1`` gives the paper's arithmetic exactly).
  If neither side has room (a map shorter than the formation) the surplus slots are clamped onto
  the edge row by Algorithm 1's clamp.
* Algorithm 1's obstacle loop ``while G[x][y] is obstacle and x < w: x += 1`` indexes one past
  the map; we stop at ``w - 1`` (the text: "fixed at the right boundary"), and clamp x and y into
  the map first. A slot still blocked at the right edge is returned as is; the pursuer moves its
  goal to the nearest free cell.

Kept as in the paper: the x formula ``x = x_target + |N_above - i| - 1``. With ``j = |N_above - i|``
the slot's distance (in slots) from the target row, ``x = x_target + j - 1``: the nearest rows sit
in the target's column and each further row one column further ahead (+x, where the target flies),
a chevron opening in the direction of flight. That is a sensible net, so it is not "corrected".

Slot assignment. ``assignment="paper"`` gives the non-main trackers, sorted by sysid, the slots
from the top (North) down; this is the paper's order (tracker index order) made deterministic.
``assignment="hungarian"`` instead minimises the summed Euclidean distance trackers→slots
(``scipy.optimize.linear_sum_assignment``), which avoids trackers crossing each other.

Prediction (beyond the paper, ``intercept_point``): aim where the target will be after the lead
time ``k`` that best matches the pursuer's own time to get there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np

from companion.core.geometry import Point, cell_centre
from companion.core.grid import Cell, Grid

Assignment = Literal["paper", "hungarian"]


@dataclass(frozen=True, slots=True)
class VtAssignment:
    """One VTB-T election: who the main hunter is and every tracker's (virtual) target.

    Attributes:
        term: increases when the main hunter changes; receivers prefer the newest term. The pure
            functions take it as an input; the pursuer uses the step at which the current main
            hunter was first elected, which is monotonic and the same on every tracker that saw
            the same positions.
        main: sysid of the main hunter; ``targets[main]`` is the target's (base) cell.
        targets: goal cell per tracker sysid, main hunter included.
        base: the target cell the slots were built around (the predicted cell with prediction).
        step: the observation step at which it was computed (for staleness checks).
    """

    term: int
    main: int
    targets: Mapping[int, Cell]
    base: Cell | None = None
    step: int = 0


@dataclass(frozen=True, slots=True)
class Intercept:
    """Where to aim to meet a moving target, and how many steps ahead that is."""

    point: Point
    lead_steps: int


def _check_finite(label: str, point: Point) -> None:
    if not (math.isfinite(point[0]) and math.isfinite(point[1])):
        raise ValueError(f"{label} position {point} is not finite")


def nearest_tracker(positions: Mapping[int, Point], target: Point) -> int:
    """The sysid of the tracker nearest to the target (paper Algorithm 2, corrected).

    Args:
        positions: tracker sysid → position ``(x, y)`` in cells.
        target: the target position in cells.

    Returns:
        The nearest tracker's sysid; on equal distances the lowest sysid.

    Raises:
        ValueError: no trackers, or a non-finite position.
    """
    if not positions:
        raise ValueError("nearest_tracker needs at least one tracker position")
    _check_finite("target", target)
    d_min = math.inf
    k_min: int | None = None
    # Ascending sysid plus a strict comparison is the tie-break: the first (lowest) one stays.
    for sysid in sorted(positions):
        position = positions[sysid]
        _check_finite(f"tracker {sysid}", position)
        d_i = math.hypot(position[0] - target[0], position[1] - target[1])
        # Paper line 5 reads "d_i < k_min" and never updates d_min: compare and update d_min.
        if d_i < d_min:
            d_min = d_i
            k_min = sysid
    assert k_min is not None  # every distance is finite, so the first one is < inf
    return k_min


def targets_above(n: int, target_y: int, height: int, *, spacing_t: int = 1) -> int:
    """How many virtual targets go above (North of) the target (paper Algorithm 3).

    Half the non-main trackers go above and the rest below; when one side runs out of room at
    the map edge, the other side takes the surplus (paper lines 4–11).

    Args:
        n: number of trackers, main hunter included.
        target_y: the target's row (our frame: y grows North).
        height: map height in cells.
        spacing_t: rows between virtual targets. The paper has no such argument and counts rows;
            we count the slots that fit, ``rows // spacing_t`` (1 = the paper exactly).

    Returns:
        ``N_above``; ``N_below = n - 1 - N_above``.

    Raises:
        ValueError: ``n < 1``, ``spacing_t < 1`` or ``target_y`` outside ``0..height-1``.
    """
    if n < 1:
        raise ValueError(f"need at least one tracker, got n={n}")
    if spacing_t < 1:
        raise ValueError(f"spacing_t must be >= 1, got {spacing_t}")
    if not 0 <= target_y < height:
        raise ValueError(f"target_y {target_y} is outside 0..{height - 1}")
    # The paper's "y_target" (rows above, y down) is our rows North; its
    # "height - y_target - 1" (rows below) is our target_y.
    room_above = (height - 1 - target_y) // spacing_t
    room_below = target_y // spacing_t
    n_above = n // 2
    n_below = n - n_above - 1  # the main hunter sits on the target, in no slot
    if n_above > room_above:
        n_below += n_above - room_above
        n_above = room_above
    if n_below > room_below:
        n_above += n_below - room_below
        n_below = room_below
    return n_above


def slot_cells(n: int, n_above: int, target_cell: Cell, grid: Grid, spacing_t: int) -> list[Cell]:
    """The N-1 virtual-target cells, top (North) to bottom (Algorithm 1 lines 4–10).

    Slot ``i`` in ``0..n-1`` except ``n_above`` (the main hunter's, on the target) sits
    ``n_above - i`` spacings North of the target and ``|n_above - i| - 1`` columns ahead of it;
    it is clamped into the map and then shifted right past obstacles, stopping at the right edge.
    """
    x_target, y_target = target_cell
    width, height = grid.width, grid.height
    cells: list[Cell] = []
    for i in range(n):
        if i == n_above:
            continue
        x = x_target + abs(n_above - i) - 1
        # Mirrored from the paper's y + t(i - N_above) because our y grows North.
        y = y_target + spacing_t * (n_above - i)
        x = min(max(x, 0), width - 1)
        y = min(max(y, 0), height - 1)
        while grid.is_blocked((x, y)) and x < width - 1:
            x += 1
        cells.append((x, y))
    return cells


def virtual_targets(
    positions: Mapping[int, Point],
    target_cell: Cell,
    grid: Grid,
    spacing_t: int,
    *,
    main: int | None = None,
    assignment: Assignment = "paper",
    term: int = 0,
) -> VtAssignment:
    """Elect the main hunter and give every other tracker a virtual target (Algorithm 1).

    Args:
        positions: tracker sysid → position ``(x, y)`` in cells, main hunter included.
        target_cell: the target's cell (or its predicted cell), the base of the formation.
        grid: the tracker's belief grid (obstacles known so far) for the shift-right rule.
        spacing_t: the paper's interval ``t``, rows between virtual targets.
        main: the main hunter if already elected; default ``nearest_tracker`` to the centre of
            ``target_cell``.
        assignment: ``"paper"`` (non-main trackers by ascending sysid, slots top-down) or
            ``"hungarian"`` (minimum summed tracker→slot distance).
        term: passed through to the result.

    Returns:
        The assignment; ``targets[main] == target_cell``.

    Raises:
        ValueError: no trackers, ``main`` not among them, the target cell off the grid, or
            ``spacing_t < 1``.
    """
    if not positions:
        raise ValueError("virtual_targets needs at least one tracker position")
    if not grid.in_bounds(target_cell):
        raise ValueError(
            f"target cell {target_cell} is outside the {grid.width}x{grid.height} grid"
        )
    if main is None:
        main = nearest_tracker(positions, cell_centre(target_cell))
    elif main not in positions:
        raise ValueError(f"main hunter {main} is not among the trackers {sorted(positions)}")
    n = len(positions)
    n_above = targets_above(n, target_cell[1], grid.height, spacing_t=spacing_t)
    slots = slot_cells(n, n_above, target_cell, grid, spacing_t)
    others = sorted(sysid for sysid in positions if sysid != main)
    targets: dict[int, Cell] = {main: target_cell}
    if assignment == "paper":
        targets.update(zip(others, slots, strict=True))
    elif assignment == "hungarian":
        if others:
            # scipy comes with the optional ``sim`` extra: only this assignment needs it
            from scipy.optimize import linear_sum_assignment

            cost = np.array(
                [
                    [math.dist(positions[sysid], cell_centre(slot)) for slot in slots]
                    for sysid in others
                ]
            )
            rows, cols = linear_sum_assignment(cost)
            for row, col in zip(rows, cols, strict=True):
                targets[others[int(row)]] = slots[int(col)]
    else:
        raise ValueError(f"unknown assignment {assignment!r}; expected 'paper' or 'hungarian'")
    return VtAssignment(
        term=term, main=main, targets=dict(sorted(targets.items())), base=target_cell
    )


def intercept_point(
    target: Point,
    velocity_cells_per_step: Point,
    pursuer: Point,
    speed_cells_per_step: float,
    width: int,
    height: int,
    *,
    max_lead_steps: int | None = None,
) -> Intercept:
    """Where to aim to meet a target moving at constant velocity (beyond the paper).

    Picks the integer lead time ``k`` minimising ``| |p_target + k·v - p_own| / speed - k |``, the
    mismatch between the target's and the pursuer's time to the aim point (the first, i.e.
    earliest, ``k`` on ties), then clamps the point onto the map.

    Args:
        target: the target position in cells.
        velocity_cells_per_step: the target's velocity estimate.
        pursuer: the pursuer's position in cells.
        speed_cells_per_step: the pursuer's speed (> 0).
        width: map width in cells (for the clamp and the default horizon).
        height: map height in cells.
        max_lead_steps: the horizon; default ``2 * (width + height)``, long enough to cross the
            map at half a cell per step.

    Raises:
        ValueError: non-finite inputs or a non-positive speed.
    """
    _check_finite("target", target)
    _check_finite("target velocity", velocity_cells_per_step)
    _check_finite("pursuer", pursuer)
    if not (math.isfinite(speed_cells_per_step) and speed_cells_per_step > 0):
        raise ValueError(f"pursuer speed must be positive, got {speed_cells_per_step}")
    horizon = 2 * (width + height) if max_lead_steps is None else max(0, max_lead_steps)
    vx, vy = velocity_cells_per_step
    best_k = 0
    best_mismatch = math.inf
    for k in range(horizon + 1):
        ax, ay = target[0] + k * vx, target[1] + k * vy
        mismatch = abs(math.hypot(ax - pursuer[0], ay - pursuer[1]) / speed_cells_per_step - k)
        if mismatch < best_mismatch:
            best_mismatch, best_k = mismatch, k
    ax = target[0] + best_k * vx
    ay = target[1] + best_k * vy
    # Just inside the far edges, so floor() of the point is always a map cell.
    ax = min(max(ax, 0.0), math.nextafter(float(width), 0.0))
    ay = min(max(ay, 0.0), math.nextafter(float(height), 0.0))
    return Intercept(point=(ax, ay), lead_steps=best_k)
