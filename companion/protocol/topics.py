"""MQTT topic builders and parsers for one mission.

Every message a tracker authors lives in its own subtree, ``uavtrack/<mission>/uav/<sysid>/``:
``state``, ``status``, ``target`` (its sightings), ``obstacles`` (cells it discovered), ``vt``
(its virtual-target assignments as main hunter) and ``events``. There is no topic the whole fleet
writes, so a broker ACL can give each tracker's user write access to its own subtree only (see
docs/mosquitto/acl), and a receiver knows the author from the topic before reading the payload.

``Topics.parse`` is how receivers filter by topic: amqtt hands a new client retained messages of
topics it never subscribed to, so anything that does not parse to a known kind is dropped before
its payload is looked at.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import Enum

ROOT = "uavtrack"
_MISSION_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
#: ASCII digits without a leading zero (``str.isdigit`` also accepts "²", which ``int`` refuses)
_SYSID_RE = re.compile(r"^[1-9][0-9]{0,2}$")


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
    """Delivery options of a kind: its leaf under ``uav/<sysid>/``, QoS, whether retained."""

    leaf: str
    qos: int
    retain: bool


SPECS: dict[TopicKind, TopicSpec] = {
    TopicKind.STATE: TopicSpec("state", 0, False),
    TopicKind.STATUS: TopicSpec("status", 1, True),
    TopicKind.TARGET: TopicSpec("target", 0, False),
    TopicKind.VT_ASSIGNMENT: TopicSpec("vt", 1, False),
    TopicKind.OBSTACLES: TopicSpec("obstacles", 1, False),
    TopicKind.EVENT: TopicSpec("events", 1, False),
}
_KIND_OF_LEAF = {spec.leaf: kind for kind, spec in SPECS.items()}


@dataclass(frozen=True, slots=True)
class TopicRef:
    """A parsed topic: its kind and the sysid of the tracker whose subtree it is in."""

    kind: TopicKind
    sysid: int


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

    def subtree(self, sysid: int) -> str:
        """``uav/<sysid>/``: everything tracker ``sysid`` may write."""
        return f"{self.prefix}uav/{_sysid(sysid)}/"

    def for_kind(self, kind: TopicKind, sysid: int) -> str:
        """The topic tracker ``sysid`` publishes ``kind`` on: ``uav/<sysid>/<leaf>``."""
        return self.subtree(sysid) + SPECS[kind].leaf

    def state(self, sysid: int) -> str:
        """``uav/<sysid>/state``."""
        return self.for_kind(TopicKind.STATE, sysid)

    def status(self, sysid: int) -> str:
        """``uav/<sysid>/status`` (retained; the offline one is the will)."""
        return self.for_kind(TopicKind.STATUS, sysid)

    def subscriptions(self) -> tuple[str, ...]:
        """The filters a companion subscribes to: every kind, every UAV."""
        return tuple(f"{self.prefix}uav/+/{spec.leaf}" for spec in SPECS.values())

    def parse(self, topic: str) -> TopicRef | None:
        """The kind and author of a topic of this mission, None for anything else."""
        if not topic.startswith(self.prefix):
            return None
        parts = topic[len(self.prefix) :].split("/")
        if len(parts) != 3 or parts[0] != "uav" or parts[2] not in _KIND_OF_LEAF:
            return None
        if not _SYSID_RE.match(parts[1]):
            return None
        sysid = int(parts[1])
        if not 1 <= sysid <= 254:
            return None
        return TopicRef(_KIND_OF_LEAF[parts[2]], sysid)


def _sysid(sysid: int) -> int:
    if not 1 <= sysid <= 254:
        raise ValueError(f"sysid must be 1..254, got {sysid}")
    return sysid
