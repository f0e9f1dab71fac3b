"""The reliability matrix's link faults as trials: a companion's MAVLink cut (T3), the broker
down (T5) or crashed with persistence (T6), its messages replayed by a rogue client (T12) or
stamped by a skewed clock (T13), and what reaches the trackers' views through them.

Each trial flies one seeded live fleet and returns its figures (``tools/reliability_tests.py``
has the terms they share); the traffic logs the companions write are what most are judged on.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from reliability_fleet import Fleet
from reliability_injectors import MosquittoChild, Rogue
from reliability_tests import FAULT_STEP, FLEET_MISSION, Figures, fleet_sysids, tracebacks

from companion.core.mission_loader import load_mission

#: How soon the matrix asks a lost MAVLink link to be flagged (simulated seconds).
DETECT_BOUND_SIM_S = 1.5


def link_cut_trial(outage_s: float) -> Callable[[Path, int, float], Figures]:
    """T3: one tracker's MAVLink cut both ways for ``outage_s`` simulated seconds."""

    def run(out: Path, seed: int, speed: float) -> Figures:
        mission = FLEET_MISSION
        victim = fleet_sysids(mission)[0]
        with Fleet(
            mission,
            out,
            speed,
            offboard_loss_wall_s=None,
            relayed=(victim,),
            sysids=fleet_sysids(mission),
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
                "tracebacks": tracebacks(fleet),
            }

    return run


def broker_outage_trial(
    outage_s: float, mission: Path = FLEET_MISSION
) -> Callable[[Path, int, float], Figures]:
    """T5: the broker SIGTERMed for ``outage_s`` simulated seconds, restarted on its port (on
    ``mission``: the chase must outlast the outage for the reconnect to be seen)."""

    def run(out: Path, seed: int, speed: float) -> Figures:
        with Fleet(mission, out, speed, sysids=fleet_sysids(mission)) as fleet:
            fleet.wait_line(fleet.sysids[0], f"step {FAULT_STEP}:")
            _, up_at = fleet.broker_outage(outage_s / speed)
            codes = fleet.finish()
            heard = [
                min((t for t, _ in fleet.assignments(s) if t > up_at), default=math.inf)
                for s in fleet.sysids
            ]
            status_back = [_first_in_after(fleet, s, up_at) for s in fleet.sysids]
            vehicles = fleet.truth().get("vehicles", {})
            return {
                "reconnect_wall_s": max(status_back) - up_at,
                "first_assignment_wall_s": min(heard) - up_at,
                "failed": sum(1 for c in codes.values() if c != 0),
                # the world's count: a collision aborts its trackers, so "failed" shows it too
                "collisions": sum(v.get("collisions", 0) for v in vehicles.values()),
                "blind_decisions": max(
                    (b for s in fleet.sysids if not math.isnan(b := _blind_decisions(fleet, s))),
                    default=math.nan,
                ),
                "tracebacks": tracebacks(fleet),
            }

    return run


def _blind_decisions(fleet: Fleet, sysid: int) -> float:
    """Decisions companion ``sysid`` held for want of a majority (its result.json)."""
    path = fleet.out / f"uav{sysid}" / "result.json"
    if not path.exists():
        return math.nan
    options = json.loads(path.read_text()).get("options", {})
    return float(options.get("blind_decisions", math.nan))


def _first_in_after(fleet: Fleet, sysid: int, after: float) -> float:
    path = fleet.out / f"uav{sysid}" / f"mqtt-uav{sysid}.jsonl"
    if not path.exists():
        return math.inf
    for line in path.read_text().splitlines():
        m = json.loads(line)
        if m["dir"] == "in" and float(m["wall_t"]) > after:
            return float(m["wall_t"])
    return math.inf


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
    with Fleet(
        FLEET_MISSION, out, speed, sysids=fleet_sysids(FLEET_MISSION), broker=broker
    ) as fleet:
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
            "tracebacks": tracebacks(fleet),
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
    with Fleet(FLEET_MISSION, out, speed, sysids=fleet_sysids(FLEET_MISSION)) as fleet:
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
            "tracebacks": tracebacks(fleet),
        }


#: The wall-clock skew of one companion (T13), seconds; the sign alternates with the seed.
SKEW_S = 5.0


def _dropped_for_stamps(fleet: Fleet, sysid: int, skewed: int) -> int:
    """Messages to or from ``skewed`` that companion ``sysid`` dropped, but for a duplicate (a
    seq already taken: a QoS 1 redelivery, or a will arriving after the clean "offline"),
    which is dropped whatever the clocks say."""
    dropped = 0
    for m in _inbound(fleet, sysid):
        p = m["payload"]
        sender = p.get("sysid") if isinstance(p, dict) else None
        involved = sysid == skewed or sender == skewed
        if involved and m["drop"] not in (None, "own", "duplicate"):
            dropped += 1
    return dropped


def clock_skew_trial(out: Path, seed: int, speed: float) -> Figures:
    """T13: one companion's wall clock 5 s ahead (even seeds) or behind (odd seeds). No
    message to or from it may be dropped for its stamp, and the chase is caught."""
    sysids = fleet_sysids(FLEET_MISSION)
    skewed = sysids[-1]
    skew = SKEW_S if seed % 2 == 0 else -SKEW_S
    with Fleet(FLEET_MISSION, out, speed, sysids=sysids, skew_s={skewed: skew}) as fleet:
        codes = fleet.finish()
        return {
            "skew_s": skew,
            "fresh_dropped": sum(_dropped_for_stamps(fleet, s, skewed) for s in fleet.sysids),
            "failed": sum(1 for c in codes.values() if c != 0),
            "not_caught": float(fleet.truth().get("outcome") != "caught"),
            "tracebacks": tracebacks(fleet),
        }
