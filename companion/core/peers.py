"""What one tracker knows about the others: latest states, target sightings, assignments.

Pure bookkeeping fed by the peer exchange (or a test): every update says when its data was true
and every query takes "now", so nothing here reads a clock.

The staleness rule, the only one applied to live peer data:

* Every time is in seconds of simulated (mission) time, on the caller's clock. A live companion
  at ``--speed K`` counts K simulated seconds per wall second; the mission's ``tick_s`` is one
  step of that time on every tracker.
* A datum is dated by when it was true, not when it arrived: the arrival time minus its transit
  age (the bus measures that without trusting the sender's clock) and, for a relayed sighting,
  minus the age its sender reported.
* A peer's state or a target sighting is usable while its age is at most ``Freshness.live_s``
  (``LIVE_TICKS`` ticks, never under ``JITTER_FLOOR_WALL_S`` wall seconds); a virtual-target
  assignment while its age is at most ``Freshness.assignment_s`` (twice that).
* The same test is applied when data arrives (an update already too old is ignored, so it cannot
  displace what we hold) and when it is read.

A fresh assignment is handed out stamped with the step it is read at: the table has judged it,
so for the pursuer it is a current one (``Pursuer``'s own age-in-steps check exists for callers
that hand it assignments unjudged, as the lockstep simulator does).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from companion.core.grid import Cell
from companion.core.observation import PeerObs, ReportedCells, TargetObs
from companion.core.vtbt import VtAssignment

#: A state or sighting older than this many ticks is useless for pursuit.
LIVE_TICKS = 3
#: ...but never drop data younger than this in wall seconds: at a high ``--speed`` a tick is a
#: few tens of milliseconds, less than the jitter of a loaded loopback.
JITTER_FLOOR_WALL_S = 0.5
#: Obstacle cells held between two ticks; beyond, reports are dropped and counted, so a flood
#: of reports costs bounded memory and bounded work for the tick that applies them.
MAX_PENDING_OBSTACLES = 16_384


#: How long (simulated seconds) a peer that went silent is still kept away from where it last
#: was: PX4 holds after its offboard-loss timeout and lands only on a later failsafe, ArduPilot
#: stops in GUIDED; half a minute covers a frozen companion's wake-up and a killed one's hover.
GHOST_S = 30.0


@dataclass(frozen=True, slots=True)
class Freshness:
    """How long peer data stays usable, in seconds of simulated time.

    Attributes:
        tick_s: simulated seconds per step (the mission's ``tick_s``), for extrapolation.
        live_s: the bound for a peer's state and a target sighting.
        assignment_s: the bound for a virtual-target assignment.
    """

    tick_s: float
    live_s: float
    assignment_s: float

    def __post_init__(self) -> None:
        if not (self.tick_s > 0 and self.live_s > 0 and self.assignment_s > 0):
            raise ValueError(f"freshness bounds must be > 0, got {self}")

    @classmethod
    def for_mission(cls, tick_s: float, speed: float = 1.0) -> Freshness:
        """The rule for a mission ticking every ``tick_s`` flown at ``speed`` × real time."""
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed}")
        live_s = max(LIVE_TICKS * tick_s, JITTER_FLOOR_WALL_S * speed)
        return cls(tick_s=tick_s, live_s=live_s, assignment_s=2 * live_s)


def is_majority(heard: int, counted: int) -> bool:
    """Whether ``heard`` trackers are a strict majority of ``counted`` (``has_quorum``)."""
    return 2 * heard > counted


@dataclass(frozen=True, slots=True)
class PeerState:
    """A peer's last reported state (positions in cells, velocity in cells per step).

    ``as_of_s`` is when the report was true (simulated seconds on the table's clock).
    """

    sysid: int
    x: float
    y: float
    role: str
    as_of_s: float
    vx: float = 0.0
    vy: float = 0.0
    #: the chase step the peer said it was at, as of ``as_of_s``
    step: int | None = None
    #: the peer's chase clock (simulated seconds since its step 0), as of ``as_of_s``
    chase_s: float | None = None


@dataclass(frozen=True, slots=True)
class Sighting:
    """A target sighting (own ADS-B or shared by a peer); velocity in cells per step.

    ``as_of_s`` is when the target was there (simulated seconds on the table's clock).
    """

    x: float
    y: float
    vx: float | None
    vy: float | None
    source_sysid: int
    as_of_s: float


@dataclass
class PeerTable:
    """Latest-wins tables of peers, sightings, assignments and pending obstacle cells.

    Every table is bounded: one entry per peer sysid (1..254), one sighting, one assignment,
    at most ``max_pending_obstacles`` cells until the next tick takes them.

    Args:
        own_sysid: our sysid (our own reports are never stored as a peer's).
        freshness: the staleness rule (see the module docstring).
        max_pending_obstacles: the bound on obstacle cells held between two ticks.

    Attributes:
        obstacles_dropped: reported cells dropped because that bound was reached.
    """

    own_sysid: int
    freshness: Freshness
    peers: dict[int, PeerState] = field(default_factory=dict)
    #: every peer's last state, kept when it goes stale or offline: its vehicle may still be in
    #: the air where it was (a frozen or killed companion's vehicle holds), so the separation
    #: guard keeps away from it for ``GHOST_S`` (``ghosts``)
    last_states: dict[int, PeerState] = field(default_factory=dict)
    offline: set[int] = field(default_factory=set)
    sighting: Sighting | None = None
    assignment: VtAssignment | None = None
    assignment_as_of_s: float | None = None
    pending_obstacles: dict[int, set[Cell]] = field(default_factory=dict)
    ended: tuple[str, int | None] | None = None
    #: the step the announcer said the chase ended at (its own count), if it said one
    ended_step: int | None = None
    max_pending_obstacles: int = MAX_PENDING_OBSTACLES
    obstacles_dropped: int = 0

    def _fresh(self, as_of_s: float, now_s: float, bound_s: float) -> bool:
        return now_s - as_of_s <= bound_s

    # -- updates -------------------------------------------------------------------------------

    def update_state(
        self,
        sysid: int,
        x: float,
        y: float,
        role: str,
        now_s: float,
        velocity: tuple[float, float] = (0.0, 0.0),
        age_s: float = 0.0,
        step: int | None = None,
        chase_s: float | None = None,
    ) -> None:
        """A peer's state arrived at ``now_s``, ``age_s`` old (``velocity`` in cells per step)."""
        as_of_s = now_s - age_s
        if sysid == self.own_sysid or not self._fresh(as_of_s, now_s, self.freshness.live_s):
            return
        state = PeerState(sysid, x, y, role, as_of_s, velocity[0], velocity[1], step, chase_s)
        self.peers[sysid] = state
        self.last_states[sysid] = state
        self.offline.discard(sysid)

    def set_offline(self, sysid: int) -> None:
        """A peer said (or its will said) it is offline: forget it at once."""
        self.peers.pop(sysid, None)
        self.offline.add(sysid)

    def update_sighting(self, sighting: Sighting, now_s: float) -> None:
        """A sighting arrived at ``now_s``; the newest (by ``as_of_s``) wins."""
        if not self._fresh(sighting.as_of_s, now_s, self.freshness.live_s):
            return
        if self.sighting is None or sighting.as_of_s >= self.sighting.as_of_s:
            self.sighting = sighting

    def update_assignment(self, assignment: VtAssignment, now_s: float, age_s: float = 0.0) -> None:
        """An assignment arrived at ``now_s``, ``age_s`` old; the latest wins, except an older
        term of the same main hunter (a late duplicate). Terms are each main hunter's own
        election step, so the terms of two different main hunters say nothing about which is
        newer."""
        as_of_s = now_s - age_s
        if not self._fresh(as_of_s, now_s, self.freshness.assignment_s):
            return
        last = self.assignment
        if last is not None and assignment.main == last.main and assignment.term < last.term:
            return
        self.assignment = assignment
        self.assignment_as_of_s = as_of_s

    def add_obstacles(self, reporter: int, cells: Iterable[Cell]) -> None:
        """Obstacle cells ``reporter`` discovered (already judged plausible); the next tick
        hands them to the pursuer as that peer's hearsay (up to the bound, over all peers)."""
        pending = self.pending_obstacles.setdefault(reporter, set())
        held = sum(len(c) for c in self.pending_obstacles.values())
        for cell in cells:
            if cell in pending:
                continue
            if held >= self.max_pending_obstacles:
                self.obstacles_dropped += 1
            else:
                pending.add(cell)
                held += 1

    def take_obstacles(self) -> tuple[ReportedCells, ...]:
        """The cells received since the last call, per reporter, sorted (deterministic)."""
        reports = tuple(
            ReportedCells(reporter, tuple(sorted(cells)))
            for reporter, cells in sorted(self.pending_obstacles.items())
            if cells
        )
        self.pending_obstacles.clear()
        return reports

    def mark_ended(self, outcome: str, sysid: int | None, step: int | None = None) -> None:
        """A peer announced the end of the chase (caught/escaped/aborted), at ``step``."""
        if self.ended is None:
            self.ended = (outcome, sysid)
            self.ended_step = step

    # -- queries ------------------------------------------------------------------------------

    def live_peers(self, now_s: float) -> tuple[PeerObs, ...]:
        """Fresh peers, by sysid, moved on to ``now_s``.

        A peer's report is up to a tick old; projected with its velocity, every tracker sees
        the others where they are now, so the main-hunter election agrees across trackers
        instead of each seeing the others a tick behind.
        """
        out = []
        for p in sorted(self.peers.values(), key=lambda p: p.sysid):
            if not self._fresh(p.as_of_s, now_s, self.freshness.live_s):
                continue
            steps = max(0.0, now_s - p.as_of_s) / self.freshness.tick_s
            out.append(
                PeerObs(
                    sysid=p.sysid,
                    x=p.x + p.vx * steps,
                    y=p.y + p.vy * steps,
                    role=p.role,
                    age_steps=int(steps),
                )
            )
        return tuple(out)

    def heard(self, now_s: float) -> tuple[int, int]:
        """``(heard, counted)``: the trackers this one hears now (itself and its fresh peers)
        and the fleet's members that count (itself and every peer heard in this chase that has
        not said it is offline). A member never heard has not started; one offline is dead or
        cut off from the broker, and holds either way (``has_quorum``)."""
        counted = 1 + len(set(self.last_states) - self.offline)
        fresh = sum(
            1 for p in self.peers.values() if self._fresh(p.as_of_s, now_s, self.freshness.live_s)
        )
        return 1 + fresh, counted

    def has_quorum(self, now_s: float) -> bool:
        """Whether this tracker hears a strict majority of the members that count.

        Separation is kept from the peers' reports, so a tracker that cannot hear its fleet
        cannot keep apart from it: it holds (``SeparationGuard.apply``'s ``blind``). A majority,
        not "anyone": split by a broken bridge, the side with no majority holds while the other
        flies on past where the silent side stopped; with every broker down, everyone holds.
        One peer gone silent in a fleet of three leaves the two others a majority, so a frozen
        or killed tracker does not stop the chase (its vehicle holds on its own failsafe)."""
        return is_majority(*self.heard(now_s))

    def ghosts(self, now_s: float) -> tuple[PeerState, ...]:
        """Peers gone silent (stale or offline) less than ``GHOST_S`` ago, by sysid, where they
        last said they were: a companion that froze or died leaves its vehicle holding there."""
        return tuple(
            p
            for sysid, p in sorted(self.last_states.items())
            if not self._fresh(p.as_of_s, now_s, self.freshness.live_s) or sysid not in self.peers
            if now_s - p.as_of_s <= GHOST_S
        )

    def fresh_sighting(self, now_s: float) -> Sighting | None:
        """The newest sighting if it is still fresh at ``now_s``, as it was reported."""
        s = self.sighting
        if s is None or not self._fresh(s.as_of_s, now_s, self.freshness.live_s):
            return None
        return s

    def target(self, now_s: float) -> TargetObs | None:
        """The freshest sighting, moved on to ``now_s``.

        A sighting is up to a message period plus a tick old when it is used; at pursuit
        distances that is the difference between "caught" and "one cell behind", so a sighting
        with a velocity is extrapolated by its age.
        """
        s = self.fresh_sighting(now_s)
        if s is None:
            return None
        age = max(0.0, now_s - s.as_of_s) / self.freshness.tick_s
        x, y = s.x, s.y
        if s.vx is not None and s.vy is not None:
            x, y = x + s.vx * age, y + s.vy * age
        return TargetObs(x=x, y=y, vx=s.vx, vy=s.vy, age_steps=int(age))

    def fresh_assignment(self, now_s: float, step: int) -> VtAssignment | None:
        """The last assignment if it is still fresh at ``now_s``, stamped with ``step``."""
        a = self.assignment
        if a is None or self.assignment_as_of_s is None:
            return None
        if not self._fresh(self.assignment_as_of_s, now_s, self.freshness.assignment_s):
            return None
        return VtAssignment(term=a.term, main=a.main, targets=a.targets, base=a.base, step=step)
