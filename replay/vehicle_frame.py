"""The vehicle's local frame, learned from a tlog as the live companion learned it.

A vehicle's LOCAL_POSITION_NED is relative to wherever its EKF put the local origin (on PX4,
where it initialised; on the mock, its home), not to the mission map's corner
(docs/architecture.md §4.1). Before it flew, the companion asked for GPS_GLOBAL_ORIGIN and
HOME_POSITION and converted every position with the offset they give; the tlog holds both
answers, so a replay reading the same packets through ``MavlinkSession`` adopts the same
offset as soon as they appear (the origin preferred, home with its local position otherwise),
and positions before that are in the map frame only if the vehicle's origin is the map's corner.
"""

from __future__ import annotations

from companion.core.geometry import GridFrame
from companion.core.local_frame import MAP_FRAME, frame_from_home, frame_from_origin
from companion.protocol.mavlink_session import MavlinkSession

__all__ = ["learn_frame"]


def learn_frame(session: MavlinkSession, frame: GridFrame) -> None:
    """Adopt the vehicle's local frame once the session has heard what fixes it (idempotent:
    the first frame learned stays, as it did live)."""
    if session.local_frame != MAP_FRAME:
        return
    evidence = session.state.frame_evidence()
    if evidence.origin is not None:
        session.set_local_frame(frame_from_origin(frame, evidence.origin))
    elif evidence.home is not None and evidence.home_local is not None:
        session.set_local_frame(frame_from_home(frame, evidence.home, evidence.home_local))
