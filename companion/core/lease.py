"""The main hunter's lease: its authority lapses when it stops hearing the fleet.

A main hunter cut off from the broker (a partition: its session may look alive) would go on
steering a fleet that no longer hears it, and on rejoining would reclaim the role on the
strength of a term the others have long replaced. The lease bounds that: the role is held only
while a peer's report no older than ``lease_steps`` has been heard. Past that the tracker steps
down (it chases on its own, role ``solo``) and forgets its incumbency, so after a heal it takes
the role again only by a fresh election, under a new term.

PURE: time is the step and the peers' reported ages, both from the observation. In the lockstep
simulator every peer is heard at age 0, so the lease never lapses there.

The default (``DEFAULT_LEADER_LEASE_S``, two seconds) is two status periods at the shipped
missions' one-second tick: one lost or late status is ridden out, two are not. It stays below
the peer freshness bound (``companion.core.peers.LIVE_TICKS`` ticks), so the step-down is the
lease's doing, not the peers merely ageing out.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

__all__ = ["DEFAULT_LEADER_LEASE_S", "LeaderLease"]

#: ``pursuers.leader_lease_s`` when the mission does not say.
DEFAULT_LEADER_LEASE_S = 2.0


class LeaderLease:
    """One tracker's lease on the main hunter's role.

    Args:
        lease_steps: how many steps the newest peer report may be old for the role to hold.

    Attributes:
        heard_step: the step the newest peer report heard was true at (None: none yet).
        stepdowns: times this tracker gave the role up because the lease lapsed.
    """

    def __init__(self, lease_steps: float) -> None:
        if not (math.isfinite(lease_steps) and lease_steps > 0):
            raise ValueError(f"lease_steps must be > 0, got {lease_steps}")
        self.lease_steps = lease_steps
        self.heard_step: float | None = None
        self.stepdowns = 0
        self._stepped_down = False

    @classmethod
    def of_seconds(cls, lease_s: float, tick_s: float) -> LeaderLease:
        """A lease of ``lease_s`` simulated seconds on a mission ticking every ``tick_s``, and
        never under a step (a report is dated to the step at best)."""
        return cls(max(1.0, lease_s / tick_s))

    def hear(self, step: int, peer_ages_steps: Iterable[int]) -> None:
        """Peers reported at ``step``, each ``age_steps`` old: the newest renews the lease.

        Ages are whole steps, rounded down: a report ``n`` steps old may have been true up to
        ``n + 1`` steps ago, and the lease counts from then, so it never outlives its bound.
        """
        newest = min(peer_ages_steps, default=None)
        if newest is None:
            return
        heard = float(step - newest - 1)
        if self.heard_step is None or heard > self.heard_step:
            self.heard_step = heard

    def holds(self, step: int) -> bool:
        """Whether the role may be held at ``step``."""
        return self.heard_step is not None and step - self.heard_step <= self.lease_steps

    def step_down(self) -> bool:
        """The role is given up at a lapse; True the first time for this lapse (to count it),
        False while it stays lapsed."""
        if self._stepped_down:
            return False
        self._stepped_down = True
        self.stepdowns += 1
        return True

    def renewed(self) -> None:
        """The role is held again under a valid lease: a later lapse is a new step-down."""
        self._stepped_down = False
