"""The reliability matrix's tests as trials: each runs one seeded trial and returns its figures.

Durations in the matrix (a 10 s freeze, a 5 s outage) are simulated seconds of the mission: at
``--speed S`` the fault lasts ``D / S`` wall seconds, as everything else in the flight does.
Each ``Test`` names its figures and the criterion each must meet (docs/architecture.md, the
reliability matrix); ``tools/reliability.py`` runs the trials and prints the table.
"""

from __future__ import annotations

import json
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
#: The step at which a fault is injected: the chase is on, the roles are settled.
FAULT_STEP = 10
#: The peers' dead time in wall seconds at a high speed (companion.core.peers: 0.5 s floor).
PEER_DEAD_TIME_WALL_S = 0.5

#: How soon the matrix asks a lost MAVLink link to be flagged (simulated seconds).
DETECT_BOUND_SIM_S = 1.5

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


def five_tracker_mission(folder: Path) -> Path:
    """open_3uav with five trackers (for T1 with N = 5)."""
    text = FLEET_MISSION.read_text()
    text = text.replace("count = 3", "count = 5").replace(
        "sysids = [2, 3, 4]", "sysids = [2, 3, 4, 5, 6]"
    )
    text = text.replace(
        "starts = [[2, 20], [2, 30], [2, 40]]",
        "starts = [[2, 10], [2, 20], [2, 30], [2, 40], [2, 50]]",
    )
    text = text.replace('name = "open_3uav"', 'name = "open_5uav"')
    path = folder / "open_5uav.toml"
    folder.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _sysids(mission: Path) -> tuple[int, ...]:
    return tuple(load_mission(mission).pursuers.sysid_list())


def _tracebacks(fleet: Fleet) -> int:
    return sum(1 for c in fleet.children.values() for _, line in c.lines if "Traceback" in line)


def _capture_step(fleet: Fleet) -> float:
    truth = fleet.truth()
    return float(truth["steps"]) if truth.get("outcome") == "caught" else math.inf


def _roles_by_step(folder: Path) -> dict[int, str]:
    path = folder / "decisions.jsonl"
    roles: dict[int, str] = {}
    if path.exists():
        for line in path.read_text().splitlines()[1:]:
            record = json.loads(line)
            roles[record["step"]] = record["decision"]["role"]
    return roles


_BASELINES: dict[tuple[str, float], float] = {}


def baseline_capture_step(mission: Path, out: Path, speed: float) -> float:
    """The capture step of a fault-free flight (flown once per mission and speed)."""
    key = (str(mission), speed)
    if key not in _BASELINES:
        with Fleet(mission, out / "baseline", speed, sysids=_sysids(mission)) as fleet:
            fleet.finish()
            _BASELINES[key] = _capture_step(fleet)
    return _BASELINES[key]


def kill_trial(mission_of: Callable[[Path], Path]) -> Callable[[Path, int, float], Figures]:
    """T1: kill -9 the main hunter at step 10."""

    def run(out: Path, seed: int, speed: float) -> Figures:
        mission = mission_of(out)
        baseline = baseline_capture_step(mission, out.parent, speed)
        with Fleet(mission, out, speed, sysids=_sysids(mission)) as fleet:
            first = fleet.sysids[0]
            fleet.wait_line(first, f"step {FAULT_STEP}:")
            victim = fleet.main_hunter(f"step {FAULT_STEP}:") or first
            killed_at = fleet.kill(victim)
            codes = fleet.finish()
            survivors = [s for s in fleet.sysids if s != victim]
            reassigned = [
                t
                for s in survivors
                for t, a in fleet.assignments(s)
                if t > killed_at and a["main_sysid"] != victim and str(victim) not in a["targets"]
            ]
            return {
                "reassign_s": min(reassigned, default=math.inf) - killed_at,
                "capture_ratio": _capture_step(fleet) / baseline,
                "survivors_failed": sum(1 for s in survivors if codes[s] != 0),
                "tracebacks": _tracebacks(fleet),
            }

    return run


def freeze_trial(out: Path, seed: int, speed: float) -> Figures:
    """T2: SIGSTOP the main hunter for 10 simulated seconds, then SIGCONT."""
    with Fleet(FLEET_MISSION, out, speed, sysids=_sysids(FLEET_MISSION)) as fleet:
        fleet.wait_line(fleet.sysids[0], f"step {FAULT_STEP}:")
        zombie = fleet.main_hunter(f"step {FAULT_STEP}:") or fleet.sysids[0]
        fleet.freeze(zombie, 10.0 / speed)
        codes = fleet.finish()
        roles = {s: _roles_by_step(fleet.out / f"uav{s}") for s in fleet.sysids}
        steps = sorted({k for r in roles.values() for k in r})
        overlap = sum(1 for k in steps if sum(r.get(k) == "main" for r in roles.values()) > 1)
        return {
            "steps_with_two_mains": overlap,
            "failed": sum(1 for c in codes.values() if c != 0),
            "not_caught": float(fleet.truth().get("outcome") != "caught"),
            "tracebacks": _tracebacks(fleet),
        }


def link_cut_trial(outage_s: float) -> Callable[[Path, int, float], Figures]:
    """T3: one tracker's MAVLink cut both ways for ``outage_s`` simulated seconds."""

    def run(out: Path, seed: int, speed: float) -> Figures:
        mission = FLEET_MISSION
        victim = _sysids(mission)[0]
        with Fleet(
            mission,
            out,
            speed,
            offboard_loss_wall_s=None,
            relayed=(victim,),
            sysids=_sysids(mission),
        ) as fleet:
            fleet.wait_line(victim, f"step {FAULT_STEP}:")
            cut_at = fleet.cut_link(victim, outage_s / speed)
            codes = fleet.finish()
            lost = fleet.children[victim].first_line("autopilot link lost", cut_at)
            result = fleet.children[victim].result()
            if lost is not None:
                detect_sim_s = (lost - cut_at) * speed
            else:  # never flagged: a failure if the outage outlasted the bound, else moot
                detect_sim_s = math.inf if outage_s > DETECT_BOUND_SIM_S else math.nan
            return {
                "detect_sim_s": detect_sim_s,
                "victim_failed": float(codes[victim] != 0),
                "reengagements": float(result.get("options", {}).get("reengagements", 0)),
                "others_failed": sum(1 for s, c in codes.items() if s != victim and c != 0),
                "tracebacks": _tracebacks(fleet),
            }

    return run


def broker_outage_trial(outage_s: float) -> Callable[[Path, int, float], Figures]:
    """T5: the broker SIGTERMed for ``outage_s`` simulated seconds, restarted on its port."""

    def run(out: Path, seed: int, speed: float) -> Figures:
        with Fleet(FLEET_MISSION, out, speed, sysids=_sysids(FLEET_MISSION)) as fleet:
            fleet.wait_line(fleet.sysids[0], f"step {FAULT_STEP}:")
            _, up_at = fleet.broker_outage(outage_s / speed)
            codes = fleet.finish()
            heard = [
                min((t for t, _ in fleet.assignments(s) if t > up_at), default=math.inf)
                for s in fleet.sysids
            ]
            status_back = [_first_in_after(fleet, s, up_at) for s in fleet.sysids]
            return {
                "reconnect_wall_s": max(status_back) - up_at,
                "first_assignment_wall_s": min(heard) - up_at,
                "failed": sum(1 for c in codes.values() if c != 0),
                "tracebacks": _tracebacks(fleet),
            }

    return run


def _first_in_after(fleet: Fleet, sysid: int, after: float) -> float:
    path = fleet.out / f"uav{sysid}" / f"mqtt-uav{sysid}.jsonl"
    if not path.exists():
        return math.inf
    for line in path.read_text().splitlines():
        m = json.loads(line)
        if m["dir"] == "in" and float(m["wall_t"]) > after:
            return float(m["wall_t"])
    return math.inf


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
        victim = _sysids(FLEET_MISSION)[0]
        with Fleet(
            FLEET_MISSION,
            folder,
            speed,
            relayed=(victim,) if fault == "T3" else (),
            sysids=_sysids(FLEET_MISSION),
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
            crashes += _tracebacks(fleet) + sum(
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
