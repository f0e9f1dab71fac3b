"""What one tracker knows about the others: latest states, target sightings, assignments.

Pure bookkeeping fed by the MQTT adapter (or the lockstep simulator): every update carries the
receive time in seconds, and every query takes "now" and a maximum age, so staleness is decided
here and never by reading a clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from companion.core.grid import Cell
from companion.core.observation import PeerObs, TargetObs
from companion.core.vtbt import VtAssignment


@dataclass(frozen=True, slots=True)
class PeerState:
    """A peer's last reported state (positions in cells, velocity in cells per step)."""

    sysid: int
    x: float
    y: float
    role: str
    received_s: float
    vx: float = 0.0
    vy: float = 0.0


@dataclass(frozen=True, slots=True)
class Sighting:
    """A target sighting (own ADS-B or shared by a peer); velocity in cells per step."""

    x: float
    y: float
    vx: float | None
    vy: float | None
    source_sysid: int
    received_s: float


@dataclass
class PeerTable:
    """Latest-wins tables of peers, sightings, assignments and pending obstacle cells.

    Args:
        own_sysid: our sysid (our own reports are never stored as a peer's).
    """

    own_sysid: int
    peers: dict[int, PeerState] = field(default_factory=dict)
    offline: set[int] = field(default_factory=set)
    sighting: Sighting | None = None
    assignment: VtAssignment | None = None
    assignment_received_s: float | None = None
    pending_obstacles: set[Cell] = field(default_factory=set)
    ended: tuple[str, int | None] | None = None

    def update_state(
        self,
        sysid: int,
        x: float,
        y: float,
        role: str,
        now_s: float,
        velocity: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        """A peer's state arrived (``velocity`` in cells per step)."""
        if sysid == self.own_sysid:
            return
        self.peers[sysid] = PeerState(sysid, x, y, role, now_s, velocity[0], velocity[1])
        self.offline.discard(sysid)

    def set_offline(self, sysid: int) -> None:
        """A peer said (or its will said) it is offline: forget it at once."""
        self.peers.pop(sysid, None)
        self.offline.add(sysid)

    def update_sighting(self, sighting: Sighting) -> None:
        """A sighting arrived; the newest (by receive time) wins."""
        if self.sighting is None or sighting.received_s >= self.sighting.received_s:
            self.sighting = sighting

    def update_assignment(self, assignment: VtAssignment, now_s: float) -> None:
        """An assignment arrived; the latest wins, except an older term of the same main hunter
        (a late duplicate). Terms are each main hunter's own election step, so the terms of
        two different main hunters say nothing about which is newer."""
        last = self.assignment
        if last is not None and assignment.main == last.main and assignment.term < last.term:
            return
        self.assignment = assignment
        self.assignment_received_s = now_s

    def add_obstacles(self, cells: list[Cell]) -> None:
        """Obstacle cells a peer discovered; the next tick applies them."""
        self.pending_obstacles.update(cells)

    def take_obstacles(self) -> tuple[Cell, ...]:
        """The obstacle cells received since the last call, sorted (deterministic order)."""
        cells = tuple(sorted(self.pending_obstacles))
        self.pending_obstacles.clear()
        return cells

    def mark_ended(self, outcome: str, sysid: int | None) -> None:
        """A peer announced the end of the chase (caught/escaped/aborted)."""
        if self.ended is None:
            self.ended = (outcome, sysid)

    # -- queries ------------------------------------------------------------------------------

    def live_peers(
        self, now_s: float, max_age_s: float, tick_s: float | None = None
    ) -> tuple[PeerObs, ...]:
        """Peers heard from within ``max_age_s``, by sysid, moved on to ``now_s``.

        A peer's report is up to a tick old; projected with its velocity (``tick_s`` = wall
        seconds per step), every tracker sees the others where they are now, so the main-hunter
        election agrees across trackers instead of each seeing the others a tick behind.
        """
        out = []
        for p in sorted(self.peers.values(), key=lambda p: p.sysid):
            age_s = now_s - p.received_s
            if age_s > max_age_s:
                continue
            steps = max(0.0, age_s) / tick_s if tick_s else 0.0
            out.append(
                PeerObs(sysid=p.sysid, x=p.x + p.vx * steps, y=p.y + p.vy * steps, role=p.role)
            )
        return tuple(out)

    def target(self, now_s: float, max_age_s: float, tick_s: float) -> TargetObs | None:
        """The freshest sighting within ``max_age_s``, moved on to ``now_s``.

        A sighting is up to a message period plus a tick old when it is used; at pursuit
        distances that is the difference between "caught" and "one cell behind", so a sighting
        with a velocity is extrapolated by its age (``tick_s`` = wall seconds per step).
        """
        s = self.sighting
        if s is None or now_s - s.received_s > max_age_s:
            return None
        age = max(0.0, now_s - s.received_s) / tick_s if tick_s > 0 else 0.0
        x, y = s.x, s.y
        if s.vx is not None and s.vy is not None:
            x, y = x + s.vx * age, y + s.vy * age
        return TargetObs(x=x, y=y, vx=s.vx, vy=s.vy, age_steps=int(age))

    def fresh_assignment(self, now_s: float, max_age_s: float, step: int) -> VtAssignment | None:
        """The last assignment if received within ``max_age_s``, stamped with ``step``."""
        a = self.assignment
        if a is None or self.assignment_received_s is None:
            return None
        if now_s - self.assignment_received_s > max_age_s:
            return None
        return VtAssignment(term=a.term, main=a.main, targets=a.targets, base=a.base, step=step)
