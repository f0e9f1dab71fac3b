"""The serve loop's schedule: a late loop catches up at most ``MAX_CATCH_UP_SIM_S`` of simulated
time in a burst, so a starved mock never flies the world on faster than the companions can follow
(the survivors of a kill lost the target behind bursts of up to two simulated seconds at 8x)."""

from __future__ import annotations

import pytest

from sitl_mock.serve import DEFAULT_RATE_HZ, MAX_CATCH_UP_SIM_S, next_deadline


def burst_sim_s(stall_wall_s: float, speed: float) -> float:
    """Simulated seconds run back to back (no sleep) after the loop was stalled this long."""
    period_s = 1.0 / (DEFAULT_RATE_HZ * speed)
    dt_sim_s = 1.0 / DEFAULT_RATE_HZ
    now = stall_wall_s  # the loop wakes up this late for the deadline at 0
    deadline, burst = 0.0, 0.0
    while True:
        deadline, overran = next_deadline(deadline, now, period_s, MAX_CATCH_UP_SIM_S / speed)
        if overran or deadline > now:
            return burst
        burst += dt_sim_s


@pytest.mark.parametrize("speed", [1.0, 8.0, 20.0], ids=["1x", "8x", "20x"])
@pytest.mark.parametrize(
    "stall_wall_s", [0.01, 0.1, 0.25, 2.0], ids=["10ms", "100ms", "250ms", "2s"]
)
def test_a_stalled_loop_bursts_at_most_the_catch_up_bound(
    speed: float, stall_wall_s: float
) -> None:
    # the iteration due at the bound itself still runs
    assert burst_sim_s(stall_wall_s, speed) <= MAX_CATCH_UP_SIM_S + 1 / DEFAULT_RATE_HZ + 1e-9


@pytest.mark.parametrize("speed", [1.0, 8.0], ids=["1x", "8x"])
def test_a_loop_on_time_keeps_its_schedule(speed: float) -> None:
    period_s = 1.0 / (DEFAULT_RATE_HZ * speed)
    deadline, overran = next_deadline(0.0, period_s / 2, period_s, MAX_CATCH_UP_SIM_S / speed)
    assert (deadline, overran) == (period_s, False)


def test_a_short_lag_is_caught_up_rather_than_dropped() -> None:
    period_s = 1.0 / DEFAULT_RATE_HZ
    deadline, overran = next_deadline(0.0, 2 * period_s, period_s, MAX_CATCH_UP_SIM_S)
    assert (deadline, overran) == (period_s, False)
