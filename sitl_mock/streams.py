"""Which telemetry streams a vehicle sends and when: rates, SET_MESSAGE_INTERVAL, scheduling.

Stream rates are wall-clock rates: the link is real and a client's heartbeat timeout (MAVSDK:
3 s) is wall time, whatever ``--speed`` the world runs at.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from companion.mavlink_facts import MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_UNSUPPORTED

HEARTBEAT_ID: int = mavlink.MAVLINK_MSG_ID_HEARTBEAT
LOCAL_POSITION_ID: int = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED

#: Default stream intervals in wall seconds by message id (None = only on request).
DEFAULT_INTERVALS_S: dict[int, float | None] = {
    HEARTBEAT_ID: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
    LOCAL_POSITION_ID: 0.1,
    mavlink.MAVLINK_MSG_ID_OBSTACLE_DISTANCE: 0.2,
    mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE: 0.2,  # only sent while the target is visible
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 0.1,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 0.5,
    # MAVSDK's telemetry.home() only yields HOME_POSITIONs that arrive after it subscribed
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 1.0,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
}
#: Fastest stream SET_MESSAGE_INTERVAL may ask for (the serve loop caps it anyway).
MIN_INTERVAL_S = 0.005
_US_PER_S = 1e6


@dataclass
class _Stream:
    interval_s: float | None
    next_due_s: float = 0.0


class StreamSchedule:
    """The streams of one vehicle, in the fixed order they are sent when due together."""

    def __init__(self) -> None:
        self._streams = {mid: _Stream(iv) for mid, iv in DEFAULT_INTERVALS_S.items()}

    def is_on(self, msg_id: int) -> bool:
        return self._streams[msg_id].interval_s is not None

    def interval_s(self, msg_id: int) -> float | None:
        return self._streams[msg_id].interval_s

    def set_interval(self, msg_id: float, interval_us: float, wall_s: float) -> int:
        """SET_MESSAGE_INTERVAL (p1 message id, p2 interval in µs: -1 off, 0 default).

        Returns the MAV_RESULT; an accepted change is due at once.
        """
        if not (math.isfinite(msg_id) and math.isfinite(interval_us)):
            return MAV_RESULT_DENIED
        stream = self._streams.get(int(msg_id))
        if stream is None or int(msg_id) != msg_id:
            return MAV_RESULT_UNSUPPORTED
        if interval_us < 0:
            stream.interval_s = None
        elif interval_us == 0:
            stream.interval_s = DEFAULT_INTERVALS_S[int(msg_id)]
        else:
            stream.interval_s = max(MIN_INTERVAL_S, interval_us / _US_PER_S)
        stream.next_due_s = wall_s
        return MAV_RESULT_ACCEPTED

    def send_due(self, wall_s: float, send: Callable[[int], None]) -> None:
        """Call ``send(msg_id)`` for every stream due at ``wall_s`` and schedule its next one."""
        for msg_id, stream in self._streams.items():
            if stream.interval_s is None or wall_s < stream.next_due_s:
                continue
            send(msg_id)
            # Keep the phase (so the rate is exact) unless we fell more than a period behind.
            stream.next_due_s += stream.interval_s
            if stream.next_due_s < wall_s:
                stream.next_due_s = wall_s + stream.interval_s
