"""The mission and geofence examples on the legacy API (see mavsdk_legacy_examples.py)."""

from __future__ import annotations

import asyncio
import math
import warnings

from mavsdk_legacy_drone import Run, check, first, near, observe_is_in_air, printing, within

with warnings.catch_warnings():  # the rename notice, see mavsdk_legacy_drone
    warnings.simplefilter("ignore", FutureWarning)
    from mavsdk.geofence import Circle, FenceType, GeofenceData, Point, Polygon
    from mavsdk.mission import MissionItem, MissionPlan
    from mavsdk.mission_raw import MissionItem as RawMissionItem
    from mavsdk.mission_raw import MissionRawError

#: The mission example's waypoints (the follow-me example's fake target locations too).
MISSION_POINTS = [
    (47.398039859999997, 8.5455725400000002),
    (47.398036222362471, 8.5450146439425509),
    (47.397825620791885, 8.5450092830163271),
]
MAV_FRAME_GLOBAL_INT = 5
MAV_MISSION_TYPE_RALLY = 2
MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION = 5003
MAV_CMD_NAV_RALLY_POINT = 5100


def _item(lat: float, lon: float, altitude_m: float, action: object) -> MissionItem:
    """The example's MissionItem: 25 m, 10 m/s, fly-through, everything else unset."""
    nan = math.nan
    none = MissionItem.CameraAction.NONE
    return MissionItem(
        lat, lon, altitude_m, 10, True, nan, nan, none, nan, nan, nan, nan, nan, action
    )


async def mission(r: Run) -> None:
    d = r.drone
    await r.connected()
    async with printing(d.mission.mission_progress()) as progress, asyncio.TaskGroup() as tg:
        termination = tg.create_task(observe_is_in_air(d))
        none = MissionItem.VehicleAction.NONE
        items = [_item(lat, lon, 25, none) for lat, lon in MISSION_POINTS]
        if not r.px4:  # item 0 is home; on the ground AUTO needs a take-off
            home = await first(d.telemetry.home())
            at_home = (home.latitude_deg, home.longitude_deg)
            takeoff = MissionItem.VehicleAction.TAKEOFF
            items = [_item(*at_home, 0, none), _item(*at_home, 25, takeoff), *items]
        await d.mission.set_return_to_launch_after_mission(True)
        await d.mission.upload_mission(MissionPlan(items))
        await r.healthy()
        await d.action.arm()
        await d.mission.start_mission()
        await within("landed after RTL", termination, 30.0)
    check(bool(progress), "no mission progress printed")
    last = progress[-1]
    check(last.current == last.total, f"last progress {last.current}/{last.total}")
    check(await d.mission.is_mission_finished(), "mission not finished")
    home = await first(d.telemetry.home())
    away_m = await r.distance_to_m(home.latitude_deg, home.longitude_deg)
    check(away_m < 0.5, f"landed {away_m:.2f} m from home")
    downloaded = await d.mission.download_mission()
    flown = [(i.latitude_deg, i.longitude_deg) for i in downloaded.mission_items][-3:]
    for (lat, lon), (want_lat, want_lon) in zip(flown, MISSION_POINTS, strict=True):
        near(lat, want_lat, 1e-7, "downloaded waypoint latitude")
        near(lon, want_lon, 1e-7, "downloaded waypoint longitude")


async def geofence(r: Run) -> None:
    d = r.drone
    await r.connected()
    home = await first(d.telemetry.home())
    latitude, longitude = home.latitude_deg, home.longitude_deg
    await r.sleep(1)
    p1 = Point(latitude - 0.0001, longitude - 0.0001)
    p2 = Point(latitude + 0.0001, longitude - 0.0001)
    p3 = Point(latitude + 0.0001, longitude + 0.0001)
    p4 = Point(latitude - 0.0001, longitude + 0.0001)
    polygon = Polygon([p1, p2, p3, p4], FenceType.INCLUSION)
    circle = Circle(Point(0, 0), 0, FenceType.INCLUSION)
    await d.geofence.upload_geofence(GeofenceData([polygon], [circle]))
    # What the vehicle stored: four vertices and the (empty) circle the example must send.
    stored = [i.command for i in await d.mission_raw.download_geofence()]
    fence = [MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION] * 4 + [MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION]
    check(stored == fence, f"fence stored as commands {stored}")
    downloaded = await d.geofence.download_geofence()
    check(len(downloaded.polygons) == 1, f"{len(downloaded.polygons)} polygons downloaded")
    check(len(downloaded.polygons[0].points) == 4, "the polygon came back without 4 points")
    await d.geofence.clear_geofence()
    check(not await _stored_fence(r), "a fence is still stored after clear_geofence()")
    # Rally points: the third plan type, stored and returned.
    rally = RawMissionItem(
        0,
        MAV_FRAME_GLOBAL_INT,
        MAV_CMD_NAV_RALLY_POINT,
        1,
        0,
        0.0,
        0.0,
        0.0,
        0.0,
        round(latitude * 1e7),
        round(longitude * 1e7),
        20.0,
        MAV_MISSION_TYPE_RALLY,
    )
    await d.mission_raw.upload_rally_points([rally])
    rally_points = await d.mission_raw.download_rallypoints()
    check(len(rally_points) == 1, f"{len(rally_points)} rally points downloaded, expected 1")


async def _stored_fence(r: Run) -> list[object]:
    try:
        return list(await r.drone.mission_raw.download_geofence())
    except MissionRawError as error:  # an empty plan is NO_MISSION_AVAILABLE to some versions
        if error._result.result == error._result.result.NO_MISSION_AVAILABLE:
            return []
        raise
