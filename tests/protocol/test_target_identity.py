"""Which ADS-B report is the target: the mission's ICAO address, and its callsign if given."""

from __future__ import annotations

import pytest

from companion.core.geometry import LocalNED
from companion.protocol.sensing import TargetIdentity, TargetSighting


def _report(icao_address: int, callsign: str) -> TargetSighting:
    return TargetSighting(
        icao_address=icao_address,
        callsign=callsign,
        cell=(3, 4),
        position_cells=(3.5, 4.5),
        position_ned=LocalNED(22.5, 17.5, -20.0),
        velocity_ned=None,
        time_s=1.0,
    )


@pytest.mark.parametrize(
    ("identity", "icao_address", "callsign", "is_target"),
    [
        pytest.param(TargetIdentity(0xA1B2C3), 0xA1B2C3, "ANY", True, id="address"),
        pytest.param(TargetIdentity(0xA1B2C3), 0xA1B2C4, "TARGET", False, id="other-address"),
        pytest.param(TargetIdentity(0xA1B2C3, "TGT1"), 0xA1B2C3, "tgt1", True, id="callsign"),
        pytest.param(TargetIdentity(0xA1B2C3, "TGT1"), 0xA1B2C3, "TGT2", False, id="spoofed"),
        pytest.param(TargetIdentity(None), 0x123456, "", True, id="no-address-takes-any"),
    ],
)
def test_only_the_targets_transponder_is_the_target(
    identity: TargetIdentity, icao_address: int, callsign: str, is_target: bool
) -> None:
    assert identity.matches(_report(icao_address, callsign)) is is_target
