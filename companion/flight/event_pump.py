"""The link's events, taken as they come: sensing into the peer exchange, status into the log.

``LinkEventPump`` runs beside the tracking loop for the whole flight: obstacle scans and free
cells are kept for the next decision and shared with the peers, ADS-B sightings go to the peer
exchange (which keeps only the target's), and a STATUSTEXT that reports an offboard-loss
failsafe is kept as the failsafe rules' evidence that a Hold was the autopilot's doing.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

from companion.core.grid import Cell
from companion.flight.failsafe import FailsafeText, is_offboard_loss_text
from companion.flight.flight_log import FlightLog
from companion.flight.peer_exchange import PeerExchange
from companion.flight.ports import EventLink
from companion.mavlink_facts import MAV_SEVERITY_CRITICAL, MAV_SEVERITY_WARNING
from companion.protocol.mavlink_session import LinkStatusChanged, StatusText
from companion.protocol.sensing import ObstacleScan, TargetSighting
from companion.protocol.source_lock import ForeignSetpoint

__all__ = ["LinkEventPump"]

log = logging.getLogger(__name__)


@dataclass
class LinkEventPump:
    """The link's sensing and status events, into the peer exchange and the flight log.

    Attributes:
        failsafe_text: the last STATUSTEXT (WARNING or worse) that reported an offboard-loss
            failsafe, with its receive time: the failsafe rules' evidence that a Hold is the
            autopilot's reaction to a starved stream, not a pilot's.
    """

    exchange: PeerExchange
    log: FlightLog
    sysid: int
    say: Callable[[str], None]
    own_sensed: set[Cell] = field(default_factory=set)
    own_free: set[Cell] = field(default_factory=set)
    failsafe_text: FailsafeText | None = None

    async def run(self, link: EventLink) -> None:
        async for event in link.events():
            if isinstance(event, ObstacleScan):
                self.own_sensed |= event.cells
                self.own_free |= event.free_cells
                self.exchange.sensed(event.cells)
            elif isinstance(event, TargetSighting):
                self.exchange.own_sighting(event)
            elif isinstance(event, ForeignSetpoint):
                self.say(event.describe())  # once per sender: someone else steers our vehicle
            elif isinstance(event, LinkStatusChanged):
                self.say(f"autopilot link {'up' if event.alive else 'lost'}")
            elif isinstance(event, StatusText):
                log.info("uav %d autopilot: %s", self.sysid, event.text)
                offboard_loss = event.severity <= MAV_SEVERITY_WARNING and is_offboard_loss_text(
                    event.text
                )
                if offboard_loss:
                    self.failsafe_text = (event.time_s, event.text)
                if event.severity <= MAV_SEVERITY_CRITICAL:
                    self.log.critical_text = event.text
                if event.severity <= MAV_SEVERITY_CRITICAL or offboard_loss:
                    self.say(f"autopilot: {event.text}")
            self.log.heard(event)

    def take_sensed(self) -> tuple[set[Cell], set[Cell]]:
        """Our own sensor's obstacle cells and free cells since the last call."""
        cells, self.own_sensed = self.own_sensed, set()
        free, self.own_free = self.own_free - cells, set()
        return cells, free
