"""Versioned JSON payloads of the peer bus, their core objects, and the duplicate filter.

Every payload is one pydantic model with the envelope ``v`` (schema major version), ``type``
(the topic kind), ``sysid``, ``epoch`` (boot id: the sender's start time in ms, so a reboot is a
larger epoch), ``seq`` (per-sender counter) and ``t`` (sender wall time, s). Floats must be finite.
Unknown extra fields are ignored, so a v1 sender may add fields without breaking v1 readers.

This module is the one place where wire models and core objects meet: ``VtAssignmentMsg.of`` and
``.to_core`` for the core's ``VtAssignment``, ``ObstaclesMsg.to_core`` for obstacle cells,
``NedModel``/``VelocityModel`` for positions and velocities.

``PeerFilter`` decides what a receiver keeps: it drops its own messages, payloads whose ``type``
or ``sysid`` does not match the topic (every tracker writes only its own ``uav/<sysid>/``
subtree), replays (``seq`` not newer than the last accepted from the same sender, epoch and
kind; an older epoch is a previous boot) and stamps or epochs no clock skew explains. It also
measures each message's transit age without trusting the sender's clock; whether that age makes
the data too old to use is decided once, by the core's ``PeerTable`` (see
``companion/core/peers.py``). Signatures are checked before, by ``peer_auth``.
"""

from __future__ import annotations

import json
import math
from collections import Counter, deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from companion.core.geometry import LocalNED
from companion.core.grid import Cell
from companion.core.vtbt import VtAssignment
from companion.errors import ProtocolError
from companion.protocol.mavlink_codec import VelocityNED
from companion.protocol.topics import TopicKind, TopicRef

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


#: Messages per sender over which the smallest receive lag is taken (see ``PeerFilter``).
LAG_WINDOW = 32
#: A message whose lag is this much smaller than its sender's smallest recent one (wall
#: seconds) claims a stamp from the future: faster-than-ever transit explains milliseconds.
STAMP_AHEAD_S = 1.0
#: A new epoch (boot time, in the sender's clock) may be this far past the sender's clock now,
#: as estimated from its recent lags; a reboot cannot be later than now.
EPOCH_SLACK_S = 60.0
#: Bound on the first epoch and stamp heard from a sender, against our own clock: clocks of
#: drones without NTP may be off by minutes or be decades behind, never a day ahead.
MAX_CLOCK_AHEAD_S = 86_400.0
_AHEAD = frozenset({"implausible_stamp", "implausible_epoch"})


@dataclass(slots=True)
class SenderState:
    """What the filter keeps per fleet member: a fixed size, whatever the sender sends.

    Attributes:
        epoch: the sender's current boot id.
        last_seq: the last accepted sequence number per kind, in ``epoch``.
        lags: receive lags of its last ``LAG_WINDOW`` accepted messages (any epoch: a reboot
            keeps the clock).
        refused_ahead: messages refused in a row for claiming a future stamp or epoch.
    """

    epoch: int
    last_seq: dict[TopicKind, int] = field(default_factory=dict)
    lags: deque[float] = field(default_factory=lambda: deque(maxlen=LAG_WINDOW))
    refused_ahead: int = 0


@dataclass
class PeerFilter:
    """The receiver's keep/drop decision, and the transit age of what it keeps.

    Authorship: the payload's ``type`` and ``sysid`` must be the topic's (``topic_mismatch``,
    ``topic_sysid_mismatch``), and what a tracker says is about itself (an assignment's
    ``main_sysid``, a sighting's ``source_sysid``: ``author_mismatch``). Our own echoes are
    ``own``; with a ``fleet``, other senders are ``unknown_sender`` and never tracked.

    Replay protection, as MAVLink signing does it, per sender: the epoch never goes back
    (``old_epoch``), and within an epoch each kind's ``seq`` strictly increases
    (``duplicate``; per kind because the broker reorders QoS 0 and QoS 1 traffic).

    Ages are measured without trusting the sender's clock to agree with ours. Each message's
    lag (receive time minus its stamp ``t``) is the transit time plus the clock offset; the
    smallest lag over the sender's last ``LAG_WINDOW`` messages estimates that offset (plus the
    fastest transit), so ``lag - smallest`` is how much later than the best case a message
    came. Drones without NTP, seconds apart, keep their fresh messages; a message that sat in
    a queue still shows its delay. A clock stepped back is forgotten after a window.

    Plausibility, judged the same skew-proof way: a stamp more than ``STAMP_AHEAD_S`` ahead of
    the sender's recent ones, or a new epoch later than the sender's clock now (its recent lags
    tell) plus ``EPOCH_SLACK_S``, is dropped (``implausible_stamp``, ``implausible_epoch``) and
    never becomes the baseline, so one forged message cannot make a peer's genuine traffic
    look old or outdated. The first message from a sender can only be bounded against our own
    clock (``MAX_CLOCK_AHEAD_S``). When messages are ``authenticated``, the refused ones were
    signed by the sender itself, so ``LAG_WINDOW`` of them in a row mean its clock really
    stepped forward: they become the new baseline. Unsigned, a flood of forgeries could walk
    the baseline that way, so it never is.

    Retained deliveries are the broker replaying an old message: judged, never adopted.

    State is one ``SenderState`` per sender: at most the fleet's size (254 without a fleet).

    Args:
        own_sysid: our sysid (our own messages come back from the broker and are dropped).
        fleet: the sysids whose messages are tracked; None for any.
        authenticated: whether every message checked was signed by its sender.

    Attributes:
        drops: dropped messages by reason.
        last_age_s: the age ``check`` measured for the message it judged last.
    """

    own_sysid: int
    fleet: frozenset[int] | None = None
    authenticated: bool = False
    drops: Counter[str] = field(default_factory=Counter)
    senders: dict[int, SenderState] = field(default_factory=dict)
    last_age_s: float = 0.0

    def check(
        self, ref: TopicRef, message: PeerMessage, now_s: float, retained: bool = False
    ) -> str | None:
        """Why to drop ``message`` received on ``ref`` at ``now_s``, or None to keep it.

        Keeping a (non-retained) message records its epoch, seq and lag, so call this once
        per delivery.
        """
        kind = kind_of(message)
        if kind is not ref.kind:
            return "topic_mismatch"
        if message.sysid != ref.sysid:
            return "topic_sysid_mismatch"
        if not _speaks_for_itself(message):
            return "author_mismatch"
        if message.sysid == self.own_sysid:
            return "own"
        if self.fleet is not None and message.sysid not in self.fleet:
            return "unknown_sender"
        lag = now_s - message.t
        state = self.senders.get(message.sysid)
        if state is None:
            reason = self._first_implausible(message, now_s)
            if reason is not None or retained:
                self.last_age_s = 0.0
                return reason
            state = self.senders[message.sysid] = SenderState(message.epoch)
        else:
            reason = self._judge(state, kind, message, lag, now_s)
            if retained:
                self.last_age_s = max(0.0, lag - min(state.lags, default=lag))
                return reason
            if reason in _AHEAD:
                state.refused_ahead += 1
                if not (self.authenticated and state.refused_ahead >= LAG_WINDOW):
                    return reason
                state.lags.clear()  # the sender's own clock stepped: start over from here
            elif reason is not None:
                return reason
            if message.epoch != state.epoch:
                state.epoch = message.epoch
                state.last_seq.clear()
        state.refused_ahead = 0
        state.last_seq[kind] = message.seq
        state.lags.append(lag)
        self.last_age_s = lag - min(state.lags)
        return None

    def _first_implausible(self, message: PeerMessage, now_s: float) -> str | None:
        limit_s = now_s + MAX_CLOCK_AHEAD_S
        if message.epoch > limit_s * 1000:
            return "implausible_epoch"
        if message.t > limit_s:
            return "implausible_stamp"
        return None

    def _judge(
        self, state: SenderState, kind: TopicKind, message: PeerMessage, lag: float, now_s: float
    ) -> str | None:
        if message.epoch < state.epoch:
            return "old_epoch"
        if message.epoch == state.epoch:
            last = state.last_seq.get(kind)
            if last is not None and message.seq <= last:
                return "duplicate"
        smallest = min(state.lags, default=lag)
        if lag < smallest - STAMP_AHEAD_S:
            return "implausible_stamp"
        if message.epoch > state.epoch:
            sender_now_s = now_s - smallest
            if (
                message.epoch
                > (min(sender_now_s, now_s + MAX_CLOCK_AHEAD_S) + EPOCH_SLACK_S) * 1000
            ):
                return "implausible_epoch"
        return None

    def count(self, reason: str) -> None:
        """Count a drop decided elsewhere (foreign topic, invalid payload, signature)."""
        self.drops[reason] += 1


def _speaks_for_itself(message: PeerMessage) -> bool:
    if isinstance(message, VtAssignmentMsg):
        return message.main_sysid == message.sysid
    if isinstance(message, TargetMsg):
        return message.source_sysid == message.sysid
    return True
