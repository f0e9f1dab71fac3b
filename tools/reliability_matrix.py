"""The reliability matrix as the tool runs it: each test's id, what it does, its figures'
criteria (docs/architecture.md, the reliability matrix) and the trial that measures them
(``tools/reliability_process_faults.py``, ``tools/reliability_link_faults.py``, T16 and T17 in
``tools/reliability_tests.py``); the table is ``tools/reliability.py``'s."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from reliability_link_faults import (
    broker_outage_trial,
    clock_skew_trial,
    link_cut_trial,
    replay_trial,
    stale_retained_trial,
)
from reliability_process_faults import (
    crash_while_flying_trial,
    five_tracker_mission,
    freeze_trial,
    kill_trial,
)
from reliability_tests import (
    FLEET_MISSION,
    LONG_FLEET_MISSION,
    PEER_DEAD_TIME_WALL_S,
    Criterion,
    Test,
    bug_injection_trial,
)


def _mission_is(path: Path) -> Callable[[Path], Path]:
    return lambda _out: path


def matrix() -> dict[str, Test]:
    """The tests the tool runs, by id (e.g. ``T3-5s``)."""
    alive = Criterion("tracebacks", 0, "no uncaught exception")
    #: what every whole-fleet fault must leave: nobody failed, the target caught, no traceback
    fleet_fine = (
        Criterion("failed", 0, "nobody exits non-zero"),
        Criterion("not_caught", 0, "still caught"),
        alive,
    )
    tests = [
        Test(
            "T1-N3",
            "kill -9 the main hunter at step 10, N = 3",
            (
                Criterion(
                    "reassign_s",
                    PEER_DEAD_TIME_WALL_S + 1.0,
                    "agreed reassignment <= dead time + 1 s",
                ),
                Criterion("capture_ratio", 1.5, "capture <= 1.5x the fault-free flight's step"),
                Criterion("survivors_failed", 0, "every survivor exits 0"),
                alive,
            ),
            kill_trial(_mission_is(FLEET_MISSION)),
        ),
        Test(
            "T1-N5",
            "kill -9 the main hunter at step 10, N = 5",
            (
                Criterion(
                    "reassign_s",
                    PEER_DEAD_TIME_WALL_S + 1.0,
                    "agreed reassignment <= dead time + 1 s",
                ),
                Criterion("capture_ratio", 1.5, "capture <= 1.5x the fault-free flight's step"),
                Criterion("survivors_failed", 0, "every survivor exits 0"),
                alive,
            ),
            kill_trial(lambda out: five_tracker_mission(out.parent)),
        ),
        Test(
            "T2-10s",
            "SIGSTOP the main hunter 10 s (simulated), then SIGCONT",
            (
                Criterion("stale_mains", 0, "the woken one takes no role from its stale view"),
                Criterion("failed", 0, "everyone exits 0"),
                Criterion("not_caught", 0, "still caught"),
                alive,
            ),
            freeze_trial,
        ),
    ]
    for outage in (0.5, 2.0, 5.0, 15.0):
        tests.append(
            Test(
                f"T3-{outage:g}s",
                f"MAVLink cut both ways {outage:g} s (simulated), PX4's own 1 s offboard loss",
                (
                    Criterion(
                        "detect_sim_s", 1.5, "link loss flagged <= 1.5 s (when it lasts that long)"
                    ),
                    Criterion("victim_failed", 0, "the cut tracker exits 0"),
                    Criterion("others_failed", 0, "the others exit 0"),
                    alive,
                ),
                link_cut_trial(outage),
            )
        )
    tests.append(
        Test(
            "T4",
            "kill -9 a companion at step 10 while its vehicle flies, PX4's own 1 s offboard loss",
            (
                Criterion("hold_after_sim_s", 1.2, "the vehicle holds <= 1.2 s after the crash"),
                Criterion("drift_in_hold_m", 1.0, "and holds within 1 m (3 s watched)"),
                Criterion("others_failed", 0, "the others exit 0"),
                alive,
            ),
            crash_while_flying_trial,
        )
    )
    for outage in (1.0, 5.0, 30.0):
        tests.append(
            Test(
                f"T5-{outage:g}s",
                f"broker SIGTERM for {outage:g} s (simulated), restarted on its port",
                (
                    Criterion(
                        "reconnect_wall_s",
                        2.0,
                        "everyone hears the broker again <= 2 s after it is back",
                    ),
                    Criterion("failed", 0, "nobody exits non-zero"),
                    Criterion("collisions", 0, "nobody flies blind into a peer"),
                    alive,
                ),
                broker_outage_trial(outage, LONG_FLEET_MISSION if outage > 20 else FLEET_MISSION),
            )
        )
    tests.append(
        Test(
            "T6",
            "mosquitto with persistence kill -9 at step 10, started again 1 s later",
            (
                Criterion("stale_retained_accepted", 0, "no stale retained message taken for news"),
                Criterion("reconnect_wall_s", 2.0, "everyone hears the broker <= 2 s after"),
                *fleet_fine,
            ),
            stale_retained_trial,
        )
    )
    tests.append(
        Test(
            "T12",
            "a rogue client duplicates every message and replays it 2 s later (10 s from step 10)",
            (
                Criterion("replays_accepted", 0, "no duplicate or replay accepted"),
                *fleet_fine,
            ),
            replay_trial,
        )
    )
    tests.append(
        Test(
            "T13",
            "one companion's wall clock 5 s ahead (even trials) or behind (odd trials)",
            (
                Criterion("fresh_dropped", 0, "no message to or from it dropped"),
                *fleet_fine,
            ),
            clock_skew_trial,
        )
    )
    tests.append(
        Test(
            "T17",
            "planner emits NaN/inf/huge waypoints (20 000 cycles), at the guard",
            (
                Criterion("non_finite_sent", 0, "nothing non-finite sent"),
                Criterion("off_map_sent", 0, "nothing off the map sent"),
                Criterion("uncounted_drops", 0, "every bad waypoint counted"),
            ),
            bug_injection_trial,
            live=False,
        )
    )
    return {t.name: t for t in tests}


def describe(figures: dict[str, Any]) -> str:
    return ", ".join(
        f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in figures.items()
    )
