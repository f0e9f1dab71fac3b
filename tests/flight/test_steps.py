"""Steps on the autopilot's clock."""

from __future__ import annotations

import pytest

from companion.flight.steps import StepClock


@pytest.mark.parametrize(
    ("time_ms", "step"),
    [
        pytest.param(10_000, 0, id="start"),
        pytest.param(10_999, 0, id="just-before-1"),
        pytest.param(11_000, 1, id="on-boundary"),
        pytest.param(15_500, 5, id="mid-step"),
    ],
)
def test_steps_count_ticks_of_autopilot_time(time_ms: int, step: int) -> None:
    assert StepClock(1.0, 10_000).step_at(time_ms) == step


def test_a_clock_that_jumps_back_holds_the_step() -> None:
    clock = StepClock(0.5, 0)
    assert clock.step_at(2_600) == 5
    assert clock.step_at(100) == 5
    assert clock.step_at(3_000) == 6


def test_boundaries_follow_the_tick() -> None:
    assert StepClock(0.25, 1_000).boundary_ms(4) == 2_000


def test_a_bad_tick_is_refused() -> None:
    with pytest.raises(ValueError, match="tick_s"):
        StepClock(0.0, 0)


def test_a_late_starter_joins_the_fleets_clock_and_never_goes_back() -> None:
    clock = StepClock(1.0, 20_000)
    assert clock.step_at(20_500) == 0
    assert clock.chase_s(20_500) == 0.5
    assert clock.join(9.7, 20_500)  # the fleet has been chasing for 9.7 s: 0.3 s to step 10
    assert clock.chase_s(20_500) == pytest.approx(9.7)
    assert clock.step_at(20_500) == 9
    assert clock.step_at(20_800) == 10
    assert not clock.join(3.0, 21_600)  # a fleet behind us never pulls us back
    assert clock.step_at(21_700) == 10
