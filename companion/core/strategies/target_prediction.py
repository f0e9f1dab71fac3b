"""Where the target is going, from its sightings only: a predicted track and how far to trust it.

The target's velocity is the mean of its sightings' velocities over the last
``VELOCITY_WINDOW_STEPS`` steps (their displacement where a sighting has no velocity): a planned
route flies cell centre to cell centre, so one step's heading jumps by 45° and back, and the
window smooths that; while the history is shorter, the sighting's own velocity. The track rolls that velocity forward on the belief grid for at most
``PREDICTION_HORIZON_STEPS`` steps: where the next point is in a blocked cell the target is
assumed to slide along the wall (keeping the free component of its motion at full speed), where
it would leave the map the track ends there (the target escapes), and where neither axis is
free the track stops.

The prediction is poor, and the track is only the target's own position (so the trackers fall
back to pure pursuit), when the target turned by more than ``MAX_TURN_DEG`` between the last
two windows and has not yet settled on its new heading (its last two steps agree within
``MAX_TURN_DEG``), or slowed below ``MIN_SPEED_FRACTION`` of its recent top speed, or has not
moved.
Nothing here knows the target's route file.
"""

from __future__ import annotations

import enum
import itertools
import math
from collections import deque
from dataclasses import dataclass

from companion.core.geometry import Point
from companion.core.grid import Grid
from companion.core.observation import TargetObs

__all__ = [
    "MAX_TURN_DEG",
    "MIN_SPEED_FRACTION",
    "PREDICTION_HORIZON_STEPS",
    "VELOCITY_WINDOW_STEPS",
    "PredictedTrack",
    "Quality",
    "TargetHistory",
    "predict_track",
]

#: The stated horizon: the track is predicted this many steps ahead at most.
PREDICTION_HORIZON_STEPS = 60
#: Steps of sightings averaged into one velocity estimate.
VELOCITY_WINDOW_STEPS = 2
#: A turn by more than this between the last two velocity windows makes the prediction poor.
MAX_TURN_DEG = 30.0
#: Slower than this share of the recent top speed makes the prediction poor.
MIN_SPEED_FRACTION = 0.5
#: Sightings kept: two velocity windows plus the top-speed memory.
_HISTORY_STEPS = 4 * VELOCITY_WINDOW_STEPS + 1
#: Below this speed (cells per step) the target counts as standing still.
_STILL_CELLS_PER_STEP = 1e-6


class Quality(enum.StrEnum):
    """How far the predicted track can be trusted."""

    #: Steady heading and speed: the track runs to the horizon.
    GOOD = "good"
    #: The heading changed too much recently: pure pursuit.
    TURNING = "turning"
    #: The target slowed down or stands still: pure pursuit.
    SLOWED = "slowed"


@dataclass(frozen=True, slots=True)
class PredictedTrack:
    """The target's predicted positions.

    Attributes:
        points: ``points[k]`` is where the target is predicted ``k`` steps after the sighting;
            ``points[0]`` is the sighting. One point when the prediction is poor.
        velocity_cells_per_step: the velocity that was rolled forward.
        quality: whether the track is trusted.
        escapes: the track ends because the target leaves the map there.
    """

    points: tuple[Point, ...]
    velocity_cells_per_step: Point
    quality: Quality
    escapes: bool = False


class TargetHistory:
    """The recent sightings of the target, one per step (the newest wins within a step)."""

    def __init__(self) -> None:
        self._sightings: deque[tuple[int, Point, Point | None]] = deque(maxlen=_HISTORY_STEPS)

    def record(self, step: int, target: TargetObs) -> None:
        """Remember the sighting of ``step``; an older step than the last one is ignored."""
        point = (target.x, target.y)
        velocity = None if target.vx is None or target.vy is None else (target.vx, target.vy)
        entry = (step, point, velocity)
        if self._sightings and self._sightings[-1][0] >= step:
            if self._sightings[-1][0] == step:
                self._sightings[-1] = entry
            return
        self._sightings.append(entry)

    def key(self) -> tuple[tuple[int, Point, Point | None], ...]:
        """The sightings as a hashable value (equal histories predict equal tracks)."""
        return tuple(self._sightings)

    def window_velocity(self, end: int, steps: int = VELOCITY_WINDOW_STEPS) -> Point | None:
        """Mean velocity over the ``steps`` sightings ending ``end`` entries from the newest
        (0 = the newest); None without enough sightings.

        The sightings' own velocities where every one in the window has one (live: the ADS-B
        report's, whose position is sampled at any moment within a step, so position
        differences per step jitter by a good part of a cell); else the displacement across
        the window.
        """
        items = self._sightings
        last = len(items) - 1 - end
        first = last - steps
        if first + 1 < 0:
            return None
        window = [items[i][2] for i in range(first + 1, last + 1)]
        if all(v is not None for v in window):
            velocities = [v for v in window if v is not None]
            n = len(velocities)
            return (sum(v[0] for v in velocities) / n, sum(v[1] for v in velocities) / n)
        if first < 0:
            return None
        (s0, (x0, y0), _), (s1, (x1, y1), _) = items[first], items[last]
        if s1 <= s0:
            return None
        return ((x1 - x0) / (s1 - s0), (y1 - y0) / (s1 - s0))

    def top_speed(self) -> float:
        """The highest speed among the kept sightings: their own velocities, or their
        displacements where one has none (0 with nothing to measure)."""
        best = 0.0
        for (s0, a, _), (s1, b, v) in itertools.pairwise(self._sightings):
            if v is not None:
                best = max(best, math.hypot(*v))
            elif s1 > s0:
                best = max(best, math.dist(a, b) / (s1 - s0))
        if self._sightings and self._sightings[0][2] is not None:
            best = max(best, math.hypot(*self._sightings[0][2]))
        return best


def _turn_deg(a: Point, b: Point) -> float:
    angle = math.degrees(math.atan2(b[1], b[0]) - math.atan2(a[1], a[0]))
    return abs((angle + 180.0) % 360.0 - 180.0)


def _settled(history: TargetHistory) -> bool:
    """Whether the target has settled on a heading after a turn: its last two steps'
    velocities agree within ``MAX_TURN_DEG``.

    The window comparison alone keeps a turn "turning" until the previous window has left the
    turn behind, ``2 * VELOCITY_WINDOW_STEPS - 1`` steps after it, while the target flies its
    new leg. Two agreeing single steps say the new leg has begun. A planned route's staircase
    (single steps alternating by 45°) never passes this test, so there the windows alone decide.
    """
    newest = history.window_velocity(0, steps=1)
    before = history.window_velocity(1, steps=1)
    if newest is None or before is None:
        return False
    if math.hypot(*newest) < _STILL_CELLS_PER_STEP or math.hypot(*before) < _STILL_CELLS_PER_STEP:
        return False
    return _turn_deg(before, newest) <= MAX_TURN_DEG


def predict_track(
    belief: Grid,
    target: TargetObs,
    history: TargetHistory,
    horizon_steps: int = PREDICTION_HORIZON_STEPS,
) -> PredictedTrack:
    """The target's predicted track from its sighting and history, on the belief grid."""
    start = (target.x, target.y)
    velocity = history.window_velocity(0)
    if velocity is None:
        velocity = (target.vx or 0.0, target.vy or 0.0)
    speed = math.hypot(*velocity)
    if speed < _STILL_CELLS_PER_STEP or speed < MIN_SPEED_FRACTION * history.top_speed():
        return PredictedTrack((start,), velocity, Quality.SLOWED)
    previous = history.window_velocity(VELOCITY_WINDOW_STEPS)
    turned = previous is not None and _turn_deg(previous, velocity) > MAX_TURN_DEG
    if turned and not _settled(history):
        return PredictedTrack((start,), velocity, Quality.TURNING)
    points = [start]
    vx, vy = velocity
    x, y = start
    escapes = False
    for _ in range(horizon_steps):
        nx, ny = x + vx, y + vy
        if not (0.0 <= nx < belief.width and 0.0 <= ny < belief.height):
            escapes = True
            break
        if belief.is_blocked((math.floor(nx), math.floor(ny))):
            # Slide along the wall: keep the axis that stays free, at the same speed.
            if vx and belief.is_free((math.floor(x + vx), math.floor(y))):
                vx, vy = math.copysign(speed, vx), 0.0
            elif vy and belief.is_free((math.floor(x), math.floor(y + vy))):
                vx, vy = 0.0, math.copysign(speed, vy)
            else:
                break
            nx, ny = x + vx, y + vy
            if not (0.0 <= nx < belief.width and 0.0 <= ny < belief.height):
                escapes = True
                break
            if belief.is_blocked((math.floor(nx), math.floor(ny))):
                break
        x, y = nx, ny
        points.append((x, y))
    return PredictedTrack(tuple(points), velocity, Quality.GOOD, escapes=escapes)
