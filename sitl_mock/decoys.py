"""Other ADS-B traffic the mock puts in the air besides the target (``target.decoys``).

A real ADS-B receiver hears every equipped aircraft in range, not only the one being chased;
these decoys exercise the companion's filter on ``target.icao_address``. Half of them (the
even ones) shadow the target a few cells away on the same course, the hardest case: a
companion that takes any report for the target is pulled off by a few cells at every message.
The others cross the map on straight lines at various speeds and headings, coming back from the
other side when they leave it, as passing traffic does.

PURE and deterministic: the decoys are drawn from the mission's seed when the world is set up,
and where each one is follows from the target's truth and the world's time alone.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from companion.core.mission import Mission
from sitl_mock.truth import TargetTruth

#: The target's ADS-B identity when the mission gives none (a live companion refuses to fly
#: such a mission, a bench may still serve it).
DEFAULT_TARGET_ICAO = 0xA1B2C3
DEFAULT_TARGET_CALLSIGN = "TARGET"
#: A shadowing decoy stays this many cells from the target (range of its fixed offset).
SHADOW_OFFSET_CELLS = (3.0, 8.0)
#: A crossing decoy flies at this many times the target's speed (range).
CROSSING_SPEED_RATIO = (0.8, 2.5)
#: Crossing decoys wrap around a box this many cells larger than the map on every side.
WRAP_MARGIN_CELLS = 10.0


@dataclass(frozen=True, slots=True)
class AdsbReport:
    """One aircraft as its transponder reports it; position in cells, velocity in cells/step.

    Attributes:
        icao_address: the 24-bit address.
        callsign: up to 8 characters.
        x, y: position in cells (may be off the map).
        vx, vy: velocity in cells per step.
    """

    icao_address: int
    callsign: str
    x: float
    y: float
    vx: float
    vy: float


@dataclass(frozen=True, slots=True)
class _Decoy:
    icao_address: int
    callsign: str
    shadow: bool
    #: shadow: the offset from the target; crossing: the position at time 0
    x0: float
    y0: float
    #: crossing: the velocity, cells per step
    vx: float
    vy: float


def target_identity(mission: Mission) -> tuple[int, str]:
    """The ICAO address and callsign the mock's target transmits."""
    t = mission.target
    return (
        t.icao_address if t.icao_address is not None else DEFAULT_TARGET_ICAO,
        t.callsign if t.callsign is not None else DEFAULT_TARGET_CALLSIGN,
    )


class DecoyTraffic:
    """The decoys of one mission (none unless ``target.decoys`` is set)."""

    def __init__(self, mission: Mission) -> None:
        target_icao, _ = target_identity(mission)
        rng = random.Random(f"decoys/{mission.mission.seed}")
        width, height = mission.map.width, mission.map.height
        speed = mission.target.speed_cells_per_step
        self._box = (
            -WRAP_MARGIN_CELLS,
            -WRAP_MARGIN_CELLS,
            width + 2 * WRAP_MARGIN_CELLS,
            height + 2 * WRAP_MARGIN_CELLS,
        )
        self.decoys: list[_Decoy] = []
        used = {target_icao}
        for i in range(mission.target.decoys):
            icao = target_icao
            while icao in used or icao == 0:
                icao = rng.randrange(1, 2**24)
            used.add(icao)
            heading = rng.uniform(0.0, 2 * math.pi)
            if i % 2 == 0:
                r = rng.uniform(*SHADOW_OFFSET_CELLS)
                x0, y0, vx, vy = r * math.cos(heading), r * math.sin(heading), 0.0, 0.0
            else:
                v = speed * rng.uniform(*CROSSING_SPEED_RATIO)
                x0, y0 = rng.uniform(0, width), rng.uniform(0, height)
                vx, vy = v * math.cos(heading), v * math.sin(heading)
            self.decoys.append(_Decoy(icao, f"TFC{i:02d}", i % 2 == 0, x0, y0, vx, vy))

    def reports(self, target: TargetTruth, time_steps: float) -> list[AdsbReport]:
        """Where every decoy is at ``time_steps``."""
        out = []
        bx, by, bw, bh = self._box
        for d in self.decoys:
            if d.shadow:
                x, y = target.x + d.x0, target.y + d.y0
                vx, vy = target.vx_cells_per_step, target.vy_cells_per_step
            else:
                x = bx + (d.x0 - bx + d.vx * time_steps) % bw
                y = by + (d.y0 - by + d.vy * time_steps) % bh
                vx, vy = d.vx, d.vy
            out.append(AdsbReport(d.icao_address, d.callsign, x, y, vx, vy))
        return out
