"""Versioned JSON payloads of the peer bus, their core objects, and the duplicate filter.

Every payload is one pydantic model with the envelope ``v`` (schema major version), ``type``
(the topic kind), ``sysid``, ``epoch`` (boot id: the sender's start time in ms, so a reboot is a
larger epoch), ``seq`` (per-sender counter) and ``t`` (sender wall time, s). Floats must be finite.
Unknown extra fields are ignored, so a v1 sender may add fields without breaking v1 readers.

This module is the one place where wire models and core objects meet: ``VtAssignmentMsg.of`` and
``.to_core`` for the core's ``VtAssignment``, ``ObstaclesMsg.to_core`` for obstacle cells,
``NedModel``/``VelocityModel`` for positions and velocities.

What a receiver keeps of them is ``companion.protocol.peer_filter``'s decision; who signed them,
``companion.protocol.peer_auth``'s.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from companion.core.geometry import LocalNED
from companion.core.grid import Cell
from companion.core.vtbt import VtAssignment
from companion.errors import ProtocolError
from companion.protocol.topics import TopicKind
from companion.protocol.vehicle_state import VelocityNED

SCHEMA_VERSION = 1
#: Largest obstacle list one message may carry; bigger discoveries are split by the sender.
MAX_OBSTACLE_CELLS = 4096

SysId = Annotated[int, Field(ge=1, le=254)]
CellCoord = Annotated[int, Field(ge=-1_000_000, le=1_000_000)]
CellModel = tuple[CellCoord, CellCoord]
ShortText = Annotated[str, Field(min_length=1, max_length=64)]
JsonScalar = str | int | float | bool | None
EventKind = Literal["caught", "escaped", "collision", "failsafe", "aborted"]


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="ignore", allow_inf_nan=False, strict=False)


class NedModel(_Model):
    """A local NED position, metres."""

    north_m: float
    east_m: float
    down_m: float

    @classmethod
    def of(cls, ned: LocalNED) -> NedModel:
        """From the core type."""
        return cls(north_m=ned.north_m, east_m=ned.east_m, down_m=ned.down_m)

    def to_core(self) -> LocalNED:
        """To the core type."""
        return LocalNED(self.north_m, self.east_m, self.down_m)


class VelocityModel(_Model):
    """A NED velocity, metres per second."""

    north_m_s: float
    east_m_s: float
    down_m_s: float

    @classmethod
    def of(cls, v: VelocityNED) -> VelocityModel:
        """From the codec type."""
        return cls(north_m_s=v.north_m_s, east_m_s=v.east_m_s, down_m_s=v.down_m_s)

    def to_core(self) -> VelocityNED:
        """To the codec type."""
        return VelocityNED(self.north_m_s, self.east_m_s, self.down_m_s)


class Envelope(_Model):
    """Fields every payload carries."""

    v: Literal[1] = 1  # SCHEMA_VERSION; a v2 reader must accept both
    sysid: SysId
    epoch: Annotated[int, Field(ge=0)]
    seq: Annotated[int, Field(ge=0)]
    t: float


class UavStateMsg(Envelope):
    """``uav/<sysid>/state`` (QoS 0): where a tracker is and what it is doing."""

    type: Literal["state"] = "state"
    position_ned: NedModel
    position_cells: tuple[float, float]
    cell: CellModel
    velocity_ned: VelocityModel
    role: ShortText
    planner: ShortText
    status: ShortText
    #: the chase step the sender is at (``companion/flight/steps.py``); a late starter joins it
    step: Annotated[int, Field(ge=0, le=1_000_000)] | None = None
    #: the sender's chase clock when it sent this: simulated seconds since its step 0, on its
    #: autopilot's clock (a late starter joins it to the fraction of a step, not to the step)
    chase_s: Annotated[float, Field(ge=0.0, le=1e7, allow_inf_nan=False)] | None = None
    #: the cell the sender plans to this tick (target, intercept point or virtual target);
    #: informative only (the live map draws it), no tracker acts on another's goal
    goal: CellModel | None = None


class UavStatusMsg(Envelope):
    """``uav/<sysid>/status`` (QoS 1, retained): online/offline; offline is also the will."""

    type: Literal["status"] = "status"
    status: Literal["online", "offline"]
    reason: Annotated[str, Field(max_length=64)] = ""


class TargetMsg(Envelope):
    """``uav/<sysid>/target`` (QoS 0): a sighting of the target by ``sysid`` itself."""

    type: Literal["target"] = "target"
    cell: CellModel
    position_ned: NedModel
    velocity_ned: VelocityModel | None
    source_sysid: SysId
    age_s: Annotated[float, Field(ge=0)]


class VtAssignmentMsg(Envelope):
    """``uav/<sysid>/vt`` (QoS 1): main hunter ``sysid``'s virtual-target assignment for a term."""

    type: Literal["vt_assignment"] = "vt_assignment"
    term: Annotated[int, Field(ge=0)]
    main_sysid: SysId
    targets: dict[SysId, CellModel]

    @classmethod
    def of(cls, assignment: VtAssignment, envelope: Mapping[str, Any]) -> VtAssignmentMsg:
        """The wire form of a core assignment, under ``envelope`` (``Stamper.envelope``).

        ``base`` and ``step`` stay with the sender: the step is its own tick count, which means
        nothing to a receiver, and the receiver dates the assignment by its arrival instead.
        """
        return cls(
            **envelope,
            term=assignment.term,
            main_sysid=assignment.main,
            targets=dict(assignment.targets),
        )

    def to_core(self) -> VtAssignment:
        """The core assignment (``base`` None, ``step`` 0: see ``of``)."""
        targets = {int(sysid): (cell[0], cell[1]) for sysid, cell in self.targets.items()}
        return VtAssignment(term=self.term, main=self.main_sysid, targets=targets)


class ObstaclesMsg(Envelope):
    """``uav/<sysid>/obstacles`` (QoS 1): obstacle cells tracker ``sysid`` discovered."""

    type: Literal["obstacles"] = "obstacles"
    cells: Annotated[list[CellModel], Field(max_length=MAX_OBSTACLE_CELLS)]

    def to_core(self) -> list[Cell]:
        """The obstacle cells as core cells."""
        return [(x, y) for x, y in self.cells]


class EventMsg(Envelope):
    """``uav/<sysid>/events`` (QoS 1): caught / escaped / collision / failsafe / aborted."""

    type: Literal["event"] = "event"
    event: EventKind
    details: dict[Annotated[str, Field(max_length=64)], JsonScalar] = Field(default_factory=dict)


PeerMessage = UavStateMsg | UavStatusMsg | TargetMsg | VtAssignmentMsg | ObstaclesMsg | EventMsg
_ADAPTER: TypeAdapter[PeerMessage] = TypeAdapter(
    Annotated[PeerMessage, Field(discriminator="type")]
)
MODEL_OF_KIND: dict[TopicKind, type[Envelope]] = {
    TopicKind.STATE: UavStateMsg,
    TopicKind.STATUS: UavStatusMsg,
    TopicKind.TARGET: TargetMsg,
    TopicKind.VT_ASSIGNMENT: VtAssignmentMsg,
    TopicKind.OBSTACLES: ObstaclesMsg,
    TopicKind.EVENT: EventMsg,
}


def kind_of(message: PeerMessage) -> TopicKind:
    """The topic kind a payload belongs on."""
    return TopicKind(message.type)


def encode(message: PeerMessage) -> bytes:
    """Compact JSON bytes of a payload."""
    return message.model_dump_json().encode("utf-8")


def decode(payload: bytes | str) -> PeerMessage:
    """Validate a payload.

    Raises:
        ProtocolError: not JSON, wrong version, or fails the schema (the message says where).
    """
    try:
        return _ADAPTER.validate_json(payload)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        raise ProtocolError(f"invalid peer payload at {where or '<root>'}: {first['msg']}") from exc


#: Payloads longer than this go to the traffic log as their size and first bytes only.
MAX_LOGGED_PAYLOAD_BYTES = 64 * 1024


def payload_for_log(payload: bytes) -> Any:
    """A payload as JSON for the traffic log: parsed if it is JSON, else the text.

    Hostile payloads must not break the log line: a huge one is cut short, and one nested too
    deeply to parse (or to write back) is logged as text.
    """
    if len(payload) > MAX_LOGGED_PAYLOAD_BYTES:
        head = payload[:256].decode("utf-8", "replace")
        return {"truncated": True, "bytes": len(payload), "head": head}
    try:
        parsed = json.loads(payload)
        json.dumps(parsed)
    except (ValueError, UnicodeDecodeError, RecursionError):
        return payload.decode("utf-8", "replace")
    return parsed


@dataclass
class Stamper:
    """Fills the envelope of outgoing payloads for one sender.

    Attributes:
        sysid: our sysid.
        epoch: our boot id.
        seq: the last sequence number used.
    """

    sysid: int
    epoch: int
    seq: int = -1

    def next_seq(self) -> int:
        """Allocate a sequence number."""
        self.seq += 1
        return self.seq

    def envelope(self, t: float) -> dict[str, Any]:
        """``sysid/epoch/seq/t`` for the next message."""
        if not math.isfinite(t):
            raise ValueError(f"sender time must be finite, got {t}")
        return {"sysid": self.sysid, "epoch": self.epoch, "seq": self.next_seq(), "t": t}
