"""What the autopilot asks its endpoint to do or to tell: the state machine's outputs."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class StatusText:
    """A STATUSTEXT the vehicle should send."""

    severity: int
    text: str


@dataclass(frozen=True, slots=True)
class ModeChanged:
    old: str
    new: str


@dataclass(frozen=True, slots=True)
class ArmedChanged:
    armed: bool
    reason: str


@dataclass(frozen=True, slots=True)
class VehicleDown:
    """The vehicle fell out of the sky (a collision or an injected failure) and stays down."""

    cause: str


Effect = StatusText | ModeChanged | ArmedChanged | VehicleDown


@dataclass(frozen=True, slots=True)
class CommandOutcome:
    """The COMMAND_ACK result and what happened."""

    result: int
    effects: tuple[Effect, ...] = ()
