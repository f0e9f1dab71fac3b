"""The known-free record (prior map, own sensing, belief overrides) and its corridor test."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from companion.core.geometry import Point
from companion.core.grid import Cell, Grid
from companion.core.known_free import KnownFree


def test_the_prior_map_is_known_free_and_nothing_else() -> None:
    grid = Grid(4, 3)
    prior = np.zeros((3, 4), dtype=bool)
    prior[:, :2] = True  # columns 0 and 1 (indexed [y, x])
    known = KnownFree(grid, prior)
    assert known.is_known_free((1, 2))
    assert not known.is_known_free((2, 0))
    assert (known.to_array() == prior).all()


def test_without_a_map_no_cell_is_known_free() -> None:
    assert not KnownFree(Grid(4, 3)).to_array().any()


def test_a_prior_of_the_wrong_shape_is_refused() -> None:
    with pytest.raises(ValueError, match=r"expected \(height, width\) = \(3, 4\)"):
        KnownFree(Grid(4, 3), np.ones((4, 3), dtype=bool))


def test_seen_free_cells_join_and_blocked_ones_leave() -> None:
    known = KnownFree(Grid(4, 3))
    known.mark_seen_free([(0, 0), (3, 2), (-1, 0), (4, 2)])  # two off the map: ignored
    assert known.is_known_free((0, 0))
    assert known.is_known_free((3, 2))
    assert not known.is_known_free((-1, 0))
    known.forget([(0, 0), (9, 9)])
    assert not known.is_known_free((0, 0))
    assert int(known.to_array().sum()) == 1


def test_a_cell_blocked_in_the_belief_is_not_known_free() -> None:
    grid = Grid(4, 3)
    known = KnownFree(grid, np.ones((3, 4), dtype=bool))
    grid.set_blocked([(2, 1)])
    assert not known.is_known_free((2, 1))
    assert not known.to_array()[1, 2]
    assert not known.corridor_clear((0.5, 1.5), (3.5, 1.5), 0.0)
    grid.set_blocked([(2, 1)], blocked=False)
    assert known.is_known_free((2, 1))


# Known free: all of a 10x10 map but the cells in UNSEEN.
UNSEEN: list[Cell] = [(4, 4), (5, 4), (4, 5), (5, 5), (8, 0)]


@pytest.mark.parametrize(
    ("a", "b", "clearance", "clear"),
    [
        pytest.param((0.5, 0.5), (9.5, 0.5), 0.0, False, id="row-through-an-unseen-cell"),
        pytest.param((0.5, 1.5), (9.5, 1.5), 0.0, True, id="row-beside-it"),
        pytest.param((0.5, 1.5), (9.5, 1.5), 0.49, True, id="row-outside-the-clearance"),
        pytest.param((0.5, 1.5), (9.5, 1.5), 0.5, False, id="row-at-the-clearance"),
        pytest.param((0.5, 0.5), (9.5, 9.5), 0.0, False, id="diagonal-through-the-block"),
        pytest.param((4.0, 0.5), (4.0, 3.5), 0.0, True, id="stops-short-of-a-face"),
        pytest.param((4.0, 0.5), (4.0, 4.0), 0.0, False, id="ends-on-a-face"),
        pytest.param((3.0, 3.0), (3.0, 9.0), 0.0, True, id="along-a-grid-line-beside-it"),
        pytest.param((4.0, 3.0), (4.0, 9.0), 0.0, False, id="along-its-edge-grazes"),
        pytest.param((4.0, 8.0), (8.0, 4.0), 0.0, False, id="anti-diagonal-through-a-corner"),
        pytest.param((4.0, 8.1), (8.1, 4.0), 0.05, True, id="anti-diagonal-past-the-corner"),
        pytest.param((4.0, 8.1), (8.1, 4.0), 0.08, False, id="anti-diagonal-within-0.0707"),
        pytest.param((2.5, 2.5), (2.5, -0.5), 0.0, False, id="leaves-the-map"),
        pytest.param((0.2, 0.2), (0.2, 0.8), 0.25, False, id="clearance-off-the-map"),
        pytest.param((6.5, 6.5), (6.5, 6.5), 0.0, True, id="a-point"),
    ],
)
def test_corridor_clear(a: Point, b: Point, clearance: float, clear: bool) -> None:
    grid = Grid(10, 10)
    known = KnownFree(grid, np.ones((10, 10), dtype=bool))
    known.forget(UNSEEN)
    assert known.corridor_clear(a, b, clearance) is clear
    assert known.corridor_clear(b, a, clearance) is clear


def _sampled_distance(a: Point, b: Point, cells: NDArray[np.float64], samples: int = 801) -> float:
    """Distance from the segment's sample points to the nearest of the cells' squares (rows of
    ``cells`` are their lower-left corners): never below the true distance, and at most half a
    sample spacing above it."""
    t = np.linspace(0.0, 1.0, samples)[:, np.newaxis]
    x = a[0] + t * (b[0] - a[0])
    y = a[1] + t * (b[1] - a[1])
    ex = np.maximum(np.maximum(cells[:, 0] - x, x - cells[:, 0] - 1), 0.0)
    ey = np.maximum(np.maximum(cells[:, 1] - y, y - cells[:, 1] - 1), 0.0)
    return float(np.hypot(ex, ey).min())


def _unknown_cells(free: NDArray[np.bool_]) -> NDArray[np.float64]:
    height, width = free.shape
    cells = [(int(x), int(y)) for y, x in zip(*np.nonzero(~free), strict=True)]
    ring = [(x, -1) for x in range(-1, width + 1)] + [(x, height) for x in range(-1, width + 1)]
    ring += [(-1, y) for y in range(height)] + [(width, y) for y in range(height)]
    return np.array(cells + ring, dtype=float)  # off the map is never known free


@pytest.mark.parametrize("seed", range(12), ids=lambda s: f"seed{s}")
def test_corridor_clear_is_exact_for_the_round_corridor(seed: int) -> None:
    rng = np.random.default_rng(seed)
    free = rng.random((12, 12)) > 0.15
    known = KnownFree(Grid(12, 12), free)
    unknown = _unknown_cells(free)
    for _ in range(60):
        a = (float(rng.uniform(0, 12)), float(rng.uniform(0, 12)))
        b = (float(rng.uniform(0, 12)), float(rng.uniform(0, 12)))
        clearance = float(rng.choice([0.0, 0.1, 0.35]))
        nearest = _sampled_distance(a, b, unknown)
        spacing = float(np.hypot(b[0] - a[0], b[1] - a[1])) / 800
        if known.corridor_clear(a, b, clearance):
            assert nearest > clearance, (a, b, clearance)
        else:
            assert nearest <= clearance + spacing / 2 + 1e-9, (a, b, clearance)
