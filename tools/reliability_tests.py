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
from typing import Any

from reliability_fleet import Fleet, MosquittoChild, Rogue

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


def baseline_capture_step(mission: Path, out: Path, speed: float) -> float:
    """The capture step of a fault-free flight of ``mission``, flown now (one per trial: on a
    loaded machine the same flight varies by several steps, so each trial is judged against a
    flight under the same load)."""
    with Fleet(mission, out, speed, sysids=_sysids(mission)) as fleet:
        fleet.finish()
        return _capture_step(fleet)


def kill_trial(mission_of: Callable[[Path], Path]) -> Callable[[Path, int, float], Figures]:
    """T1: kill -9 the main hunter at step 10."""

    def run(out: Path, seed: int, speed: float) -> Figures:
        mission = mission_of(out)
        baseline = baseline_capture_step(mission, out / "baseline", speed)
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
                "baseline_step": baseline,
                "survivors_failed": sum(1 for s in survivors if codes[s] != 0),
                "tracebacks": _tracebacks(fleet),
            }

    return run


#: A tracker's decision stands this many ticks (a live one decides every tick, waiting at most
#: 1.5 ticks for its step): an older one is a stopped tracker's, which acts on nothing.
DECISION_STANDS_TICKS = 1.5


@dataclass(frozen=True)
class Decided:
    """One decision of a tracker: when (the flight clock's first read for its observation: the
    machine's monotonic clock, the same in every process), its role, and the peers its view
    said were main."""

    t: float
    role: str
    mains_seen: frozenset[int]


def decisions_by_time(folder: Path) -> list[Decided]:
    """Every decision in ``folder``'s ``decisions.jsonl``, in order."""
    path = folder / "decisions.jsonl"
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines()[1:]:
        record = json.loads(line)
        reads = record.get("inputs", {}).get("reads") or []
        peers = record.get("observation", {}).get("peers") or []
        mains = frozenset(int(p[0]) for p in peers if len(p) > 3 and p[3] == "main")
        if reads:
            out.append(Decided(float(reads[0]), record["decision"]["role"], mains))
    return out


def stale_mains(
    zombie: int, timelines: dict[int, list[Decided]], woken_t: float, tick_wall_s: float
) -> int:
    """The woken tracker's decisions as main, after ``woken_t``, while another tracker's
    standing decision was main and the woken one's view did not know it: a role taken from its
    stale view. (A handover from a fresh view, the other stepping down a tick later, is the
    election's ordinary way and happens in fault-free flights too.)"""
    stands_s = DECISION_STANDS_TICKS * tick_wall_s
    count = 0
    for d in timelines[zombie]:
        if d.t < woken_t or d.role != "main":
            continue
        for other, theirs in timelines.items():
            standing = [u for u in theirs if d.t - stands_s <= u.t <= d.t]
            if (
                other != zombie
                and standing
                and standing[-1].role == "main"
                and other not in d.mains_seen
            ):
                count += 1
                break
    return count


def longest_two_mains_s(timelines: dict[int, list[Decided]], tick_wall_s: float) -> float:
    """The longest time two trackers' standing decisions both said main (a handover lasts up
    to a tick or so: each tracker changes role on its own tick)."""
    stands_s = DECISION_STANDS_TICKS * tick_wall_s
    events = sorted((d.t, s, d.role) for s, ds in timelines.items() for d in ds)
    latest: dict[int, tuple[float, str]] = {}
    longest = 0.0
    since: float | None = None
    for t, sysid, role in events:
        latest[sysid] = (t, role)
        mains = sum(1 for u, r in latest.values() if r == "main" and t - u <= stands_s)
        if mains > 1:
            since = t if since is None else since
            longest = max(longest, t - since)
        else:
            since = None
    return longest


def freeze_trial(out: Path, seed: int, speed: float) -> Figures:
    """T2: SIGSTOP the main hunter for 10 simulated seconds, then SIGCONT."""
    with Fleet(FLEET_MISSION, out, speed, sysids=_sysids(FLEET_MISSION)) as fleet:
        fleet.wait_line(fleet.sysids[0], f"step {FAULT_STEP}:")
        zombie = fleet.main_hunter(f"step {FAULT_STEP}:") or fleet.sysids[0]
        fleet.freeze(zombie, 10.0 / speed)
        woken_t = time.monotonic()
        codes = fleet.finish()
        timelines = {s: decisions_by_time(fleet.out / f"uav{s}") for s in fleet.sysids}
        tick_wall_s = load_mission(FLEET_MISSION).mission.tick_s / speed
        return {
            "stale_mains": stale_mains(zombie, timelines, woken_t, tick_wall_s),
            "longest_two_mains_s": longest_two_mains_s(timelines, tick_wall_s),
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


def broker_outage_trial(
    outage_s: float, mission: Path = FLEET_MISSION
) -> Callable[[Path, int, float], Figures]:
    """T5: the broker SIGTERMed for ``outage_s`` simulated seconds, restarted on its port (on
    ``mission``: the chase must outlast the outage for the reconnect to be seen)."""

    def run(out: Path, seed: int, speed: float) -> Figures:
        with Fleet(mission, out, speed, sysids=_sysids(mission)) as fleet:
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


#: The vehicle's Hold mode as the mock's autopilot log names it (PX4's AUTO.LOITER).
HOLD_MODE = "AUTO.LOITER"
#: How long (simulated seconds) a vehicle takes to brake to a stop in its Hold: the distance
#: flown on is measured to there (T4).
BRAKE_SIM_S = 2.0
#: How long (simulated seconds) after that its drift is watched (T4).
HOLD_WATCH_SIM_S = 3.0


def _autopilot_effects(fleet: Fleet, sysid: int) -> list[dict[str, Any]]:
    path = fleet.out / "mock" / "autopilot.jsonl"
    if not path.exists():
        return []
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    return [e for e in lines if e.get("sysid") == sysid]


def crash_while_flying_trial(out: Path, seed: int, speed: float) -> Figures:
    """T4: kill -9 a companion at step 10 while its vehicle flies; PX4's own 1 s offboard
    loss. When did the vehicle hold (its simulated seconds after the kill), how far did it fly
    on (to where it stopped, ``BRAKE_SIM_S`` into the Hold), how far did it drift from there
    in the next ``HOLD_WATCH_SIM_S``; and do the others go on."""
    victim = _sysids(FLEET_MISSION)[0]
    with Fleet(
        FLEET_MISSION,
        out,
        speed,
        offboard_loss_wall_s=None,
        relayed=(victim,),
        sysids=_sysids(FLEET_MISSION),
    ) as fleet:
        fleet.wait_line(victim, f"step {FAULT_STEP}:")
        killed_at = fleet.kill(victim)
        codes = fleet.finish()
        positions = fleet.relays[victim].positions
        before = [p for p in positions if p[0] <= killed_at]
        if not before:
            raise RuntimeError("no position of the victim's vehicle before the kill")
        wall0, boot_ms0, north0, east0 = before[-1]
        killed_sim_s = boot_ms0 / 1000 + (killed_at - wall0) * speed
        hold_sim_s = next(
            (
                e["time_s"]
                for e in _autopilot_effects(fleet, victim)
                if e["kind"] == "ModeChanged"
                and e["new"] == HOLD_MODE
                and e["time_s"] >= killed_sim_s
            ),
            math.inf,
        )
        stopped_s = hold_sim_s + BRAKE_SIM_S
        stopped = [p for p in positions if p[1] / 1000 >= stopped_s]
        flown_on_m = drift_m = math.inf
        if stopped:
            _, _, north_h, east_h = stopped[0]
            flown_on_m = math.hypot(north_h - north0, east_h - east0)
            watched = [p for p in stopped if p[1] / 1000 <= stopped_s + HOLD_WATCH_SIM_S]
            drift_m = max(math.hypot(n - north_h, e - east_h) for _, _, n, e in watched)
        return {
            "hold_after_sim_s": hold_sim_s - killed_sim_s,
            "flown_on_m": flown_on_m,
            "drift_in_hold_m": drift_m,
            "others_failed": sum(1 for s, c in codes.items() if s != victim and c != 0),
            "tracebacks": _tracebacks(fleet),
        }


def _inbound(fleet: Fleet, sysid: int) -> list[dict[str, Any]]:
    path = fleet.out / f"uav{sysid}" / f"mqtt-uav{sysid}.jsonl"
    if not path.exists():
        return []
    return [m for m in map(json.loads, path.read_text().splitlines()) if m["dir"] == "in"]


def _changes_the_view(payload: dict[str, Any]) -> bool:
    """Whether a peer message, believed, changes a tracker's view (an ``online`` status does
    not: only ``offline`` takes a tracker out)."""
    kind = payload.get("type")
    if kind == "status":
        return payload.get("status") == "offline"
    return kind in ("state", "target", "vt_assignment", "event", "obstacles")


def stale_retained_trial(out: Path, seed: int, speed: float) -> Figures:
    """T6: mosquitto with persistence killed (SIGKILL) at step 10 and started again 1 s later:
    it brings back the retained statuses of before. None of them may be taken for news."""
    broker = MosquittoChild(out / "mosquitto")
    with Fleet(FLEET_MISSION, out, speed, sysids=_sysids(FLEET_MISSION), broker=broker) as fleet:
        fleet.wait_line(fleet.sysids[0], f"step {FAULT_STEP}:")
        _, up_at = fleet.broker_crash(1.0 / speed)
        codes = fleet.finish()
        stale_seen = stale_accepted = 0
        for sysid in fleet.sysids:
            newest: dict[int, tuple[int, int]] = {}
            for m in _inbound(fleet, sysid):
                p = m["payload"]
                if not isinstance(p, dict) or "sysid" not in p:
                    continue
                key = (int(p["epoch"]), int(p["seq"]))
                sender = int(p["sysid"])
                stale = sender in newest and key <= newest[sender]
                if m["retain"] and m["wall_t"] > up_at and stale:
                    stale_seen += 1
                    if m["drop"] is None and _changes_the_view(p):
                        stale_accepted += 1
                if m["drop"] is None and not stale:
                    newest[sender] = key
        back = [_first_in_after(fleet, s, up_at) for s in fleet.sysids]
        return {
            "stale_retained_seen": stale_seen,
            "stale_retained_accepted": stale_accepted,
            "reconnect_wall_s": max(back) - up_at,
            "failed": sum(1 for c in codes.values() if c != 0),
            "not_caught": float(fleet.truth().get("outcome") != "caught"),
            "tracebacks": _tracebacks(fleet),
        }


def _replays_accepted(fleet: Fleet, sysid: int) -> int:
    """Messages companion ``sysid`` accepted although it had accepted the same or a newer one
    from their sender before (a duplicate, a replay)."""
    newest: dict[int, tuple[int, int]] = {}
    accepted = 0
    for m in _inbound(fleet, sysid):
        p = m["payload"]
        if m["drop"] is not None or m["retain"] or not isinstance(p, dict) or "seq" not in p:
            continue
        key, sender = (int(p["epoch"]), int(p["seq"])), int(p["sysid"])
        if sender in newest and key <= newest[sender]:
            accepted += 1
        else:
            newest[sender] = key
    return accepted


#: How long (simulated seconds) the rogue replays for (T12), from the fault step.
ROGUE_SIM_S = 10.0


def replay_trial(out: Path, seed: int, speed: float) -> Figures:
    """T12: from step 10, a rogue client sends every tracker message again at once (a
    duplicate) and 2 simulated seconds later (stale, out of order), for 10 simulated seconds."""
    mission = load_mission(FLEET_MISSION)
    with Fleet(FLEET_MISSION, out, speed, sysids=_sysids(FLEET_MISSION)) as fleet:
        rogue = Rogue(fleet.broker.url, f"uavtrack/{mission.mission.name}/#", 2.0 / speed)
        try:
            fleet.wait_line(fleet.sysids[0], f"step {FAULT_STEP}:")
            rogue.start_injecting()
            time.sleep(ROGUE_SIM_S / speed)
        finally:
            rogue.close()
        codes = fleet.finish()
        return {
            "injected": rogue.injected,
            "replays_accepted": sum(_replays_accepted(fleet, s) for s in fleet.sysids),
            "failed": sum(1 for c in codes.values() if c != 0),
            "not_caught": float(fleet.truth().get("outcome") != "caught"),
            "tracebacks": _tracebacks(fleet),
        }


#: The wall-clock skew of one companion (T13), seconds; the sign alternates with the seed.
SKEW_S = 5.0


def clock_skew_trial(out: Path, seed: int, speed: float) -> Figures:
    """T13: one companion's wall clock 5 s ahead (even seeds) or behind (odd seeds). No
    message to or from it may be dropped for its stamp, and the chase is caught."""
    sysids = _sysids(FLEET_MISSION)
    skewed = sysids[-1]
    skew = SKEW_S if seed % 2 == 0 else -SKEW_S
    with Fleet(FLEET_MISSION, out, speed, sysids=sysids, skew_s={skewed: skew}) as fleet:
        codes = fleet.finish()
        dropped = 0
        for sysid in fleet.sysids:
            for m in _inbound(fleet, sysid):
                p = m["payload"]
                sender = p.get("sysid") if isinstance(p, dict) else None
                involved = sysid == skewed or sender == skewed
                if involved and m["drop"] not in (None, "own"):
                    dropped += 1
        return {
            "skew_s": skew,
            "fresh_dropped": dropped,
            "failed": sum(1 for c in codes.values() if c != 0),
            "not_caught": float(fleet.truth().get("outcome") != "caught"),
            "tracebacks": _tracebacks(fleet),
        }
