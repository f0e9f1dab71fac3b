"""Which position setpoint to stream right now: a waypoint queue with a last-moment guard.

Pure logic behind the adapters' ``SetpointStreamer``. The caller gives waypoints in cell space;
each cycle the follower advances past waypoints the vehicle has reached, turns the current one
into local NED at the mission altitude, and checks it with ``GridFrame.contains_ned`` just before
it would go on the wire. A non-finite or off-map setpoint is counted, dropped from the queue and
replaced by the last valid one, so the autopilot never receives garbage (docs/architecture.md §6). With no
waypoints, the follower holds: it streams the position the vehicle was at when holding began.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

from companion.core.geometry import GridFrame, LocalNED
from companion.core.geometry import Point as Point
from companion.core.grid import Cell
from companion.core.pace import Pace, carrot, feed_forward_mps


def cell_centre(cell: Cell) -> Point:
    """The continuous grid point at a cell's centre."""
    return (cell[0] + 0.5, cell[1] + 0.5)


@dataclass(frozen=True, slots=True)
class SetpointChoice:
    """The follower's decision for one streaming cycle.

    Attributes:
        position: what to send, None = send nothing (no valid setpoint and no position yet).
        source: ``"waypoint"``, ``"hold"`` or ``"last_valid"`` (a fallback after a drop).
        waypoint_index: how many waypoints have been passed since the last ``set_waypoints``.
        velocity_ned: the velocity feed-forward to send with it (m/s), None = position only.
    """

    position: LocalNED | None
    source: str
    waypoint_index: int
    velocity_ned: tuple[float, float, float] | None = None


class WaypointFollower:
    """Waypoint queue + acceptance radius + the never-send-garbage guard.

    Args:
        frame: the mission's grid frame (bounds and scale).
        altitude_m: flight altitude above the NED origin; every setpoint uses it.
        acceptance_radius_cells: distance at which a waypoint counts as reached.
        pace: fly a carrot with a velocity feed-forward along the waypoints
            (``companion.core.pace``); None = the current waypoint itself, position only.

        fence_margin_cells: an on-map setpoint closer than this to the map's edge is moved
            inward to it (``map.fence_margin_m``; the separation guard keeps waypoints there
            already, so this only catches what bypassed it, e.g. a hold at the edge).

    Attributes:
        dropped_invalid: setpoints refused by the guard (non-finite or off the map).
        fenced: setpoints moved inside the fence margin.
    """

    def __init__(
        self,
        frame: GridFrame,
        altitude_m: float,
        acceptance_radius_cells: float = 0.35,
        fence_margin_cells: float = 0.0,
        pace: Pace | None = None,
    ) -> None:
        if not (math.isfinite(altitude_m) and altitude_m > 0):
            raise ValueError(f"altitude_m must be finite and > 0, got {altitude_m}")
        if not (math.isfinite(acceptance_radius_cells) and acceptance_radius_cells > 0):
            raise ValueError(f"acceptance radius must be > 0, got {acceptance_radius_cells}")
        self.frame = frame
        self.altitude_m = altitude_m
        self.acceptance_radius_cells = acceptance_radius_cells
        self.pace = pace
        self._stop_at_end = False
        self.dropped_invalid = 0
        self.fence_margin_cells = fence_margin_cells
        self.fenced = 0
        self._queue: deque[Point] = deque()
        self._passed = 0
        self._hold: LocalNED | None = None
        self._holding = True
        self._last_valid: LocalNED | None = None

    @property
    def waypoints(self) -> tuple[Point, ...]:
        """The waypoints still ahead, the current one first."""
        return tuple(self._queue)

    @property
    def last_valid(self) -> LocalNED | None:
        """The last setpoint that passed the guard."""
        return self._last_valid

    def set_waypoints(self, points: Iterable[Point], *, stop_at_end: bool = False) -> None:
        """Replace the queue with continuous grid points (cells), flown in order; with
        ``stop_at_end`` the feed-forward brakes to a stop at the last one instead of meeting
        the goal's speed there (a tracker that yields must not fly on past where it yields)."""
        self._queue = deque((float(x), float(y)) for x, y in points)
        self._stop_at_end = stop_at_end
        self._passed = 0
        self._holding = not self._queue
        self._hold = None

    def set_path(self, cells: Sequence[Cell]) -> None:
        """Replace the queue with the centres of a planner's path cells."""
        self.set_waypoints(cell_centre(c) for c in cells)

    def hold(self) -> None:
        """Forget the waypoints and stream where the vehicle is when the next cycle runs."""
        self._queue.clear()
        self._holding = True
        self._hold = None

    def _to_ned(self, point: Point) -> LocalNED:
        return self._fence(self.frame.point_to_ned(point[0], point[1], self.altitude_m))

    def _fence(self, ned: LocalNED) -> LocalNED:
        """An on-map setpoint moved inside the fence margin; anything else as it is."""
        m, frame = self.fence_margin_cells, self.frame
        if m <= 0 or not frame.contains_ned(ned):
            return ned
        x, y = frame.ned_to_point(ned)
        fx, fy = min(max(x, m), frame.width - m), min(max(y, m), frame.height - m)
        if (fx, fy) == (x, y):
            return ned
        self.fenced += 1
        return frame.point_to_ned(fx, fy, -ned.down_m)

    def _valid(self, ned: LocalNED | None) -> bool:
        return ned is not None and self.frame.contains_ned(ned)

    def _paced(self, vehicle: LocalNED | None, lead_s: float | None) -> SetpointChoice | None:
        """The carrot along the queue with its feed-forward, None without a pace or position
        (or if the carrot fails the guard)."""
        if self.pace is None or vehicle is None:
            return None
        own = self.frame.ned_to_point(vehicle)
        lookahead = (
            self.pace.lookahead_cells if lead_s is None else self.pace.lookahead_cells_for(lead_s)
        )
        ahead = carrot(own, tuple(self._queue), lookahead)
        position = self._to_ned(ahead.point)
        if not self._valid(position):
            return None
        velocity: tuple[float, float, float] | None = None
        if ahead.direction is not None:
            pace = replace(self.pace, meet_speed_mps=0.0) if self._stop_at_end else self.pace
            speed = feed_forward_mps(pace, ahead.remaining_cells * self.frame.cell_m)
            velocity = (ahead.direction[1] * speed, ahead.direction[0] * speed, 0.0)
        return SetpointChoice(position, "waypoint", self._passed, velocity)

    def next_setpoint(
        self, vehicle: LocalNED | None, lead_s: float | None = None
    ) -> SetpointChoice:
        """Decide this cycle's setpoint from the vehicle's current NED position (or None);
        ``lead_s`` is how far ahead the carrot goes in seconds of travel (None: the pace's
        ``LOOKAHEAD_S``; ``companion.core.link_delay.carrot_lead_s`` for a delayed link)."""
        if vehicle is not None and not all(
            math.isfinite(v) for v in (vehicle.north_m, vehicle.east_m, vehicle.down_m)
        ):
            vehicle = None
        if vehicle is not None:
            x, y = self.frame.ned_to_point(vehicle)
            # keep the final waypoint as the place to stay; advance past the others
            while len(self._queue) > 1:
                wx, wy = self._queue[0]
                # written as "not <=" so a NaN waypoint is never taken as reached
                if not math.hypot(wx - x, wy - y) <= self.acceptance_radius_cells:
                    break
                self._queue.popleft()
                self._passed += 1
        while self._queue:
            candidate = self._to_ned(self._queue[0])
            if self._valid(candidate):
                paced = self._paced(vehicle, lead_s)
                if paced is not None:
                    self._last_valid = paced.position
                    return paced
                self._last_valid = candidate
                return SetpointChoice(candidate, "waypoint", self._passed)
            # an offending waypoint is dropped so the valid ones behind it still get flown
            self.dropped_invalid += 1
            self._queue.popleft()
            self._passed += 1
            if not self._queue:
                self._holding = self._last_valid is None
        if self._holding:
            if self._hold is None and vehicle is not None:
                candidate = self._fence(LocalNED(vehicle.north_m, vehicle.east_m, -self.altitude_m))
                if self._valid(candidate):
                    self._hold = candidate
                else:
                    self.dropped_invalid += 1
            if self._hold is not None:
                self._last_valid = self._hold
                return SetpointChoice(self._hold, "hold", self._passed)
        return SetpointChoice(self._last_valid, "last_valid", self._passed)
