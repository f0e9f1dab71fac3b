"""The benchmark missions of tools/eval_strategies.py: generated, seeded, by family.

A family is a function ``(quick) -> Iterator[BenchMission]``; ``FAMILIES`` lists them by name,
so a new kind of target (e.g. an evasive one) is one more entry. Every mission is the paper's
base mission (``mission_configs/three_areas.toml``) with its map, target and trackers replaced,
and its variations (tracker count 1-8, speed ratio a from 1.0 to 2.0, map seed) drawn from
``random.Random`` seeded by the family and the mission's index: the same set every time.

* ``flanking``: trackers start ahead of the target, north and south of its straight route.
* ``head_on``: trackers start ahead of the target, on its route, facing it.
* ``wide_weave``: the target weaves across the whole map height through three areas.
* ``dense_small``: many small obstacles; the target crosses them on a planned route.
* ``big_short``: big blocks and a short sensor (3 cells).
* ``sparse``: few obstacles, up to eight trackers.
* ``open_waypoints``: an open map and a scripted zig-zag of straight legs (``waypoints``).
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
BASE_MISSION = ROOT / "mission_configs" / "three_areas.toml"
SPEED_RATIOS = (1.0, 1.25, 1.5, 1.75, 2.0)
#: Missions per family (full set); --quick uses the tiny set instead.
PER_FAMILY = 5
WIDTH, HEIGHT = 90, 50


@dataclass(frozen=True)
class BenchMission:
    """One benchmark mission: a name, its family and the overrides of the base mission."""

    name: str
    family: str
    sections: dict[str, dict[str, Any]] = field(hash=False)

    def build(self) -> Any:
        """The validated mission (``companion.core.mission.Mission``)."""
        from companion.core.mission_loader import load_mission

        base = load_mission(BASE_MISSION)
        return base.with_overrides(**self.sections)


def _areas(layout: str, density: float, sizes: tuple[int, int]) -> list[dict[str, Any]]:
    gen = {"kind": "rectangles", "density": density, "min_size": sizes[0], "max_size": sizes[1]}
    if layout == "open":
        return [{"kind": "open", "x": (0, WIDTH)}]
    if layout == "ahead":  # a wide open area where the chase starts, obstacles at the end
        return [
            {"kind": "open", "x": (0, 55)},
            {"kind": "known", "x": (55, WIDTH), "generator": gen},
        ]
    return [
        {"kind": "open", "x": (0, 30)},
        {"kind": "known", "x": (30, 60), "generator": gen},
        {"kind": "unknown", "x": (60, WIDTH), "generator": gen},
    ]


def _mission(
    name: str,
    family: str,
    rng: random.Random,
    *,
    layout: str,
    target_start: tuple[int, int],
    starts: list[tuple[int, int]],
    waypoints: tuple[tuple[int, int], ...] = (),
    route_kind: str = "planned",
    density: float = 0.2,
    sizes: tuple[int, int] = (2, 6),
    sensor_range: float = 6.0,
    speed_ratio: float | None = None,
    max_steps: int = 300,
) -> BenchMission:
    route: dict[str, Any] = {"kind": route_kind, "waypoints": waypoints}
    route["exit_y"] = target_start[1] if route_kind == "planned" else None
    n = len(starts)
    sections: dict[str, dict[str, Any]] = {
        "mission": {"name": name, "seed": rng.randrange(1, 10_000), "max_steps": max_steps},
        "map": {
            "width": WIDTH,
            "height": HEIGHT,
            "areas": _areas(layout, density, sizes),
        },
        "target": {"start": target_start, "route": route},
        "pursuers": {
            "count": n,
            "sysids": tuple(range(2, 2 + n)),
            "starts": tuple(starts),
            "speed_ratio": speed_ratio if speed_ratio is not None else rng.choice(SPEED_RATIOS),
            "sensor_range_cells": sensor_range,
            "acceleration_mps2": "unlimited",
        },
    }
    return BenchMission(name, family, sections)


def _column(n: int, x: int, y: int, spacing: int = 4) -> list[tuple[int, int]]:
    return [(x, max(1, min(HEIGHT - 2, y + round((i - (n - 1) / 2) * spacing)))) for i in range(n)]


def flanking(quick: bool) -> Iterator[BenchMission]:
    """Trackers ahead of the target, half north and half south of its straight route."""
    rng = random.Random("flanking")
    for i in range(PER_FAMILY):
        n = rng.choice((2, 2, 3, 4))
        y = rng.randrange(18, 32)
        ahead = rng.randrange(14, 26)
        offset = rng.randrange(8, 15)
        starts = [
            (4 + ahead + 3 * (j // 2), y + (offset + 3 * (j // 2)) * (1 if j % 2 == 0 else -1))
            for j in range(n)
        ]
        yield _mission(
            f"flanking-{i}",
            "flanking",
            rng,
            layout="ahead",
            target_start=(4, y),
            starts=starts,
            speed_ratio=rng.choice((1.0, 1.0, 1.25, 1.5)),
        )


def head_on(quick: bool) -> Iterator[BenchMission]:
    """Trackers ahead of the target on its route, coming towards it."""
    rng = random.Random("head_on")
    for i in range(PER_FAMILY):
        n = rng.choice((1, 2, 3))
        y = rng.randrange(15, 35)
        yield _mission(
            f"head_on-{i}",
            "head_on",
            rng,
            layout="ahead",
            target_start=(4, y),
            starts=_column(n, rng.randrange(35, 52), y + rng.randrange(-3, 4)),
        )


def _weave_points(rng: random.Random, legs: int, x0: int) -> tuple[tuple[int, int], ...]:
    xs = sorted(rng.sample(range(x0 + 8, WIDTH - 6), legs))
    return tuple(
        (x, 4 + rng.randrange(3) if j % 2 else HEIGHT - 5 - rng.randrange(3))
        for j, x in enumerate(xs)
    )


def wide_weave(quick: bool) -> Iterator[BenchMission]:
    """The target weaves from edge to edge; the trackers start behind it."""
    rng = random.Random("wide_weave")
    for i in range(PER_FAMILY):
        n = rng.choice((1, 2, 3, 5))
        y = rng.randrange(15, 35)
        yield _mission(
            f"wide_weave-{i}",
            "wide_weave",
            rng,
            layout="three",
            target_start=(12, y),
            starts=_column(n, 2, y),
            waypoints=_weave_points(rng, 3, 12),
            density=0.15,
        )


def dense_small(quick: bool) -> Iterator[BenchMission]:
    """Many small obstacles (1-2 cells) filling a third of the known and unknown areas."""
    rng = random.Random("dense_small")
    for i in range(PER_FAMILY):
        n = rng.choice((1, 2, 3, 4))
        y = rng.randrange(15, 35)
        yield _mission(
            f"dense_small-{i}",
            "dense_small",
            rng,
            layout="three",
            target_start=(rng.randrange(10, 20), y),
            starts=_column(n, 2, y),
            density=0.3,
            sizes=(1, 2),
        )


def big_short(quick: bool) -> Iterator[BenchMission]:
    """Big blocks (6-12 cells) and a short sensor (3 cells)."""
    rng = random.Random("big_short")
    for i in range(PER_FAMILY):
        n = rng.choice((1, 2, 3))
        y = rng.randrange(15, 35)
        yield _mission(
            f"big_short-{i}",
            "big_short",
            rng,
            layout="three",
            target_start=(rng.randrange(10, 20), y),
            starts=_column(n, 2, y),
            waypoints=_weave_points(rng, 1, 30),
            density=0.25,
            sizes=(6, 12),
            sensor_range=3.0,
        )


def sparse(quick: bool) -> Iterator[BenchMission]:
    """Few obstacles and many trackers (up to eight)."""
    rng = random.Random("sparse")
    for i in range(PER_FAMILY):
        n = rng.choice((3, 5, 6, 8))
        y = rng.randrange(18, 32)
        yield _mission(
            f"sparse-{i}",
            "sparse",
            rng,
            layout="three",
            target_start=(rng.randrange(10, 20), y),
            starts=_column(n, 2, y, spacing=3),
            waypoints=_weave_points(rng, 2, 20),
            density=0.05,
            sizes=(2, 4),
        )


def open_waypoints(quick: bool) -> Iterator[BenchMission]:
    """An open map and a scripted route of straight legs (route kind ``waypoints``)."""
    rng = random.Random("open_waypoints")
    for i in range(PER_FAMILY):
        n = rng.choice((1, 2, 4, 8))
        y = rng.randrange(15, 35)
        legs = _weave_points(rng, 4, 10)
        yield _mission(
            f"open_waypoints-{i}",
            "open_waypoints",
            rng,
            layout="open",
            target_start=(10, y),
            starts=_column(n, 2, y, spacing=3),
            waypoints=(*legs, (WIDTH - 1, legs[-1][1])),
            route_kind="waypoints",
        )


def tiny(quick: bool) -> Iterator[BenchMission]:
    """Three small, short missions for the tool's own test (--quick)."""
    rng = random.Random("tiny")
    shapes = (
        ("tiny-flanking", (2, 10), [(12, 16), (12, 4)], 1.25),
        ("tiny-behind", (8, 10), [(2, 9), (2, 11)], 1.5),
        ("tiny-solo", (6, 10), [(2, 10)], 2.0),
    )
    for name, target, starts, a in shapes:
        mission = _mission(
            name,
            "tiny",
            rng,
            layout="open",
            target_start=target,
            starts=starts,
            speed_ratio=a,
            max_steps=60,
        )
        mission.sections["map"].update(
            {"width": 30, "height": 20, "areas": [{"kind": "open", "x": (0, 30)}]}
        )
        yield mission


#: Every family of the full benchmark by name.
FAMILIES: dict[str, Callable[[bool], Iterator[BenchMission]]] = {
    "flanking": flanking,
    "head_on": head_on,
    "wide_weave": wide_weave,
    "dense_small": dense_small,
    "big_short": big_short,
    "sparse": sparse,
    "open_waypoints": open_waypoints,
}


def benchmark_missions(quick: bool, families: tuple[str, ...] | None = None) -> list[BenchMission]:
    """The benchmark set: every family's missions, or with ``quick`` the three tiny ones.

    A mission whose generated map blocks a start or a waypoint is skipped (the set stays the
    same from run to run, because the generation is seeded).
    """
    from companion.core.mission import ConfigError
    from sitl_mock.world import World

    if quick:
        return list(tiny(True))
    out: list[BenchMission] = []
    for name, family in FAMILIES.items():
        if families is not None and name not in families:
            continue
        for mission in family(quick):
            try:
                World(mission.build())
            except ConfigError:
                continue
            out.append(mission)
    return out
