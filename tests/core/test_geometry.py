"""Cell ↔ NED ↔ lat/lon conversions and cell centres."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.core.geometry import GlobalPosition, GridFrame, LocalNED, cell_centre

FRAME = GridFrame(
    cell_m=5.0, width=120, height=60, origin=GlobalPosition(47.397742, 8.545594, 488.0)
)


def test_cell_centre_follows_design_axes() -> None:
    ned = FRAME.cell_centre_ned((3, 7), altitude_m=20.0)
    assert ned == LocalNED(north_m=37.5, east_m=17.5, down_m=-20.0)
    assert FRAME.ned_to_cell(ned) == (3, 7)


@given(
    north=st.floats(-1000, 1000, allow_nan=False),
    east=st.floats(-1000, 1000, allow_nan=False),
    down=st.floats(-100, 0, allow_nan=False),
)
def test_global_round_trip(north: float, east: float, down: float) -> None:
    ned = LocalNED(north, east, down)
    back = FRAME.global_to_ned(FRAME.ned_to_global(ned))
    assert back.north_m == pytest.approx(north, abs=1e-6)
    assert back.east_m == pytest.approx(east, abs=1e-6)
    assert back.down_m == pytest.approx(down, abs=1e-6)


def test_one_kilometre_north_is_about_nine_thousandths_of_a_degree() -> None:
    pos = FRAME.ned_to_global(LocalNED(1000.0, 0.0, -20.0))
    assert pos.lat_deg - 47.397742 == pytest.approx(0.008983, rel=1e-3)
    assert pos.alt_m == pytest.approx(508.0)


@pytest.mark.parametrize(
    ("ned", "inside"),
    [
        pytest.param(LocalNED(1.0, 1.0, -20.0), True, id="inside"),
        pytest.param(LocalNED(-0.1, 1.0, -20.0), False, id="south-of-map"),
        pytest.param(LocalNED(1.0, 600.0, -20.0), False, id="east-edge-excluded"),
        pytest.param(LocalNED(math.nan, 1.0, -20.0), False, id="nan"),
        pytest.param(LocalNED(1.0, 1.0, math.inf), False, id="inf"),
    ],
)
def test_contains_ned(ned: LocalNED, inside: bool) -> None:
    assert FRAME.contains_ned(ned) is inside


@pytest.mark.parametrize(
    ("cell", "centre"),
    [
        pytest.param((0, 0), (0.5, 0.5), id="origin"),
        pytest.param((3, 7), (3.5, 7.5), id="inside"),
        pytest.param((-1, 2), (-0.5, 2.5), id="off-map"),
    ],
)
def test_cell_centre_is_half_a_cell_in(cell: tuple[int, int], centre: tuple[float, float]) -> None:
    assert cell_centre(cell) == centre
