"""Decision replay: re-run the pure core on what a live companion recorded, tick by tick, and
find the first decision that differs from the one it made live.

What comes from where (see also docs/run-folders.md):

- **the observation**, rebuilt from the raw logs (``replay.observations``): the own position is
  the tlog's LOCAL_POSITION_NED the decision log names by ``time_boot_ms``, read through the
  companion's own ``MavlinkSession``; obstacle scans and ADS-B sightings are the session's, and
  the peer messages are the traffic log's, fed to a live ``PeerExchange`` in the order and at
  the clock reads of the decision's input trail (``decision-inputs.jsonl``). A rebuilt
  observation that differs from the recorded one is an input mismatch; where the trail and the
  logs disagree, or a folder has no trail, the recorded observation is used from there on (with
  the tlog's own position);
- **checks of the decision log against the raw logs**: the tlog's scans cover every cell a tick
  sensed, every peer in an observation was heard (a kept state message), and the n-th state
  message this tracker published carries the n-th decision's role and planner;
- **planning work**: every planner call gets the expansions the live call made (the live
  budget is wall-clock time), so an unchanged core reproduces every decision exactly.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

from companion.adapters.run_manifest import DECISION_INPUTS_FILE
from companion.core import pursuer as pursuer_module
from companion.core.decision_log import (
    COMPARED,
    SCHEMA,
    Attempt,
    attempts_of,
    decision_fields,
    observation_from_json,
    observation_to_json,
)
from companion.core.grid import Cell
from companion.core.mission import Mission
from companion.core.planning import make_planner
from companion.core.planning.base import UNLIMITED, Budget, Plan, Planner
from replay.observations import ObservationRebuilder, TrailMismatch
from replay.raw_inputs import Telemetry, Traffic, telemetry, traffic
from replay.report import Divergence, InputCheck, ReplayReport
from replay.run_folder import CompanionFolder, RunFolderError, recorded_mission

#: A time allowance no replayed call reaches (its clock stands still): a time budget keeps the
#: planners on their budgeted code path (I-ARA*'s ε schedule), the expansion cap does the rest.
_NEVER_S = 1e9


def _still() -> float:
    return 0.0


class _SpentClock:
    """A budget clock that is past its deadline from the second read on: the first read sets
    the deadline, so the call stops at its first check, before any expansion (as a live call
    whose time ran out at once)."""

    def __init__(self) -> None:
        self._reads = 0

    def __call__(self) -> float:
        self._reads += 1
        return 0.0 if self._reads == 1 else _NEVER_S * 2


class AttemptScript:
    """The planner calls of the tick being replayed, handed out in order."""

    def __init__(self) -> None:
        self._attempts: list[Attempt] = []

    def load(self, attempts: Sequence[Attempt]) -> None:
        self._attempts = list(attempts)

    def budget_for(self, planner: str) -> Budget:
        """The next call's budget: the live call's expansions when it was the same planner."""
        if self._attempts:
            attempt = self._attempts.pop(0)
            if attempt.planner == planner and attempt.expansions == 0:
                return Budget(time_s=1.0, clock=_SpentClock())
            if attempt.planner == planner:
                return Budget(max_expansions=attempt.expansions, time_s=_NEVER_S, clock=_still)
        return Budget(time_s=_NEVER_S, clock=_still)


class ScriptedPlanner:
    """A planner whose every call gets the budget the script says, whatever it is given."""

    def __init__(self, inner: Planner, script: AttemptScript) -> None:
        self.inner, self.script = inner, script
        self.name = inner.name
        self.grid = inner.grid

    def replan(
        self,
        start: Cell,
        goal: Cell,
        changed_cells: Sequence[Cell] = (),
        budget: Budget = UNLIMITED,
    ) -> Plan:
        return self.inner.replan(start, goal, changed_cells, self.script.budget_for(self.name))

    def reset(self) -> None:
        self.inner.reset()


def read_trail(folder: CompanionFolder) -> list[dict[str, Any]] | None:
    """The decision input trail, None when the folder has none."""
    path = folder.path / DECISION_INPUTS_FILE
    if not path.is_file():
        return None
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()]


def read_decisions(folder: CompanionFolder) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The decision log's header and ticks.

    Raises:
        RunFolderError: no decision log, or one of another schema.
    """
    if not folder.decisions.is_file():
        raise RunFolderError(f"{folder.path}: no decision log (decisions.jsonl)")
    lines = folder.decisions.read_text(encoding="utf-8").splitlines()
    head = json.loads(lines[0]) if lines else {}
    if head.get("schema") != SCHEMA:
        raise RunFolderError(f"{folder.decisions}: not a {SCHEMA} log")
    return head, [json.loads(line) for line in lines[1:]]


def _first_difference(recorded: Mapping[str, Any], replayed: Mapping[str, Any]) -> str | None:
    for name in COMPARED:
        if recorded.get(name) != replayed.get(name):
            return name
    return None


def _inputs_at(record: Mapping[str, Any]) -> dict[str, Any]:
    o = record["observation"]
    return {
        **record["inputs"],
        "own": o["own"][1:3],
        "target": o["target"],
        "peer_positions": o["peers"],
        "sensed_cells": len(o["sensed_cells"]),
        "reported_cells": sum(len(r[1]) for r in o["reported_cells"]),
    }


class _Checks:
    def __init__(self, tele: Telemetry, peers: Traffic) -> None:
        self.tele, self.peers = tele, peers
        self.position = InputCheck("own position from the tlog")
        self.sensed = InputCheck("sensed cells covered by the tlog's scans")
        self.heard = InputCheck("peers heard in the traffic log")
        self.published = InputCheck("published role/planner in the traffic log")
        self.rebuilt = InputCheck("observation rebuilt from the raw logs")
        self._sensed_so_far: set[Cell] = set()

    def all(self) -> list[InputCheck]:
        return [self.rebuilt, self.position, self.sensed, self.heard, self.published]

    def observation(
        self, tick: int, recorded: Mapping[str, Any], rebuilt: Mapping[str, Any]
    ) -> None:
        self.rebuilt.checked += 1
        for key, value in recorded.items():
            if rebuilt.get(key) != value:
                self.rebuilt.miss(
                    f"tick {tick}: {key} recorded {json.dumps(value)[:200]}, "
                    f"rebuilt {json.dumps(rebuilt.get(key))[:200]}"
                )
                return

    def own(self, tick: int, time_ms: int | None, x: float, y: float) -> tuple[float, float]:
        rebuilt = self.tele.positions.get(time_ms) if time_ms is not None else None
        self.position.checked += 1
        if rebuilt is None:
            self.position.miss(f"tick {tick}: no LOCAL_POSITION_NED at {time_ms} ms in the tlog")
            return x, y
        if rebuilt != (x, y):
            self.position.miss(f"tick {tick}: recorded {(x, y)}, tlog {rebuilt}")
        return rebuilt

    def sensing(self, tick: int, cells: Sequence[Cell], next_time_ms: int | None) -> None:
        self._sensed_so_far.update(cells)
        self.sensed.checked += 1
        missing = self._sensed_so_far - self.tele.sensed_before(next_time_ms)
        if missing:
            self.sensed.miss(f"tick {tick}: {len(missing)} cells, e.g. {min(missing)}")

    def peers_of(self, tick: int, peers: Sequence[Sequence[Any]]) -> None:
        for peer in peers:
            self.heard.checked += 1
            if int(peer[0]) not in self.peers.heard_from:
                self.heard.miss(f"tick {tick}: peer {peer[0]} never heard")

    def publication(self, tick: int, fields: Mapping[str, Any]) -> None:
        if tick >= len(self.peers.published):
            return  # the last decision's state may not have gone out (the chase ended on it)
        out = self.peers.published[tick]
        self.published.checked += 1
        planner = fields["planner"] or "-"
        if (out.role, out.planner) != (fields["role"], planner):
            self.published.miss(
                f"tick {tick}: decided {fields['role']}/{planner}, published "
                f"{out.role}/{out.planner} (line {out.line})"
            )


def replay_companion(
    folder: CompanionFolder,
    *,
    mission: Mission | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
    stop_at_first: bool = False,
    clock: Callable[[], float] = time.perf_counter,
) -> ReplayReport:
    """Replay one companion's decisions (see the module docstring for what comes from where).

    Args:
        mission: fly this mission instead of the recorded ``mission.json``.
        overrides: mission keys to change, by section (``{"planners": {"open": "astar"}}``).
        stop_at_first: stop at the first divergence instead of counting them all.
        clock: times the replay (for the messages-per-second figure only).

    Raises:
        RunFolderError: no decision log or no mission.
    """
    started = clock()
    head, records = read_decisions(folder)
    flown = mission if mission is not None else recorded_mission(folder)
    if overrides:
        flown = flown.with_overrides(**{k: dict(v) for k, v in overrides.items()})
    frame = flown.frame()
    tele = telemetry(folder, frame)
    checks = _Checks(tele, traffic(folder))
    report = ReplayReport(sysid=folder.sysid, checks=checks.all())
    if tele.corrupt is not None:
        report.tlog_error = str(tele.corrupt)
    script = AttemptScript()

    def factory(name: str, grid: Any, **options: Any) -> Planner:
        return ScriptedPlanner(make_planner(name, grid, **options), script)

    trail = read_trail(folder)
    rebuilder = (
        None
        if trail is None
        else ObservationRebuilder(
            flown, folder.sysid, float(head.get("speed", 1.0)), tele, checks.peers, trail
        )
    )
    if rebuilder is None:
        checks.rebuilt.miss("no input trail (decision-inputs.jsonl): recorded observations used")
    settings = head.get("pursuer", {})
    core = pursuer_module.Pursuer(
        flown,
        folder.sysid,
        clock=_still,
        planner_factory=factory,
        capture_margin_cells=float(settings.get("capture_margin_cells", 0.0)),
        peer_captures=bool(settings.get("peer_captures", True)),
    )
    try:
        for i, record in enumerate(records):
            observation = observation_from_json(record["observation"])
            inputs = record["inputs"]
            x, y = checks.own(i, inputs["position_time_ms"], observation.own.x, observation.own.y)
            observation = replace(observation, own=replace(observation.own, x=x, y=y))
            if rebuilder is not None:
                try:
                    rebuilt = rebuilder.observe(record, (x, y))
                except (TrailMismatch, KeyError) as exc:
                    checks.rebuilt.miss(f"tick {i}: {exc}; recorded observations from here on")
                    rebuilder = None
                else:
                    checks.observation(i, record["observation"], observation_to_json(rebuilt))
                    observation = rebuilt
            following = (
                records[i + 1]["inputs"]["position_time_ms"] if i + 1 < len(records) else None
            )
            checks.sensing(i, observation.sensed_cells, following)
            checks.peers_of(i, record["observation"]["peers"])
            checks.publication(i, record["decision"])
            script.load(attempts_of(record))
            decision = core.tick(observation)
            replayed = decision_fields(observation, decision, frame, flown.map.altitude_m)
            report.ticks += 1
            name = _first_difference(record["decision"], replayed)
            if name is None:
                continue
            report.diverged_ticks += 1
            if report.divergence is None:
                report.divergence = Divergence(
                    i,
                    int(record["step"]),
                    name,
                    record["decision"][name],
                    replayed[name],
                    _inputs_at(record),
                )
                if stop_at_first:
                    break
    finally:
        core.close()
    report.messages = tele.records + checks.peers.lines
    report.seconds = clock() - started
    return report
