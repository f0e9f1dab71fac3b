"""Re-deciding between steps, so a sighting or an assignment reaches the wire at once.

The behaviour tree ticks once per step (``tick_s`` of the autopilot's clock), and that is the
lockstep simulator's only decision. Live, a sighting that puts the target in another cell, or a
new virtual-target assignment, arrives between two steps; waiting for the next step cost up to
``tick_s`` (measured before this existed, ``tools/bench_companion.py`` at 1x: sighting to new
setpoint p50 ~0.45 s, p95 ~0.93 s). Planning takes milliseconds, so the tracking loop decides
again for the step it is in as soon as what a decision depends on has changed: the target's
cell or the assignment (main hunter and slots). A sighting that leaves the target in its cell
changes nothing a planner would do, so it wakes the loop but not the tree.

Re-decisions are capped per step, so a peer that floods sightings cannot turn the loop into a
busy planner (the sighting gate drops floods before this, but the cap needs nothing of it).
The lockstep simulator never re-decides: its results do not change.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Awaitable, Mapping
from dataclasses import dataclass

from companion.core.grid import Cell
from companion.core.observation import TargetObs
from companion.core.vtbt import VtAssignment

__all__ = ["MAX_REDECISIONS_PER_STEP", "DecisionInputs", "Reaction", "news_first"]

#: Re-decisions allowed within one step, on top of the step's own decision.
MAX_REDECISIONS_PER_STEP = 4


@dataclass(frozen=True, slots=True)
class DecisionInputs:
    """What a decision depends on that can change between steps.

    Attributes:
        target_cell: the cell of the target estimate (None: no fresh sighting).
        assignment: the main hunter and the slots of the assignment in force (None: none).
    """

    target_cell: Cell | None
    assignment: tuple[int, tuple[tuple[int, Cell], ...]] | None

    @classmethod
    def of(cls, target: TargetObs | None, assignment: VtAssignment | None) -> DecisionInputs:
        """The inputs of a decision that saw ``target`` and ``assignment``."""
        cell = None if target is None else (math.floor(target.x), math.floor(target.y))
        slots = None if assignment is None else (assignment.main, _slots(assignment.targets))
        return cls(cell, slots)


def _slots(targets: Mapping[int, Cell]) -> tuple[tuple[int, Cell], ...]:
    return tuple(sorted((sysid, (cell[0], cell[1])) for sysid, cell in targets.items()))


class Reaction:
    """When a change between steps is worth a new decision.

    Attributes:
        redecisions: re-decisions made over the flight (result.json ``options``).
    """

    def __init__(self, max_per_step: int = MAX_REDECISIONS_PER_STEP) -> None:
        if max_per_step < 0:
            raise ValueError(f"max_per_step must be >= 0, got {max_per_step}")
        self._max_per_step = max_per_step
        self._step: int | None = None
        self._inputs: DecisionInputs | None = None
        self._this_step = 0
        self.redecisions = 0

    def decided(self, step: int, inputs: DecisionInputs) -> None:
        """A decision for ``step`` was made on ``inputs`` (the step's own or a re-decision)."""
        if step != self._step:
            self._step, self._this_step = step, 0
        self._inputs = inputs

    def worth_redeciding(self, step: int, inputs: DecisionInputs) -> bool:
        """Whether ``inputs``, seen during ``step``, call for deciding again now."""
        if self._step != step or self._inputs is None:
            return False  # nothing decided for this step yet: its own decision comes first
        return inputs != self._inputs and self._this_step < self._max_per_step

    def redecided(self, step: int, inputs: DecisionInputs) -> None:
        """A re-decision for ``step`` was made on ``inputs``: counted against the cap."""
        self.decided(step, inputs)
        self._this_step += 1
        self.redecisions += 1


async def news_first(until: Awaitable[object], news: asyncio.Event) -> bool:
    """Wait for ``until`` or for ``news`` to be set; True when the news came first.

    Both waits are cancelled and awaited before this returns (or raises ``until``'s error, or
    is cancelled itself): nothing is left running. ``until`` finishing first wins a tie.
    """
    waiting = asyncio.ensure_future(until)
    heard = asyncio.ensure_future(news.wait())
    try:
        await asyncio.wait((waiting, heard), return_when=asyncio.FIRST_COMPLETED)
    finally:
        waiting.cancel()
        heard.cancel()
        await asyncio.gather(waiting, heard, return_exceptions=True)
    if waiting.done() and not waiting.cancelled():
        error = waiting.exception()
        if error is not None:
            raise error
        return False
    return heard.done() and not heard.cancelled()
