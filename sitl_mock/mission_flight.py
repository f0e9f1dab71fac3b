"""Flying the stored mission: which item is current, when it is reached, where to fly.

Items flown: NAV_WAYPOINT (reached within its acceptance radius, else ``NAV_ACC_RAD`` /
``WPNAV_RADIUS``, and within 1 m of its height), NAV_TAKEOFF, NAV_LAND (flies to its position,
if it has one, then lands), NAV_RETURN_TO_LAUNCH (switches to the RTL mode); other items
(DO_CHANGE_SPEED, camera, ...) are reached at once and passed over. Each reached item is
reported (MISSION_ITEM_REACHED) and each new current item (MISSION_CURRENT).

PX4 takes off by itself when the mission starts on the ground with a waypoint; ArduPilot's
item 0 is home and is not flown, and on the ground it needs a NAV_TAKEOFF item. After the last
item the vehicle holds (PX4: AUTO.LOITER, ArduPilot: LOITER).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from companion.core.geometry import GlobalPosition, GridFrame, Point
from companion.mavlink_facts import (
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    MAV_MISSION_TYPE_MISSION,
    Flavour,
    LandedState,
)
from sitl_mock.autopilot import Autopilot
from sitl_mock.effects import Effect
from sitl_mock.mission_protocol import MissionItem, MissionProtocol
from sitl_mock.modes import PX4_HOLD, RTL_MODE
from sitl_mock.world import World

#: The mission items the mock flies; the others are passed over.
FLOWN_ITEMS = frozenset(
    {MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_TAKEOFF, MAV_CMD_NAV_LAND, MAV_CMD_NAV_RETURN_TO_LAUNCH}
)
#: A waypoint's height counts as reached within this.
ALTITUDE_ACCEPT_M = 1.0
#: A NAV_LAND item lands once this close to its position.
LAND_POSITION_ACCEPT_M = 0.5
#: Take-off height when the flavour has no ``MIS_TAKEOFF_ALT``.
DEFAULT_TAKEOFF_ALT_M = 2.5
_DEG_E7 = 1e7


def map_point(world: World, frame: GridFrame, lat_deg: float, lon_deg: float) -> Point | None:
    """Where a latitude/longitude is on the map, in cells (None: off the map)."""
    ned = frame.global_to_ned(GlobalPosition(lat_deg, lon_deg, frame.origin.alt_m))
    point = frame.ned_to_point(ned)
    grid = world.grid
    if not (0 <= point[0] < grid.width and 0 <= point[1] < grid.height):
        return None
    return point


@dataclass(frozen=True, slots=True)
class MissionEvent:
    """What the endpoint should tell: a new current item and/or an item reached."""

    current: int | None = None
    reached: int | None = None


class MissionFlight:
    """The mission state of one vehicle.

    Attributes:
        current: the current item's seq (``len(plan)`` once the mission is done).
        started: the mission is being flown (MISSION_CURRENT says ACTIVE).
    """

    def __init__(
        self,
        *,
        world: World,
        sysid: int,
        frame: GridFrame,
        autopilot: Autopilot,
        protocol: MissionProtocol,
        on_effects: Callable[[Iterable[Effect]], None],
        on_mission: Callable[[MissionEvent], None],
    ) -> None:
        self._world = world
        self._sysid = sysid
        self._frame = frame
        self._ap = autopilot
        self.protocol = protocol
        self._on_effects = on_effects
        self._on_mission = on_mission
        self.current = 0
        self.started = False
        self._version = -1

    @property
    def plan(self) -> list[MissionItem]:
        return self.protocol.plans[MAV_MISSION_TYPE_MISSION]

    def set_current(self, seq: int) -> bool:
        """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT: False if the plan has no such item."""
        if not 0 <= seq < len(self.plan):
            return False
        self._set_current(seq)
        return True

    def _set_current(self, seq: int) -> None:
        self.current = seq
        self._on_mission(MissionEvent(current=seq))

    def sync(self) -> None:
        """Pick up a newly uploaded (or cleared) plan: back to its first item, not started."""
        version = self.protocol.versions[MAV_MISSION_TYPE_MISSION]
        if version == self._version:
            return
        self._version = version
        self.started = False
        self._ap.mission_ready = bool(self.plan)
        self._set_current(self._first())

    def _first(self) -> int:
        return 1 if self._ap.flavour is Flavour.ARDUPILOT and len(self.plan) > 1 else 0

    # -- items ---------------------------------------------------------------------------------

    def _item_point(self, item: MissionItem) -> Point | None:
        if item.x == 0 and item.y == 0:
            return None
        return map_point(self._world, self._frame, item.x / _DEG_E7, item.y / _DEG_E7)

    def _item_altitude(self, item: MissionItem) -> float | None:
        if not math.isfinite(item.z):
            return None
        if item.frame in (MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            return item.z
        return item.z - self._ap.home_alt_amsl_m

    def _acceptance_m(self, item: MissionItem) -> float:
        if math.isfinite(item.param2) and item.param2 > 0:
            return item.param2
        if self._ap.flavour is Flavour.PX4:
            return self._ap.params["NAV_ACC_RAD"]
        return self._ap.params["WPNAV_RADIUS"] / 100.0

    def _distance_m(self, point: Point) -> float:
        v = self._world.vehicles[self._sysid]
        return math.dist(point, (v.x, v.y)) * self._frame.cell_m

    def _reached(self) -> None:
        """The current item is done: report it, make the next one current (or finish)."""
        self._on_mission(MissionEvent(reached=self.current))
        if self.current + 1 < len(self.plan):
            self._set_current(self.current + 1)
            return
        self.current = len(self.plan)
        self.started = False
        ap = self._ap
        hold = PX4_HOLD if ap.flavour is Flavour.PX4 else "LOITER"
        self._on_effects(ap.enter_mode(ap.modes_by_name[hold]))

    def _finish(self) -> None:
        """A landing or RTL item ends the mission (the vehicle lands)."""
        self._on_mission(MissionEvent(reached=self.current))
        self.current = len(self.plan)
        self.started = False

    # -- flying --------------------------------------------------------------------------------

    def fly(self) -> Point | None:
        """Run the current item (in the mission mode); the point to fly to (None: hold)."""
        plan = self.plan
        if self.current < len(plan):
            self.started = True
        if self._ap.flavour is Flavour.ARDUPILOT and self.current == 0 and len(plan) > 1:
            self._set_current(1)  # ArduPilot's item 0 is home: a mission starts at 1
        for _ in range(len(plan) + 1):  # items reached at once are passed in the same step
            if self.current >= len(plan):
                return None
            item = plan[self.current]
            if item.command not in FLOWN_ITEMS:
                self._reached()
                continue
            done, target = self._fly_item(item)
            if not done:
                return target
        return None

    def _fly_item(self, item: MissionItem) -> tuple[bool, Point | None]:
        """(reached, point to fly to) for one flown item."""
        ap = self._ap
        altitude = self._item_altitude(item)
        auto_takeoff = ap.flavour is Flavour.PX4 and item.command == MAV_CMD_NAV_WAYPOINT
        if not ap.in_air:
            if ap.armed and (item.command == MAV_CMD_NAV_TAKEOFF or auto_takeoff):
                default = ap.params.get("MIS_TAKEOFF_ALT", DEFAULT_TAKEOFF_ALT_M)
                ap.begin_takeoff(altitude if altitude and altitude > 0 else default)
            return False, None
        if ap.landed_state is not LandedState.IN_AIR:
            return False, None  # taking off or landing: hold
        if item.command == MAV_CMD_NAV_TAKEOFF:
            goal = altitude if altitude and altitude > 0 else ap.altitude_m
            if ap.altitude_m >= goal - ALTITUDE_ACCEPT_M:
                self._reached()
                return True, None
            ap.set_altitude_goal(goal)
            return False, None
        point = self._item_point(item)
        if item.command == MAV_CMD_NAV_WAYPOINT:
            v = self._world.vehicles[self._sysid]
            target = point if point is not None else (v.x, v.y)
            if altitude is not None:
                ap.set_altitude_goal(altitude)
            close = self._distance_m(target) <= min(self._acceptance_m(item), self._frame.cell_m)
            height_ok = altitude is None or abs(ap.altitude_m - altitude) <= ALTITUDE_ACCEPT_M
            if close and height_ok:
                self._reached()
                return True, None
            return False, target
        if item.command == MAV_CMD_NAV_LAND:
            if point is not None and self._distance_m(point) > LAND_POSITION_ACCEPT_M:
                return False, point
            self._finish()
            ap.begin_landing()
            return False, None
        self._finish()  # NAV_RETURN_TO_LAUNCH
        self._on_effects(ap.enter_mode(ap.modes_by_name[RTL_MODE[ap.flavour]]))
        return False, None
