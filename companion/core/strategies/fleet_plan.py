"""The fleet's interception plan: who meets the target where, and where the others cut it off.

Every tracker computes the whole fleet's plan from the same shared information (the positions
of all trackers, the target's predicted track, its belief grid), so on equal inputs every
tracker gets the same plan. For each tracker the *meeting time* at a point ``k`` steps along the
track is ``max(arrival, k)``: the tracker waits there if early, the target has gone if it is
late. A tracker's best meeting is the earliest such time over the track; the tracker with the
earliest best meeting is the main hunter. The others get cut-off points ahead of the main
hunter's meeting point: on the track further along it and beside it (in case the target turns),
given by a bottleneck assignment (``companion.core.strategies.bottleneck``) that minimises the
latest meeting time over them, so no tracker is sent behind the target.

Arrival times are shared by a small cache keyed by the belief's content and the tracker's
position: in the lockstep simulator every tracker has the same belief and asks the same
questions, so each is answered once per step. A hit gives exactly what a fresh computation
would, so the cache changes speed, never a result.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass

from companion.core.geometry import Point, cell_centre
from companion.core.grid import Cell, Grid
from companion.core.line_of_sight import segment_clear
from companion.core.strategies.arrival import ArrivalTimes
from companion.core.strategies.bottleneck import bottleneck_assignment
from companion.core.strategies.target_prediction import (
    PREDICTION_HORIZON_STEPS,
    PredictedTrack,
    Quality,
)
from companion.core.vtbt import intercept_point

__all__ = ["Meeting", "arrival_times", "best_meeting", "cut_off_points", "support_slots"]

#: Arrival fields kept (one per tracker position and belief content).
_CACHE_ENTRIES = 64
#: Slack on "in time" (steps): float rounding must not make a reachable point late.
_TOLERANCE_STEPS = 1e-9


@dataclass(frozen=True, slots=True)
class Meeting:
    """Where and when one tracker is predicted to meet the target.

    Attributes:
        point: the point on the predicted track to fly to.
        lead_steps: how many steps along the track it is.
        time_steps: the predicted meeting time: ``lead_steps`` when the tracker is there in
            time; otherwise the track's length plus how late it is there, so a tracker that
            cannot meet the target on the track ranks behind every one that can, by how late.
        in_time: the tracker reaches the point no later than the target.
    """

    point: Point
    lead_steps: int
    time_steps: float
    in_time: bool


class _ArrivalCache:
    """Arrival times by (belief content, position, speed); the least recently used go first."""

    def __init__(self, entries: int) -> None:
        self._entries = entries
        self._snapshots: OrderedDict[bytes, Grid] = OrderedDict()
        self._arrivals: OrderedDict[tuple[bytes, Point, float], ArrivalTimes] = OrderedDict()

    def get(self, belief: Grid, position: Point, speed: float) -> ArrivalTimes:
        content = bytes(belief.blocked) + belief.width.to_bytes(4, "little")
        key = (content, position, speed)
        found = self._arrivals.get(key)
        if found is not None:
            self._arrivals.move_to_end(key)
            return found
        snapshot = self._snapshots.get(content)
        if snapshot is None:
            # A copy: the tracker's belief changes in place, a cached answer must not.
            snapshot = belief.copy()
            self._snapshots[content] = snapshot
            if len(self._snapshots) > 8:
                self._snapshots.popitem(last=False)
        else:
            self._snapshots.move_to_end(content)
        arrivals = ArrivalTimes(snapshot, position, speed)
        self._arrivals[key] = arrivals
        if len(self._arrivals) > self._entries:
            self._arrivals.popitem(last=False)
        return arrivals


_CACHE = _ArrivalCache(_CACHE_ENTRIES)


def arrival_times(belief: Grid, position: Point, speed_cells_per_step: float) -> ArrivalTimes:
    """The (shared) arrival times of a tracker at ``position`` on ``belief``."""
    return _CACHE.get(belief, position, speed_cells_per_step)


def best_meeting(
    arrivals: ArrivalTimes, track: PredictedTrack, reach_cells: float = 0.0
) -> Meeting:
    """One tracker's best meeting with the target along the track.

    The earliest point it reaches in time; when it reaches none, the target itself (pure
    pursuit), ranked by how late it is at the point where it is least late.
    """
    speed = arrivals.speed_cells_per_step
    # Within the capture radius of a point is close enough to meet the target there.
    reach_steps = reach_cells / speed
    late: Meeting | None = None
    late_by = math.inf
    length = len(track.points)
    for k, point in enumerate(track.points):
        # The straight line is the least any flight can take: a point it cannot reach in
        # time, and cannot make less late than the best so far, needs no geodesic.
        straight = math.dist(arrivals.position, point) / speed
        if late is not None and straight - reach_steps - k >= late_by:
            continue
        arrival = arrivals.steps_to(point) - reach_steps
        if arrival <= k + _TOLERANCE_STEPS:
            return Meeting(point, k, float(k), in_time=True)
        if arrival - k < late_by - _TOLERANCE_STEPS:
            late_by = arrival - k
            late = Meeting(point, k, length + late_by, in_time=False)
    assert late is not None  # a track has at least its first point
    return Meeting(_late_aim(arrivals, track), 0, late.time_steps, in_time=False)


def _late_aim(arrivals: ArrivalTimes, track: PredictedTrack) -> Point:
    """Where a tracker that meets the target nowhere on the track aims: the lead point of
    constant-bearing pursuit where the way there is straight and clear, else the target itself
    (pure pursuit).

    Late everywhere (typically at equal speed from behind) no pursuit closes in on a straight
    leg: the target is caught when it turns. Pure pursuit falls in on the target's line behind
    it, where a turn either way leaves the tracker behind again. The lead point
    (``companion.core.vtbt.intercept_point``: the point of the target's line, up to the
    prediction's horizon, where both times to it differ least, clamped onto the map) keeps the
    tracker abreast of the target rather than behind it, so the turn the map's edge forces
    sooner or later may bring the target to it. The horizon bounds the lead as it bounds the
    track: beyond it the clamp onto the map would swing the bearing round.
    A bearing is a straight flight: where the belief blocks the straight line to the lead
    point the planner's way round loses it, and pure pursuit is kept (among obstacles,
    ``three_areas``, the lead escaped where pure pursuit caught). The track's own points do
    not serve: the least-late one is its far end, and flying there at equal speed runs
    parallel to the target and never closes in.
    """
    start = track.points[0]
    if track.quality is not Quality.GOOD or len(track.points) < 2:
        return start
    belief = arrivals.belief
    lead = intercept_point(
        start,
        track.velocity_cells_per_step,
        arrivals.position,
        arrivals.speed_cells_per_step,
        belief.width,
        belief.height,
        max_lead_steps=PREDICTION_HORIZON_STEPS,
    ).point
    # The tracker flies to the lead point's cell: its centre, clear of the map's edge.
    aim = cell_centre((math.floor(lead[0]), math.floor(lead[1])))
    return lead if segment_clear(belief, arrivals.position, aim) else start


def cut_off_points(
    track: PredictedTrack, main_lead_steps: int, spacing_cells: float, count: int
) -> list[tuple[Point, int]]:
    """Candidate cut-off points ahead of the main hunter's meeting, each with the step at which
    the target is predicted abreast of it.

    Level ``j`` (1, 2, ...) is ``j * gap`` steps further along the track, ``gap`` being the
    steps the target needs for ``spacing_cells``; each level offers the track point and the
    points one and two ``spacing_cells`` to its left and right. The outer pair gives a support
    coming from behind a way to the front that keeps clear of the main hunter's
    (``support_slots``). Levels run until there are ``count`` of them (a support each) or the
    track ends.
    """
    points = track.points
    vx, vy = track.velocity_cells_per_step
    speed = math.hypot(vx, vy)
    if speed <= 0.0 or len(points) < 2:
        return []
    gap = max(1, math.ceil(spacing_cells / speed))
    nx, ny = -vy / speed, vx / speed  # left of the heading
    out: list[tuple[Point, int]] = []
    last = len(points) - 1
    for level in range(1, count + 1):
        k = main_lead_steps + level * gap
        if k > last:
            k = last
        px, py = points[k]
        out.append(((px, py), k))
        for offset in (spacing_cells, 2 * spacing_cells):
            out.append(((px + offset * nx, py + offset * ny), k))
            out.append(((px - offset * nx, py - offset * ny), k))
        if k == last:
            break
    return out


def support_slots(
    belief: Grid,
    arrivals: Mapping[int, ArrivalTimes],
    supports: list[int],
    candidates: list[tuple[Point, int]],
    own_meetings: Mapping[int, Meeting],
    main_approach: tuple[Point, Point],
    clearance_cells: float,
    passing_cells: float = 0.0,
) -> dict[int, tuple[Point, int]]:
    """Each support's cut-off point and the target's step there: the bottleneck assignment of
    supports to the reachable, distinct candidate cells (cost: the meeting time there; among
    equally good ones the least total flight time, so no two supports cross). Supports
    left without a candidate go to their own best meeting.

    A candidate closer than ``clearance_cells`` to the main hunter's approach (the segment from
    its position to its meeting point) costs the track's length more: a support waiting there
    would make the main hunter give way to it (head-on, the track beyond the meeting point is
    the main hunter's own way in), so it is used only when nothing else is left. So is a
    candidate whose straight way from the support passes the main hunter on its way in closer
    than ``passing_cells`` and closer than the two start (both flying at their speed,
    ``_closes_in``): the separation guard gives the right of way to the tracker nearer the
    target, which on the way to a cut-off point ahead is often the support, so the main hunter
    would give way to it and meet the target late (without the guard the two would not touch).
    """
    seen: set[Cell] = set()
    usable: list[tuple[Point, int]] = []
    for point, k in candidates:
        cell = (math.floor(point[0]), math.floor(point[1]))
        if cell in seen or not belief.in_bounds(cell) or belief.is_blocked(cell):
            continue
        seen.add(cell)
        usable.append((cell_centre(cell), k))
    last_resort = float(1 + max((k for _, k in usable), default=0))
    near_approach = [_segment_distance(p, *main_approach) < clearance_cells for p, _k in usable]
    arrival = [[arrivals[s].steps_to(p) for p, _k in usable] for s in supports]
    cost = [
        [
            max(t, float(k))
            + (
                last_resort
                if near
                or _closes_in(
                    (arrivals[s].position, p),
                    main_approach,
                    arrivals[s].speed_cells_per_step,
                    passing_cells,
                )
                else 0.0
            )
            for t, (p, k), near in zip(row, usable, near_approach, strict=True)
        ]
        for s, row in zip(supports, arrival, strict=True)
    ]
    slots: dict[int, tuple[Point, int]] = {}
    reachable = [j for j in range(len(usable)) if any(math.isfinite(row[j]) for row in cost)]
    if len(reachable) >= len(supports) and supports:
        matrix = [[row[j] for j in reachable] for row in cost]
        # The tie-break sums flight times: supports in time all "cost" the target's step.
        times = [[row[j] for j in reachable] for row in arrival]
        try:
            columns = bottleneck_assignment(matrix, times)
        except ValueError:
            columns = ()
        for sysid, column in zip(supports, columns, strict=False):
            slots[sysid] = usable[reachable[column]]
    for sysid in supports:
        if sysid not in slots:
            meeting = own_meetings[sysid]
            slots[sysid] = (meeting.point, meeting.lead_steps)
    return slots


#: Time resolution (steps) of the closest approach of two straight flights.
_PASSING_SAMPLE_STEPS = 0.25


def _closes_in(
    first: tuple[Point, Point],
    second: tuple[Point, Point],
    speed_cells_per_step: float,
    passing_cells: float,
) -> bool:
    """Whether two trackers flying straight from the start to the end of ``first`` and
    ``second`` at the same speed (each waiting at its end once there) come closer than
    ``passing_cells`` and closer than they start: the guard lets a pair that is already close
    stay so, it only stops it closing in further."""
    start = math.dist(first[0], second[0])
    return _closest_approach(first, second, speed_cells_per_step) < min(passing_cells, start)


def _closest_approach(
    first: tuple[Point, Point], second: tuple[Point, Point], speed_cells_per_step: float
) -> float:
    """The least distance between two trackers flying straight from the start to the end of
    ``first`` and ``second`` at the same speed, each waiting at its end once there; sampled
    every ``_PASSING_SAMPLE_STEPS`` after the start."""
    (a0, a1), (b0, b1) = first, second
    la, lb = math.dist(a0, a1), math.dist(b0, b1)
    duration = max(la, lb) / speed_cells_per_step
    samples = max(1, math.ceil(duration / _PASSING_SAMPLE_STEPS))
    least = math.inf
    for i in range(1, samples + 1):
        flown = min(i * _PASSING_SAMPLE_STEPS, duration) * speed_cells_per_step
        ta = 1.0 if la <= flown else flown / la
        tb = 1.0 if lb <= flown else flown / lb
        pa = (a0[0] + ta * (a1[0] - a0[0]), a0[1] + ta * (a1[1] - a0[1]))
        pb = (b0[0] + tb * (b1[0] - b0[0]), b0[1] + tb * (b1[1] - b0[1]))
        least = min(least, math.dist(pa, pb))
    return least


def _segment_distance(point: Point, a: Point, b: Point) -> float:
    """Distance from ``point`` to the segment a-b."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length2 = dx * dx + dy * dy
    if length2 == 0.0:
        return math.dist(point, a)
    t = ((point[0] - a[0]) * dx + (point[1] - a[1]) * dy) / length2
    t = min(max(t, 0.0), 1.0)
    return math.dist(point, (a[0] + t * dx, a[1] + t * dy))
