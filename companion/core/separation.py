"""The separation and fence guard: the last word on a tracker's waypoints before the wire.

Every tick, after ``Pursuer.tick`` decided where to fly and before the waypoints go to the
vehicle (the live tracking loop) or the world (the lockstep simulator), ``SeparationGuard.apply``
makes two promises:

* **Fence.** Every waypoint lies inside the map less ``map.fence_margin_m`` on every side
  (a point outside is moved onto the fence), so no setpoint leads toward the map's edge.
* **Separation.** No tracker closes to within ``pursuers.separation_m`` of a peer that has the
  right of way over it. Peers are where the peer table says they are now (their last report
  moved on by its velocity and age), flying on at that velocity; this tracker flies its
  waypoints at its speed. Both are followed over ``HORIZON_STEPS`` (a tick and the latency of
  the next decision) and the closest approach is computed exactly.

The right of way is a strict total order, the same on every tracker given the same view: the
tracker nearer the target (by whole ``RANK_BUCKET_CELLS``) goes first, and within a bucket the
lower sysid. Only the one of a pair that is later in that order yields, so two trackers never
both wait for each other, and the first in the order never yields for the separation: the
tracker closest to the target, which is the one about to catch it, is not held back by a peer
it is not about to touch. Only trackers are kept
apart; the target is no obstacle to them, so the capture radius and the separation do not
interact except through that order (two trackers both within the capture radius of the target
is a capture either way).

Yielding alone does not keep two trackers apart: the one that yields accelerates from rest, and
a wall, the fence or a third tracker may hem it in, so a tracker with the right of way flying
straight at it (down a corridor one cell wide, say) can run into it. So every tracker, whatever
its place in the order, also keeps out of ``KEEP_OUT_FRACTION`` of the separation around every
peer, around where the peer is now and where its velocity takes it; that is the only thing
that ever holds back the first in the order, and only when it is about to touch a peer.

Yielding is deterministic: if the decided waypoints keep the separation (with
``BUFFER_CELLS`` for the peers' projections being off), they pass unchanged. Otherwise the guard
tries holding where it is and short moves in ``SIDESTEP_DIRECTIONS`` directions, each inside the
fence and, when the caller gives one, along a corridor it knows to be free; of those that keep
the separation it takes the one ending nearest where the decided path would have taken it.
If none does (a peer already too close, cornered against a wall), it takes the move that leaves
the most room, out of every peer's keep-out if any move is. A pair already closer than the threshold is only required not to close further.
The peer's projection is widened into a cone growing by ``CONE_RATE`` of the speed per step
ahead: a peer that was holding may start again, one that flew straight may turn. So a yielding
tracker stops about the separation plus a tick of flight from a peer with the right of way; a
goal closer than that to such a peer is approached only that far, until the order changes.

**Blind.** All of this works from the peers' reports. A tracker that cannot hear a majority of
its fleet (a broker outage, its own connection down, the losing side of a split) cannot know
where the others fly, and the others cannot know where it does: it holds where it is until it
hears them again. Each side of a fleet that lost its broker holds within the staleness bound
of its last message, so nobody flies blind for longer than that (the reliability matrix's
T5-30s: before this rule, two trackers flew into each other 30 s into an outage).

Pure and deterministic: no clock, no I/O; positions in cells, velocities in cells per step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from companion.core.geometry import Point

if TYPE_CHECKING:
    from companion.core.mission import Mission

#: How far ahead (steps) both motions are followed: the tick the waypoints are flown for, and
#: half a tick more for the next decision to reach the vehicle.
HORIZON_STEPS = 1.5
#: Extra room (cells) on top of the separation: a peer's projection is its velocity of up to a
#: tick ago, and it may have turned since.
BUFFER_CELLS = 0.5
#: How fast (a fraction of the tracker speed, per step ahead) a peer may stray from its
#: projection: it turns, or starts again after holding. Its cone grows by this much.
CONE_RATE = 0.5
#: Points per horizon at which a motion is compared with a peer's cone.
CONE_SAMPLES = 24
#: Distances to the target within one bucket count as equal for the right of way (then the
#: lower sysid goes first): two trackers that see each other a little differently still agree.
RANK_BUCKET_CELLS = 0.5
#: Directions a yielding tracker tries, evenly spaced, each at a full and a half step.
SIDESTEP_DIRECTIONS = 16
#: Every tracker, whatever its place in the order, keeps out of this fraction of the separation
#: around every peer: the one that yields may not get out of the way in time (it accelerates
#: from rest, or a wall or another tracker hems it in).
KEEP_OUT_FRACTION = 0.5
#: Float slack in the geometric comparisons, cells.
EPS_CELLS = 1e-9

GuardAction = Literal["clear", "fenced", "hold", "sidestep", "evade", "blind"]
#: Whether a vehicle may fly straight from one point to another (e.g. a known-free corridor).
Corridor = Callable[[Point, Point], bool]
#: A motion as breakpoints ``(t_steps, x, y)``, held after the last one.
Motion = list[tuple[float, float, float]]


@dataclass(frozen=True, slots=True)
class Neighbour:
    """A peer tracker as the guard sees it: where it is now and how it flies.

    Attributes:
        sysid: the peer's system id.
        x, y: position now, cells.
        vx, vy: velocity, cells per step (0 when unknown).
    """

    sysid: int
    x: float
    y: float
    vx: float = 0.0
    vy: float = 0.0


@dataclass(frozen=True, slots=True)
class Fence:
    """The box every waypoint stays in, cells: the map less the fence margin."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    @classmethod
    def for_map(cls, width: int, height: int, margin_cells: float) -> Fence:
        """The fence of a ``width`` x ``height`` map, ``margin_cells`` inside every edge."""
        if not 0 <= 2 * margin_cells <= min(width, height):
            raise ValueError(f"fence margin {margin_cells} cells leaves no room on the map")
        return cls(margin_cells, margin_cells, width - margin_cells, height - margin_cells)

    def contains(self, p: Point, slack_cells: float = EPS_CELLS) -> bool:
        """Whether ``p`` lies inside the fence (within ``slack_cells``)."""
        x, y = p
        return (
            self.x_min - slack_cells <= x <= self.x_max + slack_cells
            and self.y_min - slack_cells <= y <= self.y_max + slack_cells
        )

    def clamp(self, p: Point) -> Point:
        """The nearest point to ``p`` inside the fence."""
        return (min(max(p[0], self.x_min), self.x_max), min(max(p[1], self.y_min), self.y_max))


@dataclass(frozen=True, slots=True)
class GuardVerdict:
    """What the guard made of one decision.

    Attributes:
        waypoints: what to fly.
        action: ``clear`` (unchanged), ``fenced`` (moved inside the fence only), ``hold``,
            ``sidestep``, ``evade`` (no move kept the separation: the one with most room), or
            ``blind`` (held: the fleet it keeps apart from is not heard).
        yielded_to: the peers with the right of way the decided path would have closed on.
    """

    waypoints: tuple[Point, ...]
    action: GuardAction
    yielded_to: tuple[int, ...] = ()


def rank(sysid: int, position: Point, target: Point | None) -> tuple[int, int]:
    """A tracker's place in the right-of-way order (smaller goes first)."""
    if target is None:
        return (0, sysid)
    d = math.hypot(position[0] - target[0], position[1] - target[1])
    return (math.floor(d / RANK_BUCKET_CELLS), sysid)


@dataclass(frozen=True, slots=True)
class SeparationGuard:
    """The guard for one mission (see the module docstring).

    Attributes:
        separation_cells: the least distance between two trackers; 0 turns separation off.
        fence: the box waypoints stay in.
        speed_cells_per_step: how fast this tracker flies.
    """

    separation_cells: float
    fence: Fence
    speed_cells_per_step: float

    @classmethod
    def for_mission(cls, mission: Mission) -> SeparationGuard:
        """The guard of a validated mission."""
        m = mission.map
        return cls(
            separation_cells=mission.pursuers.separation_m / m.cell_m,
            fence=Fence.for_map(m.width, m.height, m.fence_margin_cells()),
            speed_cells_per_step=mission.pursuers.speed_ratio * mission.target.speed_cells_per_step,
        )

    def apply(
        self,
        sysid: int,
        own: Point,
        waypoints: Sequence[Point],
        peers: Sequence[Neighbour],
        target: Point | None,
        corridor: Corridor | None = None,
        *,
        blind: bool = False,
    ) -> GuardVerdict:
        """The waypoints to fly instead of ``waypoints`` (see the module docstring).

        Args:
            sysid: this tracker.
            own: where it is now, cells.
            waypoints: what the pursuer decided.
            peers: the other trackers (this one is skipped if listed); a peer listed twice is
                kept away from at both places.
            target: the target estimate, for the right of way; None: by sysid alone.
            corridor: where a sidestep may go; None: anywhere inside the fence.
            blind: this tracker does not hear a majority of its fleet (``PeerTable.has_quorum``):
                ``peers`` may be anywhere, so it holds where it is (inside the fence).
        """
        if blind and self.separation_cells > 0:
            return GuardVerdict((self.fence.clamp(own),), "blind")
        fenced = tuple(self.fence.clamp(p) for p in waypoints)
        action: GuardAction = "fenced" if fenced != tuple(waypoints) else "clear"
        if self.separation_cells <= 0:
            return GuardVerdict(fenced, action)
        mine = rank(sysid, own, target)
        reach = self.separation_cells + BUFFER_CELLS + 2 * self.speed_cells_per_step * HORIZON_STEPS
        near = [
            p
            for p in peers
            if p.sysid != sysid
            and math.hypot(p.x - own[0], p.y - own[1])
            <= reach + math.hypot(p.vx, p.vy) * HORIZON_STEPS
        ]
        if not near:
            return GuardVerdict(fenced, action)
        first = [p for p in near if rank(p.sysid, (p.x, p.y), target) < mine]
        threshold = self.separation_cells + BUFFER_CELLS
        planned = self._motion(own, fenced)
        # A peer may be listed more than once (where it may be: ``PeerExchange.neighbours``).
        room: dict[int, float] = {}
        for p in near:
            value = min(
                self._keep_out(planned, p),
                self._margin(planned, p, threshold) if p in first else math.inf,
            )
            room[p.sysid] = min(value, room.get(p.sysid, math.inf))
        if min(room.values()) >= -EPS_CELLS:
            return GuardVerdict(fenced, action)
        blocking = tuple(s for s, m in room.items() if m < -EPS_CELLS)
        intended = _position_at(planned, 1.0)
        # Moves that keep out of contact and keep the separation: the one ending nearest the
        # intended point; else the one with the most room, out of contact if any is. Ties go
        # to the earlier candidate (holding first).
        best: tuple[int, float, int] | None = None
        point = own
        for order, candidate in enumerate(self._candidates(own, corridor)):
            motion = self._motion(own, (candidate,))
            keep = min(self._keep_out(motion, p) for p in near)
            margin = min((self._margin(motion, p, threshold) for p in first), default=math.inf)
            if keep < -EPS_CELLS:
                key = (2, -keep, order)
            elif margin < -EPS_CELLS:
                key = (1, -margin, order)
            else:
                away = math.hypot(candidate[0] - intended[0], candidate[1] - intended[1])
                key = (0, away, order)
            if best is None or key < best:
                best, point = key, candidate
        assert best is not None  # holding is always a candidate
        if best[0] > 0:
            return GuardVerdict((point,), "evade", blocking)
        return GuardVerdict((point,), "hold" if point == own else "sidestep", blocking)

    def _candidates(self, own: Point, corridor: Corridor | None) -> list[Point]:
        """Holding, then short moves around ``own``, inside the fence and the corridor."""
        out = [own]
        step = self.speed_cells_per_step
        for fraction in (1.0, 0.5):
            for k in range(SIDESTEP_DIRECTIONS):
                angle = 2 * math.pi * k / SIDESTEP_DIRECTIONS
                p = self.fence.clamp(
                    (
                        own[0] + fraction * step * math.cos(angle),
                        own[1] + fraction * step * math.sin(angle),
                    )
                )
                if p == own or p in out:
                    continue
                if corridor is None or corridor(own, p):
                    out.append(p)
        return out

    def _motion(self, own: Point, waypoints: Sequence[Point]) -> Motion:
        """This tracker flying ``waypoints`` in order at its speed, up to the horizon."""
        motion: Motion = [(0.0, own[0], own[1])]
        t, (x, y) = 0.0, own
        speed = self.speed_cells_per_step
        for wx, wy in waypoints:
            if t >= HORIZON_STEPS or speed <= 0:
                break
            d = math.hypot(wx - x, wy - y)
            if d <= EPS_CELLS:
                continue
            dt = d / speed
            if t + dt > HORIZON_STEPS:
                f = (HORIZON_STEPS - t) / dt
                wx, wy, dt = x + (wx - x) * f, y + (wy - y) * f, HORIZON_STEPS - t
            t += dt
            x, y = wx, wy
            motion.append((t, x, y))
        return motion

    def _keep_out(self, motion: Motion, peer: Neighbour) -> float:
        """How far this motion stays outside the peer's keep-out (negative: inside).

        The keep-out is ``KEEP_OUT_FRACTION`` of the separation around the peer, both where it
        is now (it may stop at once) and where its velocity takes it; a pair already closer
        than that is held to not closing any further.
        """
        keep_out = KEEP_OUT_FRACTION * self.separation_cells
        now = math.hypot(motion[0][1] - peer.x, motion[0][2] - peer.y)
        base = min(keep_out, now)
        best = math.inf
        for k in range(CONE_SAMPLES + 1):
            t = HORIZON_STEPS * k / CONE_SAMPLES
            x, y = _position_at(motion, t)
            held = math.hypot(peer.x - x, peer.y - y)
            moving = math.hypot(peer.x + peer.vx * t - x, peer.y + peer.vy * t - y)
            best = min(best, held - base, moving - base)
        return best

    def _margin(self, motion: Motion, peer: Neighbour, threshold: float) -> float:
        """How far this motion stays outside the peer's cone (negative: inside).

        The cone is the threshold around the peer's projected position, widened by
        ``CONE_RATE`` of this tracker's speed per step ahead (the peer may turn or speed up);
        a pair already inside the threshold is held to not closing any further.
        """
        now = math.hypot(motion[0][1] - peer.x, motion[0][2] - peer.y)
        base = min(threshold, now)
        rate = CONE_RATE * self.speed_cells_per_step
        best = math.inf
        px, py, pvx, pvy = peer.x, peer.y, peer.vx, peer.vy
        hypot = math.hypot
        for k in range(CONE_SAMPLES + 1):
            t = HORIZON_STEPS * k / CONE_SAMPLES
            x, y = _position_at(motion, t)
            margin = hypot(px + pvx * t - x, py + pvy * t - y) - base - rate * t
            if margin < best:
                best = margin
        return best


def _position_at(motion: Motion, t: float) -> Point:
    prev = motion[0]
    for i in range(1, len(motion)):
        cur = motion[i]
        if t <= cur[0]:
            span = cur[0] - prev[0]
            f = 0.0 if span <= 0 else (t - prev[0]) / span
            return (prev[1] + (cur[1] - prev[1]) * f, prev[2] + (cur[2] - prev[2]) * f)
        prev = cur
    return (prev[1], prev[2])
