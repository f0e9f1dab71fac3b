"""The lockstep simulator: the world and one ``Pursuer`` per tracker, in one process.

Each step: the world has played the step's obstacle changes (``[map.changes]``), every
tracker senses (72 rays against the true map), the trackers share the obstacles
they sensed (as they would over MQTT's ``map/obstacles``) and each keeps the cells its own rays
saw free (as a live companion does), each ``Pursuer.tick`` decides on the
positions at the start of the step, then the world advances one tick. Planning compute is charged
as a deterministic expansion budget per tick (``planners.expansions_per_tick``); a planner that
has not finished keeps its vehicle on the previous path. Same mission and seed → the same
``result.json``, ``ticks.jsonl`` and ``world.npz``, byte for byte; the wall time goes to
``timings.json`` (docs/run-folders.md).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from companion.core.decision import Decision
from companion.core.grid import Cell
from companion.core.mission import Mission
from companion.core.observation import Observation, PeerObs, TargetObs, VehicleObs
from companion.core.outcome import Outcome
from companion.core.pursuer import Pursuer
from companion.core.recorder import RunRecorder
from companion.core.result import RunResult, RunTimings
from companion.core.run_out import RunOut
from companion.core.sensing import cells_from_rays, free_cells_from_rays
from companion.core.separation import SeparationGuard
from companion.core.vtbt import VtAssignment
from sitl_mock.dynamics import rendezvous_speed_cells
from sitl_mock.evasion import is_evasive
from sitl_mock.proximity import neighbours
from sitl_mock.run_folder import change_layers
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
    #: wall seconds the run took (timings.json, never result.json)
    wall_time_s: float = 0.0


def target_route_preview(mission: Mission, max_steps: int) -> list[tuple[float, float]]:
    """The target's position per step for the whole route, as if nobody chased it.

    A scripted target's motion does not depend on the trackers, so a fresh world with idle
    vehicles replays it exactly: this is the "route known in advance" of the clairvoyant bound.
    (An evasive target runs from the trackers, so it only holds here: ``sitl_mock.evasion``.)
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
    separation_guard: bool = True,
) -> LockstepRun:
    """Fly a mission to its end (caught, escaped or timeout) and return the run.

    ``separation_guard=False`` sends the pursuers' waypoints to the world unguarded (a baseline
    for ``tools/separation_sweep.py``; a companion always guards them).
    """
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
    sensor_range = mission.pursuers.sensor_range_cells
    max_steps = mission.mission.max_steps
    changing = bool(world.changes)
    meet = rendezvous_speed_cells(mission)
    run_out = RunOut.for_mission(mission)

    recorder = RunRecorder(mission, sysids, mode="lockstep")
    guard = SeparationGuard.for_mission(mission) if separation_guard else None
    guard_actions: dict[str, int] = {}

    def record_positions(step: int) -> None:
        recorder.record_step(
            step,
            (world.target.x, world.target.y),
            {s: (world.vehicles[s].x, world.vehicles[s].y) for s in sysids},
        )

    record_positions(0)
    sensed_all: set[Cell] = set()
    ticks: list[dict[str, Any]] = []
    assignment: VtAssignment | None = None
    previous_target = (world.target.x, world.target.y)
    outcome: Outcome = Outcome.TIMEOUT
    caught_by: int | None = None
    step = 0

    while step < max_steps:
        # Sense, then share: every tracker learns what any tracker saw (map/obstacles).
        sensed_now: set[Cell] = set()
        seen_free: dict[int, tuple[Cell, ...]] = {}
        for s in sysids:
            v = world.vehicles[s]
            if v.crashed:
                continue
            distances = world.obstacle_distances(s)
            sensed_now |= cells_from_rays(v.x, v.y, distances, width=width, height=height)
            free = free_cells_from_rays(
                v.x, v.y, distances, sensor_range, width=width, height=height
            )
            seen_free[s] = tuple(sorted(free))
        # Obstacles that change (``[map.changes]``) may clear and come back: then every cell
        # sensed now is news, not only those never sensed before.
        fresh = sensed_now if changing else sensed_now - sensed_all
        new_cells = tuple(sorted(fresh))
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
                free_cells=seen_free[s],
            )
            decision = pursuers[s].tick(observation)
            decisions[s] = decision
            if decision.vt_assignment is not None:
                next_assignment = decision.vt_assignment
            waypoints = decision.waypoints
            end_speed = meet
            if guard is not None:
                # the same guard as the live tracking loop, between the decision and the world
                verdict = guard.apply(
                    s,
                    (v.x, v.y),
                    waypoints,
                    neighbours(world.vehicles.values(), s),
                    None if target_obs is None else target_xy,
                    pursuers[s].known_free.corridor_clear,
                )
                waypoints = verdict.waypoints
                guard_actions[verdict.action] = guard_actions.get(verdict.action, 0) + 1
                if verdict.action != "clear":
                    # a tracker that yields, or whose goal the fence moved in, stops there:
                    # flying on through that point at the target's speed would carry it into
                    # cells nobody checked, or over the fence
                    end_speed = 0.0
            if run_out.stops((v.x, v.y), waypoints, pursuers[s].known_free.corridor_clear):
                end_speed = 0.0  # flying on past the end would enter cells nobody checked
            if waypoints:
                world.set_waypoints(s, list(waypoints), end_speed_cells_per_step=end_speed)
            recorder.record_decision(s, planner=decision.planner, role=decision.role)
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
        record_positions(step)
        finished = False
        for event in events:
            if event.kind == "collision" and event.sysid is not None:
                recorder.record_collision(event.sysid)
            elif event.kind == "caught" and outcome is not Outcome.CAUGHT:
                outcome, caught_by, finished = Outcome.CAUGHT, event.sysid, True
            elif event.kind == "escaped" and outcome is not Outcome.CAUGHT:
                outcome, finished = Outcome.ESCAPED, True
        if progress is not None:
            progress(step, max_steps)
        if finished:
            break
        if all(world.vehicles[s].crashed for s in sysids):
            outcome = Outcome.ABORTED
            break

    for pursuer in pursuers.values():
        pursuer.close()  # py_trees' blackboard is process-wide: free this run's keys

    recorder.finish(outcome, caught_by=caught_by)
    # an evasive target's track is known only once flown (sitl_mock.evasion)
    route = (
        recorder.target_track if is_evasive(mission) else target_route_preview(mission, max_steps)
    )
    result = recorder.build(
        # the static map: the obstacles that change only ever add to it, so the bound holds
        grid=world.maps.truth_grid(),
        route=route,
        options={
            "speed_ratio": mission.pursuers.speed_ratio,
            "prediction": mission.pursuers.prediction,
            "assignment": mission.pursuers.assignment,
            "expansions_per_tick": mission.planners.expansions_per_tick,
            "trackers": len(sysids),
            **_change_counts(world),
            "proximity": world.proximity.figures(),
            "separation_guard": dict(sorted(guard_actions.items())) if guard else "off",
        },
    )
    wall_time_s = round(time.perf_counter() - wall_start, 3)
    return LockstepRun(
        mission=mission,
        result=result,
        world=world,
        sensed=sensed_all,
        ticks=ticks,
        wall_time_s=wall_time_s,
    )


def _change_counts(world: World) -> dict[str, object]:
    """How many obstacle changes the run scheduled and played (nothing without changes)."""
    if not world.changes:
        return {}
    kinds = [e.kind for e in world.events]
    return {
        "obstacle_changes": {
            "scheduled": len(world.changes),
            "appeared": kinds.count("obstacle_appeared"),
            "cleared": kinds.count("obstacle_cleared"),
        }
    }


def write_run(run: LockstepRun, out_dir: Path, plot: bool = True) -> Path:
    """Write a lockstep run folder (docs/run-folders.md): result.json, timings.json, world.npz,
    ticks.jsonl when ticks were recorded, and trajectories.png unless ``plot`` is False."""
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "result.json").write_text(run.result.to_json() + "\n", encoding="utf-8")
    timings = RunTimings(wall_time_s=run.wall_time_s)
    (out_dir / "timings.json").write_text(timings.to_json() + "\n", encoding="utf-8")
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
        **change_layers(run.world),
    )
    if run.ticks:
        with (out_dir / "ticks.jsonl").open("w", encoding="utf-8") as fh:
            for tick in run.ticks:
                fh.write(json.dumps(tick) + "\n")
    if plot:
        from sitl_mock.plot import plot_run

        plot_run(out_dir, cell_m=run.mission.map.cell_m)
    return out_dir
