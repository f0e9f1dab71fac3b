"""The world's watch over how close the trackers come to each other and to the map's edge.

PURE, like the world: over each advance of the chase, the vehicles' piecewise-linear tracks
(``sitl_mock.tracks``) are compared pair by pair, exactly in continuous time.

* **Contact** — two vehicles closer than ``CONTACT_M`` (a small multicopter's span): a
  collision. Both are crashed at that moment, as an obstacle collision crashes one, so the
  autopilots come down and the companions see it; the truth logs one ``uav_collision`` event
  for the pair (``sysid`` and ``other``) besides each vehicle's ``collision``.
* **Near miss** — closer than ``pursuers.separation_m``: a ``near_miss`` event when the pair
  comes that close, and none again until it has been apart once more.
* **Fence breach** — a vehicle outside the map less ``map.fence_margin_m``
  (``companion.core.separation.Fence``): a ``fence_breach`` event where it is first seen
  outside (at the end of a straight piece of its track), and none again until it is back.

The figures (counts, the least distance between two trackers and the least distance inside
the fence) go to ``result.json`` as ``options.proximity`` (``ProximityWatch.figures``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from companion.core.separation import Fence, Neighbour
from sitl_mock.tracks import Track, at, first_within
from sitl_mock.truth import EventKind, WorldEvent

if TYPE_CHECKING:
    from companion.core.mission import Mission
    from sitl_mock.truth import VehicleTruth

#: Two trackers closer than this touch: a collision.
CONTACT_M = 1.0
#: Float slack in cells: a vehicle flown onto the fence line is inside it.
SLACK_CELLS = 1e-6

Pair = tuple[int, int]


@dataclass
class ProximityWatch:
    """The watch of one world (see the module docstring); distances in cells.

    Attributes:
        separation_cells: the near-miss distance.
        contact_cells: the collision distance.
        fence: where the trackers should stay.
        near_misses, collisions, fence_breaches: counted so far.
        min_distance_cells: the least distance between two trackers so far.
        min_fence_cells: the least distance of a tracker inside the fence (negative: outside).
    """

    separation_cells: float
    contact_cells: float
    fence: Fence
    cell_m: float
    near_misses: int = 0
    collisions: int = 0
    fence_breaches: int = 0
    min_distance_cells: float = math.inf
    min_fence_cells: float = math.inf
    _near: set[Pair] = field(default_factory=set)
    _outside: set[int] = field(default_factory=set)

    @classmethod
    def for_mission(cls, mission: Mission) -> ProximityWatch:
        m = mission.map
        return cls(
            separation_cells=mission.pursuers.separation_m / m.cell_m,
            contact_cells=CONTACT_M / m.cell_m,
            fence=Fence.for_map(m.width, m.height, m.fence_margin_cells()),
            cell_m=m.cell_m,
        )

    def contacts(
        self, tracks: Mapping[int, Track], crash_s: Mapping[int, float]
    ) -> dict[int, float]:
        """The fraction of this advance at which each vehicle touches another, if it does
        (before it hits an obstacle): the world crashes it then."""
        out: dict[int, float] = {}
        reach = {s: _reach(t) for s, t in tracks.items()}
        for a, b in itertools.combinations(sorted(tracks), 2):
            if _apart(tracks[a], tracks[b], reach[a] + reach[b]) > self.contact_cells:
                continue
            limit = min(crash_s.get(a, 1.0), crash_s.get(b, 1.0))
            s = first_within(tracks[a], tracks[b], self.contact_cells, limit)
            if s is not None:
                out[a] = min(out.get(a, s), s)
                out[b] = min(out.get(b, s), s)
        return out

    def observe(
        self,
        tracks: Mapping[int, Track],
        stop_s: Mapping[int, float],
        *,
        t0_steps: float,
        dt_steps: float,
        tick_s: float,
    ) -> list[WorldEvent]:
        """Watch one advance: each vehicle's track up to its ``stop_s``; the new events."""
        events: list[WorldEvent] = []

        def event(
            s: float, kind: EventKind, sysid: int, p: tuple[float, float], other: int | None
        ) -> None:
            t_steps = t0_steps + s * dt_steps
            step = max(0, math.ceil(t_steps - 1e-9))
            events.append(WorldEvent(step, t_steps * tick_s, kind, sysid, p[0], p[1], other))

        reach = {s: _reach(t) for s, t in tracks.items()}
        for a, b in itertools.combinations(sorted(tracks), 2):
            pair = (a, b)
            # a pair too far apart to come near, or nearer than ever, costs one distance
            bound = _apart(tracks[a], tracks[b], reach[a] + reach[b])
            if bound > self.separation_cells and bound >= self.min_distance_cells:
                self._near.discard(pair)  # apart for the whole advance
                continue
            limit = min(stop_s[a], stop_s[b])
            closest = closest_approach(tracks[a], tracks[b], limit)
            self.min_distance_cells = min(self.min_distance_cells, closest)
            # slack: a contact stops both there, so it lies exactly at the end of their tracks
            contact = None
            if closest <= self.contact_cells + SLACK_CELLS:
                contact = first_within(
                    tracks[a], tracks[b], self.contact_cells + SLACK_CELLS, limit
                )
            if contact is not None:
                self.collisions += 1
                event(contact, "uav_collision", a, at(tracks[a], contact), b)
            if pair not in self._near and closest < self.separation_cells:
                s = first_within(tracks[a], tracks[b], self.separation_cells - SLACK_CELLS, limit)
                if s is not None:
                    self.near_misses += 1
                    self._near.add(pair)
                    event(s, "near_miss", a, at(tracks[a], s), b)
            (ax, ay), (bx, by) = at(tracks[a], limit), at(tracks[b], limit)
            if math.hypot(ax - bx, ay - by) >= self.separation_cells:
                self._near.discard(pair)
        for sysid in sorted(tracks):
            track = [p for p in tracks[sysid] if p[0] <= stop_s[sysid]]
            track.append((stop_s[sysid], *at(tracks[sysid], stop_s[sysid])))
            inside = [self._inside_cells((x, y)) for _, x, y in track]
            self.min_fence_cells = min(self.min_fence_cells, *inside)
            if sysid not in self._outside:
                out = next((i for i, d in enumerate(inside) if d < -SLACK_CELLS), None)
                if out is not None:
                    self.fence_breaches += 1
                    self._outside.add(sysid)
                    event(track[out][0], "fence_breach", sysid, track[out][1:], None)
            if inside[-1] >= -SLACK_CELLS:
                self._outside.discard(sysid)
        return events

    def _inside_cells(self, p: tuple[float, float]) -> float:
        f = self.fence
        return min(p[0] - f.x_min, f.x_max - p[0], p[1] - f.y_min, f.y_max - p[1])

    def figures(self) -> dict[str, Any]:
        """``options.proximity`` of result.json: counts and least distances, metres."""
        return {
            "separation_m": round(self.separation_cells * self.cell_m, 6),
            "near_misses": self.near_misses,
            "uav_collisions": self.collisions,
            "fence_breaches": self.fence_breaches,
            "min_distance_m": _metres(self.min_distance_cells, self.cell_m),
            "min_fence_m": _metres(self.min_fence_cells, self.cell_m),
        }


def _reach(track: Track) -> float:
    """How far a track ever gets from its start: at most its length."""
    return sum(
        math.hypot(x1 - x0, y1 - y0) for (_, x0, y0), (_, x1, y1) in itertools.pairwise(track)
    )


def _apart(a: Track, b: Track, reach: float) -> float:
    """A lower bound on the distance between two tracks: their starts less both reaches."""
    return math.hypot(a[0][1] - b[0][1], a[0][2] - b[0][2]) - reach


def _metres(cells: float, cell_m: float) -> float | None:
    return None if not math.isfinite(cells) else round(cells * cell_m, 6)


def closest_approach(a: Track, b: Track, limit_s: float) -> float:
    """The least distance between two piecewise-linear tracks over ``[0, limit_s]``."""
    times = sorted({s for s, _, _ in a} | {s for s, _, _ in b} | {0.0, limit_s})
    times = [s for s in times if s <= limit_s]
    best = math.inf
    for s0, s1 in itertools.pairwise(times or [0.0]):
        (ax0, ay0), (bx0, by0) = at(a, s0), at(b, s0)
        (ax1, ay1), (bx1, by1) = at(a, s1), at(b, s1)
        dx0, dy0 = bx0 - ax0, by0 - ay0
        ddx, ddy = (bx1 - ax1) - dx0, (by1 - ay1) - dy0
        qa = ddx * ddx + ddy * ddy
        u = 0.0 if qa <= 0 else min(1.0, max(0.0, -(dx0 * ddx + dy0 * ddy) / qa))
        best = min(best, math.hypot(dx0 + ddx * u, dy0 + ddy * u))
    if len(times) < 2:
        (ax, ay), (bx, by) = at(a, 0.0), at(b, 0.0)
        best = math.hypot(ax - bx, ay - by)
    return best


def neighbours(vehicles: Iterable[VehicleTruth], sysid: int) -> tuple[Neighbour, ...]:
    """The other flying trackers as the separation guard sees them: where they are and the
    velocity they flew at over the last advance (what a live peer reports)."""
    return tuple(
        Neighbour(v.sysid, v.x, v.y, v.vx_cells_per_step, v.vy_cells_per_step)
        for v in vehicles
        if v.sysid != sysid and v.active and not v.crashed
    )


def proximity_counts(events: Iterable[Mapping[str, Any]]) -> dict[str, int]:
    """Near misses, UAV collisions and fence breaches in a truth log's events (the harness's
    result.json, which is built from ``mock/truth.jsonl``)."""
    kinds = [e.get("kind") for e in events]
    return {
        "near_misses": kinds.count("near_miss"),
        "uav_collisions": kinds.count("uav_collision"),
        "fence_breaches": kinds.count("fence_breach"),
    }
