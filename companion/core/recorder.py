"""``RunRecorder``: the one assembly of a ``RunResult`` (``result.json``), fed step by step.

Pure: no I/O, no clock. A writer feeds it, in this order (docs/run-folders.md defines a step):

1. ``record_step(0, target, uavs)``: the positions when the chase began;
2. for each step k it decided on: ``record_decision(sysid, planner=…, role=…)`` per tracker,
   then, once the world (or the vehicle) has moved on, ``record_step(k + 1, …)``;
   ``record_collision(sysid)`` whenever a tracker hits an obstacle;
3. ``finish(outcome, caught_by=…)`` once; then ``build()``.

``record_step`` must be called with increasing steps; a step skipped (a live companion whose
tick came late) repeats the positions of the last step recorded, so every track has exactly
``steps + 1`` points.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Literal

from companion.core.distance import clairvoyant_bound_steps
from companion.core.geometry import Point
from companion.core.grid import Grid
from companion.core.mission import Mission
from companion.core.outcome import Outcome
from companion.core.result import RunResult, UavResult, track_length_cells

#: Decimals kept for positions and lengths in result.json (a tenth of a millimetre per 1 m cell).
_DECIMALS = 4


def _rounded(track: Sequence[Point]) -> list[Point]:
    return [(round(x, _DECIMALS), round(y, _DECIMALS)) for x, y in track]


class RunRecorder:
    """Collects one run's positions, decisions and end, and builds its ``RunResult``.

    Args:
        mission: the mission flown (name, method, seed, speeds, capture radius, tick).
        sysids: the trackers this writer reports on (a companion: its own sysid only).
        mode: ``lockstep`` for the in-process simulator, ``live`` otherwise.
    """

    def __init__(
        self, mission: Mission, sysids: Sequence[int], *, mode: Literal["live", "lockstep"]
    ) -> None:
        if not sysids:
            raise ValueError("a run needs at least one tracker")
        self.mission = mission
        self.mode = mode
        self.sysids = tuple(sorted(sysids))
        self.target_track: list[Point] = []
        self.tracks: dict[int, list[Point]] = {s: [] for s in self.sysids}
        self.planner_ticks: dict[int, Counter[str]] = {s: Counter() for s in self.sysids}
        self.roles: dict[int, Counter[str]] = {s: Counter() for s in self.sysids}
        self.vt_followed: dict[int, int | None] = dict.fromkeys(self.sysids)
        self.collisions: Counter[int] = Counter()
        self.outcome: Outcome | None = None
        self.caught_step: int | None = None
        self.caught_by: int | None = None

    @property
    def steps(self) -> int:
        """The last step recorded (-1 before ``record_step(0, …)``)."""
        return len(self.target_track) - 1

    def record_step(self, step: int, target: Point, uavs: Mapping[int, Point]) -> None:
        """The positions at ``step``: the target's and every tracker's (in cells).

        Raises:
            ValueError: a step not after the last one, a finished run, or a tracker missing.
        """
        if self.outcome is not None:
            raise ValueError(f"step {step} recorded after the run finished")
        if step <= self.steps:
            raise ValueError(f"step {step} recorded after step {self.steps}")
        missing = set(self.sysids) - set(uavs)
        if missing:
            raise ValueError(f"step {step}: no position for trackers {sorted(missing)}")
        if self.steps < 0 and step != 0:
            raise ValueError(f"the first step recorded must be 0, got {step}")
        while self.steps < step - 1:  # steps not observed hold the last positions
            self.target_track.append(self.target_track[-1])
            for s in self.sysids:
                self.tracks[s].append(self.tracks[s][-1])
        self.target_track.append((float(target[0]), float(target[1])))
        for s in self.sysids:
            x, y = uavs[s]
            self.tracks[s].append((float(x), float(y)))

    def record_decision(
        self, sysid: int, *, planner: str | None, role: str, followed_vt: bool | None = None
    ) -> None:
        """One tracker's decision at the current step.

        Args:
            planner: the planner that produced the path (None or "" when none ran).
            role: the behaviour-tree role it acted in.
            followed_vt: whether it flew to a virtual target received from the main hunter;
                None where the writer does not count that (then the field is left out).
        """
        if planner:
            self.planner_ticks[sysid][planner] += 1
        self.roles[sysid][role] += 1
        if followed_vt is not None:
            self.vt_followed[sysid] = (self.vt_followed[sysid] or 0) + int(followed_vt)

    def record_collision(self, sysid: int) -> None:
        """A tracker hit an obstacle."""
        self.collisions[sysid] += 1

    def finish(
        self, outcome: Outcome, *, caught_by: int | None = None, caught_step: int | None = None
    ) -> None:
        """The run ended at the last step recorded; a capture holds at that step, or at
        ``caught_step`` (a tracker told of a capture by its catcher heard it a step or two
        after it happened, and flew on meanwhile).

        Raises:
            ValueError: nothing recorded yet, finished twice, a capture without a catcher, or
                a ``caught_step`` outside 0..steps or without a capture.
        """
        outcome = Outcome(outcome)
        if self.steps < 0:
            raise ValueError("finish() before record_step(0, …)")
        if self.outcome is not None:
            raise ValueError(f"the run already finished ({self.outcome})")
        if (outcome is Outcome.CAUGHT) != (caught_by is not None):
            raise ValueError("caught_by is given exactly when the outcome is caught")
        if caught_step is not None and (
            outcome is not Outcome.CAUGHT or not 0 <= caught_step <= self.steps
        ):
            raise ValueError(f"caught_step {caught_step} with {outcome} after {self.steps} steps")
        self.outcome = outcome
        if outcome is Outcome.CAUGHT:
            self.caught_step = self.steps if caught_step is None else caught_step
            self.caught_by = caught_by

    def final_distance_cells(self) -> float:
        """0 when caught, else the smallest tracker-target distance at the last step."""
        if self.outcome is Outcome.CAUGHT:
            return 0.0
        tx, ty = self.target_track[-1]
        return min(math.hypot(t[-1][0] - tx, t[-1][1] - ty) for t in self.tracks.values())

    def build(
        self,
        *,
        grid: Grid | None = None,
        route: Sequence[Point] | None = None,
        options: Mapping[str, object] | None = None,
    ) -> RunResult:
        """The ``RunResult``; with ``grid`` (the true map) and ``route`` (the target's whole
        route), also the clairvoyant bound and the efficiency.

        Raises:
            ValueError: ``finish`` was not called.
        """
        if self.outcome is None:
            raise ValueError("build() before finish()")
        mission = self.mission
        speed = mission.pursuers.speed_ratio * mission.target.speed_cells_per_step
        bound = None
        if grid is not None and route is not None:
            starts = {s: (math.floor(t[0][0]), math.floor(t[0][1])) for s, t in self.tracks.items()}
            bound = clairvoyant_bound_steps(
                grid,
                starts,
                dict.fromkeys(self.sysids, speed),
                route,
                mission.mission.capture_radius_cells,
                target_speed_cells_per_step=mission.target.speed_cells_per_step,
            )
        caught_step = self.caught_step
        efficiency = (caught_step / bound) if (caught_step is not None and bound) else None
        uavs = {
            str(s): UavResult(
                track=_rounded(self.tracks[s]),
                speed_cells_per_step=speed,
                path_length_cells=round(track_length_cells(self.tracks[s]), _DECIMALS),
                planner_ticks=dict(sorted(self.planner_ticks[s].items())),
                collisions=self.collisions[s],
                roles=dict(sorted(self.roles[s].items())),
                vt_followed_ticks=self.vt_followed[s],
            )
            for s in self.sysids
        }
        return RunResult(
            mission=mission.mission.name,
            mode=self.mode,
            method=mission.pursuers.method,
            vtbt=mission.pursuers.vtbt,
            seed=mission.mission.seed,
            outcome=self.outcome,
            steps=self.steps,
            caught_step=caught_step,
            caught_by=self.caught_by,
            final_distance_cells=round(self.final_distance_cells(), _DECIMALS),
            tick_s=mission.mission.tick_s,
            capture_radius_cells=mission.mission.capture_radius_cells,
            target_speed_cells_per_step=mission.target.speed_cells_per_step,
            target_track=_rounded(self.target_track),
            uavs=uavs,
            clairvoyant_bound_steps=bound,
            efficiency=round(efficiency, _DECIMALS) if efficiency is not None else None,
            options=dict(options or {}),
        )
