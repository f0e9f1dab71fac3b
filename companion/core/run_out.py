"""Whether a tracker may fly on through the end of its waypoints, or must stop there.

A tracker's goal moves (the target or a virtual target), so the end of its polyline is normally
a meeting: it keeps the goal's speed through the last waypoint instead of braking to a stop
(``companion.core.pace``, ``sitl_mock.dynamics.rendezvous_speed_cells``). Past that point it is
off the checked polyline: with an acceleration limit it brakes along its last leg over the
*run-out*, ``meet_speed² / (2 · acceleration)``, through cells nobody checked. The end of a
polyline is often exactly where checking stopped: the edge of what the tracker knows to be free
(``companion.core.path_following``), a cell centre beside a wall, the fence. Flying on there is
how trackers entered obstacles they had never seen and left the map.

So the meeting speed is kept only when the whole run-out, along the last leg, lies in a corridor
the caller knows to be free (``KnownFree.corridor_clear``, with its shortcut clearance, the
same test every shortcut passes); otherwise the tracker brakes to a stop at its last waypoint.
A last leg of no length (a hold) gives no direction to check: the vehicle would coast along its
current velocity, so that is a stop too. Without an acceleration limit the run-out is zero:
the vehicle stops dead at its last waypoint and nothing needs checking.

PURE: points in cells.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from companion.core.geometry import Point
from companion.core.pace import Pace

if TYPE_CHECKING:
    from companion.core.mission import Mission
    from companion.core.separation import Corridor

__all__ = ["RunOut"]

#: A last leg shorter than this (cells) gives no direction to brake along.
_MIN_LEG_CELLS = 1e-6


@dataclass(frozen=True, slots=True)
class RunOut:
    """How far a tracker flies on past its last waypoint before it has braked from the meeting
    speed (see the module docstring).

    Attributes:
        cells: the run-out, cells; 0 without an acceleration limit or a meeting speed.
    """

    cells: float

    @classmethod
    def for_mission(cls, mission: Mission) -> RunOut:
        """The run-out of the mission's trackers."""
        pace = Pace.of_mission(mission)
        accel = pace.acceleration_mps2
        if accel is None or accel <= 0 or pace.meet_speed_mps <= 0:
            return cls(0.0)
        return cls(pace.meet_speed_mps**2 / (2 * accel) / mission.map.cell_m)

    def stops(self, own: Point, waypoints: Sequence[Point], corridor: Corridor) -> bool:
        """Whether a tracker at ``own`` flying ``waypoints`` must stop at the last one: its
        run-out along the last leg is not all in ``corridor`` (or there is no last leg)."""
        if self.cells <= 0 or not waypoints:
            return False
        end = waypoints[-1]
        start = waypoints[-2] if len(waypoints) > 1 else own
        leg = math.hypot(end[0] - start[0], end[1] - start[1])
        if leg <= _MIN_LEG_CELLS:
            return True
        f = self.cells / leg
        beyond = (end[0] + (end[0] - start[0]) * f, end[1] + (end[1] - start[1]) * f)
        return not corridor(end, beyond)
