"""Trajectory plots say what they show: legend entries only for what is drawn."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest

from sitl_mock.plot import add_metre_axes, draw_world


def _world(known: bool, hidden: bool, sensed: bool) -> dict[str, np.ndarray]:
    truth = np.zeros((4, 6), dtype=bool)
    known_mask = np.zeros_like(truth)
    sensed_mask = np.zeros_like(truth)
    if known:
        truth[0, 0] = known_mask[0, 0] = True
    if hidden:
        truth[2, 4] = truth[3, 4] = True
    if sensed:
        sensed_mask[2, 4] = True
    return {
        "truth": truth,
        "known": known_mask,
        "sensed": sensed_mask,
        "area_kinds": np.array(["open"] * 3 + ["unknown"] * 3),
    }


@pytest.mark.parametrize(
    ("layers", "prior_map", "labels"),
    [
        ((False, False, False), True, []),
        ((True, False, False), True, ["known obstacle"]),
        (
            (True, True, True),
            True,
            ["known obstacle", "sensed hidden obstacle", "hidden obstacle (never sensed)"],
        ),
        ((False, True, False), True, ["hidden obstacle (never sensed)"]),
        ((True, False, False), False, ["hidden obstacle (never sensed)"]),
    ],
    ids=["empty-map", "known-only", "all-three", "hidden-only", "opp-has-no-prior-map"],
)
def test_the_legend_lists_only_what_is_drawn(
    layers: tuple[bool, bool, bool], prior_map: bool, labels: list[str]
) -> None:
    fig, ax = plt.subplots()
    try:
        entries = draw_world(ax, _world(*layers), prior_map=prior_map)
        assert [e.get_label() for e in entries] == labels
        assert len(ax.images) == len(labels)
    finally:
        plt.close(fig)


def test_metre_axes_scale_cells_by_the_cell_size() -> None:
    fig, ax = plt.subplots()
    try:
        ax.set_xlim(0, 10)
        add_metre_axes(ax, 5.0)
        fig.canvas.draw()
        top = ax.child_axes[0]
        assert top.get_xlim() == pytest.approx((0.0, 50.0))
        assert top.get_xlabel() == "x (m, East)"
    finally:
        plt.close(fig)
