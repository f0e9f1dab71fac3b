"""The vehicle's local frame against the map frame: the offset both ways, and when to refuse."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.core.geometry import GlobalPosition, GridFrame, LocalNED
from companion.core.local_frame import (
    MAP_FRAME,
    FrameEvidence,
    FrameProblem,
    LocalFrame,
    frame_from_home,
    frame_from_origin,
    resolve_frame,
)
from companion.core.mission import ConfigError
from companion.core.mission_loader import parse_mission
from tests.core.mission_texts import MINIMAL

FRAME = GridFrame(cell_m=5.0, width=60, height=30, origin=GlobalPosition(47.3977, 8.5456, 488.0))
START = (2, 10)
#: the start cell's centre in the map frame: (2.5, 10.5) cells
START_NED = LocalNED(52.5, 12.5, 0.0)

NOWHERE = LocalNED(0.0, 0.0, 0.0)
metres = st.floats(min_value=-2000.0, max_value=2000.0, allow_nan=False)


@given(metres, metres, metres, metres, st.floats(-100.0, 0.0))
def test_to_vehicle_undoes_to_map(on: float, oe: float, n: float, e: float, d: float) -> None:
    frame = LocalFrame(on, oe, "GPS_GLOBAL_ORIGIN")
    local = LocalNED(n, e, d)
    back = frame.to_vehicle(frame.to_map(local))
    assert math.isclose(back.north_m, n, abs_tol=1e-6)
    assert math.isclose(back.east_m, e, abs_tol=1e-6)
    assert back.down_m == d  # altitudes stay relative to the vehicle's own origin


@given(metres, metres)
def test_an_origin_reported_globally_gives_its_map_offset(north_m: float, east_m: float) -> None:
    origin = FRAME.ned_to_global(LocalNED(north_m, east_m, 0.0))
    frame = frame_from_origin(FRAME, origin)
    assert math.isclose(frame.north_m, north_m, abs_tol=1e-6)
    assert math.isclose(frame.east_m, east_m, abs_tol=1e-6)


@given(metres, metres, metres, metres)
def test_home_global_minus_home_local_is_the_offset(
    on: float, oe: float, hn: float, he: float
) -> None:
    truth = LocalFrame(on, oe)
    home_local = LocalNED(hn, he, 0.0)
    home = FRAME.ned_to_global(truth.to_map(home_local))
    frame = frame_from_home(FRAME, home, home_local)
    assert math.isclose(frame.north_m, on, abs_tol=1e-6)
    assert math.isclose(frame.east_m, oe, abs_tol=1e-6)


def _vehicle(
    origin_ned: LocalNED,
    at: LocalNED = START_NED,
    *,
    origin: bool = True,
    home: bool = True,
    gps_error: LocalNED = NOWHERE,
    home_shift: LocalNED = NOWHERE,
) -> FrameEvidence:
    """What a vehicle whose local origin is at ``origin_ned`` (map frame) reports from ``at``."""
    truth = LocalFrame(origin_ned.north_m, origin_ned.east_m)
    home_map = LocalNED(at.north_m + home_shift.north_m, at.east_m + home_shift.east_m, 0.0)
    fix = LocalNED(at.north_m + gps_error.north_m, at.east_m + gps_error.east_m, at.down_m)
    return FrameEvidence(
        origin=FRAME.ned_to_global(origin_ned) if origin else None,
        home=FRAME.ned_to_global(at) if home else None,
        home_local=truth.to_vehicle(home_map) if home else None,
        position_local=truth.to_vehicle(at),
        position_global=FRAME.ned_to_global(fix),
    )


AT_HOME = LocalNED(52.5, 12.5, 0.0)
MOVED_20M = LocalNED(20.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("evidence", "expected"),
    [
        pytest.param(_vehicle(AT_HOME), (52.5, 12.5, "GPS_GLOBAL_ORIGIN"), id="origin-at-home"),
        pytest.param(_vehicle(MOVED_20M), (20.0, 0.0, "GPS_GLOBAL_ORIGIN"), id="origin-moved-20m"),
        pytest.param(_vehicle(LocalNED(0, 0, 0)), (0.0, 0.0, "GPS_GLOBAL_ORIGIN"), id="map-corner"),
        pytest.param(
            _vehicle(MOVED_20M, origin=False), (20.0, 0.0, "HOME_POSITION"), id="home-only"
        ),
        pytest.param(
            _vehicle(AT_HOME, gps_error=LocalNED(3.0, -2.0, 0.0)),
            (52.5, 12.5, "GPS_GLOBAL_ORIGIN"),
            id="gps-within-tolerance",
        ),
    ],
)
def test_a_consistent_vehicle_at_its_start_gives_its_frame(
    evidence: FrameEvidence, expected: tuple[float, float, str]
) -> None:
    verdict = resolve_frame(FRAME, evidence, START, start_tolerance_m=10.0)
    assert isinstance(verdict, LocalFrame), verdict
    assert (round(verdict.north_m, 3), round(verdict.east_m, 3), verdict.source) == expected


@pytest.mark.parametrize(
    ("evidence", "kind", "words"),
    [
        pytest.param(
            _vehicle(AT_HOME, origin=False, home=False),
            "origin_unknown",
            "no GPS_GLOBAL_ORIGIN or HOME_POSITION",
            id="no-origin-no-home",
        ),
        pytest.param(
            FrameEvidence(origin=FRAME.origin), "origin_unknown", "no LOCAL_POSITION_NED",
            id="no-local-position",
        ),
        pytest.param(
            _vehicle(AT_HOME, home_shift=LocalNED(0.0, 12.0, 0.0)),
            "inconsistent",
            "GPS_GLOBAL_ORIGIN and HOME_POSITION place the local origin 12.0 m apart",
            id="origin-vs-home",
        ),
        pytest.param(
            _vehicle(AT_HOME, gps_error=LocalNED(20.0, 0.0, 0.0)),
            "inconsistent",
            "LOCAL_POSITION_NED and GLOBAL_POSITION_INT disagree by 20.0 m",
            id="local-vs-global",
        ),
        pytest.param(
            _vehicle(AT_HOME, at=LocalNED(52.5, 37.5, 0.0)),
            "not_at_start",
            "25.0 m from its start cell [2, 10] (at cell [7.5, 10.5]; tolerance 10 m)",
            id="five-cells-east",
        ),
    ],
)  # fmt: skip
def test_refusals_say_why(evidence: FrameEvidence, kind: str, words: str) -> None:
    verdict = resolve_frame(FRAME, evidence, START, start_tolerance_m=10.0)
    assert isinstance(verdict, FrameProblem)
    assert verdict.kind == kind
    assert words in verdict.detail


def test_the_tolerance_is_the_missions() -> None:
    evidence = _vehicle(AT_HOME, at=LocalNED(52.5, 27.5, 0.0))  # 15 m east of the start
    assert isinstance(resolve_frame(FRAME, evidence, START, 10.0), FrameProblem)
    assert isinstance(resolve_frame(FRAME, evidence, START, 20.0), LocalFrame)


def test_the_map_frame_is_the_identity() -> None:
    ned = LocalNED(1.0, 2.0, -3.0)
    assert MAP_FRAME.to_map(ned) == ned == MAP_FRAME.to_vehicle(ned)


@pytest.mark.parametrize(
    "value",
    [pytest.param("0.0", id="zero"), pytest.param("-5.0", id="negative"),
     pytest.param("1e9", id="huge"), pytest.param('"10"', id="string"), pytest.param("nan", id="nan")],
)  # fmt: skip
def test_the_start_tolerance_is_validated_like_every_key(value: str) -> None:
    text = MINIMAL.replace("starts = [[0, 5]]", f"starts = [[0, 5]]\nstart_tolerance_m = {value}")
    with pytest.raises(ConfigError) as info:
        parse_mission(text, source="m.toml")
    assert (info.value.source, info.value.key) == ("m.toml", "pursuers.start_tolerance_m")


def test_the_start_tolerance_defaults_to_ten_metres() -> None:
    assert parse_mission(MINIMAL).pursuers.start_tolerance_m == 10.0
