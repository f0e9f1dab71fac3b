"""The vehicle side of the MAVLink mission protocol, for missions, fences and rally points.

PURE: no I/O, no clock. Each input (the fields of one received MISSION_* message) returns the
replies to send, as plain records the endpoint encodes:

* upload: MISSION_COUNT → MISSION_REQUEST_INT 0 … n-1, each answered by a MISSION_ITEM_INT →
  MISSION_ACK (ACCEPTED). A repeated or out-of-order item re-requests the one expected; a new
  MISSION_COUNT restarts the upload; a count of 0 clears the plan at once.
* download: MISSION_REQUEST_LIST → MISSION_COUNT; MISSION_REQUEST_INT s → MISSION_ITEM_INT s
  (INVALID_SEQUENCE for a seq the plan does not have); the client's MISSION_ACK ends it.
* MISSION_CLEAR_ALL (ALL = every type) → MISSION_ACK.

The three plans are stored per mission type. Fence and rally plans are stored and returned; the
mock does not enforce a fence.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from companion.mavlink_facts import (
    MAV_MISSION_ACCEPTED,
    MAV_MISSION_INVALID_SEQUENCE,
    MAV_MISSION_NO_SPACE,
    MAV_MISSION_TYPE_ALL,
    MAV_MISSION_TYPE_FENCE,
    MAV_MISSION_TYPE_MISSION,
    MAV_MISSION_TYPE_RALLY,
    MAV_MISSION_UNSUPPORTED,
)

MISSION_TYPES: tuple[int, ...] = (
    MAV_MISSION_TYPE_MISSION,
    MAV_MISSION_TYPE_FENCE,
    MAV_MISSION_TYPE_RALLY,
)
#: The most items a plan may have (PX4's dataman holds a few hundred; this is plenty here).
MAX_ITEMS = 500


@dataclass(frozen=True, slots=True)
class MissionItem:
    """MISSION_ITEM_INT's fields (x/y: latitude/longitude in degE7 for global frames)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MAV_MISSION_TYPE_MISSION


@dataclass(frozen=True, slots=True)
class SendCount:
    mission_type: int
    count: int


@dataclass(frozen=True, slots=True)
class SendRequest:
    mission_type: int
    seq: int


@dataclass(frozen=True, slots=True)
class SendItem:
    item: MissionItem


@dataclass(frozen=True, slots=True)
class SendAck:
    mission_type: int
    result: int


Reply = SendCount | SendRequest | SendItem | SendAck


@dataclass(slots=True)
class _Upload:
    mission_type: int
    count: int
    items: list[MissionItem]


class MissionProtocol:
    """The stored plans and the transfer in progress.

    Attributes:
        plans: the stored items by mission type.
        versions: bumped each time a plan of that type is replaced or cleared.
    """

    def __init__(self) -> None:
        self.plans: dict[int, list[MissionItem]] = {t: [] for t in MISSION_TYPES}
        self.versions: dict[int, int] = dict.fromkeys(MISSION_TYPES, 0)
        self._upload: _Upload | None = None

    @property
    def uploading(self) -> bool:
        return self._upload is not None

    def _store(self, mission_type: int, items: list[MissionItem]) -> None:
        self.plans[mission_type] = items
        self.versions[mission_type] += 1

    def on_count(self, mission_type: int, count: int) -> list[Reply]:
        if mission_type not in MISSION_TYPES:
            return [SendAck(mission_type, MAV_MISSION_UNSUPPORTED)]
        if count > MAX_ITEMS:
            self._upload = None
            return [SendAck(mission_type, MAV_MISSION_NO_SPACE)]
        if count <= 0:
            self._upload = None
            self._store(mission_type, [])
            return [SendAck(mission_type, MAV_MISSION_ACCEPTED)]
        self._upload = _Upload(mission_type, count, [])
        return [SendRequest(mission_type, 0)]

    def on_item(self, item: MissionItem) -> list[Reply]:
        upload = self._upload
        if upload is None or item.mission_type != upload.mission_type:
            return []  # not part of an upload: ignored, as PX4 does
        expected = len(upload.items)
        if item.seq != expected:
            return [SendRequest(upload.mission_type, expected)]
        upload.items.append(replace(item, current=0))
        if len(upload.items) < upload.count:
            return [SendRequest(upload.mission_type, expected + 1)]
        self._upload = None
        self._store(upload.mission_type, upload.items)
        return [SendAck(upload.mission_type, MAV_MISSION_ACCEPTED)]

    def on_request_list(self, mission_type: int) -> list[Reply]:
        if mission_type not in MISSION_TYPES:
            return [SendAck(mission_type, MAV_MISSION_UNSUPPORTED)]
        return [SendCount(mission_type, len(self.plans[mission_type]))]

    def on_request(self, mission_type: int, seq: int) -> list[Reply]:
        if self._upload is not None:
            return []  # a request only the vehicle sends during an upload
        plan = self.plans.get(mission_type)
        if plan is None:
            return [SendAck(mission_type, MAV_MISSION_UNSUPPORTED)]
        if not 0 <= seq < len(plan):
            return [SendAck(mission_type, MAV_MISSION_INVALID_SEQUENCE)]
        return [SendItem(plan[seq])]

    def on_clear_all(self, mission_type: int) -> list[Reply]:
        types = MISSION_TYPES if mission_type == MAV_MISSION_TYPE_ALL else (mission_type,)
        if not set(types) <= set(MISSION_TYPES):
            return [SendAck(mission_type, MAV_MISSION_UNSUPPORTED)]
        self._upload = None
        for t in types:
            self._store(t, [])
        return [SendAck(mission_type, MAV_MISSION_ACCEPTED)]
