"""The evasive-target benchmark's missions: seeded bounded maps of a few geometry families.

``family_mission(family, seed)`` draws a family's map (obstacle density and block sizes, known or
unknown area), the evasive target at a random free cell and the trackers at random free cells at
least ``MIN_START_CELLS`` away from it (anywhere, or all in one corner with the target in the far
half), redrawn until the target can reach every tracker. ``tools/eval_evasive.py`` flies them.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import Any

from companion.core.grid import connected
from companion.core.mission import Mission, parse_mission_dict
from companion.core.mission_maps import build_maps

MAX_STEPS = 200
#: No tracker starts closer to the target than this (cells, straight line).
MIN_START_CELLS = 8.0


@dataclass(frozen=True)
class Family:
    """One geometry of the benchmark."""

    name: str
    width: int
    height: int
    #: ``known``: the trackers are told the obstacles (BT-OPP's prior); ``unknown``: they sense.
    area: str
    density: float
    min_size: int
    max_size: int
    trackers: int
    speed_ratio: float
    #: ``spread``: trackers anywhere; ``corner``: all in the South-West corner, the target in
    #: the North-East half, so it has the room to run.
    starts: str = "spread"


FAMILIES: tuple[Family, ...] = (
    Family("open-2", 24, 24, "open", 0.0, 1, 1, 2, 1.2, "corner"),
    Family("sparse-2", 36, 36, "known", 0.08, 2, 4, 2, 1.2, "corner"),
    Family("sparse-3", 28, 28, "known", 0.08, 2, 4, 3, 1.2),
    Family("dense-4", 28, 28, "unknown", 0.2, 1, 3, 4, 1.2),
    Family("blocks-5", 32, 32, "known", 0.25, 3, 6, 5, 1.5, "corner"),
    # Beyond the goal's setting: equal speed, where only cooperation can corner the target.
    Family("open-3-a1", 24, 24, "open", 0.0, 1, 1, 3, 1.0),
    Family("sparse-3-a1", 28, 28, "known", 0.08, 2, 4, 3, 1.0),
)


#: The goal's setting: a >= this (and >= 2 trackers, as every family has).
def family_mission(family: Family, seed: int) -> Mission:
    """The family's mission for ``seed`` (the paper strategy's settings; see ``with_strategy``).

    Starts are redrawn until the target can reach every tracker on the true map, so no target
    is walled in.
    """
    rng = random.Random(f"{family.name}/{seed}")
    for attempt in range(100):
        mission = _draw(family, seed, rng, attempt)
        grid = build_maps(mission).truth_grid()
        target = (mission.target.start[0], mission.target.start[1])
        if all(connected(grid, target, (s[0], s[1])) for s in mission.pursuers.starts):
            return mission
    raise RuntimeError(f"{family.name} seed {seed}: no connected start in 100 draws")


def _draw(family: Family, seed: int, rng: random.Random, attempt: int) -> Mission:
    w, h = family.width, family.height
    corner = family.starts == "corner"
    target = [rng.randrange(w), rng.randrange(h)]
    while corner and target[0] + target[1] < w:
        target = [rng.randrange(w), rng.randrange(h)]
    box = (w // 4, h // 4) if corner else (w, h)
    starts: list[list[int]] = []
    while len(starts) < family.trackers:
        cell = [rng.randrange(box[0]), rng.randrange(box[1])]
        far = math.dist(cell, target) >= MIN_START_CELLS
        if far and all(math.dist(cell, s) >= 2.0 for s in starts):
            starts.append(cell)
    area: dict[str, Any] = {"kind": family.area, "x": [0, w]}
    if family.density > 0:
        area["generator"] = {
            "kind": "rectangles",
            "density": family.density,
            "min_size": family.min_size,
            "max_size": family.max_size,
            "seed": seed * 100 + attempt,
        }
    data: dict[str, Any] = {
        "mission": {"name": f"evasive-{family.name}-{seed}", "seed": seed, "max_steps": MAX_STEPS},
        "map": {"width": w, "height": h, "areas": [area]},
        "target": {"start": target, "route": {"kind": "evasive"}},
        "pursuers": {
            "count": family.trackers,
            "starts": starts,
            "speed_ratio": family.speed_ratio,
        },
    }
    return parse_mission_dict(data, source=f"{family.name} seed {seed}")
