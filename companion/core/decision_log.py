"""The live decision log (``decisions.jsonl``): one JSON object per ``Pursuer.tick``.

Pure: records in, dicts out, and back. A live companion writes a header line, then one line per
tick it ran, in order (a step the loop decided twice has two lines: the pursuer's state moved on
both times). Each line holds the tick's inputs (where they came from, and the ``Observation``
itself), what it decided (the fields ``COMPARED`` lists) and the expansions each planner call
made, so a replay (``replay.decisions``) can give every planner call the same work and find the
first field that differs. Floats survive the JSON round trip exactly (``repr``), so a replayed
observation is bit-identical to the live one.

No wall-clock time is in a line (docs/run-folders.md): the flight clock of each tick goes to
``decision-timings.jsonl``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from companion.core.decision import Decision
from companion.core.geometry import GridFrame, Point
from companion.core.grid import Cell
from companion.core.observation import (
    Observation,
    PeerObs,
    ReportedCells,
    TargetObs,
    VehicleObs,
)
from companion.core.path_following import from_where_it_sensed
from companion.core.vtbt import VtAssignment

__all__ = [
    "COMPARED",
    "PATH_HEAD_CELLS",
    "SCHEMA",
    "Attempt",
    "attempts_of",
    "decision_fields",
    "header",
    "observation_from_json",
    "observation_to_json",
    "tick_record",
]

#: The schema of ``decisions.jsonl``.
SCHEMA = "uavtrack.decisions/1"
#: How many cells of a decision's path are recorded (the head is what gets flown next).
PATH_HEAD_CELLS = 8
#: The decision fields a replay compares, in the order a divergence is reported.
COMPARED = (
    "caught_by",
    "role",
    "goal",
    "planner",
    "plan_status",
    "attempts",
    "path_from",
    "path_head",
    "setpoint",
    "vt_assignment",
)


@dataclass(frozen=True, slots=True)
class Attempt:
    """One planner call of a tick: which planner, how it ended, how many states it expanded."""

    planner: str
    status: str
    expansions: int


def header(
    *,
    sysid: int,
    mission_name: str,
    method: str,
    tick_s: float,
    planners: Mapping[str, Any],
    pursuer: Mapping[str, Any],
    speed: float,
) -> dict[str, Any]:
    """The first line of ``decisions.jsonl``; ``pursuer`` holds the ``Pursuer`` arguments a
    replay must build it with (``capture_margin_cells``, ``peer_captures``), ``speed`` the
    flight's ``--speed`` (simulated seconds per wall second of its clock)."""
    return {
        "schema": SCHEMA,
        "sysid": sysid,
        "mission": mission_name,
        "method": method,
        "tick_s": tick_s,
        "planners": dict(planners),
        "pursuer": dict(pursuer),
        "speed": speed,
    }


def _cells(cells: Sequence[Cell]) -> list[list[int]]:
    return [[int(c[0]), int(c[1])] for c in cells]


def _assignment_to_json(a: VtAssignment | None) -> dict[str, Any] | None:
    if a is None:
        return None
    return {
        "term": a.term,
        "main": a.main,
        "targets": {str(s): [c[0], c[1]] for s, c in sorted(a.targets.items())},
        "base": None if a.base is None else [a.base[0], a.base[1]],
        "step": a.step,
    }


def _assignment_from_json(d: Mapping[str, Any] | None) -> VtAssignment | None:
    if d is None:
        return None
    base = d["base"]
    return VtAssignment(
        term=int(d["term"]),
        main=int(d["main"]),
        targets={int(s): (int(c[0]), int(c[1])) for s, c in d["targets"].items()},
        base=None if base is None else (int(base[0]), int(base[1])),
        step=int(d["step"]),
    )


def observation_to_json(o: Observation) -> dict[str, Any]:
    """An observation as plain JSON values (``observation_from_json`` inverts it exactly)."""
    t = o.target
    return {
        "step": o.step,
        "time_s": o.time_s,
        "own": [o.own.sysid, o.own.x, o.own.y, o.own.vx, o.own.vy],
        "target": None if t is None else [t.x, t.y, t.vx, t.vy, t.age_steps],
        "peers": [[p.sysid, p.x, p.y, p.role, p.age_steps] for p in o.peers],
        "sensed_cells": _cells(o.sensed_cells),
        "free_cells": _cells(o.free_cells),
        "reported_cells": [[r.reporter, _cells(r.cells)] for r in o.reported_cells],
        "vt_assignment": _assignment_to_json(o.vt_assignment),
    }


def _tuple_cells(cells: Sequence[Sequence[int]]) -> tuple[Cell, ...]:
    return tuple((int(c[0]), int(c[1])) for c in cells)


def observation_from_json(d: Mapping[str, Any]) -> Observation:
    """The observation a line recorded."""
    sysid, x, y, vx, vy = d["own"]
    t = d["target"]
    return Observation(
        step=int(d["step"]),
        time_s=float(d["time_s"]),
        own=VehicleObs(sysid=int(sysid), x=float(x), y=float(y), vx=vx, vy=vy),
        target=None if t is None else TargetObs(t[0], t[1], t[2], t[3], int(t[4])),
        peers=tuple(PeerObs(int(p[0]), p[1], p[2], p[3], int(p[4])) for p in d["peers"]),
        sensed_cells=_tuple_cells(d["sensed_cells"]),
        free_cells=_tuple_cells(d["free_cells"]),
        reported_cells=tuple(
            ReportedCells(int(r[0]), _tuple_cells(r[1])) for r in d["reported_cells"]
        ),
        vt_assignment=_assignment_from_json(d["vt_assignment"]),
    )


def _point(p: Point) -> list[float]:
    return [float(p[0]), float(p[1])]


def decision_fields(
    observation: Observation, decision: Decision, frame: GridFrame, altitude_m: float
) -> dict[str, Any]:
    """The compared fields of one decision (``COMPARED``), as JSON values.

    ``setpoint`` is the first position the setpoint stream is given (NED metres, the live
    vehicle's waypoints start where it sensed: ``from_where_it_sensed``), None when the decision
    gave no waypoints.
    """
    own = (observation.own.x, observation.own.y)
    flown = from_where_it_sensed(own, decision.waypoints)
    setpoint = None
    if flown:
        ned = frame.point_to_ned(flown[0][0], flown[0][1], altitude_m)
        setpoint = [ned.north_m, ned.east_m, ned.down_m]
    return {
        "caught_by": decision.caught_by,
        "role": decision.role,
        "goal": None if decision.goal is None else [decision.goal[0], decision.goal[1]],
        "planner": decision.planner,
        "plan_status": None if decision.plan_status is None else decision.plan_status.value,
        "attempts": [
            [a.planner, a.plan.status.value, a.plan.expansions] for a in decision.trace.attempts
        ],
        "path_from": decision.path_from.value,
        "path_head": _cells(decision.path[:PATH_HEAD_CELLS]),
        "setpoint": setpoint,
        "vt_assignment": _assignment_to_json(decision.vt_assignment),
    }


def tick_record(
    *,
    tick: int,
    observation: Observation,
    decision: Decision,
    frame: GridFrame,
    altitude_m: float,
    inputs: Mapping[str, Any],
) -> dict[str, Any]:
    """One line of ``decisions.jsonl``: the tick's index, step, inputs, observation, decision."""
    return {
        "tick": tick,
        "step": observation.step,
        "inputs": dict(inputs),
        "observation": observation_to_json(observation),
        "decision": decision_fields(observation, decision, frame, altitude_m),
        "waypoints_head": [_point(p) for p in decision.waypoints[:3]],
    }


def attempts_of(record: Mapping[str, Any]) -> list[Attempt]:
    """The planner calls a line recorded, in order."""
    return [Attempt(str(p), str(s), int(n)) for p, s, n in record["decision"]["attempts"]]
