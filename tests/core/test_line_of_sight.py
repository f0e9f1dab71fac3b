"""Line of sight and path shortcuts."""

from __future__ import annotations

import numpy as np
import pytest

from companion.core.grid import Grid
from companion.core.line_of_sight import segment_clear, shortcut


@pytest.mark.parametrize(
    ("a", "b", "clear"),
    [
        pytest.param((0.5, 0.5), (9.5, 0.5), True, id="open-row"),
        pytest.param((0.5, 0.5), (9.5, 9.5), False, id="through-the-block"),
        pytest.param((0.5, 5.5), (2.5, 5.5), True, id="stops-short"),
        pytest.param((4.5, 3.5), (5.5, 3.5), False, id="ends-inside"),
        pytest.param((3.0, 3.0), (3.0, 9.0), False, id="along-the-edge-grazes"),
        pytest.param((2.5, 2.5), (2.5, -0.5), False, id="leaves-the-map"),
    ],
)
def test_segment_clear(a: tuple[float, float], b: tuple[float, float], clear: bool) -> None:
    grid = Grid(10, 10, [(x, y) for x in range(3, 6) for y in range(3, 6)])
    assert segment_clear(grid, a, b) is clear
    assert segment_clear(grid, b, a) is clear


def _brute_clear(grid: Grid, a: tuple[float, float], b: tuple[float, float]) -> bool:
    # Dense sampling can only miss a touch, never invent one: it must agree when it says blocked.
    for t in np.linspace(0.0, 1.0, 4001):
        x = a[0] + t * (b[0] - a[0])
        y = a[1] + t * (b[1] - a[1])
        if grid.is_blocked((int(np.floor(x)), int(np.floor(y)))):
            return False
    return True


@pytest.mark.parametrize("seed", range(20), ids=lambda s: f"seed{s}")
def test_segment_clear_is_conservative(seed: int) -> None:
    rng = np.random.default_rng(seed)
    grid = Grid.from_array(rng.random((12, 12)) < 0.2)
    for _ in range(50):
        a = tuple(rng.uniform(0, 12, 2))
        b = tuple(rng.uniform(0, 12, 2))
        if segment_clear(grid, a, b):  # type: ignore[arg-type]
            assert _brute_clear(grid, a, b)  # type: ignore[arg-type]


def test_shortcut_flies_an_open_staircase_as_one_line() -> None:
    grid = Grid(20, 20)
    path = [(i, i // 2) for i in range(11)]
    assert shortcut(grid, (0.5, 0.5), path) == [(10.5, 5.5)]


def test_shortcut_keeps_the_corner_around_an_obstacle() -> None:
    grid = Grid(10, 10, [(x, y) for x in range(2, 8) for y in range(0, 6)])
    path = [(1, 0), (1, 1), (1, 2), (1, 3), (1, 4), (1, 5), (1, 6), (2, 6), (3, 6), (8, 6)]
    points = shortcut(grid, (1.5, 0.5), path)
    here = (1.5, 0.5)
    for p in points:
        assert segment_clear(grid, here, p)
        here = p
    assert points[-1] == (8.5, 6.5)
    assert len(points) < len(path) - 1
