"""The radio's smoothed round trip and the carrot's lead that makes up for it."""

from __future__ import annotations

import math

import pytest

from companion.core.link_delay import MAX_LEAD_S, MAX_ROUND_TRIP_S, RoundTrip, carrot_lead_s
from companion.core.pace import LOOKAHEAD_S


def test_the_first_sample_is_taken_as_it_is_and_later_ones_are_smoothed() -> None:
    rtt = RoundTrip()
    assert rtt.smoothed_s == 0.0
    rtt.add(0.2)
    assert rtt.smoothed_s == pytest.approx(0.2)
    rtt.add(0.6)  # one late reply moves it by an eighth of the difference
    assert rtt.smoothed_s == pytest.approx(0.25)
    assert rtt.samples == 2


@pytest.mark.parametrize(
    ("sample_s", "smoothed_s", "samples"),
    [
        pytest.param(-0.1, 0.0, 0, id="negative-ignored"),
        pytest.param(math.nan, 0.0, 0, id="nan-ignored"),
        pytest.param(math.inf, 0.0, 0, id="inf-ignored"),
        pytest.param(30.0, MAX_ROUND_TRIP_S, 1, id="huge-bounded"),
    ],
)
def test_bad_and_huge_samples_cannot_fling_the_estimate(
    sample_s: float, smoothed_s: float, samples: int
) -> None:
    rtt = RoundTrip()
    rtt.add(sample_s)
    assert rtt.smoothed_s == pytest.approx(smoothed_s)
    assert rtt.samples == samples


@pytest.mark.parametrize(
    ("age_s", "round_trip_s", "speed", "lead_s"),
    [
        pytest.param(None, 0.0, 1.0, LOOKAHEAD_S, id="perfect-link-unknown-age"),
        pytest.param(0.05, 0.0, 1.0, LOOKAHEAD_S, id="perfect-link-fresh-position"),
        pytest.param(0.05, 0.2, 1.0, LOOKAHEAD_S + 0.2, id="100ms-radio"),
        pytest.param(0.3, 0.2, 1.0, 0.5, id="old-position-and-radio"),
        pytest.param(0.01, 0.04, 5.0, LOOKAHEAD_S + 0.2, id="wall-times-scaled-by-speed"),
        pytest.param(0.0, 0.9, 1.0, MAX_LEAD_S, id="bounded"),
        pytest.param(-1.0, -1.0, 1.0, LOOKAHEAD_S, id="never-below-the-floor"),
    ],
)
def test_the_carrot_leads_by_the_positions_age_plus_the_round_trip(
    age_s: float | None, round_trip_s: float, speed: float, lead_s: float
) -> None:
    assert carrot_lead_s(LOOKAHEAD_S, age_s, round_trip_s, speed) == pytest.approx(lead_s)
