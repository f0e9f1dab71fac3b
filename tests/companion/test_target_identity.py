"""The command refuses to fly a mission that does not name its target's transponder."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from tests.companion.live import MISSIONS, companion_cmd

pytestmark = pytest.mark.integration


def test_a_mission_without_the_targets_icao_address_is_refused_in_one_line(
    tmp_path: Path,
) -> None:
    mission = tmp_path / "anonymous.toml"
    text = (MISSIONS / "open_field.toml").read_text()
    mission.write_text(text.replace("icao_address = 0xA1B2C3\n", ""))
    proc = subprocess.run(
        companion_cmd("--sysid", "2", "--mission", str(mission), "--connect", "udpin:127.0.0.1:9"),
        capture_output=True, text=True, timeout=60, check=False, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == (
        f"error: {mission}: target.icao_address: required to fly: without the target's 24-bit "
        "ICAO address every ADS-B aircraft in range would be taken for the target "
        "(e.g. icao_address = 0xA1B2C3)"
    )
