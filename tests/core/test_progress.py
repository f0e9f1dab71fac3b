"""companion.core.progress: a tracker's progress line folded from its traffic-log records."""

from __future__ import annotations

from typing import Any

import pytest

from companion.core.progress import STALE_S, TrackerProgress

TOPIC = "uavtrack/m/uav/2/"


def _out_state(
    t: float, step: int, role: str = "main", x: float = 3.0, y: float = 4.0
) -> dict[str, Any]:
    payload = {"position_cells": [x, y], "role": role, "planner": "iara", "step": step}
    return {"wall_t": t, "dir": "out", "topic": TOPIC + "state", "drop": None, "payload": payload}


def _in(t: float, leaf: str, payload: dict[str, Any], drop: str | None = None) -> dict[str, Any]:
    return {
        "wall_t": t,
        "dir": "in",
        "topic": "uavtrack/m/uav/3/" + leaf,
        "drop": drop,
        "payload": payload,
    }


def test_the_line_shows_the_newest_state_and_the_distance_to_the_heard_target() -> None:
    p = TrackerProgress(2)
    assert p.plain_line(0.0) == "uav 2 step - role - planner - dist - link - broker -"
    p.absorb(_out_state(10.0, 4, role="solo"))
    p.absorb(_out_state(11.0, 5))
    p.absorb(_in(11.5, "target", {"cell": [6, 8]}))
    # own (3, 4) to the sighting's centre (6.5, 8.5): 5.7 cells
    assert p.plain_line(12.0) == "uav 2 step 5 role main planner iara dist 5.7 link ok broker ok"
    p.truth_distance_cells = 2.25
    assert p.columns(12.0)[4] == "2.2"


@pytest.mark.parametrize(
    ("now", "link", "broker"),
    [
        pytest.param(10.0 + STALE_S, "ok", "ok", id="fresh"),
        pytest.param(10.0 + STALE_S + 2, "silent 5s", "quiet 5s", id="stale"),
    ],
)
def test_link_and_broker_go_stale_after_a_silence(now: float, link: str, broker: str) -> None:
    p = TrackerProgress(2)
    p.absorb(_out_state(10.0, 1))
    p.absorb(_in(10.0, "state", {"role": "x"}))
    assert (p.link(now), p.broker(now)) == (link, broker)


def test_offline_dropped_and_malformed_records_are_handled() -> None:
    p = TrackerProgress(2)
    p.absorb(_in(5.0, "state", {}, drop="bad_signature"))  # a dropped message: not delivery
    assert p.broker(5.0) == "-"
    for junk in ({}, {"wall_t": "x", "payload": {}}, {"wall_t": 1.0, "payload": [1]}):
        p.absorb(junk)
    p.absorb({**_out_state(6.0, 2), "payload": {"position_cells": [float("nan"), 1], "step": True}})
    assert p.step is None
    assert p.position_cells is None
    p.absorb(
        {"wall_t": 7.0, "dir": "out", "topic": TOPIC + "status", "payload": {"status": "offline"}}
    )
    assert p.broker(7.0) == "offline"
