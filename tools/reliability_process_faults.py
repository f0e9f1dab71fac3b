"""The reliability matrix's process faults as trials: a companion killed (T1, and T4 while
its vehicle flies) or stopped and woken again (T2), and what the others and the vehicle do then.

Each trial flies one seeded live fleet and returns its figures (``tools/reliability_tests.py``
has the terms they share).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from reliability_fleet import Fleet
from reliability_tests import FAULT_STEP, FLEET_MISSION, Figures, fleet_sysids, tracebacks

from companion.core.mission_loader import load_mission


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


def _capture_step(fleet: Fleet) -> float:
    truth = fleet.truth()
    return float(truth["steps"]) if truth.get("outcome") == "caught" else math.inf


def baseline_capture_step(mission: Path, out: Path, speed: float) -> float:
    """The capture step of a fault-free flight of ``mission``, flown now (one per trial: on a
    loaded machine the same flight varies by several steps, so each trial is judged against a
    flight under the same load)."""
    with Fleet(mission, out, speed, sysids=fleet_sysids(mission)) as fleet:
        fleet.finish()
        return _capture_step(fleet)


def kill_trial(mission_of: Callable[[Path], Path]) -> Callable[[Path, int, float], Figures]:
    """T1: kill -9 the main hunter at step 10."""

    def run(out: Path, seed: int, speed: float) -> Figures:
        mission = mission_of(out)
        baseline = baseline_capture_step(mission, out / "baseline", speed)
        with Fleet(mission, out, speed, sysids=fleet_sysids(mission)) as fleet:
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
                "tracebacks": tracebacks(fleet),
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
    with Fleet(FLEET_MISSION, out, speed, sysids=fleet_sysids(FLEET_MISSION)) as fleet:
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
            "tracebacks": tracebacks(fleet),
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
    victim = fleet_sysids(FLEET_MISSION)[0]
    with Fleet(
        FLEET_MISSION,
        out,
        speed,
        offboard_loss_wall_s=None,
        relayed=(victim,),
        sysids=fleet_sysids(FLEET_MISSION),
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
            "tracebacks": tracebacks(fleet),
        }
