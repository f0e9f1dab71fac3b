"""Whether a tracker hears its fleet: the blind hold's bookkeeping. Pure.

``PeerTable.heard`` counts the trackers heard and the members that count; without a strict
majority the separation guard holds this tracker (``SeparationGuard.apply``'s ``blind``). This
says so once each way, for the log, and counts the decisions held.
"""

from __future__ import annotations

from dataclasses import dataclass

from companion.core.peers import is_majority


@dataclass
class FleetHearing:
    """The tracker's hearing of its fleet, decision by decision.

    Attributes:
        blind: whether the last decision was held for want of a majority.
        held_decisions: decisions held so far.
    """

    blind: bool = False
    held_decisions: int = 0

    def assess(self, step: int, heard: tuple[int, int]) -> tuple[bool, str | None]:
        """One decision at ``step`` with ``heard = (heard, counted)`` trackers: whether it is
        held, and a notice when that changed."""
        hearing, counted = heard
        blind = not is_majority(hearing, counted)
        notice = None
        if blind != self.blind:
            then = "holding until the fleet is heard again" if blind else "flying on"
            notice = f"step {step}: hearing {hearing} of {counted} trackers: {then}"
            self.blind = blind
        self.held_decisions += int(blind)
        return blind, notice
