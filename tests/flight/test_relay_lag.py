"""A tracker whose step clock lags the catcher's flies on to the announced capture's step."""

from __future__ import annotations

import pytest

from companion.flight.fleet_steps import MAX_RELAY_STEPS
from companion.flight.tracking import TrackingLoop


class Announced:
    """The peer exchange after a peer's end-of-chase announcement."""

    def __init__(self, outcome: str, step: int | None) -> None:
        self.ended = (outcome, 4)
        self.ended_step = step


@pytest.mark.parametrize(
    ("outcome", "said", "own", "behind"),
    [
        pytest.param("caught", 30, 28, True, id="two-steps-ahead-fly-on"),
        pytest.param("caught", 28 + MAX_RELAY_STEPS, 28, True, id="at-the-limit"),
        pytest.param("caught", 29 + MAX_RELAY_STEPS, 28, False, id="too-far-ahead-to-believe"),
        pytest.param("caught", 28, 28, False, id="our-step-end-now"),
        pytest.param("caught", 26, 28, False, id="heard-late-end-now"),
        pytest.param("caught", None, 28, False, id="no-step-said"),
        pytest.param("escaped", 30, 28, False, id="not-a-capture"),
    ],
)
def test_a_capture_ahead_of_our_step_is_flown_on_to(
    outcome: str, said: int | None, own: int, behind: bool
) -> None:
    loop = TrackingLoop.__new__(TrackingLoop)
    loop.exchange = Announced(outcome, said)  # type: ignore[assignment]
    assert loop._behind_the_capture(own) is behind
