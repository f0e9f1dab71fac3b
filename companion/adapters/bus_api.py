"""What the flight sees of a peer bus: the ``PeerBus`` protocol and the messages it delivers.

Kept apart from ``companion/adapters/peer_bus.py`` (how a bus stamps, signs and judges) so the
flight depends on the interface, not on the machinery.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Iterable, Mapping
from dataclasses import dataclass
from typing import Protocol

from companion.core.geometry import LocalNED
from companion.core.grid import Cell
from companion.core.vtbt import VtAssignment
from companion.protocol.peer_wire import (
    EventKind,
    EventMsg,
    JsonScalar,
    ObstaclesMsg,
    PeerMessage,
    TargetMsg,
    UavStateMsg,
    VtAssignmentMsg,
)
from companion.protocol.topics import TopicKind
from companion.protocol.vehicle_state import VelocityNED


@dataclass(frozen=True, slots=True)
class InboundMessage:
    """A validated peer message that passed every filter.

    Attributes:
        kind: the topic kind.
        topic: the topic it arrived on.
        message: the payload model (``message.sysid`` is the sender).
        received_t: receive time on the bus clock (wall seconds).
        age_s: how old it was on arrival, measured without trusting the sender's clock
            (``PeerFilter.age_s``): a peer's data is ``age_s`` older than our receive time.
    """

    kind: TopicKind
    topic: str
    message: PeerMessage
    received_t: float
    age_s: float = 0.0

    @property
    def assignment(self) -> VtAssignment | None:
        """The core assignment a ``uav/<sysid>/vt`` message carries, None for other kinds."""
        m = self.message
        return m.to_core() if isinstance(m, VtAssignmentMsg) else None

    @property
    def obstacles(self) -> list[Cell] | None:
        """The cells a ``uav/<sysid>/obstacles`` message carries, None for other kinds."""
        m = self.message
        return m.to_core() if isinstance(m, ObstaclesMsg) else None


class PeerBus(Protocol):
    """What the rest of the companion needs from a bus (both buses satisfy it)."""

    @property
    def sysid(self) -> int:
        """Our sysid: the sender of everything we publish."""
        ...

    async def publish_state(
        self,
        *,
        position_ned: LocalNED,
        position_cells: tuple[float, float],
        velocity_ned: VelocityNED,
        role: str,
        planner: str,
        status: str,
        step: int | None = None,
        goal: tuple[int, int] | None = None,
        chase_s: float | None = None,
    ) -> UavStateMsg:
        """Publish our state."""
        ...

    async def publish_target(
        self,
        *,
        cell: Cell,
        position_ned: LocalNED,
        velocity_ned: VelocityNED | None,
        source_sysid: int,
        age_s: float,
    ) -> TargetMsg:
        """Publish a target sighting."""
        ...

    async def publish_assignment(self, assignment: VtAssignment) -> VtAssignmentMsg:
        """Publish a VTB-T assignment."""
        ...

    async def publish_obstacles(self, cells: Iterable[Cell]) -> list[ObstaclesMsg]:
        """Publish discovered obstacle cells."""
        ...

    async def publish_event(
        self, event: EventKind, details: Mapping[str, JsonScalar] | None = None
    ) -> EventMsg:
        """Publish a mission event."""
        ...

    def messages(self) -> AsyncIterator[InboundMessage]:
        """Inbound messages that passed the filters."""
        ...
