"""The reliability matrix's terms and what every trial shares, with the trials of no one fault
family.

A ``Test`` names its figures and the criterion each must meet (docs/architecture.md, the
reliability matrix); ``tools/reliability.py`` runs the trials and prints the table. Durations in
the matrix (a 10 s freeze, a 5 s outage) are simulated seconds of the mission: at ``--speed S``
the fault lasts ``D / S`` wall seconds, as everything else in the flight does. Here: the
missions and the fault step every trial flies, the readings every trial takes of its fleet, T16
(the soak, its faults drawn from every family) and T17 (the planner bug injection, in process).
The per-family trials are ``tools/reliability_process_faults.py`` (crashes, stalls) and
``tools/reliability_link_faults.py`` (MAVLink, broker and message faults).
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from reliability_fleet import Fleet

from companion.core.geometry import LocalNED
from companion.core.mission_loader import load_mission, shipped_missions_dir
from companion.protocol.setpoint import WaypointFollower

MISSIONS = shipped_missions_dir()
FLEET_MISSION = MISSIONS / "open_3uav.toml"
#: A fleet mission whose chase lasts about 80 steps (open_3uav's, about 32, ends 22 simulated
#: seconds after the fault step: shorter than a 30 s broker outage).
LONG_FLEET_MISSION = MISSIONS / "three_areas_3uav.toml"
#: The step at which a fault is injected: the chase is on, the roles are settled.
FAULT_STEP = 10
#: The peers' dead time in wall seconds at a high speed (companion.core.peers: 0.5 s floor).
PEER_DEAD_TIME_WALL_S = 0.5

Figures = dict[str, float]


@dataclass(frozen=True)
class Criterion:
    """``figure`` must stay at or under ``bound`` in every trial (its max is judged)."""

    figure: str
    bound: float
    text: str


@dataclass(frozen=True)
class Test:
    name: str
    what: str
    criteria: tuple[Criterion, ...]
    run: Callable[[Path, int, float], Figures]
    #: a whole flight per trial (not a fast in-process check)
    live: bool = True


def fleet_sysids(mission: Path) -> tuple[int, ...]:
    """The trackers' sysids in ``mission``: the companions a fleet of it starts."""
    return tuple(load_mission(mission).pursuers.sysid_list())


def tracebacks(fleet: Fleet) -> int:
    """How many uncaught exceptions the fleet's companions printed."""
    return sum(1 for c in fleet.children.values() for _, line in c.lines if "Traceback" in line)


BAD_POINTS: tuple[tuple[float, float], ...] = (
    (math.nan, 3.0),
    (3.0, math.inf),
    (-math.inf, -math.inf),
    (1e12, 5.0),
    (-40.0, 7.0),
)


def bug_injection_trial(out: Path, seed: int, speed: float, cycles: int = 20_000) -> Figures:
    """T17: a planner that emits NaN, inf or huge waypoints among good ones, at the guard."""
    mission = load_mission(MISSIONS / "open_field.toml")
    frame = mission.frame()
    follower = WaypointFollower(frame, mission.map.altitude_m)
    rng = random.Random(seed)
    vehicle = LocalNED(100.0, 100.0, -20.0)
    injected = non_finite = off_map = 0
    for _ in range(cycles):
        points: list[tuple[float, float]] = []
        for _ in range(rng.randint(1, 4)):
            if rng.random() < 0.3:
                points.append(rng.choice(BAD_POINTS))
                injected += 1
            else:
                points.append((rng.uniform(1, frame.width - 1), rng.uniform(1, frame.height - 1)))
        follower.set_waypoints(points)
        # the vehicle flies to each setpoint, so every waypoint comes to the front of the queue
        for _ in range(len(points) + 1):
            p = follower.next_setpoint(vehicle).position
            if p is None:
                continue
            if not all(math.isfinite(v) for v in (p.north_m, p.east_m, p.down_m)):
                non_finite += 1
            elif not frame.contains_ned(p):
                off_map += 1
            else:
                vehicle = p
    return {
        "non_finite_sent": non_finite,
        "off_map_sent": off_map,
        "uncounted_drops": max(0, injected - follower.dropped_invalid),
    }


SOAK_FAULTS = ("T1", "T3", "T5")


def soak(out: Path, seed: int, speed: float, minutes: float, fault_every_s: float) -> Figures:
    """T16: flights back to back for ``minutes``, a random T1/T3/T5 fault every
    ``fault_every_s`` wall seconds (at most one per flight, at its step 10 or later)."""
    rng = random.Random(seed)
    end = time.time() + minutes * 60
    flights = captures = crashes = 0
    next_fault = time.time() + fault_every_s
    rss: list[tuple[float, float]] = []
    started = time.time()
    while time.time() < end:
        fault = rng.choice(SOAK_FAULTS) if time.time() >= next_fault else None
        folder = out / f"flight{flights:03d}"
        victim = fleet_sysids(FLEET_MISSION)[0]
        with Fleet(
            FLEET_MISSION,
            folder,
            speed,
            relayed=(victim,) if fault == "T3" else (),
            sysids=fleet_sysids(FLEET_MISSION),
        ) as fleet:
            fleet.wait_line(victim, f"step {FAULT_STEP}:")
            if fault == "T1":
                fleet.kill(victim)
            elif fault == "T3":
                fleet.cut_link(victim, 2.0 / speed)
            elif fault == "T5":
                fleet.broker_outage(1.0 / speed)
            if fault is not None:
                next_fault = time.time() + fault_every_s
            codes = fleet.finish()
            flights += 1
            captures += fleet.truth().get("outcome") == "caught"
            crashes += tracebacks(fleet) + sum(
                1 for s, c in codes.items() if c != 0 and not (fault == "T1" and s == victim)
            )
            rss += [(t - started, mb) for c in fleet.children.values() for t, mb in c.rss_mb]
    hours = max(1e-9, (time.time() - started) / 3600)
    return {
        "flights": flights,
        "crashes": crashes,
        "captures_per_hour": captures / hours,
        "capture_rate": captures / max(1, flights),
        "peak_rss_mb": max((mb for _, mb in rss), default=0.0),
    }
