"""Payload samples of every kind, shared by the protocol tests."""

from __future__ import annotations

from companion.protocol.peer_wire import (
    EventMsg,
    NedModel,
    ObstaclesMsg,
    PeerMessage,
    TargetMsg,
    UavStateMsg,
    UavStatusMsg,
    VelocityModel,
    VtAssignmentMsg,
)

ENV = {"sysid": 3, "epoch": 1000, "seq": 7, "t": 50.0}
NED = NedModel(north_m=1.0, east_m=2.0, down_m=-20.0)
VEL = VelocityModel(north_m_s=0.0, east_m_s=1.0, down_m_s=0.0)

SAMPLES: list[PeerMessage] = [
    UavStateMsg(**ENV, position_ned=NED, position_cells=(0.4, 0.2), cell=(0, 0), velocity_ned=VEL, role="main", planner="mtdstar", status="tracking"),
    UavStatusMsg(**ENV, status="offline", reason="lost"),
    TargetMsg(**ENV, cell=(9, 4), position_ned=NED, velocity_ned=None, source_sysid=2, age_s=0.0),
    VtAssignmentMsg(**ENV, term=2, main_sysid=3, targets={2: (9, 7), 4: (9, 1)}),
    ObstaclesMsg(**ENV, cells=[(1, 2), (3, 4)]),
    EventMsg(**ENV, event="collision", details={"cell": "5,5", "step": 12, "fatal": True}),
]  # fmt: skip
