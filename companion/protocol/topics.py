"""MQTT topic builders and parsers for one mission.

Every topic lives under ``uavtrack/<mission>/``. ``Topics.parse`` is how receivers filter by topic:
amqtt hands a new client retained messages of topics it never subscribed to, so anything that
does not parse to a known kind is dropped before its payload is looked at.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import Enum

ROOT = "uavtrack"
_MISSION_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


class TopicKind(Enum):
    """The message kinds of the peer bus; the value is the payload's ``type`` field."""

    STATE = "state"
    STATUS = "status"
    TARGET = "target"
    VT_ASSIGNMENT = "vt_assignment"
    OBSTACLES = "obstacles"
    EVENT = "event"


@dataclass(frozen=True, slots=True)
class TopicSpec:
    """Delivery options of a kind: QoS and whether the broker retains it."""

    qos: int
    retain: bool


SPECS: dict[TopicKind, TopicSpec] = {
    TopicKind.STATE: TopicSpec(0, False),
    TopicKind.STATUS: TopicSpec(1, True),
    TopicKind.TARGET: TopicSpec(0, False),
    TopicKind.VT_ASSIGNMENT: TopicSpec(1, False),
    TopicKind.OBSTACLES: TopicSpec(1, False),
    TopicKind.EVENT: TopicSpec(1, False),
}


@dataclass(frozen=True, slots=True)
class TopicRef:
    """A parsed topic: its kind and, for per-UAV topics, the sysid in the path."""

    kind: TopicKind
    sysid: int | None = None


class Topics:
    """Topic names for one mission.

    Args:
        mission: the mission name (``[mission] name``), ``[A-Za-z0-9_-]{1,64}``.
    """

    def __init__(self, mission: str) -> None:
        if not _MISSION_RE.match(mission):
            raise ValueError(f"mission name {mission!r} is not a valid topic level")
        self.mission = mission
        self.prefix = f"{ROOT}/{mission}/"

    def state(self, sysid: int) -> str:
        """``uav/<sysid>/state``."""
        return f"{self.prefix}uav/{_sysid(sysid)}/state"

    def status(self, sysid: int) -> str:
        """``uav/<sysid>/status`` (retained; the offline one is the will)."""
        return f"{self.prefix}uav/{_sysid(sysid)}/status"

    @property
    def target(self) -> str:
        """``target``."""
        return f"{self.prefix}target"

    @property
    def vt_assignment(self) -> str:
        """``vt/assignment``."""
        return f"{self.prefix}vt/assignment"

    @property
    def obstacles(self) -> str:
        """``map/obstacles``."""
        return f"{self.prefix}map/obstacles"

    @property
    def events(self) -> str:
        """``events``."""
        return f"{self.prefix}events"

    def for_kind(self, kind: TopicKind, sysid: int) -> str:
        """The topic a sender with ``sysid`` publishes ``kind`` on."""
        if kind is TopicKind.STATE:
            return self.state(sysid)
        if kind is TopicKind.STATUS:
            return self.status(sysid)
        return {
            TopicKind.TARGET: self.target,
            TopicKind.VT_ASSIGNMENT: self.vt_assignment,
            TopicKind.OBSTACLES: self.obstacles,
            TopicKind.EVENT: self.events,
        }[kind]

    def subscriptions(self) -> tuple[str, ...]:
        """The filters a companion subscribes to: every kind, every UAV."""
        return (
            f"{self.prefix}uav/+/state",
            f"{self.prefix}uav/+/status",
            self.target,
            self.vt_assignment,
            self.obstacles,
            self.events,
        )

    def parse(self, topic: str) -> TopicRef | None:
        """The kind (and sysid) of a topic of this mission, None for anything else."""
        if not topic.startswith(self.prefix):
            return None
        rest = topic[len(self.prefix) :]
        fixed = {
            "target": TopicKind.TARGET,
            "vt/assignment": TopicKind.VT_ASSIGNMENT,
            "map/obstacles": TopicKind.OBSTACLES,
            "events": TopicKind.EVENT,
        }
        if rest in fixed:
            return TopicRef(fixed[rest])
        parts = rest.split("/")
        if len(parts) == 3 and parts[0] == "uav" and parts[2] in ("state", "status"):
            if not parts[1].isdigit() or parts[1] != str(int(parts[1])):
                return None
            sysid = int(parts[1])
            if not 1 <= sysid <= 254:
                return None
            kind = TopicKind.STATE if parts[2] == "state" else TopicKind.STATUS
            return TopicRef(kind, sysid)
        return None


def _sysid(sysid: int) -> int:
    if not 1 <= sysid <= 254:
        raise ValueError(f"sysid must be 1..254, got {sysid}")
    return sysid
