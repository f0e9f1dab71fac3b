"""What one companion process is told: ``CompanionSettings``, validated by the CLI.

The composition root (``companion.app``) and the in-process flight tests build a ``Companion``
from these; nothing here opens a link or a socket.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from companion.adapters.fleet_keys import BusAuth
from companion.adapters.mavlink_link_silence import LINK_TIMEOUT_S
from companion.core.mission import Mission
from companion.flight.local_origin import DEFAULT_ORIGIN_TIMEOUT_S

__all__ = ["CompanionSettings"]


@dataclass(frozen=True)
class CompanionSettings:
    """Everything one companion process needs, validated by the CLI.

    Attributes:
        mission: the validated mission.
        sysid: the vehicle's MAVLink system id.
        connect: pymavlink-style connection URL to the autopilot.
        broker_url: ``mqtt://host:port`` of the peer broker.
        out_dir: the run folder for result.json, the tlog and the MQTT log.
        speed: simulation speed factor (1 for a real vehicle).
        username, password: broker credentials, if any.
        autopilot_timeout_s: how long to wait for the first HEARTBEAT.
        broker_timeout_s: how long to wait for the first MQTT session.
        origin_timeout_s: how long the vehicle has to report its local origin.
        link_loss_timeout_s: how long a lost autopilot link may stay lost mid-chase before the
            flight is given up (wall seconds); the companion holds and waits meanwhile.
        link_timeout_s: autopilot silence (any packet; the vehicle's seconds, so simulated ones
            at a speed factor) that flags the link as lost (``adapters.mavlink_link_silence``).
        progress: called with one line of text per progress report (the CLI prints it).
        signing_key: MAVLink 2 signing key for the autopilot link (None = unsigned).
        bus_auth: the peer bus's keys: this tracker's private key and the fleet's roster, or
            an explicit ``insecure`` (``companion.adapters.fleet_keys.load_bus_auth``).
        stop: set by the CLI's signal handler; the flight unwinds as if cancelled at the next
            tick even if a cancellation got lost.
        mission_text: the mission file as given, copied into the run folder (``mission.toml``).
    """

    mission: Mission
    sysid: int
    connect: str
    broker_url: str
    out_dir: Path
    bus_auth: BusAuth
    speed: float = 1.0
    username: str | None = None
    password: str | None = None
    autopilot_timeout_s: float = 15.0
    broker_timeout_s: float = 10.0
    origin_timeout_s: float = DEFAULT_ORIGIN_TIMEOUT_S
    link_loss_timeout_s: float = 10.0
    link_timeout_s: float = LINK_TIMEOUT_S
    progress: Callable[[str], None] | None = None
    stop: asyncio.Event | None = None
    mission_text: str | None = None
    signing_key: bytes | None = None

    @property
    def tick_wall_s(self) -> float:
        """One tick in wall seconds."""
        return self.mission.mission.tick_s / self.speed
