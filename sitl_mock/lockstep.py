"""The lockstep simulator: the world and one ``Pursuer`` per tracker, in one process.

Each step: every tracker senses (72 rays against the true map), the trackers share what they
sensed (as they would over MQTT's ``map/obstacles``), each ``Pursuer.tick`` decides on the
positions at the start of the step, then the world advances one tick. Planning compute is charged
as a deterministic expansion budget per tick (``planners.expansions_per_tick``); a planner that
has not finished keeps its vehicle on the previous path. Same mission and seed → the same
``result.json`` apart from ``wall_time_s``.
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from companion.core.decision import Decision
from companion.core.distance import clairvoyant_bound_steps
from companion.core.grid import Cell
from companion.core.mission import Mission
from companion.core.observation import Observation, PeerObs, TargetObs, VehicleObs
from companion.core.pursuer import Pursuer
from companion.core.result import RunResult, UavResult, track_length_cells
from companion.core.sensing import cells_from_rays
from companion.core.vtbt import VtAssignment
from sitl_mock.world import World

ProgressCallback = Callable[[int, int], None]


@dataclass
class LockstepRun:
    """Everything a lockstep run produced."""

    mission: Mission
    result: RunResult
    world: World
    sensed: set[Cell]
    ticks: list[dict[str, Any]] = field(default_factory=list)


def _distance(a: tuple[float, float], b: tuple[float, float]) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def target_route_preview(mission: Mission, max_steps: int) -> list[tuple[float, float]]:
    """The target's position per step for the whole route, as if nobody chased it.

    The target's motion does not depend on the trackers, so a fresh world with idle vehicles
    replays it exactly: this is the "route known in advance" of the clairvoyant bound.
    """
    ghost = World(mission)
    for vehicle in ghost.vehicles.values():
        vehicle.active = False
    track = [(ghost.target.x, ghost.target.y)]
    for _ in range(max_steps):
        ghost.advance(1.0)
        track.append((ghost.target.x, ghost.target.y))
        if ghost.target.finished:
            break
    return track


def run_lockstep(
    mission: Mission,
    *,
    seed: int | None = None,
    progress: ProgressCallback | None = None,
    record_ticks: bool = False,
) -> LockstepRun:
    """Fly a mission to its end (caught, escaped or timeout) and return the run."""
    wall_start = time.perf_counter()
    if seed is not None and seed != mission.mission.seed:
        mission = mission.with_overrides(mission={"seed": seed})
    world = World(mission)
    for vehicle in world.vehicles.values():
        vehicle.active = True
    sysids = sorted(world.vehicles)
    pursuers = {s: Pursuer(mission, s, maps=world.maps) for s in sysids}
    width, height = mission.map.width, mission.map.height
    tick_s = mission.mission.tick_s
    max_steps = mission.mission.max_steps

    target_track: list[tuple[float, float]] = [(world.target.x, world.target.y)]
    tracks: dict[int, list[tuple[float, float]]] = {
        s: [(world.vehicles[s].x, world.vehicles[s].y)] for s in sysids
    }
    planner_ticks: dict[int, Counter[str]] = {s: Counter() for s in sysids}
    roles: dict[int, Counter[str]] = {s: Counter() for s in sysids}
    collisions: Counter[int] = Counter()
    sensed_all: set[Cell] = set()
    ticks: list[dict[str, Any]] = []
    assignment: VtAssignment | None = None
    previous_target = (world.target.x, world.target.y)
    outcome = "timeout"
    caught_step: int | None = None
    caught_by: int | None = None
    step = 0

    while step < max_steps:
        # Sense, then share: every tracker learns what any tracker saw (map/obstacles).
        sensed_now: set[Cell] = set()
        for s in sysids:
            v = world.vehicles[s]
            if v.crashed:
                continue
            distances = world.obstacle_distances(s)
            sensed_now |= cells_from_rays(v.x, v.y, distances, width=width, height=height)
        new_cells = tuple(sorted(sensed_now - sensed_all))
        sensed_all |= sensed_now

        target_xy = (world.target.x, world.target.y)
        velocity = (target_xy[0] - previous_target[0], target_xy[1] - previous_target[1])
        previous_target = target_xy
        peers_all = {
            s: PeerObs(sysid=s, x=world.vehicles[s].x, y=world.vehicles[s].y)
            for s in sysids
            if not world.vehicles[s].crashed
        }
        decisions: dict[int, Decision] = {}
        next_assignment = assignment
        for s in sysids:
            v = world.vehicles[s]
            if v.crashed:
                continue
            target_obs = (
                TargetObs(x=target_xy[0], y=target_xy[1], vx=velocity[0], vy=velocity[1])
                if world.target_visible_to(s)
                else None
            )
            observation = Observation(
                step=step,
                time_s=step * tick_s,
                own=VehicleObs(sysid=s, x=v.x, y=v.y),
                target=target_obs,
                peers=tuple(p for q, p in peers_all.items() if q != s),
                sensed_cells=new_cells,
                vt_assignment=assignment,
            )
            decision = pursuers[s].tick(observation)
            decisions[s] = decision
            if decision.vt_assignment is not None:
                next_assignment = decision.vt_assignment
            if decision.waypoints:
                world.set_waypoints(s, list(decision.waypoints))
            if decision.planner:
                planner_ticks[s][decision.planner] += 1
            roles[s][decision.role] += 1
        assignment = next_assignment
        if record_ticks:
            ticks.append(
                {
                    "step": step,
                    "target": list(target_xy),
                    "uavs": {
                        str(s): {
                            "pos": [world.vehicles[s].x, world.vehicles[s].y],
                            "role": d.role,
                            "goal": list(d.goal) if d.goal else None,
                            "planner": d.planner,
                            "status": d.plan_status.value if d.plan_status else None,
                            "expansions": d.expansions,
                        }
                        for s, d in decisions.items()
                    },
                }
            )

        events = world.advance(1.0)
        step += 1
        target_track.append((world.target.x, world.target.y))
        for s in sysids:
            tracks[s].append((world.vehicles[s].x, world.vehicles[s].y))
        finished = False
        for event in events:
            if event.kind == "collision" and event.sysid is not None:
                collisions[event.sysid] += 1
            elif event.kind == "caught" and caught_step is None:
                outcome, caught_step, caught_by, finished = "caught", step, event.sysid, True
            elif event.kind == "escaped" and caught_step is None:
                outcome, finished = "escaped", True
        if progress is not None:
            progress(step, max_steps)
        if finished:
            break
        if all(world.vehicles[s].crashed for s in sysids):
            outcome = "aborted"
            break

    for pursuer in pursuers.values():
        pursuer.close()  # py_trees' blackboard is process-wide: free this run's keys

    final_target = target_track[-1]
    final_distance = (
        0.0 if outcome == "caught" else min(_distance(tracks[s][-1], final_target) for s in sysids)
    )
    speeds = {s: world.vehicles[s].speed_cells_per_step for s in sysids}
    starts = {s: (math.floor(tracks[s][0][0]), math.floor(tracks[s][0][1])) for s in sysids}
    bound = clairvoyant_bound_steps(
        world.grid,
        starts,
        speeds,
        target_route_preview(mission, max_steps),
        mission.mission.capture_radius_cells,
    )
    efficiency = (caught_step / bound) if (caught_step is not None and bound) else None
    uavs = {
        str(s): UavResult(
            track=[(round(x, 4), round(y, 4)) for x, y in tracks[s]],
            speed_cells_per_step=speeds[s],
            path_length_cells=round(track_length_cells(tracks[s]), 4),
            planner_ticks=dict(sorted(planner_ticks[s].items())),
            collisions=collisions[s],
            roles=dict(sorted(roles[s].items())),
        )
        for s in sysids
    }
    result = RunResult(
        mission=mission.mission.name,
        mode="lockstep",
        method=mission.pursuers.method,
        vtbt=mission.pursuers.vtbt,
        seed=mission.mission.seed,
        outcome=outcome,  # type: ignore[arg-type]
        steps=step,
        caught_step=caught_step,
        caught_by=caught_by,
        final_distance_cells=round(final_distance, 4),
        tick_s=tick_s,
        capture_radius_cells=mission.mission.capture_radius_cells,
        target_speed_cells_per_step=mission.target.speed_cells_per_step,
        target_track=[(round(x, 4), round(y, 4)) for x, y in target_track],
        uavs=uavs,
        clairvoyant_bound_steps=bound,
        efficiency=round(efficiency, 4) if efficiency is not None else None,
        options={
            "speed_ratio": mission.pursuers.speed_ratio,
            "prediction": mission.pursuers.prediction,
            "assignment": mission.pursuers.assignment,
            "expansions_per_tick": mission.planners.expansions_per_tick,
            "trackers": len(sysids),
        },
        wall_time_s=round(time.perf_counter() - wall_start, 3),
    )
    return LockstepRun(mission=mission, result=result, world=world, sensed=sensed_all, ticks=ticks)


def write_run(run: LockstepRun, out_dir: Path, plot: bool = True) -> Path:
    """Write the run folder of DESIGN §8: result.json, world.npz, trajectories.png."""
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "result.json").write_text(run.result.to_json() + "\n", encoding="utf-8")
    maps = run.world.maps
    sensed = np.zeros_like(maps.truth)
    for x, y in run.sensed:
        sensed[y, x] = True
    np.savez_compressed(
        out_dir / "world.npz",
        truth=maps.truth,
        known=maps.known,
        sensed=sensed & maps.truth,
        area_kinds=np.array(maps.area_kinds),
    )
    if run.ticks:
        with (out_dir / "ticks.jsonl").open("w", encoding="utf-8") as fh:
            for tick in run.ticks:
                fh.write(json.dumps(tick) + "\n")
    if plot:
        from sitl_mock.plot import plot_run

        plot_run(out_dir)
    return out_dir
